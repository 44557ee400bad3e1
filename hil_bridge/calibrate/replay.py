"""Fly the model with a record's actuators and compare it with the record (computation only, no I/O).

:func:`replay` drives a glider (6-DOF or kinematic) step by step with the recorded pump volume,
battery position and fin (imposed directly, linear between record samples, held over each 0.2 s step),
in the water column the record's own CTD measured over the window (in-situ density and temperature
at the model's depth, :class:`~sim_core.vehicles.WaterTable`), and samples the model at every
flight-computer time (``m_present_time``).

Re-initialisation (documented contract): the model state is reset from the measurement at the
start of the window and at the start of each dive and climb, and never in between: a dive or climb
starts at the first sample where the sign of the pumped volume flips (beyond +-``flip_cc``). A
reset sets depth (CTD), pitch, roll and heading from the record and keeps the model's own body
velocity; at the window start the velocity is the measured one (along the measured pitch, at the
speed that gives the measured w). Between resets depth, w and pitch are free predictions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hil_bridge.calibrate.records import DiveRecord, measured_w, selection_mask
from hil_bridge.errors import ConfigError
from sim_core.vehicles import Trajectory, VehicleProfile, WaterTable, build_vehicle

__all__ = ["Replay", "replay", "segment_starts", "water_table"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Replay:
    """Model against measurement at each record time in the window (``mask``: the compared samples)."""

    mode: str
    t_s: FloatArray
    model_depth_m: FloatArray
    model_w_m_s: FloatArray
    model_pitch_rad: FloatArray
    depth_m: FloatArray
    w_m_s: FloatArray
    pitch_rad: FloatArray
    mask: npt.NDArray[np.bool_]
    resets_s: FloatArray

    @property
    def w_rms_m_s(self) -> float:
        m = self.mask
        return float(np.sqrt(np.mean((self.model_w_m_s[m] - self.w_m_s[m]) ** 2))) if m.any() else math.nan

    @property
    def pitch_rms_deg(self) -> float:
        m = self.mask
        d = np.degrees(self.model_pitch_rad[m] - self.pitch_rad[m])
        return float(np.sqrt(np.mean(d**2))) if m.any() else math.nan


def water_table(rec: DiveRecord, t0: float, t1: float) -> WaterTable:
    """The window's CTD cast(s) binned per metre (the record's whole cast if the window has too few)."""
    sel = (rec.ctd_t_s >= t0) & (rec.ctd_t_s <= t1)
    if sel.sum() < 10:
        sel = np.ones_like(sel)
    return WaterTable.from_cast(rec.ctd_depth_m[sel], rec.ctd_rho[sel], rec.ctd_temp_c[sel])


def segment_starts(pump_cc: FloatArray, flip_cc: float = 50.0) -> npt.NDArray[np.int64]:
    """Indices where a dive or climb starts: the pumped volume's sign flips (beyond +-flip_cc)."""
    sign = np.where(pump_cc > flip_cc, 1, np.where(pump_cc < -flip_cc, -1, 0))
    starts = [0]
    cur = 0
    for i, s in enumerate(sign):
        if s == 0:
            continue
        if cur not in (0, s):
            starts.append(i)
        cur = s
    return np.asarray(starts, dtype=np.int64)


def _start_velocity(w_up: float, pitch: float) -> FloatArray:
    """Body velocity [u, 0, 0, 0, 0, 0] (zero attack angle) that climbs at w_up with this pitch; at rest
    when the pitch is within 10 deg of level or points against w (an inflection)."""
    s = math.sin(pitch)
    nu = np.zeros(6)
    if abs(s) >= math.sin(math.radians(10.0)) and w_up * s > 0.0:
        nu[0] = min(w_up / s, 1.0)
    return nu


