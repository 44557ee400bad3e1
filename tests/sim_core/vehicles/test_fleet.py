"""The fleet kernel: glider k of a fleet is bit-for-bit glider k stepped alone through its own object."""

from __future__ import annotations

import numpy as np
import pytest

from sim_core.fields import CurrentProfile, SeabedGrid
from sim_core.vehicles import build_vehicle, load_vehicle_profile
from sim_core.vehicles.base import ActuatorSetpoints, Trajectory
from sim_core.vehicles.fleet import Fleet
from sim_core.vehicles.glider import GliderBase, InitialState
from sim_core.vehicles.water import WaterTable


def _setup(i: int) -> tuple[InitialState, ActuatorSetpoints, CurrentProfile]:
    rng = np.random.default_rng(i)
    ini = InitialState(north_m=float(rng.normal(0, 50)), depth_m=float(rng.uniform(1, 80)),
                       heading_rad=float(rng.uniform(-3, 3)))
    sp = ActuatorSetpoints(pump_cc=float(rng.choice([-250.0, 250.0])), battery_m=float(rng.uniform(-0.01, 0.01)),
                           rudder_rad=float(rng.uniform(-0.2, 0.2)), thruster=float(rng.choice([0.0, 0.6])))
    k = 3 + i % 3  # the gliders' current profiles have different numbers of depth rows
    z = np.linspace(0.0, 200.0, k)
    cur = CurrentProfile(z, rng.normal(0, 0.1, k), rng.normal(0, 0.1, k), np.zeros(k), rng.normal(0, 0.02, 3))
    return ini, sp, cur


def _grid(i: int) -> SeabedGrid | None:
    """A sloping seabed under most gliders, each its own grid (shape and origin); none under one."""
    if i % 4 == 3:
        return None
    ni, nj = 6 + i, 5 + 2 * i
    n0, e0 = -400.0 - 10 * i, -300.0 - 5 * i
    d = 30.0 + 3.0 * np.add.outer(np.arange(ni), 0.5 * np.arange(nj)) + i
    return SeabedGrid(n0, e0, 100.0, 80.0, d)


def _water(i: int) -> WaterTable | None:
    if i % 3 == 0:
        return None
    z = np.linspace(0.0, 150.0, 4 + i)
    return WaterTable(z, 1024.0 + 0.02 * z + 0.1 * i, 12.0 - 0.05 * z)


def _compare(fleet: Fleet, alone: list[GliderBase], where: object) -> None:
    for i, v in enumerate(alone):
        assert np.array_equal(fleet.X[i], np.concatenate([v.eta, v.nu])), (where, i)
        assert np.array_equal(fleet.ACT[i, :5], v.actuators), (where, i)
        assert fleet.vehicles[i].t_ns == v.t_ns == fleet.T[i], (where, i)
        assert fleet.vehicles[i].contact_events == v.contact_events, (where, i)


