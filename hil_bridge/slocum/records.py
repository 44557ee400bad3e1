"""Real Slocum flight records (Dinkum binary ``.dbd``/``.sbd``, read with dbdreader) and the replay of a
mission from a record's start, for comparing the interpreter and the glider model with what a real
glider did (``tools/slocum_compare.py``, ``tests/slocum/test_comet_records.py``).

The record gives the start: the first GPS fix (position), the first heading, the water depth (median
``m_water_depth``, a flat seabed) and the depth-averaged current the glider itself estimated (median
``m_water_vx``/``m_water_vy``, a uniform current). The mission is flown with
:func:`hil_bridge.slocum.harness.fly` for the record's duration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError
from hil_bridge.slocum.compare import (
    YoStats,
    heading_stats,
    resultant_length,
    surfacings,
    turn_rate_by_heading,
    yo_stats,
)
from hil_bridge.slocum.harness import Flight, fly
from hil_bridge.slocum.interpreter import SlocumConfig
from hil_bridge.slocum.mission import parse_mission
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import PlaneSeabed

__all__ = ["Comparison", "Record", "compare_with_record", "read_record"]

F = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Record:
    """A flight record's time series (t s from the record's start) and its start conditions."""

    t_s: F
    depth_m: F
    heading_t_s: F
    heading_rad: F
    start_utc_s: float
    lat_deg: float
    lon_deg: float
    heading0_deg: float
    water_depth_m: float
    seabed: PlaneSeabed
    """A plane fitted (least squares) to the record's m_water_depth at its dead-reckoned m_lat/m_lon,
    north/east metres about the start."""
    current_ne: tuple[float, float]
    """The depth-averaged current (north, east m/s) the glider estimated at the end of the record's first
    dive segment (its first new m_water_vy/vx): the sim's uniform current."""
    believed_ne: tuple[float, float]
    """The current the glider believed in at the start (its first m_water_vy/vx, from the segment before):
    what its heading corrected for until the first surfacing."""
    mission_name: str
    surface_active_t_s: tuple[float, ...] = ()
    """When a surface behaviour became active (``x_surface_active`` rising from 0), if recorded."""
    surface_phases: tuple[dict[str, float], ...] = ()
    """Per surface activation, when its phases began (s), as the interpreter's
    :attr:`~hil_bridge.slocum.interpreter.Interpreter.surface_phases` names them: active
    (x_surface_active), initial_fix (x_surface_initial_gps_is_valid), dialog and dialog_end
    (x_in_surface_dialog), final_fix (x_surface_final_gps_is_valid); a phase the record ends before is absent."""


def read_record(files: list[Path], cache_dir: Path) -> Record:
    """Read ``files`` (one mission's consecutive segments) with dbdreader; sensor lists from ``cache_dir``."""
    import dbdreader

    try:
        dbd = dbdreader.MultiDBD(filenames=[str(f) for f in files], cacheDir=str(cache_dir))
        t, d = dbd.get("m_depth")
        th, h = dbd.get("m_heading")
        _, lat = dbd.get("m_gps_lat")
        _, lon = dbd.get("m_gps_lon")
        _, wd, dlat, dlon = dbd.get_sync("m_water_depth", "m_lat", "m_lon")
        _, vx = dbd.get("m_water_vx")
        _, vy = dbd.get("m_water_vy")
        name = str(dbd.dbds["eng"][0].headerInfo.get("mission_name", "?"))
        names = set(dbd.parameterNames["eng"])
        ta, act = dbd.get("x_surface_active") if "x_surface_active" in names else ([], [])
        flags = {k: dbd.get(v) for k, v in _PHASE_FLAGS.items() if v in names}
    except (dbdreader.DbdError, OSError) as exc:
        raise ConfigError(f"{files[0]}: cannot read the flight record ({exc})") from exc
    t0 = float(t[0])
    good = np.isfinite(wd) & (wd > 5.0) & np.isfinite(dlat) & np.isfinite(dlon)
    frame = LocalFrame(float(lat[0]), float(lon[0]))
    n, e, _ = frame.to_ned(dlat[good], dlon[good])
    coef, *_ = np.linalg.lstsq(np.column_stack([np.ones_like(n), n, e]), wd[good], rcond=None)
    plane = PlaneSeabed(float(coef[0]), float(coef[1]), float(coef[2]))
    wd = wd[good]
    changed = np.nonzero((vx != vx[0]) | (vy != vy[0]))[0]
    k = int(changed[0]) if len(changed) else 0
    on = tuple(float(ta[i] - t0) for i in range(len(act)) if act[i] > 0 and (i == 0 or act[i - 1] == 0))
    return Record(
        t - t0, d, th - t0, h, t0, float(lat[0]), float(lon[0]), math.degrees(float(h[0])),
        float(np.median(wd)), plane, (float(vy[k]), float(vx[k])), (float(vy[0]), float(vx[0])), name, on,
        _phases(on, flags, t0),
    )