def replay(
    profile: VehicleProfile,
    rec: DiveRecord,
    mode: str = "6dof",
    window: tuple[float, float] | None = None,
    *,
    dt_s: float = 0.2,
    water: WaterTable | None = None,
    w_meas: FloatArray | None = None,
    mask: npt.NDArray[np.bool_] | None = None,
) -> Replay:
    """Replay ``rec`` over ``window`` (unix s; default the whole record) with ``profile`` in ``mode``.

    ``water`` defaults to the window's own CTD (:func:`water_table`); ``w_meas`` and ``mask`` to
    :func:`~hil_bridge.calibrate.records.measured_w` and ``selection_mask`` (pass them to save time
    when replaying the same record many times)."""
    t0, t1 = window if window is not None else (float(rec.t_s[0]), float(rec.t_s[-1]))
    idx = np.nonzero((rec.t_s >= t0) & (rec.t_s <= t1))[0]
    if idx.size < 2:
        raise ConfigError(f"{rec.source}: the window {t0:.0f}..{t1:.0f} holds fewer than 2 record samples")
    t = rec.t_s[idx]
    wm = (measured_w(rec) if w_meas is None else w_meas)[idx]
    mk = (selection_mask(rec) if mask is None else mask)[idx] & np.isfinite(wm)
    wt = water if water is not None else water_table(rec, t0, t1)
    depth_meas = rec.ctd_depth_at(t)
    pump, batt, fin = rec.pump_cc[idx], rec.battery_m[idx], rec.fin_rad[idx]
    starts = segment_starts(pump)
    ends = np.append(starts[1:], idx.size - 1)
    veh = build_vehicle(profile, mode=mode, dt_s=dt_s)  # type: ignore[arg-type]
    veh.set_water(wt)
    dt = veh.dt_s
    out_d = np.full(t.shape, np.nan)
    out_w = np.full(t.shape, np.nan)
    out_p = np.full(t.shape, np.nan)
    # at the window start the body velocity comes from the measurement too: along the measured pitch
    # (no attack angle) at the speed that gives the measured w; afterwards the model keeps its own
    nu = _start_velocity(float(wm[0]) if math.isfinite(wm[0]) else 0.0, float(rec.pitch_rad[idx[0]]))
    resets = []
    for a, b in zip(starts, ends, strict=True):
        ta, tb = float(t[a]), float(t[b])
        n = max(1, math.ceil((tb - ta) / dt))
        ts = ta + dt * np.arange(n)  # step k holds the actuators at its start
        sched = np.column_stack([np.interp(ts, t, pump), np.interp(ts, t, batt), np.interp(ts, t, fin)])
        eta = np.array(
            [0.0, 0.0, depth_meas[a], rec.roll_rad[idx[a]], rec.pitch_rad[idx[a]], rec.heading_rad[idx[a]]]
        )
        if eta[5] > math.pi:
            eta[5] -= 2.0 * math.pi
        veh.set_state(eta, nu)
        veh.impose(pump_cc=float(sched[0, 0]), battery_m=float(sched[0, 1]), rudder_rad=float(sched[0, 2]))
        resets.append(ta)
        tr = Trajectory(n)
        veh.advance(n, tr, schedule=sched)
        nu = veh.nu
        tt = ta + tr.t_ns[:n] / 1e9 - veh.t_ns / 1e9 + n * dt  # end-of-step times
        sl = slice(a, b + 1) if b == idx.size - 1 else slice(a, b)
        tq = t[sl]
        zs = np.concatenate([[depth_meas[a]], tr.eta[:n, 2]])
        tz = np.concatenate([[ta], tt])
        out_d[sl] = np.interp(tq, tz, zs)
        ws = tr.vertical_speed_m_s
        out_w[sl] = np.interp(tq, tt, ws)
        out_p[sl] = np.interp(tq, np.concatenate([[ta], tt]), np.concatenate([[eta[4]], tr.eta[:n, 4]]))
    return Replay(
        mode=mode,
        t_s=t,
        model_depth_m=out_d,
        model_w_m_s=out_w,
        model_pitch_rad=out_p,
        depth_m=depth_meas,
        w_m_s=wm,
        pitch_rad=rec.pitch_rad[idx],
        mask=mk & np.isfinite(out_w) & np.isfinite(out_p),
        resets_s=np.asarray(resets),
    )
