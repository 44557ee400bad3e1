"""The Slocum flight computer's mission interpreter: layered control on a fixed cycle (4 s).

Pure logic: :meth:`Interpreter.cycle` takes what the glider measured (:class:`Inputs`) and returns
:class:`~sim_core.vehicles.base.ActuatorSetpoints`; no I/O, no clock. Each cycle:

1. the measurements go into the variable store (``m_depth``, ``m_pitch``, ``m_heading``, ``m_altitude``,
   ``m_present_time``; ``m_gps_lat``/``m_gps_lon`` on a fix) and the dead reckoning advances
   (``m_lat``/``m_lon``: speed through the water from the depth rate and the pitch with an angle of
   attack, plus the depth-averaged current estimated at the last surfacing when
   ``u_use_current_correction`` is set; a GPS fix at the surface resets it);
2. every behaviour steps, from the last in the file to the first, and asks for actuators; the
   earliest in the file wins each actuator (:class:`~hil_bridge.slocum.behaviors.Commands`);
3. the requests are resolved to actuator setpoints: pump cc (clipped), pitch by battery position
   (``battpos`` in inches directly, or a PI servo on ``m_pitch``), heading by fin (``fin`` directly,
   or a PD autopilot on the heading error; a waypoint becomes a heading, crabbed against the current
   estimate), thruster watts as a fraction of full power.

"Idle" start/stop conditions see the requests of the behaviours below in the same cycle (glidersim's
order). Stack idle is :attr:`SlocumConfig.stack_idle`: by default any of pump, pitch and heading
uncommanded (MIT's simulator), or glidersim's pump and pitch both uncommanded.

Outside a mission the glider is in GliderDOS at the surface (buoyant, battery forward, fin centred):
the console's ``run`` or ``sequence`` starts the next one.
"""

from __future__ import annotations

import datetime as _dt
import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.links.extctl import ddmm_to_deg, deg_to_ddmm
from hil_bridge.slocum.behaviors import Behavior, Commands, Surface, make_behavior
from hil_bridge.slocum.enums import When, when_table
from hil_bridge.slocum.mission import Mission, MissionError, parse_mission
from hil_bridge.slocum.variables import Variables
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["Event", "Inputs", "Interpreter", "Mode", "SlocumConfig"]

_R = 6_371_000.0
IN_M = 0.0254


@dataclass(frozen=True)
class SlocumConfig:
    """How the interpreter maps Slocum's actuator units onto the simulated glider, and its options."""

    cycle_s: float = 4.0
    firmware: str = "mit-sim"
    battpos_trim_in: float = 0.0
    """The battpos (in) at which the simulated battery sits at its trim (``battery_m`` = 0)."""
    battery_m_per_in: float = IN_M
    battery_limit_m: float = 0.0254
    surface_battpos_in: float = 1.0
    """Battpos (in, forward) held at the surface to lift the tail antenna."""
    abort_battpos_in: float = -1.0
    pump_limit_cc: float = 233.0
    rudder_limit_rad: float = 0.45
    thruster_full_w: float = 15.0
    attack_deg: float = 3.0
    stay_in_gliderdos: bool = False
    """After a mission quits: stay in GliderDOS (a pilot is on the console) instead of ending the run."""
    ma_wins: bool = False
    stack_idle: str = "any"
    """"any": stack idle once any of buoyancy pump, pitch or heading is uncommanded (MIT's simulator,
    which its authors matched to their glider: inibox02 surfaces when its goto_list completes while the
    yo goes on); "pump_and_pitch": both uncommanded (glidersim)."""
    vehicle_name: str = "sim"
    pitch_settle_s: float = 8.0
    """How long the pitch servo waits after the battery has made a correction before it looks again: the
    glider's pitch follows a battery step with a time constant of 6-8 s (slocum-g2, 6-DOF). Slocum's
    servo waits a computed x_pitch_ap_period (u_min/max_pitch_ap_period 2/60 s, u_pitch_correction_time_mult);
    without the wait it corrects again while the pitch is still coming and hunts (+-10 deg)."""
    hover_for_s: float = 20.0
    """How long the depth must hold (|rate| < u_hover_rate, under water) for ``x_hover_active`` (start_when 14)."""
    roll_fin_gain: float = 1.0
    """use_heading 2/3 on a finned glider: fin rad per rad of roll error (the fin's sign by dive/climb)..."""
    roll_fin_igain: float = 0.1
    """... and per rad s of its integral."""
    battroll_roll_ratio: float = 0.63
    """Roll (rad) per rad of battery roll at equilibrium, for use_heading 3 on a glider with no roll battery:
    tan(roll) = m_batt e sin(battroll) / (m z_cg), with a 9 kg battery 2 cm off the axis (an estimate),
    65 kg and slocum-g2's fitted z_cg 4.4 mm: 9 * 0.02 / (65 * 0.00438) = 0.63."""


