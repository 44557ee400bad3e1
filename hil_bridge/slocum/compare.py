"""Flight metrics of a yo-ing glider from a depth (and heading) time series, for comparing a simulated
Slocum mission with a real glider's flight record (pure: arrays in, numbers out).

* :func:`yo_stats`: the dive and climb inflections (local depth extrema with at least ``min_swing_m``
  between them), their depths and the durations of the dives and climbs between them;
* :func:`surfacings`: when the glider came within ``surface_m`` of the surface and stayed at least
  ``min_s`` (a surfacing, not the top of a yo);
* :func:`heading_stats`: the circular mean heading, and the turn rate (deg/s) for spirals;
  :func:`resultant_length`: how much of a mean direction there is (1 straight, 0 a uniform turn: a
  spiral's circular mean is then an accident of where its turns start and stop);
  :func:`turn_rate_by_heading`: the median turn rate in each heading sector (uniform for a glider turning
  at a fixed fin; a compass deviation makes the measured rate vary with the heading).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["YoStats", "heading_stats", "resultant_length", "surfacings", "turn_rate_by_heading", "yo_stats"]

F = npt.NDArray[np.float64]


@dataclass(frozen=True)
class YoStats:
    """Inflections of a yo: depths (m) at the bottoms and tops, durations (s) of dives and climbs."""

    bottoms_m: F
    tops_m: F
    dive_s: F
    climb_s: F
    bottom_t_s: F


def yo_stats(t_s: F, depth_m: F, *, min_swing_m: float = 5.0, surface_m: float = 1.0) -> YoStats:
    """Alternating extrema of the depth with a swing of at least ``min_swing_m``; a dive runs from a top
    to the next bottom, a climb from a bottom to the next top (tops at the surface included)."""
    ok = np.isfinite(depth_m)
    t, d = t_s[ok], depth_m[ok]
    ext: list[tuple[int, bool]] = []  # (index, is_bottom)
    if len(d) == 0:
        e = np.array([])
        return YoStats(e, e, e, e, e)
    cand, looking_bottom = 0, True
    for i in range(1, len(d)):
        if looking_bottom:
            if d[i] > d[cand]:
                cand = i
            elif d[cand] - d[i] >= min_swing_m:
                ext.append((cand, True))
                cand, looking_bottom = i, False
        elif d[i] < d[cand]:
            cand = i
        elif d[i] - d[cand] >= min_swing_m:
            ext.append((cand, False))
            cand, looking_bottom = i, True
    bottoms = [i for i, b in ext if b]
    tops = [i for i, b in ext if not b]
    dive: list[float] = []
    climb: list[float] = []
    for (i, b), (j, _) in itertools.pairwise(ext):
        (climb if b else dive).append(t[j] - t[i])
    return YoStats(d[bottoms], d[tops], np.array(dive), np.array(climb), t[bottoms])


def surfacings(t_s: F, depth_m: F, *, surface_m: float = 1.0, min_s: float = 60.0) -> list[tuple[float, float]]:
    """(start s, duration s) of each stay within ``surface_m`` of the surface lasting ``min_s`` or more."""
    out: list[tuple[float, float]] = []
    start: float | None = None
    last = -math.inf
    for ti, di in zip(t_s, depth_m, strict=True):
        if not math.isfinite(di):
            continue
        if di <= surface_m:
            if start is None:
                start = float(ti)
            last = float(ti)
        elif start is not None:
            if last - start >= min_s:
                out.append((start, last - start))
            start = None
    if start is not None and last - start >= min_s:
        out.append((start, last - start))
    return out


def heading_stats(t_s: F, heading_rad: F) -> tuple[float, float]:
    """(circular mean heading deg in [0, 360), median turn rate deg/s) of a heading series."""
    ok = np.isfinite(heading_rad)
    t, h = t_s[ok], heading_rad[ok]
    mean = math.degrees(math.atan2(float(np.mean(np.sin(h))), float(np.mean(np.cos(h))))) % 360.0
    if len(h) < 2:
        return mean, math.nan
    dh = (np.diff(h) + math.pi) % (2 * math.pi) - math.pi
    dt = np.diff(t)
    good = dt > 0
    rate = float(np.median(np.degrees(dh[good] / dt[good]))) if good.any() else math.nan
    return mean, rate


def resultant_length(heading_rad: F) -> float:
    """Mean resultant length of the headings in [0, 1]."""
    h = heading_rad[np.isfinite(heading_rad)]
    if len(h) == 0:
        return math.nan
    return float(math.hypot(float(np.mean(np.sin(h))), float(np.mean(np.cos(h)))))


def turn_rate_by_heading(t_s: F, heading_rad: F, *, sectors: int = 8, max_dt_s: float = 10.0) -> F:
    """Median turn rate (deg/s) in each of ``sectors`` equal heading sectors from north (NaN if empty),
    from consecutive samples at most ``max_dt_s`` apart."""
    ok = np.isfinite(heading_rad)
    t, h = t_s[ok], heading_rad[ok]
    out = np.full(sectors, np.nan)
    if len(h) < 2:
        return out
    dh = (np.diff(h) + math.pi) % (2 * math.pi) - math.pi
    dt = np.diff(t)
    good = (dt > 0) & (dt <= max_dt_s)
    rate = np.degrees(dh[good] / dt[good])
    sector = ((np.degrees(h[1:][good]) % 360.0) // (360.0 / sectors)).astype(int)
    for k in range(sectors):
        sel = sector == k
        if sel.any():
            out[k] = float(np.median(rate[sel]))
    return out