@pytest.mark.parametrize("mode", ["6dof", "kinematic", "mixed"])
def test_fleet_is_bit_identical_to_gliders_stepped_alone(mode: str) -> None:
    """Recorded rows included, each glider with its own current, seabed grid, water table and step count."""
    prof = load_vehicle_profile("slocum-g2")
    n = 7
    alone: list[GliderBase] = []
    members: list[GliderBase] = []
    for i in range(n):
        ini, sp, cur = _setup(i)
        # vehicle parameters within their uncertainty: glider i has its own drag
        p = prof.with_params({"hull.cd0": prof.hull.cd0 * (1.0 + 0.05 * (i - 3))}) if i % 2 else prof
        m = ("6dof" if i % 2 else "kinematic") if mode == "mixed" else mode
        for group in (alone, members):
            v = build_vehicle(p, m, initial=ini)  # type: ignore[arg-type]
            v.set_environment(cur, _grid(i))
            v.set_water(_water(i))
            v.set_setpoints(sp)
            group.append(v)
    fleet = Fleet(members)
    contacts = 0
    # steps per glider and block: some gliders sit a block out, some run shorter blocks
    plans = [[1] * n, [37] * n, [300 - 40 * (i % 3) for i in range(n)], [0, 5, 5, 0, 12, 5, 1]]
    for block, steps in enumerate(plans):
        tr_alone = [Trajectory(400) for _ in range(n)]
        tr_fleet = [Trajectory(400) if i != 2 else None for i in range(n)]  # glider 2 records nothing
        for tr in (*tr_alone, *(t for t in tr_fleet if t is not None)):
            tr.length = 1  # rows after a first row, as the World's trajectories
        fleet.advance(steps, tr_fleet)
        for i, v in enumerate(alone):
            v.advance(steps[i], tr_alone[i])
        _compare(fleet, alone, block)
        for i in range(n):
            a, f = tr_alone[i], tr_fleet[i]
            if f is None:
                continue
            assert a.length == f.length == 1 + steps[i]
            for name in ("t_ns", "eta", "nu", "nu_dot", "current_ned", "actuators", "contact"):
                assert np.array_equal(getattr(a, name)[: a.length], getattr(f, name)[: f.length]), (block, i, name)
            contacts += int(np.count_nonzero(a.contact[: a.length]))
        # between blocks: new setpoints and a new current (the 6-DOF impulse of the change), per glider,
        # set on the gliders themselves as a World does, or through the fleet; a new grid for glider 1
        for i in range(n):
            _, _, cur = _setup(100 + 10 * block + i)
            sp = ActuatorSetpoints(pump_cc=200.0 * (-1) ** (block + i), battery_m=0.005, rudder_rad=0.1 * (i - 3))
            alone[i].set_environment(cur, _grid(i if block != 1 or i != 1 else 5))
            alone[i].set_setpoints(sp)
            if i % 2:
                members[i].set_environment(cur, _grid(i if block != 1 or i != 1 else 5))
            else:
                fleet.set_environment(i, cur)
                fleet.set_seabed(_grid(i), i)
            fleet.set_setpoints(i, sp)
    # the states moved and the seabed was met: the comparison compared something
    assert not np.array_equal(fleet.X[0], fleet.X[1])
    assert np.all(np.isfinite(fleet.X))
    assert len(set(fleet.T.tolist())) > 1  # the gliders ended at different times
    if mode != "kinematic":
        assert contacts > 0


def test_fleet_shares_one_grid_and_one_water_table() -> None:
    vs = [build_vehicle("slocum-g2", initial=InitialState(depth_m=10.0 + i)) for i in range(3)]
    alone = [build_vehicle("slocum-g2", initial=InitialState(depth_m=10.0 + i)) for i in range(3)]
    fleet = Fleet(vs, parallel=False)
    g = _grid(0)
    fleet.set_seabed(g)
    fleet.set_water(_water(1))
    for v in alone:
        v.set_environment(CurrentProfile.still(), g)
        v.set_water(_water(1))
    fleet.advance(50)
    for v in alone:
        v.advance(50)
    _compare(fleet, alone, "shared")
    env = fleet._pack_environment()  # (WC, KW, WI, SBG, SBZ, SBN, GI)
    assert env[0].shape[0] == 1 and env[4].shape[0] == 1 and list(env[6]) == [0, 0, 0]


def test_fleet_refuses_bad_input() -> None:
    from sim_core.errors import SimCoreError

    with pytest.raises(SimCoreError, match="share the step"):
        Fleet([build_vehicle("slocum-g2", dt_s=0.2), build_vehicle("slocum-g2", dt_s=0.1)])
    v = build_vehicle("slocum-g2")
    with pytest.raises(SimCoreError, match="only once"):
        Fleet([v, v])
    f = Fleet([build_vehicle("slocum-g2")])
    with pytest.raises(SimCoreError, match="trajectory full"):
        f.advance(10, [Trajectory(5)])
    with pytest.raises(SimCoreError, match="n_steps must be >= 0"):
        f.advance(-1)
