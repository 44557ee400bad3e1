"""The fleet kernel: glider k of a fleet is bit-for-bit glider k stepped alone through its own object."""

from __future__ import annotations

import numpy as np
import pytest

from sim_core.fields import CurrentProfile
from sim_core.vehicles import build_vehicle, load_vehicle_profile
from sim_core.vehicles.base import ActuatorSetpoints
from sim_core.vehicles.fleet import Fleet
from sim_core.vehicles.glider import InitialState


def _setup(i: int) -> tuple[InitialState, ActuatorSetpoints, CurrentProfile, dict[str, float]]:
    rng = np.random.default_rng(i)
    ini = InitialState(north_m=float(rng.normal(0, 50)), depth_m=float(rng.uniform(1, 80)),
                       heading_rad=float(rng.uniform(-3, 3)))
    sp = ActuatorSetpoints(pump_cc=float(rng.choice([-250.0, 250.0])), battery_m=float(rng.uniform(-0.01, 0.01)),
                           rudder_rad=float(rng.uniform(-0.2, 0.2)), thruster=float(rng.choice([0.0, 0.6])))
    z = np.array([0.0, 50.0, 200.0])
    cur = CurrentProfile(z, rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3), np.zeros(3), rng.normal(0, 0.02, 3))
    return ini, sp, cur, {"mass.hull_kg": 0.0}


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_fleet_is_bit_identical_to_gliders_stepped_alone(mode: str) -> None:
    prof = load_vehicle_profile("slocum-g2")
    n = 7
    alone, members = [], []
    for i in range(n):
        ini, sp, cur, _ = _setup(i)
        # vehicle parameters within their uncertainty: glider i has its own drag
        p = prof.with_params({"hull.cd0": prof.hull.cd0 * (1.0 + 0.05 * (i - 3))}) if i % 2 else prof
        for group in (alone, members):
            v = build_vehicle(p, mode, initial=ini)  # type: ignore[arg-type]
            v.set_environment(cur)
            v.set_setpoints(sp)
            group.append(v)
    fleet = Fleet(members)
    for block, steps in enumerate((1, 37, 300, 5)):
        fleet.advance(steps)
        for v in alone:
            v.advance(steps)
        for i, v in enumerate(alone):
            assert np.array_equal(fleet.X[i], np.concatenate([v.eta, v.nu])), (mode, block, i)
            assert np.array_equal(fleet.ACT[i, :5], v.actuators)
            assert fleet.vehicles[i].t_ns == v.t_ns == fleet.t_ns
        # between blocks: new setpoints and a new current (the 6-DOF impulse of the change), per glider
        for i in range(n):
            _, _, cur, _ = _setup(100 + 10 * block + i)
            sp = ActuatorSetpoints(pump_cc=200.0 * (-1) ** (block + i), battery_m=0.005, rudder_rad=0.1 * (i - 3))
            alone[i].set_environment(cur)
            alone[i].set_setpoints(sp)
            fleet.set_environment(i, cur)
            fleet.set_setpoints(i, sp)
    # the states moved: the comparison compared something
    assert not np.array_equal(fleet.X[0], fleet.X[1])
    assert np.all(np.isfinite(fleet.X))


def test_fleet_refuses_mixed_modes() -> None:
    from sim_core.errors import SimCoreError

    with pytest.raises(SimCoreError, match="share the mode"):
        Fleet([build_vehicle("slocum-g2", "6dof"), build_vehicle("slocum-g2", "kinematic")])
