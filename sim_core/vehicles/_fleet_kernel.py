"""Compiled fleet loop: many gliders stepped in one call (numba, lazy import).

Each glider is stepped by the SAME compiled single-glider kernel
(:func:`sim_core.vehicles._kernels.run_6dof` / :func:`~sim_core.vehicles._kernels.run_kinematic`) on its
own rows of the fleet's arrays, so every glider's numbers are bit-for-bit those of a
:class:`~sim_core.vehicles.glider.Glider6DOF` stepped alone (fastmath off in both; the loop over gliders
only distributes whole gliders over the threads, it never splits or reorders one glider's arithmetic).
The single-glider kernels are unchanged; only the loop here is compiled twice, with ``parallel=True``
(:func:`fleet_parallel`, a ``prange`` over gliders) and without (:func:`fleet_serial`, one thread: for
a handful of gliders in a process that already has its own parallelism, such as a dask worker).

Arrays (N gliders):

* per glider: ``NST`` int64[N] steps (0: left alone this call), ``KIN`` bool[N] (kinematic model, else
  6-DOF), ``X`` [N, 12], ``ACT`` [N, 6], ``SP`` [N, 4], ``ST`` [N, 4], ``P`` [N, n_params], ``LIM`` [N, 8],
  ``DIRECT`` bool[N], ``T0`` int64[N] (its time; ``T1`` receives the new one);
* the current, padded: ``CD``/``CN``/``CE``/``CV`` [N, kmax] of which glider i uses the first
  ``KC[i]`` columns, ``OFF`` [N, 3];
* the water tables and seabed grids, shared where gliders share them: ``WC`` [W, kmax, 3] with glider i
  on table ``WI[i]`` of ``KW[WI[i]]`` rows (0 rows: the profile's constant density), ``SBG`` [G, 5],
  ``SBZ`` [G, nmax * mmax] with glider i on grid ``GI[i]`` of ``SBN[GI[i]]`` = (rows, columns), stored
  row-major in its first rows x columns entries;
* the record: glider i writes its rows into row ``RROW[i]`` of ``O_T`` [R, n], ``O_ETA``/``O_NU``/``O_NUD``
  [R, n, 6], ``O_CUR`` [R, n, 3], ``O_ACT`` [R, n, 5], ``O_CON`` bool[R, n] from column ``L0[i]`` on when
  ``RROW[i] >= 0`` (the fleet's trajectories are views of these rows), and records nothing otherwise.

The views a glider is handed (``CD[i, :KC[i]]``, ``SBZ[g, :ni * nj]`` as [ni, nj], C-contiguous as its
own) hold exactly the values of its own arrays, so the kernel reads the same numbers as when the
glider is stepped alone.
"""

# ruff: noqa: PLR0917  (numba kernels take flat arrays positionally)
from __future__ import annotations

from types import FunctionType

import numpy as np
from numba import njit, prange

from sim_core.vehicles._kernels import run_6dof, run_kinematic

__all__ = ["fleet_parallel", "fleet_serial"]


def _fleet(  # type: ignore[no-untyped-def]
    NST, KIN, X, ACT, SP, LIM, DIRECT, P, CD, CN, CE, CV, KC, OFF, WC, KW, WI, SBG, SBZ, SBN, GI, dt, dt_ns, T0, ST,
    RROW, L0, O_T, O_ETA, O_NU, O_NUD, O_CUR, O_ACT, O_CON, T1,
):
    """Advance glider i NST[i] steps of its model (see the module docstring); new times into T1."""
    N = X.shape[0]
    no_sched = np.zeros((0, 4))
    for i in prange(N):
        n = NST[i]
        if n <= 0:
            T1[i] = T0[i]
            continue
        k = KC[i]
        w = WI[i]
        g = GI[i]
        wc = WC[w, : KW[w]]
        sbz = SBZ[g, : SBN[g, 0] * SBN[g, 1]].reshape((SBN[g, 0], SBN[g, 1]))  # C-contiguous, as alone
        r = RROW[i]
        a = L0[i]
        rec = r >= 0
        if not rec:
            r = 0  # a row of the record arrays is passed but never written (rec False)
            a = 0
        if KIN[i]:
            T1[i] = run_kinematic(
                n, X[i], ACT[i], SP[i], LIM[i], DIRECT[i], P[i], CD[i, :k], CN[i, :k], CE[i, :k], CV[i, :k], OFF[i],
                wc, no_sched, SBG[g], sbz, dt, T0[i], dt_ns, ST[i], rec,
                O_T[r, a:], O_ETA[r, a:], O_NU[r, a:], O_NUD[r, a:], O_CUR[r, a:], O_ACT[r, a:], O_CON[r, a:],
            )
        else:
            T1[i] = run_6dof(
                n, X[i], ACT[i], SP[i], LIM[i], DIRECT[i], P[i], CD[i, :k], CN[i, :k], CE[i, :k], CV[i, :k], OFF[i],
                wc, no_sched, SBG[g], sbz, dt, T0[i], dt_ns, ST[i], rec,
                O_T[r, a:], O_ETA[r, a:], O_NU[r, a:], O_NUD[r, a:], O_CUR[r, a:], O_ACT[r, a:], O_CON[r, a:],
            )


def _named(name: str) -> FunctionType:
    """A copy of :func:`_fleet` under its own name: numba's cache files are named by the function's
    qualified name, and the two compilations must not share one."""
    f = FunctionType(_fleet.__code__, _fleet.__globals__, name)
    f.__qualname__ = name
    f.__doc__ = _fleet.__doc__
    return f


fleet_parallel = njit(cache=True, parallel=True, error_model="numpy")(_named("fleet_parallel"))
fleet_serial = njit(cache=True, error_model="numpy")(_named("fleet_serial"))
