"""Currents, temperature and salinity from ocean-model output: interpolation in space and time, in tiles.

The file reading lives in :mod:`hil_bridge.environment.ocean_model`, which implements
:class:`OceanSource` (grid geometry, times, and one tile of one time slice at a time, velocities
already rotated to east/north); everything here is pure arithmetic on those tiles.

Grid and index. The model's horizontal grid has ``ny`` rows (j) and ``nx`` columns (i). A source's
``index(lat, lon)`` gives fractional ``(fj, fi)`` (exact for a regular lat/lon or projected grid;
linear within triangles of nodes for a curvilinear ROMS grid). Tiles are ``tile_nodes`` square plus
one shared node row/column, so every cell lies inside one tile.

Interpolation (:meth:`OceanField.sample`):

* vertical: at each of the cell's four corner columns, linear in depth between the column's wet
  levels (z-levels are the same everywhere; s-levels have per-column depths), holding the top value
  above the first level and the deepest wet value below the last (a z-level file masks levels under
  the seabed);
* horizontal: bilinear in ``(fj, fi)`` over the wet corners, the weights renormalised when some
  corners are land (so a coastal point sees the water next to it, not zero); exact at nodes;
* time: linear between the two bracketing fields; before the first or after the last field a
  :class:`OceanTimeError` unless the policy is ``"hold"`` (the nearest field is used).

A point with no wet corner is LAND: the current there is zero (never nan), temperature and salinity
are nan, and the sample says so (``land``); :class:`OceanCurrentSource` counts the blocks a vehicle
spends on land and warns once each time it enters.

Memory: at most ``max_tiles`` (tile, time) arrays are held, least recently used evicted.
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Protocol

import numba
import numpy as np
import numpy.typing as npt

from sim_core.errors import SimCoreError
from sim_core.fields import CurrentProfile

__all__ = [
    "TIME_POLICIES",
    "OceanCurrentSource",
    "OceanField",
    "OceanLandWarning",
    "OceanSample",
    "OceanSource",
    "OceanTile",
    "OceanTimeError",
]

FloatArray = npt.NDArray[np.float64]
TIME_POLICIES = ("error", "hold")


class OceanTimeError(SimCoreError, ValueError):
    """A time outside the ocean model's fields (and the policy is not ``hold``)."""


class OceanLandWarning(UserWarning):
    """A vehicle is on a land cell of the ocean model: it gets zero current there."""


@dataclass(frozen=True)
class OceanTile:
    """One tile of one time slice: node rows ``j0 ..`` and columns ``i0 ..`` of the full grid.

    ``depth_m`` is ``[nz]`` (z-levels) or ``[nz, ny, nx]`` (s-levels, per column), positive down,
    ascending along the first axis. Velocities ``[nz, ny, nx]`` m/s east and north, nan where dry;
    ``temperature_c`` and ``salinity`` likewise or None when the model has none.
    """

    j0: int
    i0: int
    depth_m: FloatArray
    east_m_s: FloatArray
    north_m_s: FloatArray
    temperature_c: FloatArray | None = None
    salinity: FloatArray | None = None

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.depth_m, self.east_m_s, self.north_m_s, self.temperature_c,
                                      self.salinity) if a is not None)