_PHASE_FLAGS = {"initial_fix": "x_surface_initial_gps_is_valid", "dialog": "x_in_surface_dialog",
                "final_fix": "x_surface_final_gps_is_valid"}


def _phases(on: tuple[float, ...], flags: dict[str, Any], t0: float) -> tuple[dict[str, float], ...]:
    """Each surface activation's phases: the first rise of each flag after it (and the dialog's fall)."""
    out = []
    for i, t_on in enumerate(on):
        t_next = on[i + 1] if i + 1 < len(on) else math.inf
        ph = {"active": t_on}
        for key, (t_raw, v_raw) in flags.items():
            tt, vv = np.asarray(t_raw) - t0, np.asarray(v_raw)
            up = [j for j in range(1, len(vv)) if vv[j] > 0 and vv[j - 1] == 0 and t_on <= tt[j] < t_next]
            if up:
                ph[key] = float(tt[up[0]])
                if key == "dialog":
                    down = [j for j in range(up[0] + 1, len(vv)) if vv[j] == 0 and vv[j - 1] > 0]
                    if down and tt[down[0]] < t_next:
                        ph["dialog_end"] = float(tt[down[0]])
        out.append(ph)
    return tuple(out)


@dataclass(frozen=True)
class Comparison:
    """Metrics of the record and of the simulated flight, side by side."""

    record: Record
    flight: Flight
    rec_yo: YoStats
    sim_yo: YoStats
    rec_surfacings: list[tuple[float, float]]
    sim_surfacings: list[tuple[float, float]]
    rec_heading: tuple[float, float]
    sim_heading: tuple[float, float]
    rec_segment_headings: list[float]
    sim_segment_headings: list[float]
    """Mean heading under water in each dive segment (between surfacings), degrees."""
    rec_heading_r: float = math.nan
    sim_heading_r: float = math.nan
    """Resultant length of the headings under water (1 a straight course, 0 a uniform turn)."""
    rec_turn_by_heading: npt.NDArray[np.float64] | None = None
    sim_turn_by_heading: npt.NDArray[np.float64] | None = None
    """Median turn rate (deg/s) under water per 45-deg heading sector from north."""
    rec_open_surfacing: tuple[float, float] | None = None
    """The record's last surfacing when the record ends in it (its duration is the record's, not the glider's)."""

    def surface_phase_table(self) -> list[dict[str, tuple[float, float]]]:
        """Per surface activation both had: the duration (s) of each phase, (record, simulation); NaN
        where the record ended first. Phases: to_fix (from reaching the surface to the initial GPS fix),
        postfix (fix to dialog), dialog, to_final_fix (dialog end to the final fix), to_dive (final fix
        to leaving the surface, depth > 1 m)."""
        rows = []
        sim_runs = self.flight.interpreter.surface_phases
        for rec_ph, sim_ph in zip(self.record.surface_phases, sim_runs, strict=False):
            rec = {**rec_ph, "surface": _first_after(self.record.t_s, self.record.depth_m, rec_ph["active"],
                                                     below=True)}
            sim = dict(sim_ph)
            for ph, t, d in ((rec, self.record.t_s, self.record.depth_m), (sim, self.flight.t_s, self.flight.depth_m)):
                if "final_fix" in ph:
                    ph["dive"] = _first_after(t, d, ph["final_fix"], below=False)
            nan = math.nan
            rows.append({name: (rec.get(b, nan) - rec.get(a, nan), sim.get(b, nan) - sim.get(a, nan))
                         for name, a, b in _PHASES})
        return rows

    def table(self) -> dict[str, tuple[float, float]]:
        """Metric -> (record, simulation)."""
        med = lambda a: float(np.median(a)) if len(a) else math.nan  # noqa: E731
        r, s = self.rec_yo, self.sim_yo
        return {
            "dive inflection depth (m, median)": (med(r.bottoms_m), med(s.bottoms_m)),
            "climb inflection depth (m, median)": (med(r.tops_m), med(s.tops_m)),
            "dive duration (s, median)": (med(r.dive_s), med(s.dive_s)),
            "climb duration (s, median)": (med(r.climb_s), med(s.climb_s)),
            "yos": (float(len(r.bottoms_m)), float(len(s.bottoms_m))),
            "mean heading under water (deg)": (self.rec_heading[0], self.sim_heading[0]),
            "heading resultant length": (self.rec_heading_r, self.sim_heading_r),
            "turn rate (deg/s, median)": (self.rec_heading[1], self.sim_heading[1]),
        }


