"""The Slocum behaviours this interpreter flies, each a small state machine over the variable store.

Each cycle the interpreter steps every behaviour in reverse file order and each one's requests
overwrite those before it in :class:`Commands`, so the behaviour earliest in the file wins each actuator
(Slocum's layered control as glidersim's ``LayeredControl.cycle`` and MIT's ``layered_control`` do it).
The "idle" conditions a behaviour tests see the requests of the behaviours below it in this cycle: a
yo that has just claimed the pitch keeps a stack-idle surface above it from firing. States follow MIT's
simulator (UnInited, Waiting, Active, Complete). A behaviour reads its arguments through
:meth:`Behavior.arg`, which resolves the ``1000000+k`` indirection every time,
so a backseat or a pilot changing ``u_mission_param_*`` changes it.

Units: depths m (positive down), angles rad (pitch positive nose up, headings true from north,
fin positive to starboard), battpos inches (positive forward = nose down), pump cc (positive buoyant),
times s on the mission clock. Sources in ``shared/specs/slocum.md`` s. 2-4.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from hil_bridge.links.extctl import ddmm_to_deg
from hil_bridge.slocum.enums import When
from hil_bridge.slocum.mission import BehaviorSpec, MissionError

if TYPE_CHECKING:
    from hil_bridge.slocum.interpreter import Interpreter

__all__ = ["BEHAVIORS", "Behavior", "Commands", "State", "make_behavior"]


class State(enum.Enum):
    UNINITED = "uninited"
    WAITING = "waiting"
    ACTIVE = "active"
    COMPLETE = "complete"


@dataclass
class Commands:
    """One cycle's requests per actuator (``None`` = nobody asked so far this cycle)."""

    bpump_cc: float | None = None
    pitch: tuple[str, float] | None = None
    """("battpos", in), ("servo", rad), ("once", rad) or ("nop", 0)."""
    heading: tuple[str, float, float] | None = None
    """("heading", rad, 0), ("fin", rad, 0), ("roll", rad, 0), ("wpt", lat_deg, lon_deg) or ("nop", 0, 0)."""
    thruster_w: float | None = None
    keep_busy: bool = False
    owner: dict[str, str] | None = None

    def want(self, who: str, *, bpump: float | None = None, pitch: tuple[str, float] | None = None,
             heading: tuple[str, float, float] | None = None, thruster: float | None = None) -> None:
        """Behaviours are stepped from the last in the file to the first, so the last writer (the
        earliest in the file) wins each actuator."""
        own = self.owner if self.owner is not None else {}
        self.owner = own
        if bpump is not None:
            self.bpump_cc = bpump
            own["bpump"] = who
        if pitch is not None:
            self.pitch = pitch
            own["pitch"] = who
        if heading is not None:
            self.heading = heading
            own["heading"] = who
        if thruster is not None:
            self.thruster_w = thruster
            own["thruster"] = who


class Behavior:
    """Base: start_when/stop_when handling and argument access; subclasses implement :meth:`act`."""

    name: ClassVar[str] = ""
    default_start: ClassVar[int] = 0
    default_stop: ClassVar[int] = 0

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        self.spec = spec
        self.index = index
        self.fc = fc
        self.state = State.WAITING
        self.t_state = fc.t_s
        self.t_active = math.nan
        self.label = f"{index}:{spec.name}"
        self._args = spec.args
        self.start_when = self._when("start_when", self.default_start)
        self.stop_when = self._when("stop_when", self.default_stop)

    def _when(self, key: str, default: int) -> When | None:
        code = int(self.spec.get(key, default))
        if key == "stop_when" and code == 0:
            return None  # "when the behaviour completes"
        w = self.fc.when_table.get(code)
        if w is None:
            a = self.spec.args.get(key)
            where = a.where if a else self.spec.where
            raise MissionError(f"{where}: {self.spec.name}: {key} {code} is not in the "
                               f"{self.fc.firmware!r} table")
        return w

    def arg(self, name: str, default: float = math.nan) -> float:
        a = self._args.get(name)
        if a is None:
            return default
        v = a.value
        return self.fc.vars.deref(v) if v >= 1_000_000 else v

    def set_state(self, s: State) -> None:
        if s is not self.state:
            self.state = s
            self.t_state = self.fc.t_s
            if s is State.ACTIVE:
                self.t_active = self.fc.t_s
                self.on_activate()
            self.fc.log_event("behavior", f"{self.label} {s.value}")

    def condition(self, w: When) -> bool:
        return self.fc.condition(w, self)

    def step(self, cmd: Commands) -> None:
        if self.state is State.WAITING and self.start_when is not None and self.condition(self.start_when):
            self.set_state(State.ACTIVE)
        elif self.state is State.ACTIVE and self.stop_when is not None and self.stop_when is not When.NEVER \
                and self.condition(self.stop_when):
            self.finish()
        if self.state is State.ACTIVE:
            self.act(cmd)

    def finish(self) -> None:
        """Complete; end_action 2 (resume) re-arms the behaviour (Waiting); 0 (quit, masterdata's default)
        and the others leave it Complete."""
        if int(self.arg("end_action", 0)) == 2:
            self.set_state(State.WAITING)
        else:
            self.set_state(State.COMPLETE)

    def on_activate(self) -> None:
        """Called as the behaviour becomes Active."""

    def act(self, cmd: Commands) -> None:
        """One active cycle: ask for actuators."""

    def after_surfacing(self) -> None:
        """A surface behaviour finished and resumed the mission (the next segment starts)."""


