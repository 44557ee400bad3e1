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
    # The actuator defaults fly the default rigs' glider, slocum-g2 (calibrated on a real Slocum G2,
    # whose battery zero sits 13.7 mm forward of trim and whose hull is about 120 cc light at zero
    # pump), the way that Slocum flew (its c_pitch was +-0.43 rad): dive full heavy with the battery
    # 12 mm aft of zero at about -24.5 deg and 0.27 m/s; climb 35 cc light with the battery full aft at
    # about +24 deg and 0.29 m/s (6-DOF steady glides at 22 m, sim_core.vehicles.steady; asserted by
    # tests/hil_bridge/rigs/test_default_glide.py). Another glider needs its own values in [mission]
    # (slocum-hybrid flew +-200 cc with the battery +-12 mm).
    dive_pump_cc: float = -230.0
    climb_pump_cc: float = 35.0
    surface_pump_cc: float = 230.0
    dive_battery_m: float = -0.012
    climb_battery_m: float = -0.0254
    thruster: float = 0.0
    assumed_attack_deg: float = 1.0
    """Attack angle (deg) the dead reckoning assumes without DVL bottom lock: slocum-g2's steady glides
    above fly at 0.9-1.0 deg."""
    heading_gain: float = 0.4
    heading_rate_gain: float = 1.0
    rudder_limit_rad: float = 0.45
    line_gain_per_m: float = 1.0 / 60.0
    finish_at_surface: bool = True