def _under_water_heading(t: F, depth_t: F, depth: F, ht: F, h: F) -> tuple[float, float]:
    d_at = np.interp(ht, depth_t[np.isfinite(depth)], depth[np.isfinite(depth)])
    keep = d_at > 2.0
    if not keep.any():
        return math.nan, math.nan
    return heading_stats(ht[keep], h[keep])


def compare_with_record(
    mission_path: Path, record: Record, *, vehicle: str | Path, config: SlocumConfig, extra_s: float = 0.0,
    **fly_args: Any
) -> Comparison:
    """Fly ``mission_path`` from ``record``'s start for its duration (+ ``extra_s``); the metrics of both
    (over the record's duration, except the surfacings)."""
    m = parse_mission(mission_path)
    f = fly(m, lat_deg=record.lat_deg, lon_deg=record.lon_deg, heading_deg=record.heading0_deg,
            duration_s=float(record.t_s[-1]) + extra_s, seabed=record.seabed, current_ne=record.current_ne,
            vehicle=str(vehicle), config=config, start_utc_s=record.start_utc_s,
            presets={"m_water_vy": record.believed_ne[0], "m_water_vx": record.believed_ne[1]}, **fly_args)
    within = f.t_s <= record.t_s[-1]
    rec_surf = surfacings(record.t_s, record.depth_m)
    t_end = float(record.t_s[np.isfinite(record.depth_m)][-1])
    still_up = bool(rec_surf) and rec_surf[-1][0] + rec_surf[-1][1] >= t_end - 10.0
    rec_under = _under(record.t_s, record.depth_m, record.heading_t_s)
    sim_under = _under(f.t_s, f.depth_m, f.t_s) & within
    return Comparison(
        record, f, yo_stats(record.t_s, record.depth_m), yo_stats(f.t_s[within], f.depth_m[within]),
        rec_surf[:-1] if still_up else rec_surf, surfacings(f.t_s, f.depth_m),
        _under_water_heading(record.t_s, record.t_s, record.depth_m, record.heading_t_s, record.heading_rad),
        _under_water_heading(f.t_s[within], f.t_s, f.depth_m, f.t_s[within], f.heading_rad[within]),
        _segment_headings(record.t_s, record.depth_m, record.heading_t_s, record.heading_rad),
        _segment_headings(f.t_s[within], f.depth_m[within], f.t_s[within], f.heading_rad[within]),
        resultant_length(record.heading_rad[rec_under]), resultant_length(f.heading_rad[sim_under]),
        turn_rate_by_heading(record.heading_t_s[rec_under], record.heading_rad[rec_under]),
        turn_rate_by_heading(f.t_s[sim_under], f.heading_rad[sim_under]),
        rec_surf[-1] if still_up else None,
    )


_PHASES = (("to_fix", "surface", "initial_fix"), ("postfix", "initial_fix", "dialog"),
           ("dialog", "dialog", "dialog_end"), ("to_final_fix", "dialog_end", "final_fix"),
           ("to_dive", "final_fix", "dive"))


def _under(t: F, depth: F, at: F, below_m: float = 2.0) -> npt.NDArray[np.bool_]:
    ok = np.isfinite(depth)
    return np.interp(at, t[ok], depth[ok]) > below_m


def _first_after(t: F, depth: F, t0: float, *, below: bool, level_m: float = 1.0) -> float:
    """First time after ``t0`` the depth is at or above ``level_m`` (``below`` False: deeper than it)."""
    ok = np.isfinite(depth) & (t >= t0)
    hit = np.nonzero(depth[ok] <= level_m if below else depth[ok] > level_m)[0]
    return float(t[ok][hit[0]]) if len(hit) else math.nan


def _segment_headings(t: F, depth: F, ht: F, h: F) -> list[float]:
    cuts = [s for s, _ in surfacings(t, depth)] + [float(t[-1])]
    out, start = [], float(t[0])
    for c in cuts:
        sel = (ht > start) & (ht < c)
        if sel.sum() > 50:
            mean = _under_water_heading(t, t, depth, ht[sel], h[sel])[0]
            if math.isfinite(mean):
                out.append(mean)
        start = c
    return out