def _pitch_request(mode: float, value: float) -> tuple[str, float] | None:
    m = int(mode)
    if m == 1:
        return ("battpos", value)
    if m == 2:
        return ("once", value)
    if m == 3:
        return ("servo", value)
    return None


class Abend(Behavior):
    """Mission aborts: overdepth, overtime, samedepth_for, stalled_for, max_wpt_distance, no_cop_tickle_for
    (no comms), undervolts, remaining_charge_min. Always active."""

    name = "abend"

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        super().__init__(spec, index, fc)
        self.state = State.ACTIVE
        self._same_t = fc.t_s
        self._same_depth = math.nan
        self._last_check = -math.inf

    def step(self, cmd: Commands) -> None:
        fc = self.fc
        v = fc.vars
        depth = v.get("m_depth", 0.0)
        checks = (
            ("overdepth", self.arg("overdepth", -1.0), lambda lim: depth > lim),
            ("overtime", self.arg("overtime", -1.0), lambda lim: fc.t_s - fc.t_mission_start > lim),
            ("max_wpt_distance", self.arg("max_wpt_distance", -1.0),
             lambda lim: v.get("m_dist_to_wpt", 0.0) > lim),
            ("no_cop_tickle_for", self.arg("no_cop_tickle_for", -1.0), lambda lim: fc.t_s - fc.t_last_comms > lim),
            ("undervolts", self.arg("undervolts", -1.0), lambda lim: v.get("m_battery", 15.0) < lim),
            ("remaining_charge_min", self.arg("remaining_charge_min", -1.0),
             lambda lim: lim > 0 and v.get("m_coulomb_amphr_remaining", 100.0) < lim),
        )
        for what, lim, test in checks:
            if lim >= 0 and test(lim):
                fc.abort(f"MS_ABORT_{what.upper()}")
                return
        same = self.arg("samedepth_for", -1.0)
        if same > 0 and not fc.at_surface:
            every = max(self.arg("samedepth_for_sample_time", 30.0), fc.cycle_s)
            if fc.t_s - self._last_check >= every:
                self._last_check = fc.t_s
                if math.isnan(self._same_depth) or abs(depth - self._same_depth) > 0.5:
                    self._same_depth, self._same_t = depth, fc.t_s
                elif fc.t_s - self._same_t > same:
                    fc.abort("MS_ABORT_SAMEDEPTH")
        else:
            self._same_depth, self._same_t = math.nan, fc.t_s
        stalled = self.arg("stalled_for", -1.0)
        if stalled > 0 and not fc.at_surface and fc.t_s - fc.t_moving > stalled:
            fc.abort("MS_ABORT_STALLED")


class SurfacePhase(enum.Enum):
    CLIMB = "climb"
    GPS = "waiting for gps"
    POSTFIX = "after the first fix"
    DIALOG = "surface dialog"
    FINAL_GPS = "waiting for the final gps fix"


