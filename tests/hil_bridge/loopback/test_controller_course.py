"""The loopback controller's course (pure): it follows the line towards the active waypoint, and a glider
carried past the waypoint outside its radius turns back to it instead of following the line on."""

from __future__ import annotations

import math

from hil_bridge.loopback.controller import Controller
from hil_bridge.mission import Mission

LAT0, LON0 = 47.5, -53.0


def _controller() -> Controller:
    # one waypoint about 1.1 km north of the start, 50 m radius
    return Controller(Mission(waypoints=((47.51, -53.0),), waypoint_radius_m=50.0), LAT0, LON0)


def _deg(rad: float) -> float:
    return math.degrees(rad) % 360.0


def test_on_the_line_short_of_the_waypoint_it_steers_along_the_line() -> None:
    c = _controller()
    c.dr_north_m, c.dr_east_m = 500.0, 0.0
    assert abs(_deg(c.course())) < 0.5 or abs(_deg(c.course()) - 360.0) < 0.5


def test_right_of_the_line_it_steers_back_left_of_the_line() -> None:
    c = _controller()
    c.dr_north_m, c.dr_east_m = 500.0, 60.0
    assert 270.0 < _deg(c.course()) < 360.0


def test_past_the_waypoint_outside_its_radius_it_heads_back_to_it() -> None:
    c = _controller()
    wn, we = c.to_ne(47.51, -53.0)
    # 200 m beyond the waypoint and 100 m east of the line: the line course would be about north
    c.dr_north_m, c.dr_east_m = wn + 200.0, we + 100.0
    want = math.degrees(math.atan2(-100.0, -200.0)) % 360.0  # back towards the waypoint: south-south-west
    assert abs(_deg(c.course()) - want) < 0.5
    assert 180.0 < _deg(c.course()) < 270.0
