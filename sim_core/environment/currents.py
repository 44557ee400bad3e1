"""Stratified currents: depth tables (static or varying in time), Gauss-Markov noise, tides, overrides.

What the integrator gets is a :class:`sim_core.fields.CurrentProfile` (a depth table plus a uniform
offset) from :meth:`CurrentModel.profile_at` once per block; it interpolates at the vehicle's depth
itself. Inside :class:`CurrentModel`:

    current(t, depth) = table(t, depth) + tide(t) + noise(t) + offset + sum of active window offsets

where ``table(t)`` is the base profile or the latest active window's profile. Everything but the
table is uniform in depth and goes into ``CurrentProfile.offset_ned_m_s``; when the table does not
change between blocks (a static profile and no window edge crossed) the same table arrays are
reused and only the offset is recomputed, so a block costs a few microseconds.

File formats
------------
Three-header-line CSV (:func:`read_current_csv`), the layout the published simulator used: three
header lines of any content, then rows ``north_m_s,east_m_s,depth_m`` (optionally a fourth column
``down_m_s``, positive down) by strictly ascending depth. Example:
``device_profiles/environments/currents_conception_bay.csv``.

Current series CSV (:func:`read_current_series`), the richer format of this project, a profile that
varies in time:

    # glider-current-series/1           <- required first line (format and version)
    # any further comment lines
    time_s,depth_m,north_m_s,east_m_s,down_m_s   <- header (down_m_s optional)
    0,0,0.10,0.05,0
    0,50,0.05,0.02,0
    3600,0,0.20,0.00,0
    3600,50,0.08,0.01,0

Rows are grouped into snapshots by ``time_s`` (seconds since the run start, non-decreasing); each
snapshot has strictly ascending depths (the depth sets may differ: each snapshot is interpolated
onto the union of depths). Between snapshots the table is linear in time; before the first and after
the last it holds. Example: ``device_profiles/environments/currents_series_example.csv``.

Interpolation in depth is linear and exact at the rows; above the first and below the last row the
end values hold (as :class:`~sim_core.fields.CurrentProfile` does).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sim_core.environment.tides import TideModel
from sim_core.errors import ProfileError
from sim_core.fields import CurrentProfile

__all__ = [
    "CurrentModel",
    "CurrentWindow",
    "GaussMarkov",
    "StratifiedProfile",
    "TimeVaryingProfile",
    "read_current_csv",
    "read_current_series",
]

FloatArray = npt.NDArray[np.float64]
_NS = 1_000_000_000
SERIES_MAGIC = "# glider-current-series/1"


def _read_text(source: str | Path, text: str | None, what: str) -> str:
    if text is not None:
        return text.removeprefix("\ufeff")
    try:
        # spreadsheet exports often start with a byte-order mark
        return Path(source).read_text().removeprefix("\ufeff")
    except OSError as exc:
        raise ProfileError(str(source), "file", f"a readable {what}", exc.strerror) from exc


def _fast_profile(table: CurrentProfile, offset: FloatArray) -> CurrentProfile:
    """``table.with_offset(offset)`` without re-validating a table already validated (~10x cheaper)."""
    p = object.__new__(CurrentProfile)
    object.__setattr__(p, "depth_m", table.depth_m)
    object.__setattr__(p, "north_m_s", table.north_m_s)
    object.__setattr__(p, "east_m_s", table.east_m_s)
    object.__setattr__(p, "down_m_s", table.down_m_s)
    object.__setattr__(p, "offset_ned_m_s", offset)
    return p


@dataclass(frozen=True)
class StratifiedProfile:
    """A current against depth: (north, east, down) m/s at strictly ascending depths (m)."""

    table: CurrentProfile
    source: str = "<profile>"

    @classmethod
    def from_rows(
        cls, depth_m: npt.ArrayLike, north_m_s: npt.ArrayLike, east_m_s: npt.ArrayLike,
        down_m_s: npt.ArrayLike | None = None, source: str = "<profile>",
    ) -> StratifiedProfile:
        d = np.asarray(depth_m, dtype=float)
        w = np.zeros_like(d) if down_m_s is None else np.asarray(down_m_s, dtype=float)
        try:
            n = np.asarray(north_m_s, dtype=float)
            e = np.asarray(east_m_s, dtype=float)
            return cls(CurrentProfile(d, n, e, w), source)
        except ValueError as exc:
            raise ProfileError(source, "rows", "equal-length columns by strictly ascending depth", str(exc)) from exc

    @classmethod
    def uniform(cls, north_m_s: float, east_m_s: float, down_m_s: float = 0.0) -> StratifiedProfile:
        return cls(CurrentProfile.uniform(north_m_s, east_m_s, down_m_s), "<uniform>")

    def table_at(self, t_ns: int) -> CurrentProfile:
        """The depth table (time-independent)."""
        return self.table

    def at(self, depth_m: float) -> tuple[float, float, float]:
        """(north, east, down) m/s at a depth."""
        return self.table.at(depth_m)

    @property
    def static(self) -> bool:
        return True


def read_current_csv(source: str | Path, *, text: str | None = None) -> StratifiedProfile:
    """A three-header-line current CSV from a path, or from ``text`` (``source`` then names it)."""
    name = str(source)
    body = _read_text(source, text, "current profile CSV").splitlines()
    if len(body) < 4:
        raise ProfileError(name, "rows", "three header lines then at least one 'north,east,depth' row",
                           f"{len(body)} lines")
    rows: list[list[float]] = []
    for k, ln in enumerate(body[3:], start=4):
        if not ln.strip():
            continue
        parts = [p.strip() for p in ln.split(",")]
        if len(parts) not in (3, 4):
            raise ProfileError(name, f"line {k}", "north_m_s,east_m_s,depth_m[,down_m_s]", ln)
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise ProfileError(name, f"line {k}", "numbers north_m_s,east_m_s,depth_m[,down_m_s]", ln) from None
        if not all(math.isfinite(v) for v in vals) or any(abs(v) > 20.0 for v in (vals[0], vals[1], *vals[3:])):
            raise ProfileError(name, f"line {k}", "finite velocities under 20 m/s", ln)
        if rows and vals[2] <= rows[-1][2]:
            raise ProfileError(name, f"line {k}: depth_m", f"depth greater than {rows[-1][2]} (ascending)", vals[2])
        if vals[2] < 0:
            raise ProfileError(name, f"line {k}: depth_m", "a depth >= 0 (positive down)", vals[2])
        rows.append(vals if len(vals) == 4 else [*vals, 0.0])
    if not rows:
        raise ProfileError(name, "rows", "at least one 'north,east,depth' row after the three header lines")
    a = np.array(rows)
    return StratifiedProfile.from_rows(a[:, 2], a[:, 0], a[:, 1], a[:, 3], name)


class TimeVaryingProfile:
    """A depth table that changes in time: snapshots, linear in time between them (see the module docstring)."""

    def __init__(self, times_s: npt.ArrayLike, depth_m: npt.ArrayLike, ned_m_s: npt.ArrayLike,
                 source: str = "<series>") -> None:
        """``times_s[T]`` ascending, ``depth_m[D]`` ascending, ``ned_m_s[T, D, 3]``."""
        t = np.asarray(times_s, dtype=float)
        d = np.asarray(depth_m, dtype=float)
        v = np.asarray(ned_m_s, dtype=float)
        if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0):
            raise ProfileError(source, "time_s", "strictly increasing snapshot times")
        if d.ndim != 1 or d.size < 1 or np.any(np.diff(d) <= 0):
            raise ProfileError(source, "depth_m", "strictly ascending depths")
        if v.shape != (t.size, d.size, 3) or not np.all(np.isfinite(v)):
            raise ProfileError(source, "rows", f"finite velocities of shape {(t.size, d.size, 3)}", v.shape)
        self.source = source
        self.times_s = t
        self.depth_m = d
        self.ned_m_s = v
        self._tables = [CurrentProfile(d, v[k, :, 0], v[k, :, 1], v[k, :, 2]) for k in range(t.size)]

    @property
    def static(self) -> bool:
        return self.times_s.size == 1

    def table_at(self, t_ns: int) -> CurrentProfile:
        """The depth table at a time (a held snapshot object outside the series' span)."""
        ts = t_ns / _NS
        t = self.times_s
        if ts <= t[0]:
            return self._tables[0]
        if ts >= t[-1]:
            return self._tables[-1]
        k = int(np.searchsorted(t, ts, side="right")) - 1
        w = (ts - t[k]) / (t[k + 1] - t[k])
        v = self.ned_m_s[k] + w * (self.ned_m_s[k + 1] - self.ned_m_s[k])
        return _fast_table(self.depth_m, v)

    def at(self, depth_m: float, t_ns: int = 0) -> tuple[float, float, float]:
        return self.table_at(t_ns).at(depth_m)


def _fast_table(depth: FloatArray, v: FloatArray) -> CurrentProfile:
    p = object.__new__(CurrentProfile)
    object.__setattr__(p, "depth_m", depth)
    object.__setattr__(p, "north_m_s", np.ascontiguousarray(v[:, 0]))
    object.__setattr__(p, "east_m_s", np.ascontiguousarray(v[:, 1]))
    object.__setattr__(p, "down_m_s", np.ascontiguousarray(v[:, 2]))
    object.__setattr__(p, "offset_ned_m_s", np.zeros(3))
    return p


def read_current_series(source: str | Path, *, text: str | None = None) -> TimeVaryingProfile:
    """A current series CSV (see the module docstring) from a path, or from ``text``."""
    name = str(source)
    lines = _read_text(source, text, "current series CSV").splitlines()
    if not lines or lines[0].strip() != SERIES_MAGIC:
        raise ProfileError(name, "line 1", f"'{SERIES_MAGIC}'", lines[0] if lines else "")
    body = [ln for ln in lines[1:] if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise ProfileError(name, "header", "'time_s,depth_m,north_m_s,east_m_s[,down_m_s]'")
    header = [h.strip() for h in body[0].split(",")]
    if header not in (["time_s", "depth_m", "north_m_s", "east_m_s"],
                      ["time_s", "depth_m", "north_m_s", "east_m_s", "down_m_s"]):
        raise ProfileError(name, "header", "'time_s,depth_m,north_m_s,east_m_s[,down_m_s]'", body[0])
    try:
        a = np.loadtxt(io.StringIO("\n".join(body[1:])), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise ProfileError(name, "rows", f"{len(header)} numbers per row", str(exc).splitlines()[0]) from exc
    if a.shape[0] < 1 or a.shape[1] != len(header):
        raise ProfileError(name, "rows", f"at least one row of {len(header)} numbers", a.shape)
    if a.shape[1] == 4:
        a = np.column_stack([a, np.zeros(a.shape[0])])
    if np.any(np.diff(a[:, 0]) < 0):
        raise ProfileError(name, "time_s", "non-decreasing times (rows grouped by snapshot)")
    times = np.unique(a[:, 0])
    depths = np.unique(a[:, 1])
    v = np.empty((times.size, depths.size, 3))
    for k, t in enumerate(times):
        snap = a[a[:, 0] == t]
        if np.any(np.diff(snap[:, 1]) <= 0):
            raise ProfileError(name, f"time_s {t:g}: depth_m", "strictly ascending depths within a snapshot")
        for c in range(3):
            v[k, :, c] = np.interp(depths, snap[:, 1], snap[:, 2 + c])
    return TimeVaryingProfile(times, depths, v, name)


class GaussMarkov:
    """First-order Gauss-Markov noise (north, east, down m/s), seeded, exactly discretised, stationary from t=0.

    Per component: ``x[k+1] = phi x[k] + sigma sqrt(1 - phi^2) w[k]``, ``phi = exp(-dt/tau)``, w ~ N(0, 1)
    (the exact discretisation of ``dx/dt = -x/tau + noise``: variance ``sigma^2``, autocorrelation
    ``exp(-lag/tau)``), ``x[0] ~ N(0, sigma^2)``, then ``mean`` added and the result clipped to
    ``+-limit`` (clipping leaves the process's state untouched, so the statistics are exact inside the
    limits; set ``limit`` well above ``sigma`` unless a hard cap is the point).

    The process lives on a fixed knot grid ``dt_s`` (default 1 s), generated 4096 knots at a time from
    ``rng``, linear between knots: the path depends on the seed only, not on how the caller steps.
    Queries may not go back more than one chunk before the latest (nothing grows with run length).
    """

    CHUNK = 4096

    def __init__(
        self, sigma_m_s: npt.ArrayLike, tau_s: float, rng: np.random.Generator, *, dt_s: float = 1.0,
        mean_m_s: npt.ArrayLike = 0.0, limit_m_s: npt.ArrayLike = math.inf,
    ) -> None:
        self.sigma = np.broadcast_to(np.asarray(sigma_m_s, dtype=float), (3,)).copy()
        self.mean = np.broadcast_to(np.asarray(mean_m_s, dtype=float), (3,)).copy()
        self.limit = np.broadcast_to(np.asarray(limit_m_s, dtype=float), (3,)).copy()
        if not (tau_s > 0 and dt_s > 0 and np.all(self.sigma >= 0) and np.all(self.limit > 0)):
            raise ValueError("GaussMarkov: need tau_s > 0, dt_s > 0, sigma >= 0, limit > 0")
        self.tau_s = float(tau_s)
        self.dt_s = float(dt_s)
        self._rng = rng
        self._phi = math.exp(-self.dt_s / self.tau_s)
        self._q = self.sigma * math.sqrt(1.0 - self._phi**2)
        self._state = self.sigma * rng.standard_normal(3)  # x at the first knot of the next chunk
        self._chunks: dict[int, list[list[float]]] = {}
        self._next = 0

    def _make_chunk(self) -> None:
        from scipy.signal import lfilter

        n = self.CHUNK
        w = self._rng.standard_normal((n + 1, 3))
        w[0] = 0.0
        # x[0] = state (w[0] = 0, initial condition = state); x[k] = phi x[k-1] + q w[k]
        x = np.empty((n + 1, 3))
        for c in range(3):
            x[:, c], _ = lfilter([self._q[c]], [1.0, -self._phi], w[:, c], zi=[self._state[c]])
        self._state = x[n].copy()
        out = np.clip(x + self.mean, -self.limit, self.limit)
        # nested lists: per-block scalar look-ups are ~10x cheaper than numpy indexing
        self._chunks[self._next] = out.tolist()
        self._chunks.pop(self._next - 2, None)
        self._next += 1

    def knots(self, k0: int, k1: int) -> FloatArray:
        """Values at knots ``k0 .. k1-1`` (``[k1-k0, 3]``), a chunk at a time (for statistics, plots)."""
        parts = []
        k = k0
        while k < k1:
            c, r = divmod(k, self.CHUNK)
            take = min(self.CHUNK - r, k1 - k)
            parts.append(np.array(self._chunk_for(c)[r : r + take]))
            k += take
        return np.concatenate(parts) if parts else np.empty((0, 3))

    def _chunk_for(self, c: int) -> list[list[float]]:
        if c < self._next - 2:
            raise ValueError(f"GaussMarkov: time went back more than {self.CHUNK} knots")
        while c >= self._next:
            self._make_chunk()
        return self._chunks[c]

    def _knot(self, k: int) -> list[float]:
        c, r = divmod(k, self.CHUNK)
        return self._chunk_for(c)[r]

    def value3(self, t_ns: int) -> tuple[float, float, float]:
        """(north, east, down) m/s at ``t_ns >= 0``, as floats (the per-block path)."""
        x = max(t_ns, 0) / _NS / self.dt_s
        k = int(x)
        c, r = divmod(k, self.CHUNK)
        ch = self._chunk_for(c)
        w = x - k
        # the chunk holds CHUNK + 1 knots: r + 1 is always inside it
        a = ch[r]
        b = ch[r + 1]
        return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))

    def value_at(self, t_ns: int) -> FloatArray:
        """(north, east, down) m/s at ``t_ns >= 0``."""
        return np.array(self.value3(t_ns))


@dataclass(frozen=True)
class CurrentWindow:
    """An override active for ``start_ns <= t < end_ns``: a replacement table and/or an added offset."""

    start_ns: int
    end_ns: int
    profile: StratifiedProfile | TimeVaryingProfile | None = None
    offset_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


class CurrentModel:
    """The current around the vehicles: table + tide + noise + offsets (see the module docstring).

    One model can serve several vehicles (each gets the same table; the integrator interpolates at
    its own depth). Give each vehicle its own model if the noise should differ between them.
    """

    def __init__(
        self, profile: StratifiedProfile | TimeVaryingProfile | None = None, *, tide: TideModel | None = None,
        noise: GaussMarkov | None = None, offset_ned_m_s: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> None:
        self.profile: StratifiedProfile | TimeVaryingProfile = profile or StratifiedProfile.uniform(0.0, 0.0)
        self.tide = tide
        self.noise = noise
        self.offset = np.asarray(offset_ned_m_s, dtype=float).reshape(3).copy()
        self._offset3 = (float(self.offset[0]), float(self.offset[1]), float(self.offset[2]))
        self.windows: list[CurrentWindow] = []

    # ------------------------------------------------------------------- changes
    def set_profile(self, profile: StratifiedProfile | TimeVaryingProfile) -> None:
        """Replace the base table from now on (on the fly)."""
        self.profile = profile

    def set_offset(self, offset_ned_m_s: npt.ArrayLike) -> None:
        """Replace the uniform offset from now on (on the fly)."""
        self.offset = np.asarray(offset_ned_m_s, dtype=float).reshape(3).copy()
        self._offset3 = (float(self.offset[0]), float(self.offset[1]), float(self.offset[2]))

    def add_window(
        self, start_ns: int, end_ns: int, *, profile: StratifiedProfile | TimeVaryingProfile | None = None,
        offset_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> CurrentWindow:
        """Override for a time window: ``profile`` replaces the table, ``offset`` is added. Returns the window."""
        if end_ns <= start_ns:
            raise ValueError("CurrentModel.add_window: end_ns must be after start_ns")
        a, b, c = (float(x) for x in offset_ned_m_s)
        w = CurrentWindow(int(start_ns), int(end_ns), profile, (a, b, c))
        self.windows.append(w)
        return w

    def remove_window(self, window: CurrentWindow) -> None:
        self.windows.remove(window)

    # ------------------------------------------------------------------- queries
    def offset_at(self, t_ns: int) -> FloatArray:
        """The depth-uniform part (tide + noise + offsets), NED m/s."""
        # plain floats, one array at the end: this runs once per block for every vehicle
        on, oe, od = self._offset3
        if self.tide is not None:
            n, e = self.tide.velocity_ne(t_ns)
            on += n
            oe += e
        if self.noise is not None:
            n, e, d = self.noise.value3(t_ns)
            on += n
            oe += e
            od += d
        for w in self.windows:
            if w.start_ns <= t_ns < w.end_ns:
                on += w.offset_ned_m_s[0]
                oe += w.offset_ned_m_s[1]
                od += w.offset_ned_m_s[2]
        return np.array((on, oe, od))

    def table_at(self, t_ns: int) -> CurrentProfile:
        """The depth table in force at ``t_ns`` (offset zero)."""
        prof = self.profile
        for w in self.windows:
            if w.profile is not None and w.start_ns <= t_ns < w.end_ns:
                prof = w.profile
        return prof.table_at(t_ns)

    def profile_at(self, t_ns: int) -> CurrentProfile:
        """What the integrator needs for a block starting at ``t_ns`` (table + offset)."""
        return _fast_profile(self.table_at(t_ns), self.offset_at(t_ns))

    def velocity_at(self, t_ns: int, depth_m: float) -> tuple[float, float, float]:
        """(north, east, down) m/s at one time and depth."""
        return self.profile_at(t_ns).at(depth_m)
