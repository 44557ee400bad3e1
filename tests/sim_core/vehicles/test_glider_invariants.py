"""Physical invariants of the 6-DOF glider and its integrator, and the kinematic mode's basics.

Rest stays rest; a buoyant glider rises and floats with its antenna out; with damping and
hydrodynamic forces off mechanical energy is conserved to the integrator's order; halving the
step shows 4th-order convergence; the integrator matches scipy's DOP853 on the same derivative;
the rudder turns the glider; the seabed stops it; a current carries it; runs repeat bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim_core.fields import CurrentProfile, FlatSeabed
from sim_core.vehicles import (
    ActuatorSetpoints,
    Glider6DOF,
    InitialState,
    ModelOptions,
    Trajectory,
    build_vehicle,
    load_vehicle_profile,
)
from sim_core.vehicles import _kernels as kernels

SLOCUM = load_vehicle_profile("slocum-hybrid")
VERIF = load_vehicle_profile("choi2022-verification")


def test_neutral_trim_at_rest_stays_at_rest() -> None:
    # slocum-hybrid is trimmed with the CG exactly under the CB (trim offset 0), neutral at zero pump
    veh = build_vehicle(SLOCUM, initial=InitialState(depth_m=100.0))
    veh.advance(18000)  # one hour
    # the only forces are rounding residues (~1e-15 N): after an hour nothing may have moved by
    # more than a micrometre or gained more than a nanometre per second
    assert np.max(np.abs(veh.eta - [0, 0, 100.0, 0, 0, 0])) < 1e-6
    assert np.max(np.abs(veh.nu)) < 1e-9


def test_paper_trim_rule_would_pitch_down_ours_does_not() -> None:
    # the spec: the paper's x_h = -(m_s/m_h) x_s0 ignores the ballast water and settles ~36 deg
    # nose-down with zero inputs; our trim includes it, so zero inputs give (almost) level
    veh = build_vehicle("choi2022-field", initial=InitialState(depth_m=200.0))
    veh.advance(3000)
    assert abs(math.degrees(veh.eta[4])) < 2.0  # dx_v = 0.1 mm over z_cg = 8 mm: about -0.7 deg


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_buoyant_glider_rises_and_floats_with_antenna_out(mode: str) -> None:
    veh = build_vehicle(SLOCUM, mode=mode, initial=InitialState(depth_m=50.0))  # type: ignore[arg-type]
    veh.set_setpoints(ActuatorSetpoints(pump_cc=200.0))  # rate-limited pump: 200 cc in ~6 s
    out = Trajectory(12000)
    veh.advance(12000, out)  # 40 min: ~0.1 m/s up takes ~8 min, then settles
    z = out.eta[:, 2]
    assert z[3000] < 50.0  # rising after 10 min
    # floats: the CB stays below the surface, hull mostly submerged (200 cc of 63 L out), but the
    # antenna mast (0.8 m above the axis) is out of the water: GPS and modem work there
    assert 0.0 < z[-1] < SLOCUM.geometry.radius_m + 1e-6
    assert z[-1] - SLOCUM.geometry.antenna_height_m < -0.5
    # and it does not leave the water or bob: last 10 min within 1 cm, vertical speed < 1 cm/s
    assert np.ptp(z[-3000:]) < 0.01
    assert np.min(z) > -SLOCUM.geometry.radius_m


def _energy(veh: Glider6DOF, eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Kinetic 1/2 nu^T M nu plus potential -W z_G + B z_B (z down), rows of a trajectory, frozen actuators."""
    P = veh.params
    Minv = np.empty((6, 6))
    mp = np.empty(9)
    kernels.mass_props(P, veh.actuators[0], veh.actuators[1], veh.actuators[2], Minv, mp)
    M = np.linalg.inv(Minv)
    m, xg, yg, zg = mp[0], mp[1], mp[2], mp[3]
    phi, th = eta[:, 3], eta[:, 4]
    w = m * P[0]
    b = P[1] * P[0] * veh.profile.displaced_volume_m3
    z_g = eta[:, 2] - np.sin(th) * xg + np.cos(th) * np.sin(phi) * yg + np.cos(th) * np.cos(phi) * zg
    kinetic = 0.5 * np.einsum("ij,jk,ik->i", nu, M, nu)
    return kinetic - w * z_g + b * eta[:, 2]