class Surface(Behavior):
    """Climb (c_use_bpump/c_bpump_value, c_use_pitch/c_pitch_value), then at the surface hold full
    buoyancy with the battery forward (antenna up) through the phases masterdata's surface b_args and
    Comet's records (x_surface_initial_gps_is_valid, x_in_surface_dialog, x_surface_final_gps_is_valid)
    show:

    1. wait for a GPS fix (at most gps_wait_time);
    2. gps_postfix_wait_time (masterdata 60 s: "how long to wait after initial gps fix before turning the
       iridium on"; Comet's dialog began 64 s after its initial fix at all three surfacings);
    3. the surface dialog, printed again every printout_cycle_time (masterdata 60 s), then end_action:
       0 quit, 1 wait keystroke_wait_time for ^C (quit) or ^R / the timeout (resume), 2 resume,
       3 drift at the surface until m_dist_to_wpt > end_wpt_dist (masterdata: "end_action == 3 ==> stop
       when m_dist_to_wpt > this arg"; ^R resumes earlier), 4 as 1 but once, 5 as 1 but quit on timeout;
    4. on resuming, a final GPS fix newer than the dialog (at most gps_wait_time; Comet's GPS was off
       during the Iridium call and its final fix came 100 s after the dialog), then dive.
    """

    name = "surface"
    default_start = 12
    default_stop = 0

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        super().__init__(spec, index, fc)
        self.phase = SurfacePhase.CLIMB
        self.because = ""
        self._t_phase = fc.t_s
        self._hold_until = math.nan
        self._next_print = math.inf
        self.times: dict[str, float] = {}

    def on_activate(self) -> None:
        self.phase = SurfacePhase.CLIMB
        self._t_phase = self.fc.t_s
        self.because = self.start_when.value if self.start_when else ""
        self.times = {"active": self.fc.t_s}
        self.fc.surface_starts.append((self.fc.t_s, self.index))
        self.fc.surface_phases.append(self.times)
        self.fc.log_event("surface", f"{self.label} climbing: {self.because}")

    def _to(self, phase: SurfacePhase, key: str) -> None:
        self.phase, self._t_phase = phase, self.fc.t_s
        self.times[key] = self.fc.t_s

    def act(self, cmd: Commands) -> None:
        fc = self.fc
        if self.phase is SurfacePhase.CLIMB:
            bp = self.arg("c_bpump_value", 1000.0) if int(self.arg("c_use_bpump", 2)) in (2, 3) else 1000.0
            pr = _pitch_request(self.arg("c_use_pitch", 3), self.arg("c_pitch_value", 0.4528))
            # the climb is a climb_to: pump and pitch only, the goto below keeps steering
            cmd.want(self.label, bpump=bp, pitch=pr, thruster=0.0)
            if fc.vars.get("m_depth", 0.0) <= fc.vars.get("u_reqd_depth_at_surface", 1.0):
                self._to(SurfacePhase.GPS, "surface")
                fc.reached_surface(self)
            return
        cmd.want(self.label, bpump=1000.0, pitch=("battpos", fc.config.surface_battpos_in),
                 heading=("fin", 0.0, 0.0), thruster=0.0)
        gps_wait = self.arg("gps_wait_time", 300.0)
        if self.phase is SurfacePhase.GPS:
            if fc.fix_since(self._t_phase) or fc.t_s - self._t_phase >= gps_wait:
                self._to(SurfacePhase.POSTFIX, "initial_fix")
                fc.vars.set("x_surface_initial_gps_is_valid", 1.0 if fc.fix_since(self.times["surface"]) else 0.0)
            else:
                return
        if self.phase is SurfacePhase.POSTFIX:
            if fc.t_s - self._t_phase < self.arg("gps_postfix_wait_time", 60.0):
                return
            self._to(SurfacePhase.DIALOG, "dialog")
            end = int(self.arg("end_action", 1))
            wait = self.arg("keystroke_wait_time", 300.0) if end in (1, 4, 5) else 0.0
            self._hold_until = fc.t_s + wait
            self._next_print = fc.t_s + max(self.arg("printout_cycle_time", 60.0), fc.cycle_s)
            fc.surface_dialog(self, wait)
            return
        if self.phase is SurfacePhase.DIALOG:
            # the pilot's keys arrive through fc.pilot_* (^C, ^R, callback)
            if int(self.arg("end_action", 1)) == 3:
                if fc.vars.get("m_dist_to_wpt", 0.0) > self.arg("end_wpt_dist", 0.0):
                    fc.log_event("surface", f"{self.label} drifted past end_wpt_dist: resume")
                    self.resume()
            elif fc.t_s >= self._hold_until:
                self.dialog_timeout()
            if self.phase is SurfacePhase.DIALOG and fc.t_s >= self._next_print:
                self._next_print = fc.t_s + max(self.arg("printout_cycle_time", 60.0), fc.cycle_s)
                fc.surface_dialog(self, max(self._hold_until - fc.t_s, 0.0), again=True)
            return
        # FINAL_GPS
        if fc.fix_since(self._t_phase + 1e-9) or fc.t_s - self._t_phase >= gps_wait:
            self.times["final_fix"] = fc.t_s
            fc.vars.set("x_surface_final_gps_is_valid", 1.0 if fc.fix_since(self._t_phase + 1e-9) else 0.0)
            self._done()

    def extend(self, seconds: float) -> None:
        """``callback N``: stay at the surface ``seconds`` longer before the dialog times out."""
        self._hold_until = max(self._hold_until, self.fc.t_s) + seconds

    def dialog_timeout(self) -> None:
        end = int(self.arg("end_action", 1))
        if end in (0, 5):
            self.fc.quit_mission(f"{self.label} end_action {end}: quit")
        else:
            self.resume()

    def resume(self) -> None:
        """Leave the dialog (timeout, ^R, drifted far enough): the final fix, then dive."""
        if self.phase is not SurfacePhase.DIALOG:
            return
        self.fc.log_event("surface", f"{self.label} resume")
        self._to(SurfacePhase.FINAL_GPS, "dialog_end")
        self.fc.dialog_over(self)

    def _done(self) -> None:
        if int(self.arg("end_action", 1)) == 4:
            self.set_state(State.COMPLETE)  # wait for ^C once
        else:
            self.set_state(State.WAITING)
        self.fc.resumed_from_surface(self)