@dataclass
class Inputs:
    """One cycle's measurements: time (s, mission clock), depth (m), attitude (rad), altitude (m, NaN
    when the altimeter has no bottom), a GPS fix (lat, lon deg) if one came in."""

    t_s: float
    depth_m: float
    pitch_rad: float = 0.0
    heading_rad: float = 0.0
    roll_rad: float = 0.0
    altitude_m: float = math.nan
    gps: tuple[float, float] | None = None


@dataclass(frozen=True)
class Event:
    t_s: float
    kind: str
    text: str
    data: Mapping[str, Any] = field(default_factory=dict)


class Mode(enum.Enum):
    GLIDERDOS = "gliderdos"
    RUNNING = "running"
    ABORTING = "aborting"


class Interpreter:
    """One Slocum flight computer: variables, the loaded mission, and the control cycle."""

    def __init__(
        self,
        mission: Mission | None,
        *,
        lat0_deg: float,
        lon0_deg: float,
        config: SlocumConfig | None = None,
        overrides: Mapping[str, float] | None = None,
        start_utc_s: float = 0.0,
        t0_s: float = 0.0,
    ) -> None:
        self.config = config or SlocumConfig()
        self.firmware = self.config.firmware
        self.when_table = when_table(self.firmware)
        self.cycle_s = self.config.cycle_s
        self.vars = Variables({"u_cycle_time": self.cycle_s})
        self.overrides = dict(overrides or {})
        for k, v in self.overrides.items():
            self.vars.set(k, v)
        self.start_utc_s = start_utc_s
        self.t_s = t0_s
        self.lat, self.lon = lat0_deg, lon0_deg
        self._origin = (lat0_deg, lon0_deg)
        self.mode = Mode.GLIDERDOS
        self.mission: Mission | None = None
        self.loaded: Mission | None = None
        self.sequence: list[str] = []
        self.behaviors: list[Behavior] = []
        self.ended: str | None = None
        self.events: list[Event] = []
        self.listeners: list[Callable[[Event], None]] = []
        self.surfacings: list[tuple[float, str]] = []
        """(t s, because) as each surface behaviour reached the surface."""
        self.surface_starts: list[tuple[float, int]] = []
        """(t s, behaviour index) as each surface behaviour became active (Slocum's x_surface_active)."""
        self.dialogs: list[float] = []
        self.dialog_prints: list[float] = []
        """Every time a dialog was printed (the first and each printout_cycle_time after)."""
        self.surface_phases: list[dict[str, float]] = []
        """Per surface activation, when each phase began (s): active, surface, initial_fix, dialog,
        dialog_end, final_fix."""
        self.inflections: list[tuple[float, float, bool]] = []
        """(t s, depth m, True at the bottom of a dive / False at the top of a climb)."""
        self.waypoints_hit: list[tuple[float, float, float]] = []
        self.science_log: list[tuple[float, int, bool]] = []
        self.fixes: list[tuple[float, float, float]] = []
        self.last_wpt_achieved: dict[str, int] = {}
        self.primary_wpt: tuple[float, float] | None = None
        """(lat, lon) of a goto_list's primary waypoint (primary_wpt 1: its last), for start_when 17/18."""
        self._utm: dict[tuple[int, bool], Any] = {}
        self._roll_fin: dict[float, float] | None = None
        """The roll loop's integrals of its error (rad s) diving (-1) and climbing (+1); None: no roll asked."""
        self._t_hover = math.inf
        self.dialog: Surface | None = None
        self.cur = Commands()
        self.at_surface = True
        self.depth_rate = 0.0
        self._last_depth: float | None = None
        self._last_heading: float | None = None
        self._heading_rate = 0.0
        self.t_mission_start = t0_s
        self.t_segment_start = t0_s
        self.t_last_comms = t0_s
        self.t_moving = t0_s
        self._t_dived = t0_s
        self._need_current_fix = False
        self.water_ne = (0.0, 0.0)
        self._battpos = 0.0
        self._pitch_mode: tuple[str, float] | None = None
        self._pitch_avg: list[float] = []
        self._pitch_last_err = 0.0
        self._pitch_next_run = -math.inf
        self._pitch_period = 0.0
        self._once_done = False
        self._pilot_present = False
        self.cycles = 0
        self.timer_origin_s: float | None = None
        """When the every-when_secs timers last fired before this run (a recorded start), else None:
        from the mission start."""
        self.vars.set("m_battpos", 0.0)
        self.vars.set("m_lat", deg_to_ddmm(self.lat))
        self.vars.set("m_lon", deg_to_ddmm(self.lon))
        if mission is not None:
            self.start_mission(mission)

    # ------------------------------------------------------------------ missions
    def load(self, path: str | Path) -> Mission:
        return parse_mission(path, ma_wins=self.config.ma_wins)

    def start_mission(self, mission: Mission) -> None:
        """Begin flying ``mission`` now: its sensor lines, then the run's ``--set`` overrides, apply; the
        LMC origin is here. Raises :class:`MissionError` (nothing changes) if it cannot be flown."""
        saved_vars = dict(self.vars.items())
        self.mission = mission
        self.t_mission_start = self.t_segment_start = self.t_last_comms = self.t_moving = self.t_s
        try:
            for k, a in mission.sensors.items():
                self.vars.set(k, a.value)
            for k, v in self.overrides.items():
                self.vars.set(k, v)
            behaviors = [make_behavior(spec, i, self) for i, spec in enumerate(mission.behaviors)]
        except MissionError:
            for k, v in saved_vars.items():
                self.vars.set(k, v)
            self.mission = None
            raise
        self.behaviors = behaviors
        self._origin = (self.lat, self.lon)
        # the current the glider believes in (m_water_vx east, m_water_vy north), e.g. from a recorded start
        self.water_ne = (self.vars.get("m_water_vy", 0.0) or 0.0, self.vars.get("m_water_vx", 0.0) or 0.0)
        if any(math.isnan(x) for x in self.water_ne):
            self.water_ne = (0.0, 0.0)
        self.last_wpt_achieved.clear()
        self.primary_wpt = None
        self.vars.set("m_num_dc_in_segment", 0.0)
        self.mode = Mode.RUNNING
        self.dialog = None
        self.cur = Commands()
        self.vars.set("x_in_gliderdos", 0.0)
        self.log_event("mission", f"mission {mission.name.upper()}.MI started", name=mission.name)

    def run_file(self, path: str | Path) -> None:
        self.start_mission(self.load(path))

    def quit_mission(self, reason: str) -> None:
        name = self.mission.name if self.mission else "?"
        self.log_event("mission", f"mission {name.upper()}.MI completed: {reason}", reason=reason)
        self._to_gliderdos()
        while self.sequence:
            nxt = self.sequence.pop(0)
            try:
                self.run_file(nxt)
                return
            except MissionError as exc:
                self.log_event("error", str(exc))
        if not (self.config.stay_in_gliderdos or self._pilot_present):
            self.ended = f"mission {name} completed ({reason})"

    def abort(self, reason: str) -> None:
        if self.mode is Mode.RUNNING:
            self.mode = Mode.ABORTING
            self.dialog = None
            self.log_event("abort", f"ABORT {reason}", reason=reason)
            self._abort_reason = reason

    def _to_gliderdos(self) -> None:
        self.mode = Mode.GLIDERDOS
        self.dialog = None
        self.behaviors = []
        self.vars.set("x_in_gliderdos", 1.0)

    # ------------------------------------------------------------------ services for behaviours
    def log_event(self, kind: str, text: str, **data: Any) -> None:
        ev = Event(self.t_s, kind, text, data)
        self.events.append(ev)
        for f in self.listeners:
            f(ev)

    def condition(self, w: When, b: Behavior) -> bool:
        v, prev = self.vars, self.cur
        if w is When.IMMEDIATELY:
            return True
        if w is When.NEVER:
            return False
        if w is When.STACK_IDLE:
            if prev.keep_busy:
                return False
            if self.config.stack_idle == "any":
                return prev.bpump_cc is None or prev.pitch is None or prev.heading is None
            return prev.bpump_cc is None and prev.pitch is None
        if w is When.PITCH_IDLE:
            return prev.pitch is None and not prev.keep_busy
        if w is When.HEADING_IDLE:
            return prev.heading is None and not prev.keep_busy
        if w is When.UPDOWN_IDLE:
            return prev.bpump_cc is None and not prev.keep_busy
        if w is When.WHEN_SECS:
            return self.t_s - b.t_state >= b.arg("when_secs", 0.0)
        if w is When.WHEN_WPT_DIST:
            return v.get("m_dist_to_wpt", math.inf) < b.arg("when_wpt_dist", 10.0)
        if w is When.WPT_EXCEEDS_DIST:
            return v.get("m_dist_to_wpt", 0.0) > b.arg("when_wpt_dist", 10.0)
        if w is When.WHEN_HIT_WAYPOINT:
            return bool(self.waypoints_hit) and self.waypoints_hit[-1][0] >= self.t_s - self.cycle_s
        if w in (When.EVERY_SECS, When.EVERY_SECS_UPDOWN_IDLE):
            # periodic from this behaviour's last activation (Comet's records: x_surface_active of its
            # 3 h surface came on 10809 s after the previous one; glidersim counts from the resume)
            origin = b.t_active if not math.isnan(b.t_active) else (
                self.timer_origin_s if self.timer_origin_s is not None else self.t_mission_start)
            due = self.t_s - origin >= b.arg("when_secs", 0.0)
            return due and (w is When.EVERY_SECS or prev.bpump_cc is None)
        if w is When.NOCOMM_SECS:
            return self.t_s - self.t_last_comms >= b.arg("when_secs", 0.0)
        if w is When.SCI_SURFACE:
            return v.get("sci_reqd_surface", 0.0) > 0
        if w is When.UTC_TIME:
            now = _dt.datetime.fromtimestamp(self.start_utc_s + self.t_s, _dt.UTC)
            want = (b.arg("when_utc_min", -1), b.arg("when_utc_hour", -1), b.arg("when_utc_day", -1),
                    b.arg("when_utc_month", -1))
            have = (now.minute, now.hour, now.day, now.month)
            return all(x < 0 or int(x) == y for x, y in zip(want, have, strict=True))
        if w is When.HOVER_ACTIVE:
            return v.get("x_hover_active", 0.0) != 0
        if w is When.NUM_INFLECTIONS:
            # masterdata: M_NUM_DC_IN_SEGMENT > when_num_inflections (its default -1: not armed)
            n = b.arg("when_num_inflections", -1.0)
            return n >= 0 and v.get("m_num_dc_in_segment", 0.0) > n
        if w in (When.PRIMARY_WPT_DIST, When.PRIMARY_WPT_EXCEEDS_DIST):
            if self.primary_wpt is None:
                return False  # no goto_list named a primary waypoint (primary_wpt 1)
            d = v.get("m_dist_to_primary_wpt", math.nan)
            lim = b.arg("when_wpt_dist", 10.0)
            return d < lim if w is When.PRIMARY_WPT_DIST else d > lim
        if w is When.MISSION_MODE:
            hit = (int(v.get("u_mission_mode", 0.0)) & int(b.arg("when_secs", 0.0))) != 0
            return hit if b.state.value != "active" else not hit
        raise MissionError(f"{b.spec.where}: {b.spec.name}: condition {w.value!r} is not implemented")

    def surfacing(self) -> bool:
        """Whether a surface behaviour is active (climbing, waiting for GPS, or in its dialog)."""
        return any(isinstance(b, Surface) and b.state.value == "active" for b in self.behaviors)

    def fix_since(self, t_s: float) -> bool:
        return bool(self.fixes) and self.fixes[-1][0] >= t_s

    def reached_surface(self, b: Surface) -> None:
        self.surfacings.append((self.t_s, b.because))
        self.log_event("surface", f"{b.label} at the surface: {b.because}", because=b.because)

    def surface_dialog(self, b: Surface, wait_s: float, *, again: bool = False) -> None:
        """The dialog is printed (``again``: its reprint every printout_cycle_time)."""
        self.dialog = b
        self.t_last_comms = self.t_s
        if not again:
            self.dialogs.append(self.t_s)
        self.dialog_prints.append(self.t_s)
        self.log_event("dialog", "surface dialog", because=b.because, wait_s=wait_s,
                       end_action=int(b.arg("end_action", 1)), again=again, end_wpt_dist=b.arg("end_wpt_dist", 0.0))

    def dialog_over(self, b: Surface) -> None:
        """The dialog ended (resume): no more keys for it; the final GPS fix comes before the dive."""
        self.dialog = None
        self.t_last_comms = self.t_s

    def resumed_from_surface(self, b: Surface) -> None:
        self.dialog = None
        self.t_segment_start = self.t_s
        self.vars.set("m_num_dc_in_segment", 0.0)
        for other in self.behaviors:
            other.after_surfacing()

    def inflection(self, b: Behavior, diving: bool) -> None:
        d = self.vars.get("m_depth", 0.0)
        self.inflections.append((self.t_s, d, diving))
        self.vars.set("m_num_dc_in_segment", self.vars.get("m_num_dc_in_segment", 0.0) + 1)
        self.log_event("inflection", f"{b.label} {'dive' if diving else 'climb'} done at {d:.1f} m")

    def waypoint(self, units: int, x: float, y: float, where: str, *, utm_zd: float = math.nan,
                 utm_zc: float = math.nan) -> tuple[float, float]:
        """(lat, lon) of a waypoint: units 0 LMC (x east, y north, m from the mission start), 1 UTM (x
        easting, y northing m; zone ``utm_zd`` and band ``utm_zc`` as goto_wpt's b_args, 0 = A ... 19 = T,
        else the zone and hemisphere of the mission's start), 2 DDMM (masterdata's ``wpt_units``)."""
        if units == 0:
            lat0, lon0 = self._origin
            return (lat0 + math.degrees(y / _R), lon0 + math.degrees(x / (_R * math.cos(math.radians(lat0)))))
        if units == 1:
            return self._utm_to_latlon(x, y, utm_zd, utm_zc, where)
        if units == 2:
            return ddmm_to_deg(y), ddmm_to_deg(x)
        raise MissionError(f"{where}: waypoint units {units}: expected 0 (LMC), 1 (UTM) or 2 (lat/lon DDMM)")

    def _utm_to_latlon(self, easting: float, northing: float, zd: float, zc: float, where: str) -> tuple[float, float]:
        lat0, lon0 = self._origin
        zone = int(zd) if math.isfinite(zd) and zd > 0 else int((lon0 + 180.0) // 6.0) % 60 + 1
        # bands C..X (index 2..23 with A = 0) : N (13) and after are north of the equator
        north = int(zc) >= 13 if math.isfinite(zc) and zc > 0 else lat0 >= 0
        if not 1 <= zone <= 60:
            raise MissionError(f"{where}: UTM zone {zone}: expected 1-60")
        key = (zone, north)
        tr = self._utm.get(key)
        if tr is None:
            from pyproj import CRS, Transformer

            utm = CRS.from_dict({"proj": "utm", "zone": zone, "south": not north, "ellps": "WGS84"})
            tr = self._utm[key] = Transformer.from_crs(utm, "EPSG:4326", always_xy=True)
        lon, lat = tr.transform(easting, northing)
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise MissionError(f"{where}: UTM waypoint {easting:g} E {northing:g} N (zone {zone}) is not on Earth")
        return float(lat), float(lon)

    def _ne(self, lat: float, lon: float) -> tuple[float, float]:
        return (math.radians(lat - self.lat) * _R,
                math.radians(lon - self.lon) * _R * math.cos(math.radians(self.lat)))

    def ne_between(self, a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
        """North, east metres from (lat, lon) ``a`` to ``b`` (flat Earth about ``a``)."""
        return (math.radians(b[0] - a[0]) * _R, math.radians(b[1] - a[1]) * _R * math.cos(math.radians(a[0])))

    def distance_to(self, lat: float, lon: float) -> float:
        return math.hypot(*self._ne(lat, lon))

    def set_waypoint(self, lat: float, lon: float, dist: float) -> None:
        self.vars.set("c_wpt_lat", deg_to_ddmm(lat))
        self.vars.set("c_wpt_lon", deg_to_ddmm(lon))
        self.vars.set("m_dist_to_wpt", dist)

    def waypoint_reached(self, b: Behavior, index: int) -> None:
        self.waypoints_hit.append((self.t_s, self.lat, self.lon))
        self.log_event("waypoint", f"{b.label} waypoint {index} achieved", index=index)

    def flight_state_bit(self) -> int:
        if self.at_surface:
            return 8
        if abs(self.depth_rate) < self.vars.get("u_hover_rate", 0.05):
            return 2
        return 1 if self.depth_rate > 0 else 4

    def science(self, sensor_type: int, on: bool) -> None:
        self.science_log.append((self.t_s, sensor_type, on))

    # ------------------------------------------------------------------ the pilot
    def pilot_ctrl_c(self) -> str:
        """^C: at the surface dialog, end the mission (to GliderDOS); under water nobody hears it."""
        self._pilot_present = True
        if self.dialog is not None:
            self.quit_mission("^C by the pilot")
            return "mission ended by ^C"
        if self.mode is Mode.RUNNING:
            return "no comms: the glider is under water"
        return "already in GliderDOS"

    def pilot_resume(self) -> str:
        if self.dialog is None:
            return "no surface dialog to resume"
        self.dialog.resume()
        return "mission resumed"

    def callback(self, minutes: float) -> str:
        if self.dialog is None:
            return "callback: only at the surface dialog"
        self.dialog.extend(60.0 * minutes)
        return f"staying at the surface {minutes:g} more minute(s)"

    # ------------------------------------------------------------------ the cycle
    def cycle(self, inp: Inputs) -> ActuatorSetpoints:
        dt = inp.t_s - self.t_s if self.cycles else self.cycle_s
        self.t_s = inp.t_s
        self.cycles += 1
        v = self.vars
        v.set("m_present_time", self.start_utc_s + inp.t_s)
        v.set("m_depth", inp.depth_m)
        v.set("m_pitch", inp.pitch_rad)
        v.set("m_heading", inp.heading_rad % (2 * math.pi))
        v.set("m_roll", inp.roll_rad)
        v.set("m_altitude", inp.altitude_m)
        v.set("m_water_depth", inp.depth_m + inp.altitude_m)  # NaN without a bottom in range
        v.set("m_altimeter_status", 0.0 if math.isfinite(inp.altitude_m) else 1.0)
        if self._last_depth is not None and dt > 0:
            self.depth_rate = (inp.depth_m - self._last_depth) / dt
            self._heading_rate = _wrap(inp.heading_rad - (self._last_heading or 0.0)) / dt
        self._last_depth, self._last_heading = inp.depth_m, inp.heading_rad
        if abs(self.depth_rate) >= v.get("u_stall_speed", 0.05):
            self.t_moving = self.t_s
        was_surface = self.at_surface
        self.at_surface = inp.depth_m <= v.get("u_reqd_depth_at_surface", 1.0)
        if was_surface and not self.at_surface:
            self._t_dived = self.t_s
        # x_hover_active: masterdata sets it while drift_at_depth hovers; here, while the glider has held
        # its depth (|rate| < u_hover_rate) under water for u_hover_for_s, whichever behaviour holds it
        if self.at_surface or abs(self.depth_rate) >= v.get("u_hover_rate", 0.05):
            self._t_hover = math.inf
        elif not math.isfinite(self._t_hover):
            self._t_hover = self.t_s
        v.set("x_hover_active", 1.0 if self.t_s - self._t_hover >= self.config.hover_for_s else 0.0)
        if self.primary_wpt is not None:
            v.set("m_dist_to_primary_wpt", self.distance_to(*self.primary_wpt))
        self._dead_reckon(inp, dt)
        if inp.gps is not None:
            self._fix(*inp.gps)
        cmd = Commands()
        if self.mode is Mode.RUNNING:
            self.cur = cmd
            for b in reversed(self.behaviors):
                b.step(cmd)
                if self.mode is not Mode.RUNNING:
                    break
        if self.mode is Mode.ABORTING:
            cmd = Commands()
            cmd.want("abort", bpump=1000.0, pitch=("battpos", self.config.abort_battpos_in), heading=("fin", 0.0, 0.0),
                     thruster=0.0)
            if self.at_surface:
                reason = getattr(self, "_abort_reason", "abort")
                self.log_event("mission", f"abort {reason}: at the surface, in GliderDOS")
                self._to_gliderdos()
                if not (self.config.stay_in_gliderdos or self._pilot_present):
                    self.ended = f"mission aborted: {reason}"
        if self.mode is Mode.GLIDERDOS:
            cmd = Commands()
            cmd.want("gliderdos", bpump=1000.0, pitch=("battpos", self.config.surface_battpos_in),
                     heading=("fin", 0.0, 0.0), thruster=0.0)
        surf = next((b for b in self.behaviors if isinstance(b, Surface) and b.state.value == "active"), None)
        v.set("x_surface_active", 0.0 if surf is None else float(surf.index + 1))  # Comet's records: 1-based
        v.set("m_surfacing", 0.0 if surf is None else 1.0)
        v.set("m_surface_depth_reached", 1.0 if self.at_surface else 0.0)
        v.set("x_in_surface_dialog", 8.0 if self.dialog is not None else 0.0)  # Comet's records: 8 in the dialog
        return self._resolve(cmd, dt)

    def _dead_reckon(self, inp: Inputs, dt: float) -> None:
        if self.at_surface or dt <= 0:
            return
        glide = abs(inp.pitch_rad) + math.radians(self.config.attack_deg)
        speed = min(abs(self.depth_rate) / math.tan(glide), 1.0) if glide > math.radians(5) else 0.0
        vn, ve = speed * math.cos(inp.heading_rad), speed * math.sin(inp.heading_rad)
        if self.vars.get("u_use_current_correction", 0.0):
            vn, ve = vn + self.water_ne[0], ve + self.water_ne[1]
        self.lat += math.degrees(vn * dt / _R)
        self.lon += math.degrees(ve * dt / (_R * math.cos(math.radians(self.lat))))
        self.vars.set("m_lat", deg_to_ddmm(self.lat))
        self.vars.set("m_lon", deg_to_ddmm(self.lon))
        self._need_current_fix = True

    def _fix(self, lat: float, lon: float) -> None:
        self.fixes.append((self.t_s, lat, lon))
        self.vars.set("m_gps_lat", deg_to_ddmm(lat))
        self.vars.set("m_gps_lon", deg_to_ddmm(lon))
        if not self.at_surface:
            return
        if self._need_current_fix:
            gn, ge = self._ne(lat, lon)
            under = max(self.t_s - self._t_dived, self.cycle_s)
            cn, ce = self.water_ne
            if not self.vars.get("u_use_current_correction", 0.0):
                cn = ce = 0.0
            self.water_ne = (cn + gn / under, ce + ge / under)
            self.vars.set("m_water_vy", self.water_ne[0])
            self.vars.set("m_water_vx", self.water_ne[1])
            self._need_current_fix = False
        self.lat, self.lon = lat, lon
        self.vars.set("m_lat", deg_to_ddmm(lat))
        self.vars.set("m_lon", deg_to_ddmm(lon))

    def _resolve(self, cmd: Commands, dt: float) -> ActuatorSetpoints:
        c, v = self.config, self.vars
        pump = cmd.bpump_cc if cmd.bpump_cc is not None and not math.isnan(cmd.bpump_cc) else v.get("c_de_oil_vol", 0.0)
        pump = max(-c.pump_limit_cc, min(c.pump_limit_cc, pump))
        v.set("c_de_oil_vol", pump)
        self._pitch(cmd.pitch, dt)
        rudder = self._heading(cmd.heading, dt)
        v.set("c_fin", rudder)
        thr = 0.0 if cmd.thruster_w is None else max(-1.0, min(1.0, cmd.thruster_w / c.thruster_full_w))
        v.set("c_thruster_on", thr)
        battery = (self._battpos - c.battpos_trim_in) * c.battery_m_per_in
        battery = max(-c.battery_limit_m, min(c.battery_limit_m, battery))
        return ActuatorSetpoints(pump_cc=pump, battery_m=battery, rudder_rad=rudder, thruster=thr)

    def _pitch(self, req: tuple[str, float] | None, dt: float) -> None:
        """Battery position for the pitch request: ("battpos", in) directly; ("servo", rad) and ("once",
        rad) by Slocum's pitch servo (masterdata.mi, MIT repo c50e32c): at the start of each dive or climb
        the battery goes at once to the battpos that last held that pitch (pitch servo memory:
        c_dive_battpos / c_climb_battpos, the running mean of battpos over u_battpos_avg_num_min cycles
        within the deadband; 0 in at first), then each cycle outside u_pitch_ap_deadband it moves by
        -u_pitch_ap_gain * m_pitch_error + u_pitch_ap_dgain * m_pitch_derror (m_pitch_error = m_pitch -
        c_pitch), at most u_pitch_max_delta_battpos, and waits for the motor and the pitch to follow
        before it looks again. "once" (use_pitch 2, "set once from curve") stops correcting once the
        pitch has settled inside the deadband: the start from the memory plays the curve (this glider's
        pitch per battpos depends on its pump, which one curve cannot give). The battery range here is
        +-1 in, so masterdata's "percent delta C_BATTPOS" (of the operational range) is inches."""
        v = self.vars
        lo, hi = v.get("f_battpos_safety_min", -1.4), v.get("f_battpos_safety_max", 1.4)
        if req is None or req[0] == "nop":
            self._pitch_mode = None
        elif req[0] == "battpos":
            self._battpos = req[1]
            self._pitch_mode = None
        else:
            err = v.get("m_pitch", 0.0) - req[1]
            memory = "c_dive_battpos" if req[1] < 0 else "c_climb_battpos"
            if self._pitch_mode != req:
                self._pitch_mode, self._once_done = req, False
                self._pitch_next_run = self.t_s + self.config.pitch_settle_s  # after the jump to the memory
                self._pitch_avg = []
                self._pitch_last_err = err
                if v.get("u_use_pitch_servo_memory", 1.0):
                    self._battpos = v.get(memory, 0.0)
            derr = (err - self._pitch_last_err) / dt if dt > 0 else 0.0
            self._pitch_last_err = err
            v.set("m_pitch_error", err)
            v.set("m_pitch_derror", derr)
            if abs(err) > v.get("u_pitch_ap_deadband", 0.0524):
                if not (req[0] == "once" and self._once_done) and self.t_s >= self._pitch_next_run:
                    step = -v.get("u_pitch_ap_gain", -3.0) * err + v.get("u_pitch_ap_dgain", 1.0) * derr
                    lim = v.get("u_pitch_max_delta_battpos", 0.2)
                    step = max(-lim, min(lim, step))
                    self._battpos += step
                    # run again once the motor has made the correction and the pitch has followed
                    travel = abs(step) / max(v.get("f_battpos_nominal_vel", 0.1), 1e-3)
                    self._pitch_period = max(v.get("u_min_pitch_ap_period", 2.0),
                                             travel + self.config.pitch_settle_s)
                    self._pitch_next_run = self.t_s + self._pitch_period
                self._pitch_avg.clear()
            else:
                self._pitch_avg.append(self._battpos)
                db = v.get("u_pitch_ap_deadband", 0.0524)
                if self.t_s >= self._pitch_next_run and abs(derr) * self.config.pitch_settle_s < db:
                    self._once_done = True  # settled inside the deadband, not passing through it
                if len(self._pitch_avg) >= v.get("u_battpos_avg_num_min", 5.0):
                    v.set(memory, sum(self._pitch_avg) / len(self._pitch_avg))
        self._battpos = max(lo, min(hi, self._battpos))
        v.set("c_battpos", self._battpos)
        v.set("m_battpos", self._battpos)

    def _heading(self, req: tuple[str, float, float] | None, dt: float) -> float:
        c, v = self.config, self.vars
        lim = min(c.rudder_limit_rad, v.get("u_max_fin", 0.45))
        if req is None or req[0] != "roll":
            self._roll_fin = None
        if req is None or req[0] == "nop":
            return 0.0
        if req[0] == "fin":
            return max(-lim, min(lim, req[1]))
        if req[0] == "roll":
            return self._roll_by_fin(req[1], lim, dt)
        if req[0] == "wpt":
            target = self._course_to(req[1], req[2])
        else:
            target = req[1]
        v.set("c_heading", target % (2 * math.pi))
        err = _wrap(target - v.get("m_heading", 0.0))
        fin = v.get("u_heading_ap_gain", 0.4) * err - v.get("u_heading_ap_dgain", 1.0) * self._heading_rate
        return max(-lim, min(lim, fin))

    def _roll_by_fin(self, c_roll: float, lim: float, dt: float) -> float:
        """Hold ``c_roll`` (rad, > 0 starboard wing down). Slocum's firmware rolls the battery for this
        (dc_c_battroll, with f_battroll_offset); this glider has a fin and no roll battery, so an integral
        loop on the fin holds the bank a steady turn gives: in the 6-DOF model a starboard fin banks the
        glider to port while it dives and to starboard while it climbs (slocum-g2: -5.6 / +4.9 deg at
        0.2 rad), hence the sign by the direction of flight. A roll beyond what the fin gives saturates it."""
        v, c = self.vars, self.config
        v.set("c_roll", c_roll)
        sign = 1.0 if v.get("m_pitch", 0.0) > 0 else -1.0
        err = c_roll - v.get("m_roll", 0.0)
        if self._roll_fin is None:
            self._roll_fin = {}
        # one integral for the dives and one for the climbs (the fin banks them differently), as the
        # pitch servo keeps c_dive_battpos and c_climb_battpos
        integ = self._roll_fin.get(sign, 0.0)
        fin = sign * (c.roll_fin_gain * err + c.roll_fin_igain * (integ + err * max(dt, 0.0)))
        if abs(fin) < lim:  # no wind-up against the fin's limit
            self._roll_fin[sign] = integ + err * max(dt, 0.0)
        return max(-lim, min(lim, fin))

    def _course_to(self, lat: float, lon: float) -> float:
        n, e = self._ne(lat, lon)
        track = math.atan2(e, n)
        if not self.vars.get("u_use_current_correction", 0.0):
            return track
        cn, ce = self.water_ne
        cross = -cn * math.sin(track) + ce * math.cos(track)
        # cancel the cross-track current; one stronger than the glider heads straight into it (Comet's
        # record: 0.29 m/s cross current at 0.27 m/s, c_heading 242 deg for a 335 deg track)
        speed = max(self.vars.get("m_avg_speed", 0.27), 0.05)
        return track - math.asin(max(-1.0, min(1.0, cross / speed)))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
