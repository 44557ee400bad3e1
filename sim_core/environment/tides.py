"""Tidal currents, uniform in depth: from a predictions file of events, or from harmonic constituents.

Both models give the horizontal tidal current (north, east m/s) at a simulation time ``t_ns``
(integer ns since the run start); the run's UTC start time is an input (no wall clock here).
Each samples its exact prediction on a fixed grid (``step_s``, default 60 s) one chunk at a time
(``chunk_s``, default one simulated day) and interpolates linearly between samples, so a query costs
about a microsecond. The interpolation error is at most ``A (omega step)^2 / 8``: 9 um/s for a
1 m/s M2 current at 60 s. ``velocity_ne_many`` evaluates the exact prediction for arrays (tests,
plots).

Predictions file (:func:`read_predictions`)
-------------------------------------------
NOAA-style current predictions: one header line ``Date_Time (GMT), Event, Speed (cm/sec)`` (also
accepted: ``(UTC)`` for the time, ``(cm/s)`` or ``(knots)`` for the speed; ``#`` lines are comments) then
rows like ``2020-01-01 03:29, flood,39``: time in UTC (``YYYY-MM-DD HH:MM[:SS]``), event ``flood``,
``ebb`` or ``slack`` (``max flood`` / ``max ebb`` / ``slack water`` also accepted), speed in cm/s
(the sign in the file is ignored: the event says the direction). :class:`PredictionsTide` turns the
events into a signed speed ``s(t) = A(t) sin(phi(t))`` where the phase ``phi`` is pi/2 at a flood,
3 pi/2 at an ebb and a multiple of pi at a slack (always increasing: each event takes the next phase
of its kind), and both ``phi`` and the amplitude ``A`` (the speeds of the flood/ebb events) are
monotone cubic (PCHIP) interpolants, so ``|s| <= A`` never overshoots the listed speeds. Their end
slopes match the extrapolation beyond the file (the mean phase rate; a held amplitude). The curve therefore passes
EXACTLY through every event, flood speeds positive and ebb speeds negative, zero at slacks, with a
continuous slope. Positive speed flows towards ``flood_dir_deg``, negative towards ``ebb_dir_deg``
(default: the opposite direction). The published simulator pushed flood and ebb the same way; here
they are opposite by construction.

Harmonic constituents (:class:`HarmonicTide`)
---------------------------------------------
Per named constituent (UTide / Foreman names: M2, S2, N2, K2, K1, O1, P1, Q1, M4, ...), either tidal
ellipse parameters (semi-major and semi-minor axis m/s, inclination ``theta`` deg counter-clockwise
from EAST, Greenwich phase lag ``g`` deg, UTide's convention with u = east, v = north) or per-component
amplitude and Greenwich phase lag (north and east). The prediction is

    w(t) = u + i v = sum_c F_c(t) [a+_c e^{i 2 pi (V_c(t) + U_c(t))} + a-_c e^{-i 2 pi (V_c(t) + U_c(t))}]

with the nodal amplitude factors ``F``, nodal phase corrections ``U`` and astronomical arguments
``V`` of UTide's tables (satellite-based nodal corrections, Foreman 1977; astronomy from the
Explanatory Supplement). ``F``, ``U`` and ``V`` are computed with ``utide.harmonics.FUV`` once per
simulated day (midnight UTC knots, 32 days per ``FUV`` call; ``F``, ``U`` linear between knots, which
they are to 1e-6 over a day, and ``V`` advanced linearly between its exact knot values). The tests check this against
``utide.reconstruct`` within 1 mm/s. Dropping ``F`` and ``U`` would change a current by up to ~6 cm/s.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from sim_core.errors import ProfileError

__all__ = [
    "HarmonicTide",
    "PredictionsTide",
    "TidalConstituent",
    "TidalEvent",
    "TideModel",
    "read_predictions",
    "utc_datenum",
]

FloatArray = npt.NDArray[np.float64]
_NS = 1_000_000_000
_KNOT_BATCH = 32  # days of nodal knots per utide FUV call


@runtime_checkable
class TideModel(Protocol):
    """A horizontal tidal current, uniform in depth."""

    def velocity_ne(self, t_ns: int) -> tuple[float, float]:
        """(north, east) m/s at simulation time ``t_ns``."""
        ...

    def velocity_ne_many(self, t_ns: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Exact (north[], east[]) m/s at an array of simulation times."""
        ...


