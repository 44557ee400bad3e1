"""The loopback flight computer's glider controller: pure decisions from navigation to setpoints.

It flies like simple glider flight software does (Slocum's ``yo``, ``goto_list`` and
``surface`` behaviours, reduced to their essentials):

* **Yo**: dive with the pump at its dive volume and the battery forward until the depth limit or
  the altimeter's bottom-avoidance threshold, then climb with the pump at its climb volume and the
  battery aft until the climb inflection depth; after ``yos_per_surfacing`` yos, climb to the surface.
* **Surface**: pump full up, battery aft, thruster off; wait for ``gps_fixes_per_surfacing`` fixes,
  then reset the dead reckoning to the fix and estimate the depth-averaged current from how far the
  dead reckoning drifted since the last fix. Without its fixes for ``gps_timeout_s`` (GPS denied) it
  dives on with what it has (counted in ``gps_timeouts``).
* **Navigation**: line following between waypoints on the flight computer's own dead reckoning
  (DVL bottom-track velocity over ground when the DVL has the bottom; otherwise speed through the
  water from the depth rate and pitch with an assumed attack angle, plus the estimated current);
  a waypoint is reached when the dead-reckoned position comes within ``waypoint_radius_m``; a glider
  carried past a waypoint outside that radius heads straight back to it.
* **Heading**: a PD rudder law on the heading error towards the line-following course. Its gains
  are low enough to stay stable with the commands two 4 s control cycles late (max mode lets the
  flight computer trail by that much): 1.2 and 3.0 flew the box in lockstep but zig-zagged with one
  cycle of delay.

Every input is in SI units and radians (headings true, clockwise from north; pitch positive nose-up);
the process around it (:mod:`hil_bridge.loopback.process`) turns instrument bytes into these.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from hil_bridge.mission import Mission
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["Controller", "Mission", "Nav", "Phase"]

_EARTH_R = 6_371_000.0


class Phase(enum.Enum):
    DIVE = "dive"
    CLIMB = "climb"
    SURFACING = "surfacing"
    SURFACE = "surface"
    DONE = "done"


@dataclass
class Nav:
    """The latest navigation inputs, updated by the process as messages arrive."""

    t_s: float = 0.0
    depth_m: float = 0.0
    altitude_m: float = math.nan
    heading_rad: float = 0.0
    pitch_rad: float = 0.0
    roll_rad: float = 0.0
    bottom_vel_ne: tuple[float, float] | None = None
    """DVL bottom-track velocity over ground (north, east m/s); None without bottom lock."""
    gps: tuple[float, float] | None = None
    """The newest GPS fix (lat, lon) not yet consumed by the controller."""


@dataclass
class Controller:
    """The state machine. Call :meth:`update` once per control cycle; it returns the setpoints."""

    mission: Mission
    lat0_deg: float
    lon0_deg: float
    phase: Phase = Phase.SURFACE
    wp_index: int = 0
    yos: int = 0
    fixes: int = 0
    gps_fixes_total: int = 0
    surfacings: int = 0
    waypoints_reached: list[tuple[int, float]] = field(default_factory=list)
    """(waypoint index, time s) as the flight computer declared them reached."""
    dr_north_m: float = 0.0
    dr_east_m: float = 0.0
    current_ne: tuple[float, float] = (0.0, 0.0)
    dr_error_at_fix_m: list[float] = field(default_factory=list)
    dr_before_fix: list[tuple[float, float, float]] = field(default_factory=list)
    """(time s, lat, lon) of the dead reckoning just before each first GPS fix after a dive."""
    """The gap between dead reckoning and each first GPS fix after a dive, as the FC saw it."""
    _last_t: float | None = None
    _last_depth: float = 0.0
    _last_heading: float = 0.0
    _dr_since_fix_s: float = 0.0
    _dr_at_dive: tuple[float, float] = (0.0, 0.0)
    _fix_pos: tuple[float, float] = (0.0, 0.0)
    _prev_wp: tuple[float, float] = (0.0, 0.0)
    _awaiting_first_fix: bool = True
    _surface_since_s: float | None = None
    gps_timeouts: list[float] = field(default_factory=list)
    """Times (s) it gave up waiting for its fixes at the surface and dived on (GPS denied)."""
    early_climbs: list[tuple[float, float, float]] = field(default_factory=list)
    """(time s, depth m, altitude m) of each climb the altimeter (bottom avoidance) started above dive depth."""
    laps: int = 0
    """Times a repeating mission went round its waypoints."""

    # ---- geometry on a local tangent plane (small areas: metres of error over tens of km)
    def to_ne(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n = math.radians(lat_deg - self.lat0_deg) * _EARTH_R
        e = math.radians(lon_deg - self.lon0_deg) * _EARTH_R * math.cos(math.radians(self.lat0_deg))
        return n, e

    def to_latlon(self, north_m: float, east_m: float) -> tuple[float, float]:
        lat = self.lat0_deg + math.degrees(north_m / _EARTH_R)
        lon = self.lon0_deg + math.degrees(east_m / (_EARTH_R * math.cos(math.radians(self.lat0_deg))))
        return lat, lon

    @property
    def dr_latlon(self) -> tuple[float, float]:
        return self.to_latlon(self.dr_north_m, self.dr_east_m)

    # ---- the cycle
    def update(self, nav: Nav) -> ActuatorSetpoints:
        dt = 0.0 if self._last_t is None else max(0.0, nav.t_s - self._last_t)
        depth_rate = (nav.depth_m - self._last_depth) / dt if dt > 0 else 0.0
        heading_rate = _wrap(nav.heading_rad - self._last_heading) / dt if dt > 0 else 0.0
        self._last_t, self._last_depth, self._last_heading = nav.t_s, nav.depth_m, nav.heading_rad
        self._dead_reckon(nav, dt, depth_rate)
        self._take_fix(nav)
        self._advance_phase(nav)
        self._check_waypoint(nav)
        return self._setpoints(nav, heading_rate)

    def _dead_reckon(self, nav: Nav, dt: float, depth_rate: float) -> None:
        if dt <= 0 or self.phase in (Phase.SURFACE, Phase.DONE):
            return
        if nav.bottom_vel_ne is not None:
            vn, ve = nav.bottom_vel_ne
        else:
            # speed through the water from the depth rate and the flight path (pitch + attack angle)
            m = self.mission
            glide = abs(nav.pitch_rad) + math.radians(m.assumed_attack_deg)
            horiz = abs(depth_rate) / math.tan(glide) if glide > math.radians(5) else 0.0
            horiz = min(horiz, 1.5)
            vn = horiz * math.cos(nav.heading_rad) + self.current_ne[0]
            ve = horiz * math.sin(nav.heading_rad) + self.current_ne[1]
        self.dr_north_m += vn * dt
        self.dr_east_m += ve * dt
        self._dr_since_fix_s += dt

    def _take_fix(self, nav: Nav) -> None:
        if nav.gps is None:
            return
        fix_n, fix_e = self.to_ne(*nav.gps)
        nav.gps = None
        if self.phase is not Phase.SURFACE:
            return
        self.fixes += 1
        self.gps_fixes_total += 1
        if self._awaiting_first_fix:
            self._awaiting_first_fix = False
            if self.surfacings > 0 and self._dr_since_fix_s > 0:
                self.dr_before_fix.append((nav.t_s, *self.dr_latlon))
                gap_n, gap_e = fix_n - self.dr_north_m, fix_e - self.dr_east_m
                self.dr_error_at_fix_m.append(math.hypot(gap_n, gap_e))
                # depth-averaged current: what the dead reckoning missed over the dive
                t = self._dr_since_fix_s
                cn, ce = self.current_ne
                self.current_ne = (cn + gap_n / t, ce + gap_e / t)
            else:
                self._prev_wp = (fix_n, fix_e)
        self.dr_north_m, self.dr_east_m = fix_n, fix_e
        self._fix_pos = (fix_n, fix_e)
        self._dr_since_fix_s = 0.0

    def _advance_phase(self, nav: Nav) -> None:
        m = self.mission
        if self.phase is Phase.SURFACE:
            if self._surface_since_s is None:
                self._surface_since_s = nav.t_s
            timed_out = nav.t_s - self._surface_since_s >= m.gps_timeout_s
            if self.fixes >= m.gps_fixes_per_surfacing or timed_out:
                if timed_out and self.fixes < m.gps_fixes_per_surfacing:
                    self.gps_timeouts.append(nav.t_s)
                    self._awaiting_first_fix = False
                if self.wp_index >= len(m.waypoints) and m.repeat:
                    self.wp_index = 0
                    self.laps += 1
                if self.wp_index >= len(m.waypoints):
                    self.phase = Phase.DONE
                else:
                    self.phase = Phase.DIVE
                    self.yos = 0
                self._surface_since_s = None
        elif self.phase is Phase.DIVE:
            too_low = not math.isnan(nav.altitude_m) and nav.altitude_m < m.min_altitude_m
            if nav.depth_m >= m.dive_depth_m or too_low:
                if too_low and nav.depth_m < m.dive_depth_m:
                    self.early_climbs.append((nav.t_s, nav.depth_m, nav.altitude_m))
                self.phase = Phase.CLIMB
        elif self.phase is Phase.CLIMB:
            if nav.depth_m <= m.climb_depth_m:
                self.yos += 1
                done = self.wp_index >= len(m.waypoints) and m.finish_at_surface
                self.phase = Phase.SURFACING if (self.yos >= m.yos_per_surfacing or done) else Phase.DIVE
        elif self.phase is Phase.SURFACING and nav.depth_m <= m.surface_depth_m:
            self.phase = Phase.SURFACE
            self.surfacings += 1
            self.fixes = 0
            self._awaiting_first_fix = True

    def _check_waypoint(self, nav: Nav) -> None:
        m = self.mission
        if self.wp_index >= len(m.waypoints):
            return
        wn, we = self.to_ne(*m.waypoints[self.wp_index])
        if math.hypot(wn - self.dr_north_m, we - self.dr_east_m) <= m.waypoint_radius_m:
            self.waypoints_reached.append((self.wp_index, nav.t_s))
            self._prev_wp = (wn, we)
            self.wp_index += 1

    def course(self) -> float:
        """Line-following course (rad, true) from the previous waypoint towards the active one."""
        m = self.mission
        if self.wp_index >= len(m.waypoints):
            return self._last_heading
        wn, we = self.to_ne(*m.waypoints[self.wp_index])
        pn, pe = self._prev_wp
        line = math.atan2(we - pe, wn - pn)
        # cross-track error, positive to the right of the line
        dn, de = self.dr_north_m - pn, self.dr_east_m - pe
        xte = -dn * math.sin(line) + de * math.cos(line)
        along = dn * math.cos(line) + de * math.sin(line)
        if along > math.hypot(wn - pn, we - pe):
            # past the waypoint without coming within its radius (a current, a late fix): head back to
            # it, as Slocum's goto_wpt does, rather than following the line on for ever
            return math.atan2(we - self.dr_east_m, wn - self.dr_north_m)
        return line - math.atan(m.line_gain_per_m * xte)

    def _setpoints(self, nav: Nav, heading_rate: float) -> ActuatorSetpoints:
        m = self.mission
        if self.phase in (Phase.SURFACE, Phase.DONE):
            return ActuatorSetpoints(pump_cc=m.surface_pump_cc, battery_m=m.climb_battery_m, rudder_rad=0.0)
        err = _wrap(self.course() - nav.heading_rad)
        rudder = m.heading_gain * err - m.heading_rate_gain * heading_rate
        rudder = max(-m.rudder_limit_rad, min(m.rudder_limit_rad, rudder))
        if self.phase is Phase.DIVE:
            return ActuatorSetpoints(m.dive_pump_cc, m.dive_battery_m, rudder, m.thruster)
        pump = m.surface_pump_cc if self.phase is Phase.SURFACING else m.climb_pump_cc
        return ActuatorSetpoints(pump, m.climb_battery_m, rudder, m.thruster)


def _wrap(a: float) -> float:
    """An angle wrapped into [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
