"""Tiled bathymetry on a regular local-NED grid: depth queries, beam ray-casts and local grids.

The frame
---------
Everything here is in ONE local NED frame (metres, north/east; depth positive down): the grid's
nodes are at ``north0 + i*dn``, ``east0 + j*de`` for ``i < ni``, ``j < nj``. A geodetic DEM (GEBCO
NetCDF, GeoTIFF) is resampled onto such a grid in a fixed :class:`~sim_core.environment.geodesy.
LocalFrame` by :mod:`hil_bridge.environment.dem` (and ``tools/cut_dem.py``); the tile index records that
frame's origin, and the world must use the same origin for its vehicles (``hil_bridge.environment.dem`` refuses
a mismatch). Resampling once in the rigorous topocentric frame means no per-query geodesy at all:
the hot paths are pure index arithmetic.

The surface
-----------
Depth is exact at grid nodes and bilinear inside each cell (the same interpolation as
:class:`sim_core.fields.SeabedGrid`, so the integrator's contact check and the sensors see the same
seabed). ``nan`` nodes mean "no data"; a cell with any nan node, or a point off the grid, has no
seabed (deep water): ``depth`` returns nan and rays pass through; a ray that comes out of such a
cell already below its neighbour's surface meets the edge of the data as a vertical wall.

Ray-casts are exact against that surface: the ray is walked cell by cell (Amanatides-Woo
traversal) and, inside each cell, the bilinear surface along the ray is a quadratic in the range, so
the first crossing is solved in closed form. Against a plane (or anything the grid represents
exactly) the result is exact to rounding. ``raycast_many`` does a batch (all DVL beams and altimeter
pings of a block) in one compiled call; ``raycast`` is the single-beam form.

Tiles
-----
The grid is cut into square tiles of ``tile_nodes`` cells a side (default about 1500 m) plus an
``overlap_nodes`` border on each side shared with the neighbours, so a small local grid or a short
beam near an edge usually needs one tile. A :class:`TileSource` loads one tile's node array by
index; :class:`TiledBathymetry` keeps at most ``max_tiles`` of them (least recently used evicted)
and loads on demand around every query, so any number of vehicles over a DEM of any size use
bounded memory. Tile ``(ti, tj)`` holds node rows ``max(0, ti*T - k) .. min(ni-1, (ti+1)*T + k)``
(and likewise columns), ``T = tile_nodes``, ``k = overlap_nodes``.

Costs (order of magnitude, on a lightly loaded 2-core machine): ``depth`` ~2-5 us, ``local_grid``
~1-2 us while the vehicle stays in the cached window and ~10 us when it moves on, ``raycast_many``
~20 us per call (Python overhead: patch assembly, two compiled calls) plus ~0.1 us per beam. Batch
a block's beams into one call.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numba
import numpy as np
import numpy.typing as npt

from sim_core.fields import SeabedGrid

__all__ = ["ArrayTileSource", "BathymetryStats", "TileGrid", "TileSource", "TiledBathymetry"]

FloatArray = npt.NDArray[np.float64]

DEFAULT_TILE_M = 1500.0
DEFAULT_OVERLAP_M = 100.0
_MAX_PATCH_NODES = 4_000_000  # beyond this a batch of rays is cast in pieces (memory, not speed)


@dataclass(frozen=True)
class TileGrid:
    """Geometry of a tiled grid: node origin and spacing (m), node counts, tile size and overlap (nodes)."""

    north0_m: float
    east0_m: float
    dn_m: float
    de_m: float
    ni: int
    nj: int
    tile_nodes: int
    overlap_nodes: int

    def __post_init__(self) -> None:
        if not (self.dn_m > 0 and self.de_m > 0):
            raise ValueError("TileGrid: dn_m and de_m must be positive")
        if self.ni < 2 or self.nj < 2 or self.tile_nodes < 1 or self.overlap_nodes < 0:
            raise ValueError("TileGrid: need ni, nj >= 2, tile_nodes >= 1, overlap_nodes >= 0")

    @classmethod
    def for_array(  # noqa: PLR0917 (the grid's own six numbers, positionally as in SeabedGrid)
        cls, shape: tuple[int, int], north0_m: float, east0_m: float, dn_m: float, de_m: float,
        tile_size_m: float = DEFAULT_TILE_M, overlap_m: float = DEFAULT_OVERLAP_M,
    ) -> TileGrid:
        """The tiling of a ``shape`` node array with tiles about ``tile_size_m`` and ``overlap_m`` wide."""
        spacing = max(dn_m, de_m)
        tile_nodes = max(1, round(tile_size_m / spacing))
        overlap_nodes = max(1, math.ceil(overlap_m / spacing)) if overlap_m > 0 else 0
        return cls(north0_m, east0_m, dn_m, de_m, int(shape[0]), int(shape[1]), tile_nodes, overlap_nodes)

    @property
    def n_tiles(self) -> tuple[int, int]:
        """Tiles along north and east."""
        t = self.tile_nodes
        return (-(-(self.ni - 1) // t), -(-(self.nj - 1) // t))

    def tile_rows(self, ti: int) -> tuple[int, int]:
        """Node rows ``[start, stop)`` held by tiles in row ``ti``."""
        t, k = self.tile_nodes, self.overlap_nodes
        return max(0, ti * t - k), min(self.ni, (ti + 1) * t + 1 + k)

    def tile_cols(self, tj: int) -> tuple[int, int]:
        """Node columns ``[start, stop)`` held by tiles in column ``tj``."""
        t, k = self.tile_nodes, self.overlap_nodes
        return max(0, tj * t - k), min(self.nj, (tj + 1) * t + 1 + k)

    def tile_of_node(self, i: int, j: int) -> tuple[int, int]:
        """The tile whose core holds the cell starting at node ``(i, j)``."""
        t = self.tile_nodes
        ti = min(max(i, 0), self.ni - 2) // t
        tj = min(max(j, 0), self.nj - 2) // t
        return ti, tj

    def extent_m(self) -> tuple[float, float, float, float]:
        """(north min, north max, east min, east max) of the grid, metres."""
        return (self.north0_m, self.north0_m + (self.ni - 1) * self.dn_m,
                self.east0_m, self.east0_m + (self.nj - 1) * self.de_m)


@runtime_checkable
class TileSource(Protocol):
    """Something that can load one tile's node array (depth m, positive down, nan = no data)."""

    @property
    def grid(self) -> TileGrid:
        """The geometry of the whole tiled grid."""
        ...

    def load(self, ti: int, tj: int) -> FloatArray | None:
        """Node array of tile ``(ti, tj)`` (shape from ``grid.tile_rows/tile_cols``), or None if all nan."""
        ...