def utc_datenum(when: datetime) -> float:
    """Days since 0000-12-31 (UTide's ``epoch='python'``: ``date.toordinal`` plus the day fraction), UTC."""
    if when.tzinfo is None:
        raise ValueError("utc_datenum: the time must be timezone-aware (UTC)")
    w = when.astimezone(UTC)
    midnight = datetime(w.year, w.month, w.day, tzinfo=UTC)
    return w.toordinal() + (w - midnight).total_seconds() / 86400.0


class _SampledSeries:
    """A vector function of time (s) sampled every ``step_s`` in chunks of ``chunk_s``, linear between samples.

    Holds the last two chunks (a query going back further recomputes; nothing grows with run length).
    """

    __slots__ = ("_cache", "_chunk_n", "_f", "_step")

    def __init__(self, f: Callable[[FloatArray], tuple[FloatArray, FloatArray]], step_s: float, chunk_s: float) -> None:
        if not (step_s > 0 and chunk_s >= step_s):
            raise ValueError("sampled series: need step_s > 0 and chunk_s >= step_s")
        self._f = f
        self._step = float(step_s)
        self._chunk_n = max(1, round(chunk_s / step_s))
        self._cache: dict[int, tuple[list[float], list[float]]] = {}

    def _chunk(self, c: int) -> tuple[list[float], list[float]]:
        got = self._cache.get(c)
        if got is None:
            k = np.arange(c * self._chunk_n, (c + 1) * self._chunk_n + 1, dtype=float)
            a, b = self._f(k * self._step)
            # plain lists: scalar look-ups once per block are several times cheaper than numpy indexing
            got = (np.asarray(a, dtype=float).tolist(), np.asarray(b, dtype=float).tolist())
            if len(self._cache) >= 2:
                self._cache.pop(next(iter(self._cache)))
            self._cache[c] = got
        return got

    def __call__(self, t_s: float) -> tuple[float, float]:
        x = t_s / self._step
        k = math.floor(x)
        c, r = divmod(k, self._chunk_n)
        a, b = self._chunk(c)
        w = x - k
        a0 = a[r]
        b0 = b[r]
        return (a0 + w * (a[r + 1] - a0), b0 + w * (b[r + 1] - b0))


# ---------------------------------------------------------------------------------------- events
@dataclass(frozen=True)
class TidalEvent:
    """One predicted event: UTC time, ``flood``/``ebb``/``slack``, speed (m/s, >= 0)."""

    when_utc: datetime
    kind: str
    speed_m_s: float


_EVENT_KINDS = {"flood": "flood", "max flood": "flood", "ebb": "ebb", "max ebb": "ebb", "slack": "slack",
                "slack water": "slack"}
_HEADER_RE = re.compile(
    r"^\s*date_time\s*\((gmt|utc)\)\s*,\s*event\s*,\s*speed\s*\((cm/sec|cm/s|knots)\)\s*$", re.IGNORECASE
)
_SPEED_SCALE = {"cm/sec": 0.01, "cm/s": 0.01, "knots": 1852.0 / 3600.0}  # to m/s


