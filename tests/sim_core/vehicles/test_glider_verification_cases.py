"""The six published verification cases (Choi et al. 2022; spec table) in both modes.

Fins removed, battery, pump and a 1.0 N thrust force imposed directly, from rest, level, 300 m deep
(well below the surface), for the published 60 s and for 600 s (steady state). Each assertion states
the physics it checks and why its threshold is what it is.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.vehicles import load_vehicle_profile
from sim_core.vehicles.glider import Mode
from sim_core.vehicles.verification import (
    CASES,
    START_DEPTH_M,
    CaseRun,
    run_case,
    static_pitch_rad,
    thrust_balance_speed,
)

PROFILE = load_vehicle_profile("choi2022-verification")
MODES: tuple[Mode, ...] = ("6dof", "kinematic")


@pytest.fixture(scope="module")
def runs() -> dict[tuple[int, str], CaseRun]:
    return {(c.number, m): run_case(PROFILE, c, m, 600.0) for c in CASES for m in MODES}


def _settled_vz(r: CaseRun) -> float:
    tail = slice(len(r.t_s) * 3 // 4, None)
    return float(np.polyfit(r.t_s[tail], r.depth_m[tail], 1)[0])


@pytest.mark.parametrize("mode", MODES)
def test_all_runs_finite(runs: dict[tuple[int, str], CaseRun], mode: str) -> None:
    for c in CASES:
        assert runs[(c.number, mode)].finite


@pytest.mark.parametrize("mode", MODES)
def test_case1_thrust_balances_drag(runs: dict[tuple[int, str], CaseRun], mode: str) -> None:
    r = runs[(1, mode)]
    u_exp = thrust_balance_speed(PROFILE)  # 1 N = 1/2 rho (pi b^2) cd0 U^2 -> 0.513 m/s
    # Steady state: the hull at zero attack angle has only its zero-lift drag, so the speed must be the
    # thrust/drag balance; 5 % allows the small trim pitch (dx_v = 0.1 mm) and its induced drag.
    assert abs(r.speed_m_s[-1] - u_exp) < 0.05 * u_exp
    # At 60 s from rest the glider is still accelerating: more than 80 % of the way (the surge time
    # constant (m + X_udot) / (rho A cd0 U) is about 6 s) but not beyond the balance.
    r60 = r.until(60.0)
    assert 0.8 * u_exp < r60.speed_m_s[-1] <= u_exp * 1.001
    # Neutral and trimmed: level flight, pitch within 2 deg, depth within 2 % of the distance run.
    assert abs(math.degrees(r.pitch_rad[-1])) < 2.0
    assert abs(r.depth_m[-1] - START_DEPTH_M) < 0.02 * r.north_m[-1]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(("number", "sign"), [(2, 1.0), (3, -1.0)])
def test_case2_dives_case3_climbs(runs: dict[tuple[int, str], CaseRun], mode: str, number: int, sign: float) -> None:
    r = runs[(number, mode)]
    # heavy (V_p < 0) goes down nose-down, light goes up nose-up, within the first 60 s already
    r60 = r.until(60.0)
    assert sign * (r60.depth_m[-1] - START_DEPTH_M) > 1.0  # > 1 m in 60 s: 0.13 m/s gives ~6 m
    assert sign * r.pitch_rad[-1] < -math.radians(5.0)
    # Size: 1.58 N of net weight on a hull flying at ~0.5 m/s (thrust) gives a path a few degrees to
    # tens of degrees off level: vertical speed between 2 cm/s and half the speed through the water.
    vz = sign * _settled_vz(r)
    assert 0.02 < vz < 0.5 * r.speed_m_s[-1]
    # the ballast moves forward when heavy: pitch sign follows the CG, and the two are near mirror images
    r_other = runs[(5 - number, mode)]
    assert abs(r.pitch_rad[-1] + r_other.pitch_rad[-1]) < math.radians(3.0)


@pytest.mark.parametrize("mode", MODES)
def test_case4_and_5_pitch_opposite_ways(runs: dict[tuple[int, str], CaseRun], mode: str) -> None:
    aft, fwd = runs[(4, mode)], runs[(5, mode)]
    exp = static_pitch_rad(PROFILE, 0.018)  # CG 2.5 mm forward over z_cg 5.4 mm: -24.7 deg
    # battery aft (negative offset) -> nose up, forward -> nose down (pitch positive nose-up)
    assert aft.pitch_rad[-1] > 0.0 > fwd.pitch_rad[-1]
    # Size: the pendulum pitch, within 20 % (the hull's Munk and lift moments shift it a little; the
    # kinematic mode has the fit's linear pitch law, which undershoots the atan curve here).
    for r, e in ((aft, -exp), (fwd, exp)):
        assert abs(r.pitch_rad[-1] - e) < 0.2 * abs(e)
    # neutral with thrust: the glider flies along its axis, so it climbs / dives at the pitch angle
    assert aft.depth_m[-1] < START_DEPTH_M - 50.0
    assert fwd.depth_m[-1] > START_DEPTH_M + 50.0


@pytest.mark.parametrize("mode", MODES)
def test_case6_follows_oscillating_battery(runs: dict[tuple[int, str], CaseRun], mode: str) -> None:
    r = runs[(6, mode)]
    dt = float(r.t_s[1] - r.t_s[0])
    # The pitch must oscillate at the battery's period (2 pi 4 = 25 s) and opposite to it (forward
    # battery = nose down). The 6-DOF pitch is a damped pendulum (natural period ~17 s) so it lags;
    # the best correlation over lags up to half a period must exceed 0.9 (a wrong sign gives < 0).
    best = max(
        float(np.corrcoef(r.pitch_rad[lag:], -r.battery_m[: len(r.battery_m) - lag])[0, 1])
        for lag in range(round(4.0 * math.pi / dt))
    )
    assert best > 0.9
    # amplitude: at least half the static pitch of the 0.03 m amplitude (36 deg), at most 2.5x
    # (the forcing is near the pitch resonance, damping ratio ~0.7)
    amp = 0.5 * float(np.ptp(r.pitch_rad[len(r.pitch_rad) // 2 :]))
    static = abs(static_pitch_rad(PROFILE, 0.03))
    assert 0.5 * static < amp < 2.5 * static
    # heavy throughout: the glider goes down on balance
    assert r.depth_m[-1] > START_DEPTH_M + 10.0
