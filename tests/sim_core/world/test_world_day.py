"""Two 6-DOF gliders and a surface vessel for a simulated day, each in its own current, full sensor suite."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from sim_core.environment.currents import CurrentModel, StratifiedProfile
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import CurrentProfile, FlatSeabed
from sim_core.sensors import DeadReckoningConfig, UsblConfig
from sim_core.vessel import SurfaceVessel
from sim_core.world import World

glider = pytest.importorskip("sim_core.vehicles.glider", reason="the glider models are another helper's")

DAY_S = 86_400.0
CURRENT_A = (0.10, 0.02)  # north, east m/s, uniform in depth
CURRENT_B = (-0.03, 0.06)
SURFACE_CURRENT_SHIP = (0.25, -0.15)


class YoYo:
    """The flight computer stand-in: dive to ``bottom_m``, climb, sit at the surface ``surface_s``, repeat."""

    def __init__(self, names: list[str], bottom_m: float = 70.0, surface_s: float = 600.0) -> None:
        self.state = dict.fromkeys(names, "dive")
        self.since = dict.fromkeys(names, 0)
        self.bottom_m = bottom_m
        self.surface_s = surface_s

    def __call__(self, world: World) -> None:
        for name, prev in self.state.items():
            st = prev
            v = world.vehicles[name]
            z = float(v.eta[2])
            if st == "dive" and z >= self.bottom_m:
                st = "climb"
            elif st == "climb" and z <= 1.0:
                st, self.since[name] = "surface", world.t_ns
            elif st == "surface" and world.t_ns - self.since[name] >= self.surface_s * 1e9:
                st = "dive"
            self.state[name] = st
            sp = glider.ActuatorSetpoints(pump_cc=-200.0, battery_m=0.01) if st == "dive" else \
                glider.ActuatorSetpoints(pump_cc=200.0, battery_m=-0.01)
            v.set_setpoints(sp)


def build_world(seed: int = 5, block_s: float = 60.0) -> World:
    world = World(LocalFrame(47.55, -52.95), start_utc_ns=1_780_000_000 * 10**9, seabed=FlatSeabed(100.0),
                  declination=-18.5, block_s=block_s, seed=seed)
    currents = {"a": CurrentModel(StratifiedProfile.uniform(*CURRENT_A)),
                "b": CurrentModel(StratifiedProfile.uniform(*CURRENT_B))}
    for name in ("a", "b"):
        v = glider.build_vehicle("slocum-hybrid", mode="6dof", dt_s=0.1,
                                 initial=glider.InitialState(depth_m=0.5))
        world.add_vehicle(v, currents[name], DeadReckoningConfig(), name=name)
        world.add_sensor(name, "gps", {"acquisition_s": 60.0})
        world.add_sensor(name, "pressure", {"rate_hz": 0.5})
        world.add_sensor(name, "imu", {"rate_hz": 1.0})
        world.add_sensor(name, "dvl", {"rate_hz": 0.5})
        world.add_sensor(name, "altimeter", {"rate_hz": 0.5})
        world.add_sensor(name, "truth", {"rate_hz": 1.0})
    ship = SurfaceVessel("ship", dt_s=1.0, north_m=100.0, east_m=50.0)
    ship.hold_station(100.0, 50.0)
    world.add_vehicle(ship, CurrentProfile.uniform(*SURFACE_CURRENT_SHIP))
    world.add_usbl("ship", {"a": 1, "b": 2}, UsblConfig(max_range_m=30_000.0))
    world.add_sensor("ship", "truth", {"rate_hz": 0.1})
    return world


@pytest.fixture(scope="module")
def day() -> tuple[World, Any]:
    world = build_world()
    step = world.advance(DAY_S, on_block=YoYo(["a", "b"]))
    return world, step


def test_each_glider_drifts_with_its_own_current(day: tuple[World, Any]) -> None:
    world, step = day
    drift = {}
    for name, cur in (("a", CURRENT_A), ("b", CURRENT_B)):
        truths = list(step[(name, "truth")])
        assert len(truths) == DAY_S + 1
        # each felt its own current at every recorded instant ...
        np.testing.assert_allclose([t.current_ned_m_s[:2] for t in truths], [cur] * len(truths), atol=1e-12)
        # ... and was carried by it: over-ground displacement minus the through-water one
        # (velocity relative to the water, integrated at 1 Hz) is the current times the day
        v_rel = np.array([t.velocity_ned_m_s[:2] for t in truths]) - np.array([t.current_ned_m_s[:2] for t in truths])
        through_water = v_rel[:-1].sum(axis=0) * 1.0
        over_ground = np.array(truths[-1].position_ned_m[:2]) - np.array(truths[0].position_ned_m[:2])
        drift[name] = over_ground - through_water
        # 1 Hz rectangle rule on a 0.1 s trajectory: metres over a day, against 8.8 km / 5.8 km of drift
        np.testing.assert_allclose(drift[name], np.array(cur) * DAY_S, atol=30.0)
    # so the two drifts differ as the currents do: (c_a - c_b) * T = (11.2, -3.5) km
    np.testing.assert_allclose(drift["a"] - drift["b"], (np.array(CURRENT_A) - np.array(CURRENT_B)) * DAY_S, atol=60.0)
    assert world.truth("a").position_ned_m != world.truth("b").position_ned_m
    # the gliders really flew: many dives to ~70 m, none into the seabed at 100 m
    depth = np.array([t.position_ned_m[2] for t in step[("a", "truth")]])
    assert depth.max() > 65.0 and np.count_nonzero(np.diff((depth > 35.0).astype(int)) == 1) > 20
    assert step.contacts["a"] == 0 and step.contacts["b"] == 0


def test_vessel_holds_station_in_its_current(day: tuple[World, Any]) -> None:
    _, step = day
    pos = np.array([t.position_ned_m[:2] for t in step[("ship", "truth")]])
    # after an hour to settle, within a few station radii (5 m) of (100, 50) against 0.29 m/s of current
    off = np.hypot(pos[360:, 0] - 100.0, pos[360:, 1] - 50.0)
    assert off.max() < 15.0
    # while drifting would have carried it 25 km
    assert math.hypot(*SURFACE_CURRENT_SHIP) * DAY_S > 20_000


def test_gps_fixes_only_at_the_surface(day: tuple[World, Any]) -> None:
    _, step = day
    for name in ("a", "b"):
        depth = {t.t_ns: t.position_ned_m[2] for t in step[(name, "truth")]}
        fixes = [s for s in step[(name, "gps")] if s.valid]
        assert len(fixes) > 1000  # ~20 surfacings of 10 min, 9 min of fixes each after a 60 s acquisition
        checked = [depth[s.t_ns] for s in fixes if s.t_ns in depth]
        assert checked and max(checked) <= 0.5


def test_usbl_tracks_both_gliders_within_its_accuracy(day: tuple[World, Any]) -> None:
    _, step = day
    fixes = list(step[("ship", "usbl")])
    ship = {t.t_ns: t for t in step[("ship", "truth")]}
    for tid, name in ((1, "a"), (2, "b")):
        truth = {t.t_ns: t for t in step[(name, "truth")]}
        mine = [f for f in fixes if f.target_id == tid and f.valid]
        assert len(mine) > 2000, "the glider is tracked most of the day"
        # the fix is relative to the vessel's transceiver: compare against true glider - true vessel
        err = []
        for f in mine:
            g, s = truth[f.t_ns].position_ned_m, ship[f.t_ns].position_ned_m
            rel = np.array(g) - np.array([s[0], s[1], 2.0])
            err.append((np.array(f.relative_ned_m) - rel) / f.accuracy_m)
        z = np.array(err)
        # normalised errors: zero mean, unit std per axis (2000+ fixes: 10 % is > 4 standard errors)
        assert np.all(np.abs(z.mean(axis=0)) < 0.1)
        np.testing.assert_allclose(z.std(axis=0), 1.0, rtol=0.1)
    # every fix is delivered after its two-way travel time
    b = step[("ship", "usbl")]
    assert np.all(b.deliver_ns >= b.t_ns)


def test_dead_reckoning_error_follows_the_current(day: tuple[World, Any]) -> None:
    _, step = day
    worst = {}
    for name in ("a", "b"):
        err = np.array([s.error_m for s in step[(name, "dead_reckoning")]])
        worst[name] = np.percentile(err, 95)
    # glider a's current (0.102 m/s) is stronger than b's (0.067 m/s): its dead reckoning drifts more
    assert worst["a"] > 1.2 * worst["b"]
    assert worst["b"] > 10.0  # and neither is exact: the current is invisible to it


def test_samples_merge_in_delivery_order() -> None:
    # a fresh two-hour world (building every object of the day would only take time)
    world = build_world(seed=9)
    step = world.advance(7200.0, on_block=YoYo(["a", "b"]))
    got = list(step.samples())
    times = [t for t, _, _, _ in got]
    assert len(times) == step.count() > 50_000
    assert all(a <= b for a, b in itertools.pairwise(times))
    # every (vehicle, sensor) stream is there, each sample under its own name
    assert {(v, s) for _, v, s, _ in got} == set(step.batches)
    assert all(x.t_ns <= t for t, _, _, x in got)
