"""The published verification cases (Choi et al. 2022, spec table) and their physical pass criteria.

Fins removed; battery position, pumped volume and a 1.0 N thrust FORCE along body x imposed directly
(no actuator rates), from rest, level, well below the surface. Each case runs for the published 60 s
and for a long run to steady state. Used by ``hil-bridge validate`` and by the tests.

Pass criteria are physical expectations, not snapshots of this model's output:

* case 1 (neutral): speed where thrust balances hull drag, U = sqrt(2 T / (rho A cd0)), within 15 %;
  pitch within 3 deg of level; depth change under 5 % of the distance run (level flight).
* case 2 (heavy) dives nose-down, case 3 (light) climbs nose-up, each at a vertical speed between
  1 cm/s and the speed through the water.
* cases 4 / 5 (battery aft / forward): nose-up / nose-down, within 25 % of the static pendulum
  pitch atan(m_s dx / (m z_cg)) in steady state (the hull's moments shift it somewhat).
* case 6 (battery 0.03 sin(t/4), heavy): the pitch follows the battery (correlation of pitch with
  -battery above 0.8 at the best lag up to half a period: the pitch pendulum lags) and the glider dives.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim_core.rotations import rotation_body_to_ned
from sim_core.vehicles.base import Trajectory
from sim_core.vehicles.glider import GliderBase, InitialState, Mode, build_vehicle
from sim_core.vehicles.params import ModelOptions
from sim_core.vehicles.profile import VehicleProfile, load_vehicle_profile

__all__ = ["CASES", "Case", "CaseRun", "check_case", "run_case"]

FloatArray = npt.NDArray[np.float64]

THRUST_N = 1.0
START_DEPTH_M = 300.0  # well below the surface: a 600 s climb at 0.2 m/s stays 180 m deep
VERIFICATION_OPTIONS = ModelOptions(fins=False)


@dataclass(frozen=True)
class Case:
    """One published case: battery offset (m, a function of time s) and pump volume (cc)."""

    number: int
    battery_m: Callable[[float], float]
    pump_cc: float
    summary: str


CASES: tuple[Case, ...] = (
    Case(1, lambda t: 0.0, 0.0, "neutral, thrust only"),
    Case(2, lambda t: 0.0, -157.6, "heavy: dives"),
    Case(3, lambda t: 0.0, 157.6, "light: climbs"),
    Case(4, lambda t: -0.018, 0.0, "battery aft: nose up"),
    Case(5, lambda t: 0.018, 0.0, "battery forward: nose down"),
    Case(6, lambda t: 0.03 * math.sin(t / 4.0), -157.6, "oscillating battery, heavy"),
)


@dataclass(frozen=True)
class CaseRun:
    """Time series of one run: t (s), depth (m), pitch (rad), speed through water (m/s), battery (m)."""

    case: Case
    mode: Mode
    t_s: FloatArray
    depth_m: FloatArray
    pitch_rad: FloatArray
    speed_m_s: FloatArray
    battery_m: FloatArray
    north_m: FloatArray
    finite: bool

    def until(self, t_s: float) -> CaseRun:
        """The first ``t_s`` seconds of this run (the published 60 s is a prefix of the long run)."""
        k = int(np.searchsorted(self.t_s, t_s + 1e-9))
        return CaseRun(
            self.case,
            self.mode,
            self.t_s[:k],
            self.depth_m[:k],
            self.pitch_rad[:k],
            self.speed_m_s[:k],
            self.battery_m[:k],
            self.north_m[:k],
            self.finite,
        )


def run_case(profile: VehicleProfile | str, case: Case, mode: Mode, duration_s: float, dt_s: float = 0.2) -> CaseRun:
    """Run one case from rest, level, at :data:`START_DEPTH_M`, fins removed, inputs imposed directly."""
    prof = load_vehicle_profile(profile)
    veh: GliderBase = build_vehicle(prof, mode, dt_s, InitialState(depth_m=START_DEPTH_M), VERIFICATION_OPTIONS)
    n = round(duration_s / dt_s)
    out = Trajectory(n)
    if case.number == 6:  # time-varying battery: impose it at every step (rates off)
        for k in range(n):
            veh.impose(battery_m=case.battery_m(k * dt_s), pump_cc=case.pump_cc, thrust_n=THRUST_N)
            veh.advance(1, out)
    else:
        veh.impose(battery_m=case.battery_m(0.0), pump_cc=case.pump_cc, thrust_n=THRUST_N)
        veh.advance(n, out)
    t = out.t_ns / 1e9
    rel = out.nu[:, :3] - _current_body(out)
    speed = np.sqrt(np.sum(rel * rel, axis=1))
    return CaseRun(
        case,
        mode,
        t,
        out.eta[:, 2].copy(),
        out.eta[:, 4].copy(),
        speed,
        out.actuators[:, 1].copy(),
        out.eta[:, 0].copy(),
        bool(np.all(np.isfinite(out.eta)) and np.all(np.isfinite(out.nu))),
    )


def _current_body(out: Trajectory) -> FloatArray:
    # still water in the cases; kept general: rotate the NED current into body axes (R_nb transposed)
    r = rotation_body_to_ned(out.eta[:, 3:6])
    return np.einsum("mji,mj->mi", r, out.current_ned)


def thrust_balance_speed(profile: VehicleProfile) -> float:
    """Speed (m/s) where the 1 N thrust balances the fins-off hull's zero-lift drag, 1/2 rho A cd0 U^2."""
    area = math.pi * profile.geometry.radius_m**2
    return math.sqrt(2.0 * THRUST_N / (profile.environment.rho_kg_m3 * area * profile.hull.cd0))