class _Leg:
    """Shared by yo, dive_to and climb_to: one half-cycle towards a depth or altitude target."""

    def __init__(self, b: Behavior, prefix: str, diving: bool) -> None:
        self.b, self.p, self.diving = b, prefix, diving
        self.t0 = b.fc.t_s
        self.t_slow = b.fc.t_s

    def request(self, cmd: Commands) -> None:
        b, p = self.b, self.p
        default_pump = -1000.0 if self.diving else 1000.0
        pump = b.arg(f"{p}bpump_value", default_pump) if int(b.arg(f"{p}use_bpump", 2)) in (2, 3) else default_pump
        pitch = _pitch_request(b.arg(f"{p}use_pitch", 3), b.arg(f"{p}pitch_value", -0.4528 if self.diving else 0.4528))
        thr = b.arg(f"{p}thruster_value", 0.0) if int(b.arg(f"{p}use_thruster", 0)) > 0 else None
        cmd.want(b.label, bpump=pump, pitch=pitch, thruster=thr)

    def done(self) -> bool:
        b, p, fc = self.b, self.p, self.b.fc
        depth = fc.vars.get("m_depth", 0.0)
        alt = fc.vars.get("m_altitude", math.nan)
        tgt_d = b.arg(f"{p}target_depth", 1e9 if self.diving else -1e9)
        tgt_a = b.arg(f"{p}target_altitude", -1.0)
        if abs(fc.depth_rate) >= fc.vars.get("u_hover_rate", 0.05):
            self.t_slow = fc.t_s
        hover = b.arg(f"{p}stop_when_hover_for", -1.0)
        if hover > 0 and fc.t_s - self.t_slow > hover and fc.t_s - self.t0 > hover:
            return True
        if self.diving:
            return depth >= tgt_d or (tgt_a > 0 and not math.isnan(alt) and alt <= tgt_a)
        return depth <= tgt_d or (tgt_a > 0 and not math.isnan(alt) and alt >= tgt_a)


class Yo(Behavior):
    """Alternate dive_to and climb_to half cycles (d_/c_ prefixed arguments); num_half_cycles_to_do
    (-1 for ever), then end_action (0 quit, 2 resume). The first half dives unless already below the
    dive target."""

    name = "yo"
    default_start = 2

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        super().__init__(spec, index, fc)
        self.halves = 0
        self.leg: _Leg | None = None

    def on_activate(self) -> None:
        self.halves = 0
        deep = self.fc.vars.get("m_depth", 0.0) >= self.arg("d_target_depth", 1e9)
        self.leg = _Leg(self, "c_" if deep else "d_", not deep)

    def act(self, cmd: Commands) -> None:
        leg = self.leg
        assert leg is not None
        if self.fc.surfacing():
            return  # a surface behaviour above has the glider: the yo holds its place until it resumes
        if leg.done():
            self.halves += 1
            self.fc.inflection(self, leg.diving)
            n = int(self.arg("num_half_cycles_to_do", -1))
            if 0 <= n <= self.halves:
                self.finish()
                return
            leg = self.leg = _Leg(self, "c_" if leg.diving else "d_", not leg.diving)
        leg.request(cmd)

    def after_surfacing(self) -> None:
        if self.state is State.ACTIVE:
            self.set_state(State.WAITING)


