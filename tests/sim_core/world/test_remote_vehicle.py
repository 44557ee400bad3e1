"""A remote vehicle (the glider of another process) in a world: the vessel's USBL tracks it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.environment.geodesy import LocalFrame
from sim_core.vehicles.remote import RemoteVehicle
from sim_core.vessel import SurfaceVessel
from sim_core.world import World

NS = 1_000_000_000


def _world() -> tuple[World, RemoteVehicle]:
    world = World(LocalFrame(47.5, -53.0), start_utc_ns=1_700_000_000 * NS, block_s=4.0, seed=3)
    world.add_vehicle(SurfaceVessel("ship", north_m=0.0, east_m=0.0))
    ghost = RemoteVehicle("other/glider", dt_s=1.0)
    world.add_vehicle(ghost)
    world.add_usbl("ship", {"other/glider": 2})
    return world, ghost


def test_no_reply_before_its_first_state_then_fixes_where_it_was_said_to_be() -> None:
    world, ghost = _world()
    step = world.advance(20.0)
    fixes = list(step[("ship", "usbl")])
    assert not any(f.valid for f in fixes)  # at the surface: a transponder in air does not answer
    # 300 m north, 400 m east, 30 m down, heading east at 0.5 m/s, at t = 20 s
    ghost.set_state(20 * NS, np.array([300.0, 400.0, 30.0, 0.0, 0.0, math.pi / 2]), np.array([0.5, 0, 0, 0, 0, 0]))
    step = world.advance(20.0)
    got = [f for f in step[("ship", "usbl")] if f.valid]
    assert got and all(f.target_id == 2 for f in got)
    for f in got:
        dt = min(f.t_ns / NS - 20.0, 30.0)
        north, east, _down = f.relative_ned_m
        assert north == pytest.approx(300.0, abs=3 * f.accuracy_m + 1)
        assert east == pytest.approx(400.0 + 0.5 * dt, abs=3 * f.accuracy_m + 1)  # moved on at its velocity
        assert f.depth_m == pytest.approx(30.0, abs=3 * f.accuracy_m + 1)


def test_extrapolation_stops_after_its_limit_and_old_states_are_ignored() -> None:
    ghost = RemoteVehicle("g", dt_s=1.0, max_extrapolation_s=10.0)
    ghost.set_state(0, np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]), np.array([1.0, 0, 0.1, 0, 0, 0]))
    ghost.advance(60)
    assert ghost.eta[0] == pytest.approx(10.0) and ghost.eta[2] == pytest.approx(11.0)
    ghost.set_state(-5 * NS, np.array([99.0, 0.0, 10.0, 0.0, 0.0, 0.0]), np.zeros(6))  # older: ignored
    assert ghost.eta[0] == pytest.approx(10.0) and ghost.states == 1
    with pytest.raises(ValueError):
        ghost.set_state(70 * NS, np.array([math.nan, 0, 0, 0, 0, 0]), np.zeros(6))


def test_a_remote_vehicle_changes_no_other_vehicle_or_sensor() -> None:
    a = World(LocalFrame(47.5, -53.0), block_s=4.0, seed=3)
    a.add_vehicle(SurfaceVessel("ship", north_m=0.0, east_m=0.0))
    a.add_sensor("ship", "gps")
    b, _ghost = _world()
    b.add_sensor("ship", "gps")
    fa = np.array([s.lat_deg for s in a.advance(200.0)[("ship", "gps")]])
    fb = np.array([s.lat_deg for s in b.advance(200.0)[("ship", "gps")]])
    assert np.isfinite(fa).sum() > 10
    np.testing.assert_array_equal(fa, fb)