def static_pitch_rad(profile: VehicleProfile, battery_m: float) -> float:
    """Pendulum pitch for a battery offset: the CG moves m_s dx / m forward of the CB, z_cg below it."""
    m = profile.mass
    total = m.hull_kg + m.battery_kg + m.ballast_water_kg
    return -math.atan2(m.battery_kg * battery_m / total, profile.geometry.z_cg_m)


def check_case(profile: VehicleProfile, run: CaseRun, steady: bool) -> tuple[bool, str]:
    """Whether a run shows the physically expected response; a short reason either way.

    ``steady``: the run is long enough to have settled, so the size checks apply too.
    """
    if not run.finite:
        return False, "non-finite state"
    n = run.case.number
    dz = float(run.depth_m[-1] - START_DEPTH_M)
    th = float(run.pitch_rad[-1])
    u = float(run.speed_m_s[-1])
    tail = slice(len(run.t_s) * 3 // 4, None)  # last quarter: the settled part
    vz = float(np.mean(np.gradient(run.depth_m[tail], run.t_s[tail])))
    if n == 1:
        u_exp = thrust_balance_speed(profile)
        run_m = float(run.north_m[-1])
        ok = abs(math.degrees(th)) < 3.0 and abs(dz) < 0.05 * max(run_m, 1.0)
        if steady:
            ok = ok and abs(u - u_exp) < 0.15 * u_exp
        return ok, f"U vs thrust=drag {u_exp:.3f}"
    if n in (2, 3):
        sign = 1.0 if n == 2 else -1.0
        ok = sign * dz > 0.0 and sign * th < 0.0 and 0.01 < sign * vz < max(u, 0.011)
        return ok, f"dz/dt {vz:+.3f} m/s"
    if n in (4, 5):
        exp = static_pitch_rad(profile, run.case.battery_m(0.0))
        ok = th * exp > 0.0 and abs(th) > math.radians(5.0)
        if steady:
            ok = ok and abs(th - exp) < 0.25 * abs(exp)
        return ok, f"pitch vs static {math.degrees(exp):+.1f}°"
    # the pitch answers the 25 s battery period through the pitch pendulum (natural period ~17 s,
    # damped), so it lags: take the best correlation over lags up to half the period
    dt = float(run.t_s[1] - run.t_s[0])
    corr = -1.0
    best_lag = 0.0
    for lag in range(round(4.0 * math.pi / dt)):
        a = run.pitch_rad[lag:]
        b = -run.battery_m[: len(run.battery_m) - lag]
        c = float(np.corrcoef(a, b)[0, 1])
        if c > corr:
            corr, best_lag = c, lag * dt
    return corr > 0.8 and dz > 0.0, f"r(pitch, -bat) {corr:.2f}, lag {best_lag:.1f} s"