class DiveTo(Behavior):
    """One dive to target_depth / target_altitude (use_pitch, pitch_value, use_bpump, bpump_value)."""

    name = "dive_to"
    default_start = 2
    diving = True

    def on_activate(self) -> None:
        self.leg = _Leg(self, "", self.diving)

    def act(self, cmd: Commands) -> None:
        if self.leg.done():
            self.fc.inflection(self, self.diving)
            self.finish()
            return
        self.leg.request(cmd)


class ClimbTo(DiveTo):
    name = "climb_to"
    diving = False


class GotoList(Behavior):
    """Fly to each waypoint of the list in turn (``.ma`` waypoints lon/lat DDMM, or inline
    wpt_units_N/wpt_x_N/wpt_y_N: units 0 LMC metres x east y north, 1 UTM, 2 DDMM), num_legs_to_run (-1
    loop, -2 once through, N legs), initial_wpt (N, -1 the one after the last achieved, -2 the closest).

    A leg ends on list_stop_when (masterdata's choices 1, 2, 5, 7, 15; any code of the table is read as
    stop_when reads it): 7 within list_when_wpt_dist, 15 further than list_when_wpt_dist, 8 (hit) within
    list_when_wpt_dist or past the line through the waypoint square to the leg, 5 never, 1/2/... the
    stack conditions. primary_wpt 1 makes the last waypoint the primary one (m_dist_to_primary_wpt,
    start_when 17/18 elsewhere) whose leg ends on primary_stop_when (default 15) / primary_when_wpt_dist."""

    name = "goto_list"

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        super().__init__(spec, index, fc)
        if spec.waypoints:
            self.wpts = [(ddmm_to_deg(y), ddmm_to_deg(x)) for x, y in spec.waypoints]
        else:
            n = int(spec.get("num_waypoints", 0))
            self.wpts = []
            for k in range(n):
                if f"wpt_x_{k}" not in spec.args:
                    break
                self.wpts.append(fc.waypoint(int(spec.get(f"wpt_units_{k}", 0)), spec.get(f"wpt_x_{k}", 0.0),
                                             spec.get(f"wpt_y_{k}", 0.0), spec.where,
                                             utm_zd=spec.get("utm_zd", math.nan), utm_zc=spec.get("utm_zc", math.nan)))
        if not self.wpts:
            raise MissionError(f"{spec.where}: goto_list has no waypoints")
        self.list_stop = self._leg_when("list_stop_when", 7)
        self.primary = bool(spec.get("primary_wpt", 0))
        self.primary_stop = self._leg_when("primary_stop_when", 15) if self.primary else self.list_stop
        self.current = -1
        self.legs_done = 0
        self._leg_from: tuple[float, float] | None = None

    def _leg_when(self, key: str, default: int) -> When:
        code = int(self.spec.get(key, default))
        w = self.fc.when_table.get(code)
        if w is None or code == 0:
            a = self.spec.args.get(key)
            raise MissionError(f"{a.where if a else self.spec.where}: goto_list {key} {code} is not a stop "
                               f"condition of the {self.fc.firmware!r} table")
        return w

    def _leg_done(self, dist: float) -> bool:
        last = self.current == len(self.wpts) - 1
        w, lim = ((self.primary_stop, self.arg("primary_when_wpt_dist", 10.0)) if self.primary and last
                  else (self.list_stop, self.arg("list_when_wpt_dist", 10.0)))
        if w is When.WHEN_WPT_DIST:
            return dist < lim
        if w is When.WPT_EXCEEDS_DIST:
            return dist > lim
        if w is When.WHEN_HIT_WAYPOINT:
            return dist < lim or self._passed()
        if w is When.NEVER:
            return False
        return self.condition(w)

    def _passed(self) -> bool:
        """Past the line through the waypoint square to the leg (from where the leg began)."""
        if self._leg_from is None:
            return False
        lat, lon = self.wpts[self.current]
        an, ae = self.fc.ne_between(self._leg_from, (lat, lon))
        gn, ge = self.fc.ne_between(self._leg_from, (self.fc.lat, self.fc.lon))
        leg2 = an * an + ae * ae
        return leg2 > 0 and (gn * an + ge * ae) / leg2 > 1.0

    def _begin_leg(self) -> None:
        self._leg_from = (self.fc.lat, self.fc.lon)

    def on_activate(self) -> None:
        init = int(self.arg("initial_wpt", -2))
        if init >= 0:
            self.current = init % len(self.wpts)
        elif init == -1:
            self.current = (self.fc.last_wpt_achieved.get(self.label, -1) + 1) % len(self.wpts)
        else:
            d = [self.fc.distance_to(*w) for w in self.wpts]
            self.current = d.index(min(d))
        self._begin_leg()
        if self.primary:
            self.fc.primary_wpt = self.wpts[-1]
            self.fc.vars.set("m_dist_to_primary_wpt", self.fc.distance_to(*self.wpts[-1]))

    def act(self, cmd: Commands) -> None:
        lat, lon = self.wpts[self.current]
        dist = self.fc.distance_to(lat, lon)
        self.fc.set_waypoint(lat, lon, dist)
        if self._leg_done(dist):
            self.fc.waypoint_reached(self, self.current)
            self.fc.last_wpt_achieved[self.label] = self.current
            self.legs_done += 1
            n = int(self.arg("num_legs_to_run", -1))
            last = self.current == len(self.wpts) - 1
            if (n == -2 and last) or (n > 0 and self.legs_done >= n):
                self.finish()
                return
            self.current = (self.current + 1) % len(self.wpts)
            self._begin_leg()
            lat, lon = self.wpts[self.current]
            self.fc.set_waypoint(lat, lon, self.fc.distance_to(lat, lon))
        cmd.want(self.label, heading=("wpt", lat, lon))

    def finish(self) -> None:
        self.set_state(State.COMPLETE)


