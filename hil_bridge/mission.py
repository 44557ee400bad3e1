"""The mission a rig gives the loopback flight computer: waypoints and the yo between them.

A plain data type (the rig's ``[mission]`` table), so that rigs need nothing of the flight computer
that flies it (:mod:`hil_bridge.loopback.controller`).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Mission"]


@dataclass(frozen=True)
class Mission:
    """What the loopback flight computer is told to do (from the rig's ``[mission]``)."""

    waypoints: tuple[tuple[float, float], ...]
    """(lat_deg, lon_deg) in order."""
    dive_depth_m: float = 60.0
    climb_depth_m: float = 5.0
    min_altitude_m: float = 8.0
    yos_per_surfacing: int = 3
    gps_fixes_per_surfacing: int = 5
    surface_depth_m: float = 1.0
    waypoint_radius_m: float = 60.0
    # The actuator defaults are the ones slocum-hybrid flies (+-200 cc, battery +-12 mm, 3 deg of attack).
    # A rig flying slocum-g2 (calibrated on a real Slocum G2: battery zero 13.7 mm forward of trim, hull
    # about 120 cc light at zero pump) sets its own in [mission], as loopback.toml does: dive -230 cc with
    # the battery at -12 mm (-24.5 deg, 0.27 m/s), climb +35 cc with it full aft at -25.4 mm (+24 deg,
    # 0.29 m/s), 1 deg of attack; with these defaults slocum-g2 would dive at -49 deg.
    dive_pump_cc: float = -200.0
    climb_pump_cc: float = 200.0
    surface_pump_cc: float = 230.0
    dive_battery_m: float = 0.012
    climb_battery_m: float = -0.012
    thruster: float = 0.0
    assumed_attack_deg: float = 3.0
    """Attack angle (deg) the dead reckoning assumes without DVL bottom lock."""
    heading_gain: float = 0.4
    heading_rate_gain: float = 1.0
    rudder_limit_rad: float = 0.45
    line_gain_per_m: float = 1.0 / 60.0
    finish_at_surface: bool = True
    gps_timeout_s: float = 900.0
    """At the surface, how long the flight computer waits for its ``gps_fixes_per_surfacing`` fixes (s);
    past it, it dives on with what it has (dead reckoning), as glider software does when GPS is denied."""
    repeat: bool = False
    """After the last waypoint, start over at the first (for ever): a mission for a soak."""