class OceanSource(Protocol):
    """An ocean model's grid and tiles (``hil_bridge.environment.ocean_model`` implements it)."""

    name: str
    shape: tuple[int, int]
    """(ny, nx) nodes."""
    tile_nodes: int
    times_utc_ns: npt.NDArray[np.int64]
    """UTC of each field, ns since 1970, ascending."""
    levels_m: FloatArray
    """Representative depths of the model's levels (the z-levels; for s-levels, at the deepest column)."""
    has_ts: bool

    def index(self, lat_deg: FloatArray, lon_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Fractional (row j, column i) of points; nan off the grid."""
        ...

    def load(self, tj: int, ti: int, k: int) -> OceanTile:
        """Tile (tj, ti) of field k."""
        ...


@dataclass(frozen=True)
class OceanSample:
    """The water at points: east/north current m/s (0 on land), temperature deg C and salinity (nan if none)."""

    east_m_s: FloatArray
    north_m_s: FloatArray
    temperature_c: FloatArray
    salinity: FloatArray
    land: npt.NDArray[np.bool_]


def _column_at(depths: FloatArray, values: FloatArray, z: float) -> float:
    """Linear in depth over the wet levels of one column, ends held; nan if the column is dry."""
    ok = np.isfinite(values)
    if not ok.any():
        return math.nan
    return float(np.interp(z, depths[ok], values[ok]))


@dataclass(frozen=True)
class _Prepared:
    """A tile ready for interpolation: fields stacked [4, nz, ny, nx] with each column's dry levels filled
    by its nearest wet level (so vertical interpolation is weights only), and which columns are wet."""

    j0: int
    i0: int
    depth_m: FloatArray
    values: FloatArray
    wet: npt.NDArray[np.bool_]
    """[4, ny, nx]: the column has at least one wet level."""
    nbytes: int


def _prepare(t: OceanTile) -> _Prepared:
    shape = t.east_m_s.shape
    nan = np.full(shape, np.nan)
    v = np.stack([t.east_m_s, t.north_m_s, nan if t.temperature_c is None else t.temperature_c,
                  nan if t.salinity is None else t.salinity]).astype(float)
    ok = np.isfinite(v)
    nz = shape[0]
    idx = np.where(ok, np.arange(nz)[None, :, None, None], -1)
    down = np.maximum.accumulate(idx, axis=1)  # the nearest wet level above (or at) each level
    rev = np.where(ok, np.arange(nz)[None, :, None, None], nz)
    up = np.minimum.accumulate(rev[:, ::-1], axis=1)[:, ::-1]  # the nearest wet level below
    src = np.where(down >= 0, down, np.minimum(up, nz - 1))
    filled = np.take_along_axis(v, src, axis=1)
    wet = ok.any(axis=1)
    return _Prepared(t.j0, t.i0, t.depth_m, filled, wet, filled.nbytes + wet.nbytes + t.depth_m.nbytes)


@numba.njit(cache=True)
def _zlevel_corners(values: FloatArray, wet: npt.NDArray[np.bool_], dep: FloatArray, a: npt.NDArray[np.int64],  # noqa: PLR0917
                    b: npt.NDArray[np.int64], w4: FloatArray, zq: FloatArray) -> FloatArray:
    """[4 fields, len(zq)]: z-level columns at 4 corners, linear in depth (ends held), weighted over wet corners."""
    nf, nz = values.shape[0], values.shape[1]
    nd = zq.shape[0]
    out = np.full((nf, nd), np.nan)
    for f in range(nf):
        ws = 0.0
        for c in range(4):
            if w4[c] > 0.0 and wet[f, a[c], b[c]]:
                ws += w4[c]
        if ws <= 0.0:
            continue
        for d in range(nd):
            z = min(max(zq[d], dep[0]), dep[nz - 1])
            k1 = 1
            while k1 < nz - 1 and dep[k1] <= z:
                k1 += 1
            t = 0.0 if nz == 1 else (z - dep[k1 - 1]) / (dep[k1] - dep[k1 - 1])
            acc = 0.0
            for c in range(4):
                if w4[c] > 0.0 and wet[f, a[c], b[c]]:
                    lo = values[f, k1 - 1, a[c], b[c]] if nz > 1 else values[f, 0, a[c], b[c]]
                    hi = values[f, k1, a[c], b[c]] if nz > 1 else lo
                    acc += w4[c] * (lo * (1.0 - t) + hi * t)
            out[f, d] = acc / ws
    return out


class OceanField:
    """Interpolated water from an :class:`OceanSource` (see the module docstring)."""

    def __init__(self, source: OceanSource, *, max_tiles: int = 32, time_policy: str = "error") -> None:
        if time_policy not in TIME_POLICIES:
            raise ValueError(f"OceanField: time_policy must be one of {TIME_POLICIES}, got {time_policy!r}")
        self.source = source
        self.max_tiles = max(4, int(max_tiles))
        self.time_policy = time_policy
        self._cache: OrderedDict[tuple[int, int, int], _Prepared] = OrderedDict()
        self.tiles_loaded = 0

    @property
    def bytes_in_memory(self) -> int:
        return sum(t.nbytes for t in self._cache.values())

    def _tile(self, tj: int, ti: int, k: int) -> _Prepared:
        key = (tj, ti, k)
        t = self._cache.get(key)
        if t is not None:
            self._cache.move_to_end(key)
            return t
        t = _prepare(self.source.load(tj, ti, k))
        self.tiles_loaded += 1
        self._cache[key] = t
        while len(self._cache) > self.max_tiles:
            self._cache.popitem(last=False)
        return t

    def time_weights(self, t_utc_ns: int) -> tuple[int, int, float]:
        """(k0, k1, w): the field ``k0 * (1 - w) + k1 * w`` at ``t_utc_ns``."""
        ts = self.source.times_utc_ns
        if t_utc_ns < ts[0] or t_utc_ns > ts[-1]:
            if self.time_policy != "hold":
                from datetime import UTC, datetime

                def iso(ns: int) -> str:
                    return datetime.fromtimestamp(ns / 1e9, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")

                raise OceanTimeError(
                    f"{self.source.name}: time {iso(t_utc_ns)} is outside the model's fields "
                    f"({iso(int(ts[0]))} to {iso(int(ts[-1]))}); set time_policy = \"hold\" to hold the nearest")
            k = 0 if t_utc_ns < ts[0] else len(ts) - 1
            return k, k, 0.0
        if len(ts) == 1:
            return 0, 0, 0.0
        k = int(np.searchsorted(ts, t_utc_ns, side="right")) - 1
        k = min(k, len(ts) - 2)
        w = (t_utc_ns - int(ts[k])) / (int(ts[k + 1]) - int(ts[k]))
        return k, k + 1, float(w)

    def _corners(self, fj: float, fi: float) -> list[tuple[int, int, float]] | None:
        ny, nx = self.source.shape
        if not (0.0 <= fj <= ny - 1 and 0.0 <= fi <= nx - 1):
            return None
        j = min(int(fj), ny - 2)
        i = min(int(fi), nx - 2)
        tj, ti = fj - j, fi - i
        return [(j, i, (1 - tj) * (1 - ti)), (j, i + 1, (1 - tj) * ti), (j + 1, i, tj * (1 - ti)),
                (j + 1, i + 1, tj * ti)]

    def _at_field(self, k: int, corners: list[tuple[int, int, float]], depths_q: FloatArray) -> FloatArray:
        """[4, len(depths_q)] east, north, T, S at the query depths for field k (nan where all corners dry)."""
        tn = self.source.tile_nodes
        j0, i0 = corners[0][0], corners[0][1]
        tile = self._tile(j0 // tn, i0 // tn, k)
        a = np.array([c[0] - tile.j0 for c in corners], dtype=np.int64)
        b = np.array([c[1] - tile.i0 for c in corners], dtype=np.int64)
        w4 = np.array([c[2] for c in corners])
        if tile.depth_m.ndim == 1:
            return _zlevel_corners(tile.values, tile.wet, tile.depth_m, a, b, w4,
                                   np.ascontiguousarray(depths_q, dtype=np.float64))
        # s-levels: each corner column has its own level depths
        cols = tile.values[:, :, a, b]  # [4 fields, nz, 4 corners], dry levels filled
        vals = np.empty((4, depths_q.shape[0], 4))
        for c in range(4):
            dep = tile.depth_m[:, a[c], b[c]]
            for f in range(4):
                vals[f, :, c] = np.interp(depths_q, dep, cols[f, :, c])
        ww = tile.wet[:, a, b] * w4  # [4 fields, 4 corners]
        wsum = ww.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.einsum("fdc,fc->fd", np.where(ww[:, None, :] > 0, vals, 0.0), ww) / wsum[:, None]
        out[wsum <= 0] = np.nan
        return out

    def column(self, t_utc_ns: int, lat_deg: float, lon_deg: float, depths_m: FloatArray) -> tuple[FloatArray, bool]:
        """[4, len(depths_m)] (east, north, T, S) at one place and time, and whether it is land.

        Land (or off the grid): zero current, nan temperature and salinity.
        """
        d = np.asarray(depths_m, dtype=float)
        fj, fi = self.source.index(np.array([lat_deg]), np.array([lon_deg]))
        corners = self._corners(float(fj[0]), float(fi[0])) if np.isfinite(fj[0]) and np.isfinite(fi[0]) else None
        k0, k1, w = self.time_weights(t_utc_ns)
        if corners is None:
            out = np.full((4, d.shape[0]), np.nan)
            out[0:2] = 0.0
            return out, True
        v = self._at_field(k0, corners, d)
        if w > 0.0:
            v = (1.0 - w) * v + w * self._at_field(k1, corners, d)
        land = bool(np.isnan(v[0]).all())
        v[0:2] = np.where(np.isfinite(v[0:2]), v[0:2], 0.0)
        return v, land

    def sample(self, t_utc_ns: npt.ArrayLike, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike,
               depth_m: npt.ArrayLike) -> OceanSample:
        """The water at each point (arrays of one length; ``t_utc_ns`` int64 ns or one value)."""
        lat = np.atleast_1d(np.asarray(lat_deg, dtype=float))
        lon = np.atleast_1d(np.asarray(lon_deg, dtype=float))
        dep = np.atleast_1d(np.asarray(depth_m, dtype=float))
        t = np.broadcast_to(np.atleast_1d(np.asarray(t_utc_ns, dtype=np.int64)), lat.shape)
        out = np.empty((4, lat.shape[0]))
        land = np.zeros(lat.shape[0], dtype=bool)
        for n in range(lat.shape[0]):
            v, land[n] = self.column(int(t[n]), float(lat[n]), float(lon[n]), dep[n : n + 1])
            out[:, n] = v[:, 0]
        return OceanSample(out[0], out[1], out[2], out[3], land)


class _Frame(Protocol):
    def geodetic_of(self, north_m: float, east_m: float, down_m: float = 0.0) -> tuple[float, float, float]: ...


@dataclass(frozen=True)
class _ColumnWater:
    """Temperature and salinity against depth at one place (a ``WaterProfile`` for the sensors)."""

    depth_m: FloatArray
    temperature_c: FloatArray
    salinity_psu: FloatArray

    def at(self, depth_m: Any) -> tuple[Any, Any]:
        d = np.asarray(depth_m, dtype=float)
        return np.interp(d, self.depth_m, self.temperature_c), np.interp(d, self.depth_m, self.salinity_psu)


class OceanCurrentSource:
    """The current (and water) a vehicle feels from an :class:`OceanField`, at its own position every block.

    The world calls :meth:`profile_near` with the vehicle's position at the start of each block and
    gets the column under it at the model's levels (a :class:`~sim_core.fields.CurrentProfile` the
    integrator interpolates in depth); :meth:`profile_at` is the column at the frame's origin.
    :meth:`water_near` gives the same column's temperature and salinity (None where the model has
    none, on land, or with ``water=False``). ``start_utc_ns`` is the UTC of simulation time 0.
    """

    def __init__(self, field: OceanField, frame: _Frame, start_utc_ns: int, *, name: str = "vehicle",
                 levels_m: npt.ArrayLike | None = None, water: bool = True) -> None:
        self.field = field
        self.frame = frame
        self.start_utc_ns = int(start_utc_ns)
        self.name = name
        self.water = water
        self.levels_m = np.asarray(field.source.levels_m if levels_m is None else levels_m, dtype=float)
        self.land_blocks = 0
        self.on_land = False
        self._last: tuple[int, float, float] | None = None
        self._last_v: FloatArray | None = None

    def _column(self, t_ns: int, north_m: float, east_m: float) -> FloatArray:
        key = (t_ns, north_m, east_m)
        if self._last == key and self._last_v is not None:
            return self._last_v
        lat, lon, _ = self.frame.geodetic_of(north_m, east_m, 0.0)
        v, land = self.field.column(self.start_utc_ns + t_ns, lat, lon, self.levels_m)
        if land:
            self.land_blocks += 1
            if not self.on_land:
                warnings.warn(f"{self.name} at {lat:.5f}, {lon:.5f} is on land in {self.field.source.name}: "
                              "zero current there", OceanLandWarning, stacklevel=3)
        self.on_land = land
        self._last, self._last_v = key, v
        return v

    def profile_near(self, t_ns: int, north_m: float, east_m: float) -> CurrentProfile:
        """The current column (NED) under a local position at simulation time ``t_ns``."""
        v = self._column(t_ns, north_m, east_m)
        p = object.__new__(CurrentProfile)  # validated inputs: the levels ascend, the values are finite
        object.__setattr__(p, "depth_m", self.levels_m)
        object.__setattr__(p, "north_m_s", np.ascontiguousarray(v[1]))
        object.__setattr__(p, "east_m_s", np.ascontiguousarray(v[0]))
        object.__setattr__(p, "down_m_s", np.zeros_like(self.levels_m))
        object.__setattr__(p, "offset_ned_m_s", np.zeros(3))
        return p

    def profile_at(self, t_ns: int) -> CurrentProfile:
        return self.profile_near(t_ns, 0.0, 0.0)

    def water_near(self, t_ns: int, north_m: float, east_m: float) -> _ColumnWater | None:
        """Temperature and salinity under a local position (None without them or on land)."""
        v = self._column(t_ns, north_m, east_m)
        ok = np.isfinite(v[2]) & np.isfinite(v[3])
        if not self.water or not self.field.source.has_ts or not ok.any():
            return None
        return _ColumnWater(self.levels_m[ok], v[2][ok], v[3][ok])