class GotoWpt(Behavior):
    """One waypoint, re-read each cycle (wpt_units 0 LMC m, 1 UTM (utm_zd/utm_zc), 2 DDMM; wpt_x/wpt_y may be
    ``1000000+k`` references, so a backseat moves it); completes within when_wpt_dist (stop_when 7)."""

    name = "goto_wpt"

    def act(self, cmd: Commands) -> None:
        lat, lon = self.fc.waypoint(int(self.arg("wpt_units", 0)), self.arg("wpt_x", 0.0), self.arg("wpt_y", 0.0),
                                    self.spec.where, utm_zd=self.arg("utm_zd"), utm_zc=self.arg("utm_zc"))
        dist = self.fc.distance_to(lat, lon)
        self.fc.set_waypoint(lat, lon, dist)
        if self.stop_when is When.WHEN_WPT_DIST and dist <= self.arg("when_wpt_dist", 10.0):
            self.fc.waypoint_reached(self, 0)
            self.finish()
            return
        cmd.want(self.label, heading=("wpt", lat, lon))


class SetHeading(Behavior):
    """use_heading (masterdata's set_heading; spiral.mi's own comment block): 1 HM_HEADING hold
    heading_value (rad true); 2 HM_ROLL hold the roll c_roll = heading_value (rad, > 0 bank right);
    3 HM_BATTROLL the roll battery at heading_value (rad, > 0 starboard wing down); 4 HM_FIN hold the fin
    at heading_value (rad, > 0 turns to starboard); 5 HM_CURRENT heading = heading_value + the direction
    the water flows to (m_water_vx/vy). This glider has no roll battery: 2 and 3 roll it with the fin
    (:meth:`Interpreter._roll_by_fin`), 3 through the roll the battery would give at equilibrium
    (:attr:`SlocumConfig.battroll_roll_ratio`). stop_when 6 after when_secs."""

    name = "set_heading"
    default_stop = 5

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        super().__init__(spec, index, fc)
        self.mode = int(spec.get("use_heading", 1))
        if self.mode not in (1, 2, 3, 4, 5):
            a = spec.args.get("use_heading")
            raise MissionError(f"{a.where if a else spec.where}: set_heading use_heading {self.mode}: expected "
                               "1 heading, 2 roll, 3 battroll, 4 fin or 5 relative to the current")

    def act(self, cmd: Commands) -> None:
        v = self.arg("heading_value", 0.0)
        fc = self.fc
        if self.mode == 1:
            cmd.want(self.label, heading=("heading", v, 0.0))
        elif self.mode == 2:
            cmd.want(self.label, heading=("roll", v, 0.0))
        elif self.mode == 3:
            fc.vars.set("c_battroll", v)
            roll = math.atan(fc.config.battroll_roll_ratio * math.sin(v))
            cmd.want(self.label, heading=("roll", roll, 0.0))
        elif self.mode == 4:
            cmd.want(self.label, heading=("fin", v, 0.0))
        else:
            vx, vy = fc.vars.get("m_water_vx", 0.0), fc.vars.get("m_water_vy", 0.0)
            water = math.atan2(vx, vy) if math.isfinite(vx + vy) and (vx or vy) else 0.0
            fc.vars.set("m_water_vel_dir", water % (2 * math.pi))
            cmd.want(self.label, heading=("heading", v + water, 0.0))