_KE0 = 0.5 * 66.0 * 0.5**2  # J: the order of the initial kinetic energy (m ~ 66 kg at 0.5 m/s)


def _energy_drift(dt: float) -> float:
    """Largest relative energy error over 2 min of free motion (rolling, pitching, yawing, surging)."""
    opts = ModelOptions(hydro=False, damping=False, surface=False)
    ini = InitialState(depth_m=500.0, roll_rad=0.3, pitch_rad=-0.2, nu=(0.5, 0.1, 0.05, 0.2, 0.1, 0.05))
    veh = build_vehicle(SLOCUM, dt_s=dt, initial=ini, options=opts)
    assert isinstance(veh, Glider6DOF)
    veh.impose(pump_cc=0.0, battery_m=0.01)
    n = round(120.0 / dt)
    out = Trajectory(n)
    veh.advance(n, out)
    e = _energy(veh, np.vstack([ini_eta(ini), out.eta]), np.vstack([np.array(ini.nu), out.nu]))
    return float(np.max(np.abs(e - e[0]))) / _KE0


def ini_eta(ini: InitialState) -> np.ndarray:
    return np.array([ini.north_m, ini.east_m, ini.depth_m, ini.roll_rad, ini.pitch_rad, ini.heading_rad])


def test_energy_conserved_to_integrator_order() -> None:
    # With no damping and no hydrodynamic forces the model is M nu_dot + C(nu) nu + g(eta) = 0 with C
    # skew-symmetric: the ODE conserves energy exactly, so any drift is the integrator's error. RK4's
    # global error is O(h^4); for this oscillatory motion the energy error measured falls even a bit
    # faster (about h^5). Halving the step must cut it by at least 2^3.5 = 11 and by at most
    # 2^5.5 = 45 (a larger ratio would mean the 0.2 s figure is not in the asymptotic range).
    d1 = _energy_drift(0.2)
    d2 = _energy_drift(0.1)
    assert d1 < 0.02  # at the default step, under 2 % of the kinetic energy over 2 min of tumbling
    assert 11.0 < d1 / d2 < 45.0
    # and a model that leaked energy (the paper's damping sign) would not shrink with the step at all
    assert d2 < 1e-3


def _final_state(dt: float) -> np.ndarray:
    veh = build_vehicle(SLOCUM, dt_s=dt, initial=InitialState(depth_m=300.0))
    veh.impose(pump_cc=-200.0, battery_m=0.012, rudder_rad=0.1)
    veh.advance(round(120.0 / dt))  # from rest: the full transient into a turning dive
    return np.concatenate([veh.eta, veh.nu])


def test_halving_the_step_shows_fourth_order() -> None:
    x1, x2, x3 = _final_state(0.4), _final_state(0.2), _final_state(0.1)
    e1 = np.linalg.norm(x1 - x2)
    e2 = np.linalg.norm(x2 - x3)
    # Richardson: successive differences fall by 2^p; p = 4 for RK4, accept 3.5..4.5
    order = math.log2(e1 / e2)
    assert 3.5 < order < 4.5


