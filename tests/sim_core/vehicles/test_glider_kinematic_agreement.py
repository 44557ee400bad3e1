"""The kinematic mode against the 6-DOF model on the same profile, and both against published numbers.

The kinematic coefficients in the profiles are fitted to the 6-DOF steady glides
(:func:`sim_core.vehicles.steady.fit_kinematic`); the tests check that the fit reproduces the profile,
that the two modes then agree on glide angle and speed, also at inputs outside the fit's grid, and
that the numbers match Merckelbach et al. (2019), Lamb and Whitcomb as the spec quotes them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.vehicles import ActuatorSetpoints, InitialState, build_vehicle, load_vehicle_profile
from sim_core.vehicles import _kernels as kernels
from sim_core.vehicles import _layout as lay
from sim_core.vehicles.params import lamb_added_mass, pack, wing_lift_slope
from sim_core.vehicles.steady import fit_kinematic, steady_6dof

SLOCUM = load_vehicle_profile("slocum-hybrid")


def _kinematic_glide(battery_m: float, pump_cc: float) -> tuple[float, float]:
    veh = build_vehicle(SLOCUM, mode="kinematic", initial=InitialState(depth_m=500.0))
    veh.impose(pump_cc=pump_cc, battery_m=battery_m)
    veh.advance(5)
    nu, eta = veh.nu, veh.eta
    return float(eta[4] - math.atan2(nu[2], nu[0])), math.hypot(nu[0], nu[2])


@pytest.mark.parametrize(
    ("battery_m", "pump_cc"),
    [(0.015, -200.0), (-0.015, 200.0), (0.02, -150.0), (-0.008, 120.0), (0.005, -100.0)],
)
def test_6dof_steady_glide_converges_to_the_kinematic_glide(battery_m: float, pump_cc: float) -> None:
    g = steady_6dof(SLOCUM, battery_m, pump_cc)
    path, speed = _kinematic_glide(battery_m, pump_cc)
    # Agreement reached: glide path within 1 deg and speed within 8 % (measured: 0.15 deg and
    # under 1 % at the usual 25-30 deg glides on the fit's grid; 0.5 deg off the grid, where the fit's
    # linear pitch law departs from the 6-DOF pendulum's atan curve; 6 % speed at a shallow 100 cc,
    # 0.005 m glide where the 6-DOF's alpha^2 drag terms matter most).
    assert abs(math.degrees(path - g.path_rad)) < 1.0
    assert abs(speed - g.speed_m_s) < 0.08 * g.speed_m_s


def test_fit_reproduces_the_profile_coefficients() -> None:
    # the profile's [kinematic] section was written by this fit; re-running it must give the same
    # numbers (the 6-DOF is deterministic; the profile holds 6 significant digits)
    k = fit_kinematic(SLOCUM)
    ref = SLOCUM.kinematic
    for name in ("pitch_per_battery_rad_m", "lift_slope", "cd0", "cd1", "turn_per_rad_m"):
        assert getattr(k, name) == pytest.approx(getattr(ref, name), rel=1e-4), name


def test_fit_matches_merckelbach_flight_model() -> None:
    # the Slocum profile's hull and wings are Merckelbach's coefficients re-expressed on the hull's
    # frontal area; fitting the 6-DOF glides must give back a_h + a_w = 3.8 + 3.73, C_d0 = 0.15 and
    # C_d1 = 10.5 on S = 0.1 m^2 within 3 % (the 6-DOF uses sin^2 alpha, and a small pitch damping)
    k = SLOCUM.kinematic
    assert k.lift_slope == pytest.approx(3.8 + wing_lift_slope(7.0, 43.0), rel=0.03)
    assert k.cd0 == pytest.approx(0.15, rel=0.03)
    assert k.cd1 == pytest.approx(10.5, rel=0.03)


def test_merckelbach_check_glide() -> None:
    # spec: hull neutral, rho 1025, 200 cc heavy at 26 deg nose-down: about 0.33 m/s through the
    # water, descending at about 0.16 m/s, the path about 2.4 deg steeper than the pitch
    P = pack(SLOCUM)
    P[lay.P_KIN_LIFT] = 3.8 + 3.73
    P[lay.P_KIN_CD0] = 0.15
    P[lay.P_KIN_CD1] = 10.5
    P[lay.P_KIN_S] = 0.1
    net = -1025.0 * 9.81 * 200e-6
    theta = math.radians(-26.0)
    speed, alpha = kernels.steady_glide(P, theta, net, 0.0, np.zeros(4))
    assert speed == pytest.approx(0.33, abs=0.01)
    assert speed * math.sin(alpha - theta) == pytest.approx(0.16, abs=0.01)
    assert math.degrees(alpha) == pytest.approx(2.4, abs=0.2)  # our alpha > 0: steeper than the pitch


def test_thrust_speed_is_a_velocity() -> None:
    # a neutral kinematic glider under thrust flies at v = (2 eta P / (rho S C_D))^(1/3), m/s
    veh = build_vehicle(SLOCUM, mode="kinematic", initial=InitialState(depth_m=100.0))
    veh.impose(thrust_n=2.0)
    veh.advance(5)
    u = veh.nu[0]
    # imposed force: level flight where T = 1/2 rho S cd0 U^2
    k = SLOCUM.kinematic
    assert u == pytest.approx(math.sqrt(2 * 2.0 / (1025.0 * k.area_m2 * k.cd0)), rel=1e-6)
    # power command: the speed is the power balance v = (2 P_useful / (rho S C_D))^(1/3) (a velocity),
    # with P_useful = T U, T the actuator-disk thrust at that speed (fixed point converged to 1e-3)
    speeds = []
    for cmd in (0.5, 1.0):
        veh = build_vehicle(SLOCUM, mode="kinematic", initial=InitialState(depth_m=100.0))
        veh.set_setpoints(ActuatorSetpoints(thruster=cmd))
        veh.advance(5)
        u, thrust = veh.nu[0], veh.actuators[3]
        assert u == pytest.approx((2.0 * thrust * u / (1025.0 * k.area_m2 * k.cd0)) ** (1 / 3), rel=1e-3)
        speeds.append(u)
    assert speeds[1] > speeds[0] > 0.3


def test_thrust_speed_agrees_between_modes() -> None:
    # neutral glider at full thrust (15 W electrical): both modes use the same actuator-disk thruster
    # and the same drag at zero attack angle, so the cruise speeds agree within 2 % (measured 0.01 %)
    speeds = []
    for mode in ("6dof", "kinematic"):
        veh = build_vehicle(SLOCUM, mode=mode, initial=InitialState(depth_m=100.0))
        veh.set_setpoints(ActuatorSetpoints(thruster=1.0))
        veh.advance(3000)
        speeds.append(float(np.linalg.norm(veh.nu[:3])))
    assert speeds[1] == pytest.approx(speeds[0], rel=0.02)
    assert 0.5 < speeds[0] < 1.5  # a few newtons on a 1.5 m hull: under a metre per second


def test_lamb_added_mass_and_wing_slope_match_the_spec() -> None:
    xu, zw, mq = lamb_added_mass(1.0, 0.105, 47.3)
    assert xu == pytest.approx(1.06, abs=0.02)
    assert zw == pytest.approx(45.3, abs=0.3)
    assert mq == pytest.approx(8.4, abs=0.1)
    assert wing_lift_slope(7.0, 43.0) == pytest.approx(3.73, abs=0.01)