class ArrayTileSource:
    """An in-memory DEM node array, cut into tiles (copies) on demand."""

    def __init__(
        self, depth_m: npt.ArrayLike, north0_m: float, east0_m: float, dn_m: float, de_m: float | None = None,
        *, tile_size_m: float = DEFAULT_TILE_M, overlap_m: float = DEFAULT_OVERLAP_M,
    ) -> None:
        z = np.asarray(depth_m, dtype=float)
        if z.ndim != 2 or min(z.shape) < 2:
            raise ValueError("ArrayTileSource: depth_m must be a 2-D array of at least 2x2 nodes")
        self._z = z
        self._grid = TileGrid.for_array(
            (z.shape[0], z.shape[1]), north0_m, east0_m, dn_m, dn_m if de_m is None else de_m, tile_size_m, overlap_m
        )
        self.loads = 0

    @property
    def grid(self) -> TileGrid:
        return self._grid

    @property
    def array(self) -> FloatArray:
        """The whole node array (read it, do not write it)."""
        return self._z

    def load(self, ti: int, tj: int) -> FloatArray | None:
        self.loads += 1
        r0, r1 = self._grid.tile_rows(ti)
        c0, c1 = self._grid.tile_cols(tj)
        tile = np.array(self._z[r0:r1, c0:c1], dtype=float)
        return None if tile.size == 0 or np.all(np.isnan(tile)) else tile


@dataclass
class BathymetryStats:
    """Counters of a :class:`TiledBathymetry` (for benchmarks and memory tests)."""

    tile_loads: int = 0
    tile_evictions: int = 0
    cache_hits: int = 0
    max_tiles_held: int = 0