def test_rk4_matches_dop853_on_the_same_derivative() -> None:
    # the integrator alone: DOP853 at 1e-11 integrating the kernel's own derivative for 10 min
    veh = build_vehicle(SLOCUM, initial=InitialState(depth_m=300.0, nu=(0.3, 0, 0, 0, 0, 0)))
    assert isinstance(veh, Glider6DOF)
    x0 = np.concatenate([veh.eta, veh.nu])
    veh.impose(pump_cc=-200.0, battery_m=0.01, rudder_rad=0.1)
    veh.advance(3000)
    sol = solve_ivp(
        lambda _t, y: veh.derivative_at(y, pump_cc=-200.0, battery_m=0.01, rudder_rad=0.1),
        (0.0, 600.0),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
    )
    # 0.2 s RK4 on time scales of ~1 s or slower: position error of order 1e-4 m; 1 cm is a loose bound
    assert np.linalg.norm(veh.eta[:3] - sol.y[:3, -1]) < 0.01


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_rudder_turns_the_glider(mode: str) -> None:
    rates = []
    for rudder in (0.3, -0.3):
        veh = build_vehicle(SLOCUM, mode=mode, initial=InitialState(depth_m=100.0))  # type: ignore[arg-type]
        veh.impose(pump_cc=-200.0, battery_m=0.01, rudder_rad=rudder)
        out = Trajectory(1500)
        veh.advance(1500, out)
        psi = np.unwrap(out.eta[:, 5])
        rates.append((psi[-1] - psi[750]) / 150.0)
    # positive rudder turns the nose to starboard (heading increases), negative to port, and a
    # 0.3 rad fin on a 0.34 m/s glider turns it at least 0.5 deg/s (a Slocum turns at a few deg/s)
    assert rates[0] > math.radians(0.5)
    assert rates[1] < -math.radians(0.5)
    assert abs(rates[0] + rates[1]) < 0.1 * abs(rates[0])  # symmetric


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_seabed_stops_the_glider_and_contact_is_recorded(mode: str) -> None:
    veh = build_vehicle(SLOCUM, mode=mode, initial=InitialState(depth_m=40.0))  # type: ignore[arg-type]
    veh.set_environment(CurrentProfile.still(), FlatSeabed(60.0).local_grid(0.0, 0.0, 2000.0))
    veh.impose(pump_cc=-200.0, battery_m=0.015)
    out = Trajectory(3000)
    veh.advance(3000, out)
    # the hull's lowest point (CB + radius) never goes below the seabed
    assert np.max(out.eta[:, 2]) + SLOCUM.geometry.radius_m <= 60.0 + 1e-9
    assert out.contact.any()
    assert veh.contact_events >= 1
    assert not out.contact[:100].any()  # 20 m above the bottom at first: no contact


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_current_carries_a_neutral_glider(mode: str) -> None:
    # at rest OVER GROUND at first (the default start is at rest in the water, already drifting): the
    # water must drag the hull along
    ini = InitialState(depth_m=100.0, nu_frame="ground")
    veh = build_vehicle(SLOCUM, mode=mode, initial=ini)  # type: ignore[arg-type]
    veh.set_environment(CurrentProfile.uniform(0.2, -0.1))
    out = Trajectory(18000)
    veh.advance(18000, out)
    # with no inputs the glider ends up moving with the water: quadratic drag pulls the relative speed
    # down as 1/t (about 1 cm/s left after 10 min), so after an hour it is within 5 mm/s
    v_north = (out.eta[-1, 0] - out.eta[-500, 0]) / 100.0
    v_east = (out.eta[-1, 1] - out.eta[-500, 1]) / 100.0
    assert abs(v_north - 0.2) < 0.005 and abs(v_east + 0.1) < 0.005
    np.testing.assert_allclose(out.current_ned[-1], [0.2, -0.1, 0.0])


