"""Batched beam ray-casts against any :class:`~sim_core.fields.Seabed`.

A DVL at 2 Hz casts 8 beams a second and the altimeter one more; one Python ray-cast per beam would
cost more than the physics. So every beam of a block is cast at once:

* a seabed with a ``raycast_many(origins, directions, max_range_m)`` method (the tiled DEM) does it;
* a :class:`~sim_core.fields.PlaneSeabed` is intersected analytically;
* anything else through its ``local_grid`` around the beams: march along every ray on the grid's
  bilinear surface, bracket the first crossing, then bisect and interpolate (exact for a plane,
  whose bilinear grid is the plane itself).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sim_core.fields import PlaneSeabed, Seabed, SeabedGrid

__all__ = ["grid_depth_many", "raycast_many", "segment_clear"]

FloatArray = npt.NDArray[np.float64]


def grid_depth_many(grid: SeabedGrid, north_m: FloatArray, east_m: FloatArray) -> FloatArray:
    """Bilinear seabed depth of a :class:`SeabedGrid` at many points; nan outside the grid."""
    fi = (np.asarray(north_m, dtype=float) - grid.north0_m) / grid.dn_m
    fj = (np.asarray(east_m, dtype=float) - grid.east0_m) / grid.de_m
    ni, nj = grid.depth_m.shape
    inside = (fi >= 0.0) & (fi <= ni - 1) & (fj >= 0.0) & (fj <= nj - 1)
    fi = np.where(inside, fi, 0.0)
    fj = np.where(inside, fj, 0.0)
    i = np.minimum(fi.astype(np.intp), ni - 2)
    j = np.minimum(fj.astype(np.intp), nj - 2)
    ti = fi - i
    tj = fj - j
    z = grid.depth_m
    d = (1 - ti) * ((1 - tj) * z[i, j] + tj * z[i, j + 1]) + ti * ((1 - tj) * z[i + 1, j] + tj * z[i + 1, j + 1])
    return np.where(inside, d, np.nan)


def _plane_raycast(plane: PlaneSeabed, o: FloatArray, d: FloatArray, max_range_m: float) -> FloatArray:
    # plane: z - sn*x - se*y - d0 = 0, normal (-sn, -se, 1): same algebra as PlaneSeabed.raycast
    n = np.array([-plane.slope_north, -plane.slope_east, 1.0])
    denom = d @ n
    gap = plane.depth0_m - o @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        r = gap / denom
    ok = (denom > 0.0) & (gap >= 0.0) & (r <= max_range_m)
    return np.where(ok, r, np.nan)


def _grid_raycast(grid: SeabedGrid, o: FloatArray, d: FloatArray, max_range_m: float) -> FloatArray:
    m = o.shape[0]
    h = 0.5 * min(grid.dn_m, grid.de_m)
    k = min(max(int(np.ceil(max_range_m / h)), 2), 2000)
    s = np.linspace(0.0, max_range_m, k + 1)
    pts = o[:, None, :] + s[None, :, None] * d[:, None, :]
    gap = grid_depth_many(grid, pts[..., 0], pts[..., 1]) - pts[..., 2]  # > 0: above the seabed
    below = gap <= 0.0
    hit = below.any(axis=1)
    first = np.argmax(below, axis=1)
    out = np.full(m, np.nan)
    # a beam that starts at or under the seabed has no range
    ok = hit & (first > 0)
    if not np.any(ok):
        return out
    idx = np.nonzero(ok)[0]
    lo = s[first[idx] - 1].copy()
    hi = s[first[idx]].copy()
    oo, dd = o[idx], d[idx]

    def gap_at(r: FloatArray) -> FloatArray:
        p = oo + r[:, None] * dd
        return grid_depth_many(grid, p[:, 0], p[:, 1]) - p[:, 2]

    for _ in range(6):
        mid = 0.5 * (lo + hi)
        g = gap_at(mid)
        above = g > 0.0
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    glo, ghi = gap_at(lo), gap_at(hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = lo + (hi - lo) * glo / (glo - ghi)
    r = np.where(np.isfinite(r), r, hi)
    out[idx] = r
    return out


def raycast_many(
    seabed: Seabed | None,
    origins_ned_m: FloatArray,
    directions_ned: FloatArray,
    max_range_m: float,
    grid: SeabedGrid | None = None,
) -> FloatArray:
    """Range along each unit direction [m, 3] from each origin [m, 3] to the seabed; nan if none in range.

    ``grid``: a local grid already fetched for this block (used when the seabed has no batched
    ray-cast of its own).
    """
    o = np.asarray(origins_ned_m, dtype=float).reshape(-1, 3)
    d = np.asarray(directions_ned, dtype=float).reshape(-1, 3)
    if seabed is None or o.shape[0] == 0:
        return np.full(o.shape[0], np.nan)
    if isinstance(seabed, PlaneSeabed):
        return _plane_raycast(seabed, o, d, max_range_m)
    many = getattr(seabed, "raycast_many", None)
    if many is not None:
        return np.asarray(many(o, d, max_range_m), dtype=float).reshape(-1)
    if grid is None:
        c = o.mean(axis=0)
        half = float(np.max(np.abs(o[:, :2] - c[:2]))) + max_range_m + 1.0
        grid = seabed.local_grid(float(c[0]), float(c[1]), half)
    return _grid_raycast(grid, o, d, max_range_m)


def segment_clear(
    seabed: Seabed | None, a_ned_m: FloatArray, b_ned_m: FloatArray, n_points: int = 16, *,
    clearance_m: float = 0.0, grid: SeabedGrid | None = None,
) -> npt.NDArray[np.bool_]:
    """Whether each straight segment a[i] -> b[i] stays above the seabed (by ``clearance_m``).

    Checked at ``n_points`` evenly spaced interior points (an acoustic path grazing a ridge between
    two of them is missed: choose ``n_points`` for the DEM's resolution). Unknown seabed = clear.
    ``grid``: a local grid of the seabed already at hand, used where it covers the points.
    """
    a = np.asarray(a_ned_m, dtype=float).reshape(-1, 3)
    b = np.asarray(b_ned_m, dtype=float).reshape(-1, 3)
    if seabed is None or a.shape[0] == 0:
        return np.ones(a.shape[0], dtype=bool)
    f = np.linspace(0.0, 1.0, n_points + 2)[1:-1]
    p = a[:, None, :] + f[None, :, None] * (b - a)[:, None, :]
    flat = p.reshape(-1, 3)
    z = grid_depth_many(grid, flat[:, 0], flat[:, 1]) if grid is not None else None
    if isinstance(seabed, PlaneSeabed):
        z = seabed.depth0_m + seabed.slope_north * flat[:, 0] + seabed.slope_east * flat[:, 1]
    elif z is not None and not np.isnan(z).any():
        pass  # all inside the grid
    else:
        many = getattr(seabed, "depth_many", None)
        if many is not None:
            z = np.asarray(many(flat[:, 0], flat[:, 1]), dtype=float)
        else:
            z = np.array([seabed.depth(float(x), float(y)) for x, y in flat[:, :2]])
    gap = z.reshape(p.shape[:2]) - p[..., 2]
    return np.all(~(gap < clearance_m), axis=1)