class TiledBathymetry:
    """A :class:`sim_core.fields.Seabed` over tiles loaded on demand, at most ``max_tiles`` held.

    Pure given its source: the source does the I/O the caller chose (an array, or a directory the
    caller named).
    """

    def __init__(self, source: TileSource, max_tiles: int = 16) -> None:
        if max_tiles < 1:
            raise ValueError("TiledBathymetry: max_tiles must be >= 1")
        self.source = source
        self.grid = source.grid
        self.max_tiles = max_tiles
        self.stats = BathymetryStats()
        self._cache: OrderedDict[tuple[int, int], tuple[int, int, FloatArray | None]] = OrderedDict()
        self._last_key: tuple[int, int] | None = None
        self._last_entry: tuple[int, int, FloatArray | None] | None = None
        self._last_grid_key: tuple[int, int, int, int] | None = None
        self._last_grid: SeabedGrid | None = None

    # ----------------------------------------------------------------------------------- tiles
    @property
    def tiles_in_memory(self) -> int:
        """How many tiles are held now."""
        return len(self._cache)

    @property
    def bytes_in_memory(self) -> int:
        """Bytes of tile arrays held now."""
        return sum(a.nbytes for _, _, a in self._cache.values() if a is not None)

    def _tile(self, ti: int, tj: int) -> tuple[int, int, FloatArray | None]:
        key = (ti, tj)
        if key == self._last_key and self._last_entry is not None:
            # the same tile as the previous query: already the most recent in the LRU order
            self.stats.cache_hits += 1
            return self._last_entry
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            self.stats.cache_hits += 1
            self._last_key, self._last_entry = key, hit
            return hit
        arr = self.source.load(ti, tj)
        r0, _ = self.grid.tile_rows(ti)
        c0, _ = self.grid.tile_cols(tj)
        entry = (r0, c0, arr)
        self._cache[key] = entry
        self.stats.tile_loads += 1
        while len(self._cache) > self.max_tiles:
            self._cache.popitem(last=False)
            self.stats.tile_evictions += 1
        self._last_key, self._last_entry = key, entry
        self.stats.max_tiles_held = max(self.stats.max_tiles_held, len(self._cache))
        return entry

    def prefetch(self, north_m: float, east_m: float, radius_m: float) -> None:
        """Load the tiles within ``radius_m`` of a point (call around each vehicle when it moves on)."""
        g = self.grid
        i0, i1, j0, j1 = self._node_box(north_m - radius_m, north_m + radius_m, east_m - radius_m, east_m + radius_m)
        if i1 <= i0 or j1 <= j0:
            return
        ti0, tj0 = g.tile_of_node(i0, j0)
        ti1, tj1 = g.tile_of_node(i1 - 1, j1 - 1)
        for ti in range(ti0, ti1 + 1):
            for tj in range(tj0, tj1 + 1):
                self._tile(ti, tj)

    # ----------------------------------------------------------------------------------- depth
    def depth(self, north_m: float, east_m: float) -> float:
        """Seabed depth (m) at a point: exact at nodes, bilinear between, nan off the grid or in no-data cells."""
        g = self.grid
        fi = (north_m - g.north0_m) / g.dn_m
        fj = (east_m - g.east0_m) / g.de_m
        if not (0.0 <= fi <= g.ni - 1 and 0.0 <= fj <= g.nj - 1):
            return math.nan
        i = min(int(fi), g.ni - 2)
        j = min(int(fj), g.nj - 2)
        r0, c0, z = self._tile(i // g.tile_nodes, j // g.tile_nodes)
        if z is None:
            return math.nan
        ti = fi - i
        tj = fj - j
        a = i - r0
        b = j - c0
        item = z.item  # Python floats: scalar arithmetic on numpy scalars is several times slower
        z00, z01, z10, z11 = item(a, b), item(a, b + 1), item(a + 1, b), item(a + 1, b + 1)
        return (1 - ti) * ((1 - tj) * z00 + tj * z01) + ti * ((1 - tj) * z10 + tj * z11)

    def depth_many(self, north_m: npt.ArrayLike, east_m: npt.ArrayLike) -> FloatArray:
        """Vectorised :meth:`depth` over arrays of points (grouped by tile)."""
        g = self.grid
        n = np.asarray(north_m, dtype=float)
        e = np.asarray(east_m, dtype=float)
        n, e = np.broadcast_arrays(n, e)
        shape = n.shape
        n = n.ravel()
        e = e.ravel()
        out = np.full(n.shape, np.nan)
        fi = (n - g.north0_m) / g.dn_m
        fj = (e - g.east0_m) / g.de_m
        inside = (fi >= 0) & (fi <= g.ni - 1) & (fj >= 0) & (fj <= g.nj - 1)
        idx = np.nonzero(inside)[0]
        if idx.size:
            i = np.minimum(fi[idx].astype(np.int64), g.ni - 2)
            j = np.minimum(fj[idx].astype(np.int64), g.nj - 2)
            key = (i // g.tile_nodes) * (g.n_tiles[1] + 1) + j // g.tile_nodes
            for k in np.unique(key):
                sel = key == k
                ii, jj = i[sel], j[sel]
                r0, c0, z = self._tile(int(ii[0]) // g.tile_nodes, int(jj[0]) // g.tile_nodes)
                if z is None:
                    continue
                ti = fi[idx[sel]] - ii
                tj = fj[idx[sel]] - jj
                a = ii - r0
                b = jj - c0
                out[idx[sel]] = (1 - ti) * ((1 - tj) * z[a, b] + tj * z[a, b + 1]) + ti * (
                    (1 - tj) * z[a + 1, b] + tj * z[a + 1, b + 1]
                )
        return out.reshape(shape)

    # ----------------------------------------------------------------------------------- patches
    def _node_box(self, n_lo: float, n_hi: float, e_lo: float, e_hi: float) -> tuple[int, int, int, int]:
        """Node index box ``[i0, i1) x [j0, j1)`` covering a metre box, clipped to the grid (may be empty)."""
        g = self.grid
        i0 = max(0, math.floor((n_lo - g.north0_m) / g.dn_m))
        i1 = min(g.ni, math.floor((n_hi - g.north0_m) / g.dn_m) + 2)
        j0 = max(0, math.floor((e_lo - g.east0_m) / g.de_m))
        j1 = min(g.nj, math.floor((e_hi - g.east0_m) / g.de_m) + 2)
        return i0, i1, j0, j1

    def patch(self, i0: int, i1: int, j0: int, j1: int) -> FloatArray:
        """Node array of rows ``[i0, i1)`` and columns ``[j0, j1)`` (global indices, may lie off the grid: nan).

        A view into one tile when one tile holds it all (do not write to it), else a fresh array.
        """
        g = self.grid
        inside = i0 >= 0 and j0 >= 0 and i0 < i1 <= g.ni and j0 < j1 <= g.nj
        if inside:
            ti, tj = g.tile_of_node(i0, j0)
            r0, r1 = g.tile_rows(ti)
            c0, c1 = g.tile_cols(tj)
            if r0 <= i0 and i1 <= r1 and c0 <= j0 and j1 <= c1:
                _, _, z = self._tile(ti, tj)
                if z is not None:
                    return z[i0 - r0 : i1 - r0, j0 - c0 : j1 - c0]
        out = np.full((max(i1 - i0, 0), max(j1 - j0, 0)), np.nan)
        a0, a1 = max(i0, 0), min(i1, g.ni)
        b0, b1 = max(j0, 0), min(j1, g.nj)
        if a1 <= a0 or b1 <= b0:
            return out
        t = g.tile_nodes
        for ti in range(min(a0, g.ni - 2) // t, min(a1 - 1, g.ni - 2) // t + 1):
            for tj in range(min(b0, g.nj - 2) // t, min(b1 - 1, g.nj - 2) // t + 1):
                r0, c0, z = self._tile(ti, tj)
                if z is None:
                    continue
                # copy this tile's core rows/cols (plus the closing node) that fall in the request
                ra, rb = max(a0, ti * t), min(a1, (ti + 1) * t + 1)
                ca, cb = max(b0, tj * t), min(b1, (tj + 1) * t + 1)
                out[ra - i0 : rb - i0, ca - j0 : cb - j0] = z[ra - r0 : rb - r0, ca - c0 : cb - c0]
        return out

    def local_grid(self, north_m: float, east_m: float, half_size_m: float) -> SeabedGrid:
        """The DEM nodes covering ``half_size_m`` around a point, as a :class:`SeabedGrid` (nan = no seabed).

        Node positions are the DEM's own, so the grid's bilinear depth equals :meth:`depth`. The last
        grid is returned again (same object) while the requested window covers the same nodes.
        """
        g = self.grid
        h = abs(half_size_m)
        # a spare node on each side, so the window's own edges never round off the grid
        i0 = math.floor((north_m - h - g.north0_m) / g.dn_m) - 1
        i1 = math.floor((north_m + h - g.north0_m) / g.dn_m) + 3
        j0 = math.floor((east_m - h - g.east0_m) / g.de_m) - 1
        j1 = math.floor((east_m + h - g.east0_m) / g.de_m) + 3
        key = (i0, i1, j0, j1)
        if key == self._last_grid_key and self._last_grid is not None:
            return self._last_grid
        z = self.patch(i0, i1, j0, j1)
        sg = SeabedGrid(g.north0_m + i0 * g.dn_m, g.east0_m + j0 * g.de_m, g.dn_m, g.de_m, z)
        self._last_grid_key = key
        self._last_grid = sg
        return sg

    # ----------------------------------------------------------------------------------- rays
    def raycast(self, origin_ned_m: npt.ArrayLike, direction_ned: npt.ArrayLike, max_range_m: float) -> float:
        """Range (m) along a unit direction from an origin to the seabed; nan if none within ``max_range_m``.

        nan also when the origin is under the seabed (as :class:`sim_core.fields.PlaneSeabed`).
        """
        o = np.asarray(origin_ned_m, dtype=float).reshape(1, 3)
        d = np.asarray(direction_ned, dtype=float).reshape(1, 3)
        return float(self.raycast_many(o, d, max_range_m)[0])

    def raycast_many(
        self, origins_ned_m: npt.ArrayLike, directions_ned: npt.ArrayLike, max_range_m: npt.ArrayLike
    ) -> FloatArray:
        """Ranges (m) for ``N`` rays: origins ``[N, 3]``, unit directions ``[N, 3]``, max range scalar or ``[N]``."""
        o = np.ascontiguousarray(origins_ned_m, dtype=np.float64).reshape(-1, 3)
        d = np.ascontiguousarray(directions_ned, dtype=np.float64).reshape(-1, 3)
        n = o.shape[0]
        if isinstance(max_range_m, (int, float)):
            r = np.full(n, float(max_range_m))
        else:
            r = np.ascontiguousarray(np.broadcast_to(np.asarray(max_range_m, dtype=np.float64), (n,)))
        out = np.full(n, np.nan)
        if n == 0:
            return out
        n_lo, n_hi, e_lo, e_hi = _ray_box(o, d, r)
        g = self.grid
        nodes = ((n_hi - n_lo) / g.dn_m + 3) * ((e_hi - e_lo) / g.de_m + 3)
        if nodes > _MAX_PATCH_NODES and n > 1:
            half = n // 2
            out[:half] = self.raycast_many(o[:half], d[:half], r[:half])
            out[half:] = self.raycast_many(o[half:], d[half:], r[half:])
            return out
        # one spare node each side: a point on a node line must not round out of the patch when its
        # index is recomputed from the patch's own origin
        i0 = math.floor((n_lo - g.north0_m) / g.dn_m) - 1
        i1 = math.floor((n_hi - g.north0_m) / g.dn_m) + 3
        j0 = math.floor((e_lo - g.east0_m) / g.de_m) - 1
        j1 = math.floor((e_hi - g.east0_m) / g.de_m) + 3
        z = np.ascontiguousarray(self.patch(i0, i1, j0, j1))
        _raycast_kernel(z, g.north0_m + i0 * g.dn_m, g.east0_m + j0 * g.de_m, g.dn_m, g.de_m, o, d, r, out)
        return out


@numba.njit(cache=True)
def _ray_box(o: FloatArray, d: FloatArray, r: FloatArray) -> tuple[float, float, float, float]:
    """North/east bounding box of a batch of ray segments."""
    n_lo = n_hi = o[0, 0]
    e_lo = e_hi = o[0, 1]
    for k in range(o.shape[0]):
        for t in (0.0, r[k]):
            pn = o[k, 0] + t * d[k, 0]
            pe = o[k, 1] + t * d[k, 1]
            n_lo = min(n_lo, pn)
            n_hi = max(n_hi, pn)
            e_lo = min(e_lo, pe)
            e_hi = max(e_hi, pe)
    return n_lo, n_hi, e_lo, e_hi


@numba.njit(cache=True)
def _first_root(A: float, B: float, C: float, t_lo: float, t_hi: float) -> float:
    """Smallest root of ``A t^2 + B t + C`` in ``[t_lo, t_hi]`` (with a rounding tolerance), else -1."""
    eps = 1e-9 * (1.0 + abs(t_hi))
    best = -1.0
    if abs(A) < 1e-14 * (abs(B) + abs(C) + 1e-300):
        if B != 0.0:
            t = -C / B
            if t_lo - eps <= t <= t_hi + eps:
                best = max(t, t_lo)
        return best
    disc = B * B - 4.0 * A * C
    if disc < 0.0:
        return -1.0
    sq = math.sqrt(disc)
    # numerically stable pair of roots
    q = -0.5 * (B + sq) if B >= 0.0 else -0.5 * (B - sq)
    r1 = q / A
    r2 = C / q if q != 0.0 else r1
    lo = min(r1, r2)
    hi = max(r1, r2)
    if t_lo - eps <= lo <= t_hi + eps:
        return max(lo, t_lo)
    if t_lo - eps <= hi <= t_hi + eps:
        return max(hi, t_lo)
    return -1.0


@numba.njit(cache=True)
def _raycast_kernel(  # noqa: PLR0917 (numba kernels take plain positional arrays)
    z: FloatArray, n0: float, e0: float, dn: float, de: float,
    o: FloatArray, d: FloatArray, rmax: FloatArray, out: FloatArray,
) -> None:
    ni, nj = z.shape
    for k in range(o.shape[0]):
        fi0 = (o[k, 0] - n0) / dn
        fj0 = (o[k, 1] - e0) / de
        od = o[k, 2]
        di = d[k, 0] / dn
        dj = d[k, 1] / de
        dd = d[k, 2]
        tmax = rmax[k]
        i = int(math.floor(fi0))  # noqa: RUF046 (numba: keep the integer type explicit)
        j = int(math.floor(fj0))  # noqa: RUF046
        # traversal set-up (Amanatides & Woo 1987): range to the next row/column boundary and per cell
        if di > 0.0:
            si = 1
            ti_next = (i + 1 - fi0) / di
            ti_step = 1.0 / di
        elif di < 0.0:
            si = -1
            ti_next = (i - fi0) / di
            ti_step = -1.0 / di
        else:
            si = 0
            ti_next = math.inf
            ti_step = math.inf
        if dj > 0.0:
            sj = 1
            tj_next = (j + 1 - fj0) / dj
            tj_step = 1.0 / dj
        elif dj < 0.0:
            sj = -1
            tj_next = (j - fj0) / dj
            tj_step = -1.0 / dj
        else:
            sj = 0
            tj_next = math.inf
            tj_step = math.inf
        t_in = 0.0
        result = math.nan
        first = True
        while t_in <= tmax:
            t_out = min(ti_next, tj_next, tmax)
            if 0 <= i < ni - 1 and 0 <= j < nj - 1:
                z00 = z[i, j]
                z10 = z[i + 1, j]
                z01 = z[i, j + 1]
                z11 = z[i + 1, j + 1]
                if not (math.isnan(z00) or math.isnan(z10) or math.isnan(z01) or math.isnan(z11)):
                    u0 = fi0 - i
                    v0 = fj0 - j
                    b = z10 - z00
                    c = z01 - z00
                    e = z11 - z10 - z01 + z00
                    # seabed minus ray depth along the ray: A t^2 + B t + C (> 0 while above the bottom)
                    A = e * di * dj
                    B = b * di + c * dj + e * (u0 * dj + v0 * di) - dd
                    C = z00 + b * u0 + c * v0 + e * u0 * v0 - od
                    if A * t_in * t_in + B * t_in + C < 0.0:
                        if first:
                            break  # origin under the seabed: no reading (as PlaneSeabed)
                        # entered from a no-data cell (or off the DEM) already below this cell's
                        # surface: the beam meets the DEM's edge, a vertical wall, where it enters
                        result = t_in
                        break
                    t = _first_root(A, B, C, t_in, t_out)
                    if t >= 0.0:
                        result = t
                        break
            first = False
            if t_out >= tmax:
                break
            t_in = t_out
            if ti_next < tj_next:
                i += si
                ti_next += ti_step
            else:
                j += sj
                tj_next += tj_step
            if (si != 0 and (i < -1 or i > ni)) or (sj != 0 and (j < -1 or j > nj)):
                break
        out[k] = result