def test_depth_varying_current_is_interpolated_in_the_kernel() -> None:
    cur = CurrentProfile(np.array([0.0, 100.0]), np.array([0.0, 0.4]), np.zeros(2), np.zeros(2))
    veh = build_vehicle(SLOCUM, initial=InitialState(depth_m=50.0))
    veh.set_environment(cur)
    out = Trajectory(10)
    veh.advance(10, out)
    assert out.current_ned[-1, 0] == pytest.approx(0.2, abs=1e-6)  # halfway down the linear profile


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_runs_repeat_bit_for_bit(mode: str) -> None:
    def once() -> Trajectory:
        veh = build_vehicle(SLOCUM, mode=mode, initial=InitialState(depth_m=80.0))  # type: ignore[arg-type]
        veh.set_environment(CurrentProfile.uniform(0.1, 0.05))
        out = Trajectory(4000)
        veh.set_setpoints(ActuatorSetpoints(pump_cc=-200.0, battery_m=0.01, rudder_rad=0.2, thruster=0.5))
        veh.advance(2000, out)
        veh.set_setpoints(ActuatorSetpoints(pump_cc=200.0, battery_m=-0.01))
        veh.advance(2000, out)
        return out

    a, b = once(), once()
    for name in ("t_ns", "eta", "nu", "nu_dot", "current_ned", "actuators", "contact"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_actuators_respect_rates_and_limits() -> None:
    veh = build_vehicle(SLOCUM, initial=InitialState(depth_m=100.0))
    veh.set_setpoints(ActuatorSetpoints(pump_cc=-1000.0, battery_m=1.0, rudder_rad=2.0, thruster=1.0))
    out = Trajectory(500)
    veh.advance(500, out)
    a = out.actuators
    act = SLOCUM.actuators
    # pump 32 cc/s: 6.4 cc per 0.2 s step at most; clamped at the range ends
    assert np.max(np.abs(np.diff(a[:, 0]))) <= act.pump_rate_cc_s * 0.2 + 1e-9
    assert a[-1, 0] == act.pump_min_cc
    assert a[-1, 1] == act.battery_max_m
    assert np.max(np.abs(np.diff(a[:, 2]))) <= act.rudder_rate_rad_s * 0.2 + 1e-12
    assert a[-1, 2] == act.rudder_max_rad  # 0.45 rad at 0.02 rad/s: reached in 22.5 s
    # thruster at full command: 15 W electrical, thrust positive and of a few newtons
    assert a[-1, 4] == pytest.approx(15.0)
    assert 1.0 < a[-1, 3] < 10.0


@pytest.mark.parametrize(
    ("name", "fins", "battery_m", "pump_cc"),
    [
        ("slocum-hybrid", True, 0.012, -200.0),
        ("choi2022-field", True, 0.01, -150.0),
        ("choi2022-verification", False, 0.0, -157.6),
    ],
)
def test_steady_glide_is_stable_and_inside_rk4_stability_at_default_step(
    name: str, fins: bool, battery_m: float, pump_cc: float
) -> None:
    veh = build_vehicle(name, initial=InitialState(depth_m=1000.0), options=ModelOptions(fins=fins))
    assert isinstance(veh, Glider6DOF)
    veh.impose(pump_cc=pump_cc, battery_m=battery_m)
    veh.advance(3000)  # 10 min: settled
    x0 = np.concatenate([veh.eta, veh.nu])
    jac = np.zeros((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = 1e-6
        jac[:, j] = (
            veh.derivative_at(x0 + e, pump_cc=pump_cc, battery_m=battery_m)
            - veh.derivative_at(x0 - e, pump_cc=pump_cc, battery_m=battery_m)
        ) / 2e-6
    lam = np.linalg.eigvals(jac[3:, 3:])  # attitude and velocities (position does not feed back)
    # the glide is dynamically stable: no growing mode (heading is neutral: one eigenvalue ~0)
    assert np.max(lam.real) < 1e-6
    # every mode inside RK4's stability region at the default step: |R(lambda dt)| <= 1 with
    # R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24; the fastest mode is ~-5 /s, |lambda dt| ~ 1.2
    z = lam * veh.dt_s
    growth = np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    assert np.max(growth) <= 1.0 + 1e-9
    assert np.max(np.abs(lam)) < 8.0  # and the model is not stiff (the probe had 21 /s)