class PrepareToDive(Behavior):
    """At the start: GPS on, keep the stack busy until a fix or wait_time; then complete (once)."""

    name = "prepare_to_dive"

    def act(self, cmd: Commands) -> None:
        fc = self.fc
        cmd.keep_busy = True
        cmd.want(self.label, bpump=1000.0, pitch=("battpos", fc.config.surface_battpos_in), heading=("fin", 0.0, 0.0))
        if fc.fix_since(self.t_active) or fc.t_s - self.t_active >= self.arg("wait_time", 720.0):
            self.set_state(State.COMPLETE)


class NopCmds(Behavior):
    """Commands the actuators to "ignore" (nop_pitch, nop_bpump, nop_heading): keeps the stack busy."""

    name = "nop_cmds"

    def act(self, cmd: Commands) -> None:
        cmd.keep_busy = True
        cmd.want(self.label,
                 pitch=("nop", 0.0) if self.arg("nop_pitch", 0) else None,
                 bpump=math.nan if self.arg("nop_bpump", 0) else None,
                 heading=("nop", 0.0, 0.0) if self.arg("nop_heading", 0) else None)


class Sample(Behavior):
    """Switch one science sensor (sensor_type) on in the states of state_to_sample (1 diving,
    2 hovering, 4 climbing, 8 surface); every switch is logged (:attr:`Interpreter.science_log`)."""

    name = "sample"

    def __init__(self, spec: BehaviorSpec, index: int, fc: Interpreter) -> None:
        super().__init__(spec, index, fc)
        self.on = False

    def act(self, cmd: Commands) -> None:
        mask = int(self.arg("state_to_sample", 1))
        on = bool(mask & self.fc.flight_state_bit()) and self.arg("intersample_time", 0.0) >= 0
        d = self.fc.vars.get("m_depth", 0.0)
        on = on and self.arg("min_depth", -5.0) <= d <= self.arg("max_depth", 2000.0)
        if on != self.on:
            self.on = on
            self.fc.science(int(self.arg("sensor_type", 0)), on)


class SensorsIn(Behavior):
    """Sets the sensor sampling rates (c_*_time, c_*_on): written to the variable store once."""

    name = "sensors_in"

    def on_activate(self) -> None:
        for k, a in self.spec.args.items():
            if k.startswith(("c_", "u_")):
                self.fc.vars.set(k, a.value)

    def act(self, cmd: Commands) -> None:
        self.set_state(State.COMPLETE)


class Inert(Behavior):
    """Behaviours with no effect on flight here (pinger_on): parsed, active, logged."""

    name = "pinger_on"


BEHAVIORS: dict[str, type[Behavior]] = {
    c.name: c for c in (Abend, Surface, Yo, DiveTo, ClimbTo, GotoList, GotoWpt, SetHeading, PrepareToDive,
                        NopCmds, Sample, SensorsIn, Inert)
}


def make_behavior(spec: BehaviorSpec, index: int, fc: Interpreter) -> Behavior:
    cls = BEHAVIORS.get(spec.name)
    if cls is None:
        raise MissionError(f"{spec.where}: behavior {spec.name!r} is not implemented "
                           f"(implemented: {', '.join(sorted(BEHAVIORS))})")
    return cls(spec, index, fc)