def read_predictions(source: str | Path, *, text: str | None = None) -> list[TidalEvent]:
    """Events from a predictions file at ``source``, or from ``text`` (``source`` then only names it).

    Raises :class:`ProfileError` naming the file, the line and the field on the first bad line.
    """
    name = str(source)
    if text is None:
        try:
            text = Path(source).read_text()
        except OSError as exc:
            raise ProfileError(name, "file", "a readable predictions file", exc.strerror) from exc
    text = text.removeprefix("\ufeff")  # spreadsheet exports often start with a byte-order mark
    lines = [(k + 1, ln) for k, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    header = _HEADER_RE.match(lines[0][1]) if lines else None
    if header is None:
        raise ProfileError(name, "header", "'Date_Time (GMT), Event, Speed (cm/sec)'", lines[0][1] if lines else "")
    scale = _SPEED_SCALE[header.group(2).lower()]
    events: list[TidalEvent] = []
    for lineno, ln in lines[1:]:
        parts = [p.strip() for p in ln.split(",")]
        if len(parts) != 3:
            raise ProfileError(name, f"line {lineno}", "three comma-separated fields (time, event, speed)", ln)
        ts, ev, sp = parts
        when = None
        for fmt in ("%Y-%m-%d %H:%M", "%Y-%m-%d %H:%M:%S"):
            try:
                when = datetime.strptime(ts, fmt).replace(tzinfo=UTC)
                break
            except ValueError:
                continue
        if when is None:
            raise ProfileError(name, f"line {lineno}: Date_Time", "YYYY-MM-DD HH:MM (UTC)", ts)
        kind = _EVENT_KINDS.get(ev.lower())
        if kind is None:
            raise ProfileError(name, f"line {lineno}: Event", "flood, ebb or slack", ev)
        try:
            speed = abs(float(sp)) * scale
        except ValueError:
            raise ProfileError(name, f"line {lineno}: Speed", f"a number ({header.group(2)})", sp) from None
        if not math.isfinite(speed) or speed > 10.0:
            raise ProfileError(name, f"line {lineno}: Speed", "a finite speed under 1000 cm/s", sp)
        if events and when <= events[-1].when_utc:
            raise ProfileError(name, f"line {lineno}: Date_Time", "times strictly increasing", ts)
        events.append(TidalEvent(when, kind, 0.0 if kind == "slack" else speed))
    if len(events) < 2:
        raise ProfileError(name, "rows", "at least two events")
    if not any(e.kind != "slack" for e in events):
        raise ProfileError(name, "rows", "at least one flood or ebb event")
    return events


def _monotone_cubic(x: FloatArray, y: FloatArray, slope0: float, slope1: float) -> Callable[[FloatArray], FloatArray]:
    """PCHIP (Fritsch-Carlson monotone cubic) through the points, with the end slopes given.

    Each end slope is clipped so that its end interval stays monotone (Fritsch & Carlson 1980: with
    ``alpha``, ``beta`` the interval's end slopes over its secant, ``alpha, beta >= 0`` and
    ``alpha^2 + beta^2 <= 9`` suffice); with a flat end interval the slope is zero.
    """
    from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

    dydx = np.asarray(PchipInterpolator(x, y).derivative()(x), dtype=float)
    for k, want, other in ((0, slope0, 1), (-1, slope1, -2)):
        sec = (y[k] - y[other]) / (x[k] - x[other])
        if sec == 0.0:
            dydx[k] = 0.0
            continue
        beta = dydx[other] / sec  # the interval's other end, PCHIP's (0 <= beta <= 3)
        alpha_max = math.sqrt(max(9.0 - beta * beta, 0.0))
        alpha = min(max(want / sec, 0.0), alpha_max)
        dydx[k] = alpha * sec
    spline = CubicHermiteSpline(x, y, dydx, extrapolate=False)
    return lambda q: np.asarray(spline(q), dtype=float)


def _unit_ne(direction_deg: float) -> tuple[float, float]:
    a = math.radians(direction_deg)
    return math.cos(a), math.sin(a)


class PredictionsTide:
    """Smooth current through a file's flood/ebb/slack events (see the module docstring).

    ``flood_dir_deg``/``ebb_dir_deg``: direction the water flows TOWARDS, deg true. Beyond the last
    (before the first) event the phase runs on at the file's mean rate with the end amplitude held.

    Two floods with no slack or ebb between them (a weak ebb the predictions do not list) make the
    phase run from pi/2 to 5 pi/2 through a full cycle: the current reverses in between. That is
    what such a file most likely means; document it rather than guess otherwise.
    """

    def __init__(
        self, events: Sequence[TidalEvent], start_utc: datetime, flood_dir_deg: float,
        ebb_dir_deg: float | None = None, *, step_s: float = 60.0, chunk_s: float = 86400.0,
    ) -> None:
        if start_utc.tzinfo is None:
            raise ValueError("PredictionsTide: start_utc must be timezone-aware (UTC)")
        if len(events) < 2:
            raise ValueError("PredictionsTide: need at least two events")
        self.events = list(events)
        self.start_utc = start_utc
        self.flood_ne = _unit_ne(flood_dir_deg)
        self.ebb_ne = _unit_ne(flood_dir_deg + 180.0 if ebb_dir_deg is None else ebb_dir_deg)
        t = np.array([(e.when_utc - start_utc).total_seconds() for e in self.events])
        phase = np.empty(len(self.events))
        target = {"flood": 0.5 * math.pi, "ebb": 1.5 * math.pi}
        prev = None
        for k, e in enumerate(self.events):
            if e.kind == "slack":
                base, period = 0.0, math.pi
            else:
                base, period = target[e.kind], 2.0 * math.pi
            if prev is None:
                ph = base
            else:
                # the smallest phase after the previous one that means this kind of event
                ph = base + period * math.floor((prev - base) / period + 1.0)
            phase[k] = ph
            prev = ph
        amp_t = np.array([tk for tk, e in zip(t, self.events, strict=True) if e.kind != "slack"])
        amp_v = np.array([e.speed_m_s for e in self.events if e.kind != "slack"])
        self._t = t
        self._rate = float((phase[-1] - phase[0]) / (t[-1] - t[0]))
        # beyond the file the phase runs on at the mean rate and the amplitude holds: give the cubic
        # those end slopes so the current keeps a continuous slope through the first and last events
        self._phase = _monotone_cubic(t, phase, self._rate, self._rate)
        self._phase_ends = (float(phase[0]), float(phase[-1]))
        self._amp_t = amp_t
        self._amp = _monotone_cubic(amp_t, amp_v, 0.0, 0.0) if amp_t.size > 1 else None
        self._amp_ends = (float(amp_v[0]), float(amp_v[-1]))
        self._series = _SampledSeries(self._exact_s, step_s, chunk_s)

    def signed_speed_many(self, t_s: npt.ArrayLike) -> FloatArray:
        """Signed speed (m/s, + flood, - ebb) at times in seconds since the start."""
        x = np.asarray(t_s, dtype=float)
        t0, t1 = self._t[0], self._t[-1]
        ph = np.where(
            x < t0, self._phase_ends[0] + self._rate * (x - t0),
            np.where(x > t1, self._phase_ends[1] + self._rate * (x - t1), self._phase(np.clip(x, t0, t1))),
        )
        if self._amp is None:
            amp = np.full(x.shape, self._amp_ends[0])
        else:
            a0, a1 = self._amp_t[0], self._amp_t[-1]
            amp = np.where(x < a0, self._amp_ends[0],
                           np.where(x > a1, self._amp_ends[1], self._amp(np.clip(x, a0, a1))))
        return np.asarray(amp * np.sin(ph), dtype=float)

    def _exact_s(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        s = self.signed_speed_many(t_s)
        fn, fe = self.flood_ne
        en, ee = self.ebb_ne
        pos = s >= 0
        a = np.abs(s)
        return np.where(pos, a * fn, a * en), np.where(pos, a * fe, a * ee)

    def velocity_ne_many(self, t_ns: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        return self._exact_s(np.asarray(t_ns, dtype=float) / _NS)

    def velocity_ne(self, t_ns: int) -> tuple[float, float]:
        return self._series(t_ns / _NS)


# ---------------------------------------------------------------------------------------- harmonic
@dataclass(frozen=True)
class TidalConstituent:
    """One constituent as a tidal ellipse (UTide convention: u = east, v = north, theta from east CCW).

    Build from per-component amplitudes and phases with :meth:`from_components`.
    ``speed_deg_h``, when given, is checked against the constituent's tabulated speed.
    """

    name: str
    major_m_s: float
    minor_m_s: float = 0.0
    theta_deg: float = 0.0
    g_deg: float = 0.0
    speed_deg_h: float | None = None

    @classmethod
    def from_components(  # noqa: PLR0917 (the four numbers of a tide table row, in its order)
        cls, name: str, north_amp_m_s: float, north_g_deg: float, east_amp_m_s: float, east_g_deg: float,
        speed_deg_h: float | None = None,
    ) -> TidalConstituent:
        """From ``u_east = A_e cos(phi - g_e)``, ``v_north = A_n cos(phi - g_n)`` (phi the constituent's argument)."""
        cu = east_amp_m_s * np.exp(-1j * math.radians(east_g_deg))
        cv = north_amp_m_s * np.exp(-1j * math.radians(north_g_deg))
        ap = 0.5 * (cu + 1j * cv)
        am = 0.5 * (np.conj(cu) + 1j * np.conj(cv))
        # invert UTide's ap = (Lsmaj+Lsmin)/2 e^{i(theta-g)}, am = (Lsmaj-Lsmin)/2 e^{i(theta+g)}
        major = abs(ap) + abs(am)
        minor = abs(ap) - abs(am)
        theta = 0.5 * (np.angle(am) + np.angle(ap))
        g = 0.5 * (np.angle(am) - np.angle(ap))
        return cls(name, float(major), float(minor), math.degrees(theta), math.degrees(g), speed_deg_h)

    def complex_pair(self) -> tuple[complex, complex]:
        """UTide's (a+, a-) complex amplitudes."""
        th = math.radians(self.theta_deg)
        g = math.radians(self.g_deg)
        ap = 0.5 * (self.major_m_s + self.minor_m_s) * complex(math.cos(th - g), math.sin(th - g))
        am = 0.5 * (self.major_m_s - self.minor_m_s) * complex(math.cos(th + g), math.sin(th + g))
        return ap, am


class HarmonicTide:
    """Harmonic tidal current with nodal corrections (see the module docstring).

    ``start_utc`` is the UTC time of simulation time 0; ``lat_deg`` enters the satellite corrections of
    a few diurnal/semidiurnal constituents. ``mean_ne_m_s`` is a steady residual current added on top.
    """

    def __init__(
        self, constituents: Sequence[TidalConstituent], start_utc: datetime, lat_deg: float, *,
        mean_ne_m_s: tuple[float, float] = (0.0, 0.0), step_s: float = 60.0, chunk_s: float = 86400.0,
        source: str = "<harmonic tide>",
    ) -> None:
        from utide._ut_constants import ut_constants

        if not constituents:
            raise ProfileError(source, "constituents", "at least one constituent")
        names = [str(n) for n in ut_constants.const.name]
        lind = []
        for c in constituents:
            if c.name not in names:
                raise ProfileError(source, f"constituent {c.name}", "a UTide constituent name (M2, K1, ...)", c.name)
            k = names.index(c.name)
            speed = float(ut_constants.const.freq[k]) * 360.0
            if c.speed_deg_h is not None and abs(c.speed_deg_h - speed) > 1e-3:
                raise ProfileError(source, f"constituent {c.name}: speed_deg_h", f"{speed:.6f} deg/h", c.speed_deg_h)
            lind.append(k)
        self.constituents = list(constituents)
        self.start_utc = start_utc
        self.lat_deg = float(lat_deg)
        self.mean_ne_m_s = (float(mean_ne_m_s[0]), float(mean_ne_m_s[1]))
        self._lind = np.array(lind, dtype=int)
        self._frq_cph = np.array([float(ut_constants.const.freq[k]) for k in lind])
        pairs = [c.complex_pair() for c in constituents]
        self._ap = np.array([p[0] for p in pairs], dtype=complex)
        self._am = np.array([p[1] for p in pairs], dtype=complex)
        self._t0_day = utc_datenum(start_utc)
        self._knots: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._series = _SampledSeries(self._exact_s, step_s, chunk_s)

    def _knot(self, day: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """F, U, V (cycles) at midnight UTC of absolute day number ``day``.

        ``FUV`` costs ~30 ms a call whatever the number of times, so knots are made 32 days at a time
        (one call per 32 simulated days) and the last few batches kept.
        """
        got = self._knots.get(day)
        if got is None:
            from utide.harmonics import FUV

            first = day - day % _KNOT_BATCH
            days = np.arange(first, first + _KNOT_BATCH + 1, dtype=float)
            F, U, V = FUV(days, float(first), self._lind, self.lat_deg, [False, False, False, False])
            if len(self._knots) > 4 * (_KNOT_BATCH + 1):
                self._knots.clear()
            for k, d in enumerate(days):
                self._knots[int(d)] = (
                    np.asarray(F[k], dtype=float), np.asarray(U[k], dtype=float), np.asarray(V[k], dtype=float)
                )
            got = self._knots[day]
        return got

    def _fuv(self, days: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """F, U, V (cycles) at absolute datenums, from the daily knots (see the module docstring)."""
        d0 = np.floor(days).astype(np.int64)
        F = np.empty((days.size, self._lind.size))
        U = np.empty_like(F)
        V = np.empty_like(F)
        for day in np.unique(d0):
            sel = d0 == day
            fa, ua, va = self._knot(int(day))
            fb, ub, vb = self._knot(int(day) + 1)
            w = (days[sel] - day)[:, None]
            du = ub - ua
            du -= np.round(du)  # U is a small angle in cycles; never wrap through a whole cycle
            dv = vb - va
            dv += np.round(24.0 * self._frq_cph - dv)  # whole cycles V gains in a day
            F[sel] = fa + w * (fb - fa)
            U[sel] = ua + w * du
            V[sel] = va + w * dv
        return F, U, V

    def _exact_s(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        days = self._t0_day + np.atleast_1d(np.asarray(t_s, dtype=float)) / 86400.0
        F, U, V = self._fuv(days)
        E = F * np.exp(2j * math.pi * (U + V))
        w = E @ self._ap + np.conj(E) @ self._am
        return np.imag(w) + self.mean_ne_m_s[0], np.real(w) + self.mean_ne_m_s[1]

    def velocity_ne_many(self, t_ns: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        x = np.asarray(t_ns, dtype=float)
        n, e = self._exact_s(x.ravel() / _NS)
        return n.reshape(x.shape), e.reshape(x.shape)

    def velocity_ne(self, t_ns: int) -> tuple[float, float]:
        return self._series(t_ns / _NS)

    @staticmethod
    def start_plus(start_utc: datetime, t_ns: int) -> datetime:
        """The UTC time of simulation time ``t_ns`` (for logs and cross-checks)."""
        return start_utc + timedelta(microseconds=t_ns / 1000)
