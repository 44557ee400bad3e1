"""Galilean invariance: a uniform, steady current moves the whole flight with the water, nothing else.

In a uniform steady current the motion relative to the water obeys exactly the still-water equations
(Fossen 2011, Property 8.1 and eq. 10.1: the rigid-body terms satisfy M_RB nu_dot + C_RB(nu) nu =
M_RB nu_r_dot + C_RB(nu_r) nu_r for an irrotational constant current, and every hydrodynamic term sees
nu_r). So a glider that starts at rest IN THE WATER and flies the same actuator schedule traces the
same through-water track (over-ground position minus current x time), depth, attitude and relative
velocities as in still water. Only a start at rest OVER GROUND breaks this: the water then rushes past
the hull at the current's speed and the fin weathervanes it into the current (that was the 155 m
sideways drift reported after 2 h). :class:`InitialState` therefore gives ``nu`` through the water.

A sheared current is not Galilean-invariant (the glider crosses water moving at different speeds),
so there the test asserts what physics does allow: bounded, finite motion whose speed through the
water stays near the still-water value, and which drifts with the current it flew through.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.fields import CurrentProfile
from sim_core.vehicles import ActuatorSetpoints, InitialState, Trajectory, build_vehicle

PROFILE = "slocum-hybrid"
HOURS_2 = 36000  # 2 h at the default 0.2 s step
SEGMENT = 1500  # 5 min per dive or climb: 300 m start, the glider stays between ~285 and ~340 m
CURRENT_NED = np.array([0.1, 0.05, 0.0])  # m/s: north and east, no vertical component
START = InitialState(depth_m=300.0, heading_rad=0.7)  # heading != 0: body axes != NED at the start

# The two runs integrate the same through-water equations, but the state carries velocity over ground
# (nu = nu_r + R^T v_c), so RK4's truncation error is not the same in both: the rotating R^T v_c part is
# integrated too. Observed after 2 h at 0.2 s: 4e-5 m, 6e-7 rad, 2.6e-6 rad/s, 1.6e-7 m/s, each falling
# 16x per halving of the step (4th order: integrator error, asserted below), and zero beyond rounding
# in the kinematic model, which adds the current exactly at every step. The bounds leave ~20x margin
# and are still ~1e5 below the impulsive-start error (~100 m, ~3 deg) this test was written against.
POS_TOL_M = 1e-3
ATT_TOL_RAD = 1e-5
RATE_TOL_RAD_S = 5e-5
VEL_TOL_M_S = 5e-6


def _schedule(veh_mode: str, current: CurrentProfile, dt_s: float = 0.2) -> Trajectory:
    """Dives and climbs with rudder turns (and the thruster on for one dive), 2 h, clocked by time."""
    per = round(0.2 / dt_s)  # steps per 0.2 s
    veh = build_vehicle(PROFILE, mode=veh_mode, dt_s=dt_s, initial=START)  # type: ignore[arg-type]
    veh.set_environment(current)
    out = Trajectory(HOURS_2 * per)
    rudders = (0.0, 0.2, -0.15, 0.0, 0.3, -0.3)
    for i in range(HOURS_2 // SEGMENT):
        dive = i % 2 == 0
        veh.set_setpoints(
            ActuatorSetpoints(
                pump_cc=-200.0 if dive else 200.0,
                battery_m=0.01 if dive else -0.01,
                rudder_rad=rudders[i % len(rudders)],
                thruster=0.6 if i == 5 else 0.0,
            )
        )
        veh.advance(SEGMENT * per, out)
    return out


def _rotation_t(eta: np.ndarray) -> np.ndarray:
    """R^T (NED -> body) for every row of eta, zyx Euler (Fossen 2011 eq. 2.18): shape [n, 3, 3]."""
    phi, th, psi = eta[:, 3], eta[:, 4], eta[:, 5]
    c, s = np.cos, np.sin
    r = np.empty((eta.shape[0], 3, 3))
    r[:, 0, 0] = c(psi) * c(th)
    r[:, 0, 1] = -s(psi) * c(phi) + c(psi) * s(th) * s(phi)
    r[:, 0, 2] = s(psi) * s(phi) + c(psi) * c(phi) * s(th)
    r[:, 1, 0] = s(psi) * c(th)
    r[:, 1, 1] = c(psi) * c(phi) + s(phi) * s(th) * s(psi)
    r[:, 1, 2] = -c(psi) * s(phi) + s(th) * s(psi) * c(phi)
    r[:, 2, 0] = -s(th)
    r[:, 2, 1] = c(th) * s(phi)
    r[:, 2, 2] = c(th) * c(phi)
    return np.transpose(r, (0, 2, 1))


def _relative_velocity(out: Trajectory) -> np.ndarray:
    """Body velocity through the water per row: nu1 - R^T v_c (the current the kernel says it felt)."""
    nu_c = np.einsum("nij,nj->ni", _rotation_t(out.eta), out.current_ned)
    return out.nu[:, :3] - nu_c


def _through_water_ned(out: Trajectory) -> np.ndarray:
    """NED velocity through the water per row: R (nu1 - R^T v_c) = R nu1 - v_c."""
    r = np.transpose(_rotation_t(out.eta), (0, 2, 1))
    return np.einsum("nij,nj->ni", r, out.nu[:, :3]) - out.current_ned


START_NE = np.array([START.north_m, START.east_m])


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_uniform_current_only_displaces_the_track(mode: str) -> None:
    still = _schedule(mode, CurrentProfile.still())
    moving = _schedule(mode, CurrentProfile.uniform(*CURRENT_NED))
    t_s = still.t_ns / 1e9
    assert np.array_equal(still.t_ns, moving.t_ns)
    # the flight stayed clear of the surface (free surface) and really manoeuvred
    assert still.eta[:, 2].min() > 200.0 and still.eta[:, 2].max() < 400.0
    assert np.ptp(np.unwrap(still.eta[:, 5])) > 1.0  # turned by more than ~60 deg in all
    through_water = moving.eta[:, :3] - CURRENT_NED[None, :] * t_s[:, None]
    assert np.max(np.abs(through_water - still.eta[:, :3])) < POS_TOL_M
    assert np.max(np.abs(moving.eta[:, 2] - still.eta[:, 2])) < POS_TOL_M  # depth, said twice on purpose
    assert np.max(np.abs(_wrap(moving.eta[:, 3:] - still.eta[:, 3:]))) < ATT_TOL_RAD
    assert np.max(np.abs(_relative_velocity(moving) - still.nu[:, :3])) < VEL_TOL_M_S
    assert np.max(np.abs(moving.nu[:, 3:] - still.nu[:, 3:])) < RATE_TOL_RAD_S  # p, q, r
    # the over-ground track IS displaced by current x time: ~850 m after 2 h
    drift = moving.eta[-1, :3] - still.eta[-1, :3]
    np.testing.assert_allclose(drift, CURRENT_NED * t_s[-1], atol=POS_TOL_M)


def _mismatch(dt_s: float) -> np.ndarray:
    """Through-water position, attitude, rate and relative-velocity mismatch (max over 2 h) at one step."""
    still = _schedule("6dof", CurrentProfile.still(), dt_s)
    moving = _schedule("6dof", CurrentProfile.uniform(*CURRENT_NED), dt_s)
    t_s = still.t_ns / 1e9
    return np.array(
        [
            np.max(np.abs(moving.eta[:, :3] - CURRENT_NED[None, :] * t_s[:, None] - still.eta[:, :3])),
            np.max(np.abs(_wrap(moving.eta[:, 3:] - still.eta[:, 3:]))),
            np.max(np.abs(moving.nu[:, 3:] - still.nu[:, 3:])),
            np.max(np.abs(_relative_velocity(moving) - still.nu[:, :3])),
        ]
    )


def test_the_6dof_mismatch_is_rk4_truncation_error() -> None:
    """What is left of the mismatch shrinks as RK4's global error, dt^4: it is the integrator, not a
    term of the model that sees the current (such a term would not shrink with the step)."""
    coarse = _mismatch(0.2)
    fine = _mismatch(0.1)
    # 4th order: 16x per halving (observed 15.9 for position, 16.4 for attitude); 8x allows for the
    # pre-asymptotic part and is still far from the 1x of a modelling error
    assert np.all(fine * 8.0 < coarse), (coarse, fine)


def test_a_start_at_rest_over_ground_is_still_available_and_is_an_impulsive_start() -> None:
    """``nu_frame="ground"``: the old meaning, for restarts from a recorded state over ground."""
    ini = InitialState(depth_m=300.0, heading_rad=0.7, nu_frame="ground")
    veh = build_vehicle(PROFILE, initial=ini)
    veh.set_environment(CurrentProfile.uniform(*CURRENT_NED))
    out = Trajectory(1)
    veh.advance(1, out)
    # after one 0.2 s step the hull is still nearly at rest over ground: the water streams past it
    # at ~0.11 m/s (drag accelerates a 65 kg + added-mass hull by well under 1 mm/s in 0.2 s)
    assert np.linalg.norm(out.nu[0, :3]) < 0.01
    assert np.linalg.norm(_relative_velocity(out)[0]) == pytest.approx(np.linalg.norm(CURRENT_NED), abs=0.01)


def test_initial_nu_is_through_the_water_by_default() -> None:
    ini = InitialState(depth_m=300.0, heading_rad=0.7, nu=(0.3, 0.0, 0.02, 0.0, 0.0, 0.0))
    veh = build_vehicle(PROFILE, initial=ini)
    veh.set_environment(CurrentProfile.uniform(*CURRENT_NED))
    out = Trajectory(1)
    veh.advance(1, out)
    # one step of a free (no-input) hull from 0.3 m/s: drag and hydrostatics change it by < 1 cm/s
    np.testing.assert_allclose(_relative_velocity(out)[0], [0.3, 0.0, 0.02], atol=0.01)


def test_sheared_current_stays_sensible() -> None:
    # north current from 0 at 280 m to 0.3 m/s at 340 m (5e-3 /s, a strong oceanic shear), east the
    # other way: the glider crosses the whole shear every dive and climb
    shear = CurrentProfile(
        np.array([280.0, 340.0]), np.array([0.0, 0.3]), np.array([0.05, -0.1]), np.zeros(2)
    )
    still = _schedule("6dof", CurrentProfile.still())
    out = _schedule("6dof", shear)
    assert np.all(np.isfinite(out.eta)) and np.all(np.isfinite(out.nu)) and np.all(np.isfinite(out.nu_dot))
    assert np.max(np.abs(out.eta[:, 3])) < math.radians(20.0)  # no capsize: the still run rolls < ~10 deg
    # speed through the water: the current along the path changes at dv/dz * w ~ 5e-3 * 0.1 = 5e-4 m/s^2
    # and drag relaxes the relative speed in ~20 s, so it lags by ~1 cm/s (observed 1.0 cm/s; 0.5 cm/s
    # in the first minute, the glider starting at rest in the water at 300 m). Bound: 3 cm/s against a
    # still-water speed of ~0.3 m/s at the same moment
    v_still = np.linalg.norm(still.nu[:, :3], axis=1)
    v_rel = np.linalg.norm(_relative_velocity(out), axis=1)
    assert np.max(np.abs(v_rel - v_still)) < 0.03
    # so the distance flown through the water over 2 h matches the still-water one (~2.1 km) within 3 %
    # (observed 0.15 %). The heading does NOT match: the shear swings the flow across the hull by up to
    # dv_c / U ~ 1 rad and the fin weathervanes the glider (70 deg apart after 2 h), which is physics.
    dist_still = float(np.sum(v_still)) * 0.2
    dist_rel = float(np.sum(v_rel)) * 0.2
    assert dist_rel == pytest.approx(dist_still, rel=0.03)
    # it is carried by the water it flies through: over-ground displacement minus the through-water
    # displacement is the current integrated along the path (rectangle rule on the recorded rows vs the
    # kernel's RK4, observed 2 cm over a ~750 m drift; 0.5 m allows for the row timing)
    drift = out.eta[-1, :2] - START_NE - np.sum(_through_water_ned(out)[:, :2], axis=0) * 0.2
    carried = np.sum(out.current_ned[:, :2], axis=0) * 0.2
    assert np.linalg.norm(carried) > 100.0
    assert np.linalg.norm(drift - carried) < 0.5


def test_a_current_that_starts_carries_a_neutral_glider_with_the_water() -> None:
    """A current switched on between blocks is water that accelerated: the pressure gradient on the
    displaced mass and the added mass push the hull along (the impulse (m_f + M_A) dv_c)."""
    veh = build_vehicle(PROFILE, initial=InitialState(depth_m=100.0))  # neutral, at rest in still water
    veh.advance(10)
    veh.set_environment(CurrentProfile.uniform(*CURRENT_NED))
    out = Trajectory(1)
    veh.advance(1, out)
    # trimmed neutral: m_f = m except for the hull's compression at 100 m (~0.02 kg of 65 kg), so it
    # keeps ~0 speed through the water (observed 4e-5 m/s); left behind, it would see 0.11 m/s
    assert np.linalg.norm(_relative_velocity(out)[0]) < 1e-3
    # the push acts at the CB, above the CG: a small pendulum kick in roll and pitch, nothing more
    assert np.max(np.abs(out.nu[0, 3:])) < 0.05


def test_a_current_switched_on_mid_flight_only_displaces_the_rest_of_it() -> None:
    still = _schedule("6dof", CurrentProfile.still())
    veh = build_vehicle(PROFILE, initial=START)
    out = Trajectory(HOURS_2)
    rudders = (0.0, 0.2, -0.15, 0.0, 0.3, -0.3)
    switch = 3
    for i in range(HOURS_2 // SEGMENT):
        if i == switch:
            veh.set_environment(CurrentProfile.uniform(*CURRENT_NED))
        dive = i % 2 == 0
        veh.set_setpoints(
            ActuatorSetpoints(
                pump_cc=-200.0 if dive else 200.0,
                battery_m=0.01 if dive else -0.01,
                rudder_rad=rudders[i % len(rudders)],
                thruster=0.6 if i == 5 else 0.0,
            )
        )
        veh.advance(SEGMENT, out)
    t_s = still.t_ns / 1e9
    carried = np.clip(t_s - switch * SEGMENT * 0.2, 0.0, None)
    through_water = out.eta[:, :3] - CURRENT_NED[None, :] * carried[:, None]
    # what separates the two: 200 cc pumped makes m differ from m_f by 0.2 kg (0.3 % of m + M_A, so
    # 0.3 mm/s of the 0.11 m/s jump is not carried), and the kick at the CB above the CG rocks the hull
    # briefly (observed 1 cm, 3.5 mrad). A glider left behind by the water drifts ~100 m and 3 deg.
    assert np.max(np.abs(through_water - still.eta[:, :3])) < 0.05
    assert np.max(np.abs(_wrap(out.eta[:, 3:] - still.eta[:, 3:]))) < 0.01


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_setting_the_same_current_again_changes_nothing(mode: str) -> None:
    """The world refreshes the environment every block: an unchanged current must not touch the state."""

    def run(refresh: bool) -> Trajectory:
        veh = build_vehicle(PROFILE, mode=mode, initial=START)  # type: ignore[arg-type]
        veh.set_environment(CurrentProfile.uniform(*CURRENT_NED))
        veh.set_setpoints(ActuatorSetpoints(pump_cc=-200.0, battery_m=0.01, rudder_rad=0.2))
        out = Trajectory(1000)
        for _ in range(10):
            if refresh:
                veh.set_environment(CurrentProfile.uniform(*CURRENT_NED))
            veh.advance(100, out)
        return out

    a, b = run(False), run(True)
    assert np.array_equal(a.eta, b.eta) and np.array_equal(a.nu, b.nu)
