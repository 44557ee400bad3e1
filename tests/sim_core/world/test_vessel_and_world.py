"""The surface vessel's guidance and limits; the world's seeding, block splitting, latency and errors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sim_core.environment.geodesy import LocalFrame
from sim_core.errors import ProfileError
from sim_core.fields import CurrentProfile, FlatSeabed
from sim_core.vehicles.base import Trajectory
from sim_core.vessel import SurfaceVessel, VesselConfig
from sim_core.world import World

FRAME = LocalFrame(47.5, -53.0)


def run_vessel(vessel: SurfaceVessel, current: tuple[float, float], seconds: int) -> Trajectory:
    vessel.set_environment(CurrentProfile.uniform(*current))
    tr = Trajectory(seconds)
    vessel.advance(seconds, tr)
    return tr


def test_vessel_follows_a_track_within_its_limits() -> None:
    cfg = VesselConfig(cruise_speed_m_s=2.0, max_speed_m_s=2.5, max_turn_rate_deg_s=2.0, max_accel_m_s2=0.1)
    ship = SurfaceVessel("ship", cfg, dt_s=1.0)
    square = [(500.0, 0.0), (500.0, 500.0), (0.0, 500.0), (0.0, 0.0)]
    ship.follow_track(square)
    tr = run_vessel(ship, (0.3, -0.2), 3000)
    pos = tr.eta[:, :2]
    # passed within the waypoint radius (20 m) of every corner, in order
    first, k0 = [], 0
    for n, e in square:  # the first visit of each corner after the previous one
        near = np.hypot(pos[k0:, 0] - n, pos[k0:, 1] - e) < 20.0
        assert near.any(), (n, e)
        k0 += int(np.argmax(near))
        first.append(k0)
    assert first[0] > 0
    # then holds station at the last waypoint (the track's end) against the current
    assert ship.mode == "station"
    assert np.hypot(*pos[-1]) < 15.0
    # limits: turn rate (2 deg/s at 1 s steps) and speed through the water (2.5 m/s)
    dpsi = np.abs((np.diff(tr.eta[:, 5]) + math.pi) % (2 * math.pi) - math.pi)
    assert dpsi.max() <= math.radians(2.0) + 1e-12
    v_ground = tr.nu[:, :2]
    through_water = v_ground - np.stack([
        0.3 * np.cos(tr.eta[:, 5]) - 0.2 * np.sin(tr.eta[:, 5]),
        -0.3 * np.sin(tr.eta[:, 5]) - 0.2 * np.cos(tr.eta[:, 5]),
    ], axis=1)
    assert np.hypot(through_water[:, 0], through_water[:, 1]).max() <= 2.5 + 1e-9
    # it crabs: ground track straight along the legs although the current pushes it sideways
    leg = pos[first[0] + 60:first[1] - 60]
    assert np.abs(leg[:, 0] - 500.0).max() < 25.0


def test_vessel_station_keeping_and_loop() -> None:
    ship = SurfaceVessel("ship", dt_s=0.5, north_m=-300.0, east_m=200.0)
    ship.hold_station(0.0, 0.0)
    tr = run_vessel(ship, (0.0, 0.4), 4000)  # 2000 s
    off = np.hypot(tr.eta[2000:, 0], tr.eta[2000:, 1])
    assert off.max() < 10.0  # 0.4 m/s cross current, station radius 5 m
    looped = SurfaceVessel("ship", dt_s=1.0)
    looped.follow_track([(200.0, 0.0), (0.0, 0.0)], loop=True)
    tr = run_vessel(looped, (0.0, 0.0), 2000)
    # back and forth: several visits to the far waypoint
    near = np.hypot(tr.eta[:, 0] - 200.0, tr.eta[:, 1]) < 20.0
    assert np.count_nonzero(np.diff(near.astype(int)) == 1) >= 3
    assert looped.mode == "track"


def test_vessel_config_is_strict() -> None:
    assert VesselConfig.from_dict({"cruise_speed_m_s": 1}).cruise_speed_m_s == 1.0
    with pytest.raises(ProfileError, match=r"vessel\.speed: expected one of"):
        VesselConfig.from_dict({"speed": 2.0}, "rig.toml")
    with pytest.raises(ProfileError, match=r"vessel\.max_turn_rate_deg_s"):
        VesselConfig.from_dict({"max_turn_rate_deg_s": 0.0}, "rig.toml")


def small_world(seed: int, block_s: float = 10.0, latency_s: float = 0.0) -> World:
    w = World(FRAME, start_utc_ns=10**18, seabed=FlatSeabed(50.0), declination=3.0, block_s=block_s, seed=seed)
    ship = SurfaceVessel("ship", dt_s=0.5)
    ship.follow_track([(1000.0, 0.0)])
    w.add_vehicle(ship, CurrentProfile.uniform(0.0, 0.2))
    w.add_sensor("ship", "gps", {"acquisition_s": 5.0, "latency_s": latency_s})
    w.add_sensor("ship", "imu", {"rate_hz": 4.0})
    w.add_sensor("ship", "compass")
    return w


def samples(w: World, seconds: float) -> list[Any]:
    """(deliver_ns, vehicle, sensor, repr(sample)): repr so that nan fields compare equal."""
    return [(t, v, s, repr(x)) for t, v, s, x in w.advance(seconds).samples()]


def test_world_repeatable_for_a_seed_and_independent_of_blocks() -> None:
    a = samples(small_world(1), 120.0)
    assert a == samples(small_world(1), 120.0)
    assert a != samples(small_world(2), 120.0)
    # the same seed in 2 s blocks: the same instants and the same true states (noise draws are per block)
    b = samples(small_world(1, block_s=2.0), 120.0)
    assert [(t, v, s) for t, v, s, _ in a] == [(t, v, s) for t, v, s, _ in b]
    # sensor streams are seeded by name: adding a sensor does not change another's noise
    w = small_world(1)
    w.add_sensor("ship", "pressure")
    c = [x for x in samples(w, 120.0) if x[2] == "imu"]
    assert c == [x for x in a if x[2] == "imu"]


def test_latency_carries_samples_into_the_next_block() -> None:
    w = small_world(0, block_s=10.0, latency_s=1.5)
    first = w.advance(10.0)
    gps = first[("ship", "gps")]
    # measured at 0..10 s, delivered 1.5 s later: those after 8.5 s wait for the next block
    assert len(gps) == 9 and int(gps.deliver_ns[-1]) == 9_500_000_000
    second = w.advance(10.0)[("ship", "gps")]
    assert [int(t) for t in second.t_ns[:2]] == [9_000_000_000, 10_000_000_000]
    assert np.all(second.deliver_ns - second.t_ns == 1_500_000_000)


def test_world_truth_and_errors() -> None:
    w = small_world(0)
    w.advance(30.0)
    tr = w.truth("ship")
    lat, lon, _ = FRAME.to_geodetic(*tr.position_ned_m[:2], 0.0)
    assert tr.lat_deg == pytest.approx(float(lat)) and tr.lon_deg == pytest.approx(float(lon))
    assert tr.current_ned_m_s == (0.0, 0.2, 0.0)
    assert tr.t_ns == 30 * 10**9 and w.t_ns == 30 * 10**9
    with pytest.raises(ValueError, match="already in the world"):
        w.add_vehicle(SurfaceVessel("ship"))
    with pytest.raises(ValueError, match="not a vehicle of this world"):
        w.add_usbl("ship", {"nobody": 1})
    with pytest.raises(ValueError, match="not a multiple"):
        w.advance(0.25)
