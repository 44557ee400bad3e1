"""Compiled per-beam arithmetic of the multibeam (numba): the seabed's slope under every sounding.

Imported on the multibeam's first block; numba caches the machine code on disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["grid_gradient"]

F = npt.NDArray[np.float64]


@numba.njit(cache=True)
def grid_gradient(z: F, n0: float, e0: float, dn: float, de: float, pn: F, pe: F) -> tuple[F, F]:  # noqa: PLR0917
    """(d depth / d north, d depth / d east) of the grid's bilinear surface at points; nan off the grid.

    The derivative of the same bilinear interpolation :func:`sim_core.sensors.raycast.grid_depth_many`
    evaluates, inside the cell holding each point.
    """
    m = pn.shape[0]
    gn = np.full(m, np.nan)
    ge = np.full(m, np.nan)
    ni, nj = z.shape
    for k in range(m):
        fi = (pn[k] - n0) / dn
        fj = (pe[k] - e0) / de
        if not (fi >= 0.0 and fi <= ni - 1 and fj >= 0.0 and fj <= nj - 1):
            continue
        i = min(int(fi), ni - 2)
        j = min(int(fj), nj - 2)
        ti = fi - i
        tj = fj - j
        z00, z01, z10, z11 = z[i, j], z[i, j + 1], z[i + 1, j], z[i + 1, j + 1]
        if math.isnan(z00) or math.isnan(z01) or math.isnan(z10) or math.isnan(z11):
            continue
        gn[k] = ((1.0 - tj) * (z10 - z00) + tj * (z11 - z01)) / dn
        ge[k] = ((1.0 - ti) * (z01 - z00) + ti * (z11 - z10)) / de
    return gn, ge
