"""How the loopback flight computer's controller reacts to what faults do to its inputs (pure, no processes):
a GPS outage at the surface keeps it waiting for its fixes up to its timeout, a false bottom makes it
climb early, and a repeating mission goes round its waypoints again (the soak's mission)."""

from __future__ import annotations

import math

from hil_bridge.loopback.controller import Controller, Nav, Phase
from hil_bridge.mission import Mission

LAT0, LON0 = 47.5, -53.0


def _mission(**kw: object) -> Mission:
    base: dict[str, object] = {"waypoints": ((47.51, -53.0),), "dive_depth_m": 40.0, "climb_depth_m": 4.0,
                               "min_altitude_m": 6.0, "yos_per_surfacing": 1, "gps_fixes_per_surfacing": 3}
    base.update(kw)
    return Controller(Mission(**base), LAT0, LON0).mission  # type: ignore[arg-type]


def _surface(c: Controller, t0: float, t1: float, *, fixes: bool) -> float:
    """Cycles of 4 s at the surface from t0 to t1 with or without GPS fixes; the time the glider dived (or nan)."""
    t = t0
    while t < t1:
        nav = Nav(t_s=t, depth_m=0.2, gps=(LAT0, LON0) if fixes else None)
        c.update(nav)
        if c.phase is Phase.DIVE:
            return t
        t += 4.0
    return math.nan


def test_a_gps_outage_at_the_surface_keeps_it_waiting_up_to_its_timeout() -> None:
    c = Controller(_mission(gps_timeout_s=300.0), LAT0, LON0)
    assert math.isnan(_surface(c, 0.0, 296.0, fixes=False))  # denied: it waits
    assert c.phase is Phase.SURFACE and c.gps_timeouts == []
    assert _surface(c, 296.0, 400.0, fixes=False) == 300.0  # then dives on dead reckoning
    assert c.gps_timeouts == [300.0]
    c2 = Controller(_mission(gps_timeout_s=300.0), LAT0, LON0)
    assert _surface(c2, 0.0, 400.0, fixes=True) == 8.0  # with fixes: the third one, at once
    assert c2.gps_timeouts == []


def _dive(c: Controller, altitude_m: float) -> None:
    c.phase = Phase.DIVE
    c.update(Nav(t_s=1000.0, depth_m=20.0, altitude_m=altitude_m))


def test_a_false_bottom_makes_it_climb_early_and_says_so() -> None:
    c = Controller(_mission(), LAT0, LON0)
    _dive(c, 25.0)  # the bottom far below: dives on
    assert c.phase is Phase.DIVE and c.early_climbs == []
    _dive(c, 3.0)  # a false bottom 3 m below, above the 6 m minimum altitude, at 20 of 40 m
    assert c.phase is Phase.CLIMB and c.early_climbs == [(1000.0, 20.0, 3.0)]


def test_a_repeating_mission_starts_over_and_a_plain_one_ends() -> None:
    for repeat, want in ((True, Phase.DIVE), (False, Phase.DONE)):
        c = Controller(_mission(repeat=repeat), LAT0, LON0)
        c.wp_index = len(c.mission.waypoints)  # every waypoint reached, back at the surface
        _surface(c, 0.0, 40.0, fixes=True)
        assert c.phase is want
        assert (c.laps, c.wp_index) == ((1, 0) if repeat else (0, 1))
