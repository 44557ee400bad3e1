"""The loopback flight computer in-process: its mission logic driven by the sensor samples, no bytes.

:class:`InProcessLoopback` is a :class:`~hil_bridge.run.peer.FlightComputer` peer of the run loop
(link kind ``loopback-inprocess``, flight-computer profile ``loopback-inprocess``): the same
:class:`~hil_bridge.loopback.controller.Controller` that :mod:`hil_bridge.loopback.process` runs
behind ptys, fed with what that process would have decoded from the instrument bytes, taken straight
from the samples:

* GPS: a fix with ``fix_quality > 0`` gives ``nav.gps`` (lat, lon);
* DVL: attitude (heading, pitch, roll), the bottom-track velocity over ground (earth frame; the
  wire's PD0 carries the bottom moving past the DVL and the process negates it back), and the
  altitude from the beam ranges x cos 30 deg when the rig has no altimeter;
* altimeter: the range when valid; pressure: the depth when the instrument's format carries one
  (found at open by encoding a probe sample with the instrument's own codec and parsing it back),
  else the pressure / 1.0053 dbar per m, as the process does with what it decodes.

Once per control cycle (on the loop's ``on_cycle``, where the wire link sends ``$HBTIM``) it runs
``Controller.update`` at the tick's millisecond time and maps the setpoints through the profile's
field mapping exactly as the wire does: to link units rounded to 3 decimals (what the process
writes in ``$HBACT``), back to setpoints and clamped to the mapping's limits. So the decisions differ
from the wire run's only by what the instrument formats round (NMEA positions to 1e-5 minute or
so, PD0 velocities to mm/s, attitude to 0.01 deg, depth to the format's resolution): see
tests/hil_bridge/loopback/test_inprocess.py for how far apart the two runs come.

It answers every cycle synchronously, so nothing holds the loop in lockstep; it ends the run when the
mission is done, and its summary scores the mission against the truth as the loopback supervisor
does (``mission``, ``dead_reckoning_error_m``) plus the controller's own record (``fc``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar

from hil_bridge.errors import ConfigError
from hil_bridge.loopback.controller import Controller, Nav, Phase
from hil_bridge.mission import Mission
from hil_bridge.run.peer import CycleState, Delivered, FlightComputer, RunContext
from sim_core.samples import AltimeterSample, DvlSample, GpsSample, PressureSample
from sim_core.vehicles.base import ActuatorSetpoints

if TYPE_CHECKING:
    from hil_bridge.links.profile import FlightComputerProfile
    from hil_bridge.rig import FlightComputerSpec, Rig
    from hil_bridge.run.registry import RunSpec

__all__ = ["InProcessLoopback", "make_link"]

NS = 1_000_000_000
_DVL_BEAM_COS = math.cos(math.radians(30.0))


class InProcessLoopback(FlightComputer):
    """The loopback controller as an in-process flight computer (see the module docstring)."""

    kind: ClassVar[str] = "flight_computer"

    def __init__(self, rig: Rig, mission: Mission, profile: FlightComputerProfile, initial: ActuatorSetpoints) -> None:
        super().__init__("flight_computer")
        self.rig = rig
        self.mission = mission
        self.profile = profile
        self.kinds = {s.name: s.profile.sensor_kind for s in rig.instruments}
        self.subscriptions = frozenset(("glider", name) for name, k in self.kinds.items()
                                       if k in ("gps", "dvl", "altimeter", "pressure"))
        self._has_altimeter = "altimeter" in self.kinds.values()
        self._wire_depth = {s.name: _format_carries_depth(s) for s in rig.instruments
                            if s.profile.sensor_kind == "pressure"}
        self.nav = Nav()
        self.controller: Controller | None = None
        self._sp = initial
        self._acked: int | None = None
        self.ticks = 0
        self.messages: dict[str, int] = dict.fromkeys(self.kinds, 0)
        self._t: list[float] = []
        self._ne: list[tuple[float, float]] = []

    # ---- FlightComputer
    @property
    def setpoints(self) -> ActuatorSetpoints:
        return self._sp

    @property
    def acked_ns(self) -> int | None:
        return self._acked

    # ---- Peer
    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.controller = Controller(self.mission, ctx.frame.lat0_deg, ctx.frame.lon0_deg)

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        nav = self.nav
        for d in items:
            s = d.sample
            self.messages[d.sensor] = self.messages.get(d.sensor, 0) + 1
            if isinstance(s, GpsSample):
                if s.fix_quality > 0 and math.isfinite(s.lat_deg):
                    nav.gps = (s.lat_deg, s.lon_deg)
            elif isinstance(s, DvlSample):
                nav.heading_rad = math.radians(s.heading_deg)
                nav.pitch_rad = math.radians(s.pitch_deg)
                nav.roll_rad = math.radians(s.roll_deg)
                ve, vn = s.bt_vel_earth[0], s.bt_vel_earth[1]
                nav.bottom_vel_ne = (vn, ve) if math.isfinite(ve) and math.isfinite(vn) else None
                ranges = [r for r in s.beam_ranges_m if math.isfinite(r)]
                if ranges and not self._has_altimeter:
                    nav.altitude_m = min(ranges) * _DVL_BEAM_COS
            elif isinstance(s, AltimeterSample):
                nav.altitude_m = s.range_m if s.valid and math.isfinite(s.range_m) else math.nan
            elif isinstance(s, PressureSample):
                depth = s.depth_m if self._wire_depth.get(d.sensor, True) else math.nan
                if not math.isfinite(depth):
                    depth = s.pressure_dbar / 1.0053 if math.isfinite(s.pressure_dbar) else math.nan
                if math.isfinite(depth):
                    nav.depth_m = max(0.0, float(depth))

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        c = self.controller
        assert c is not None
        self._t.append(t_ns / NS)
        self._ne.append((float(state.eta[0]), float(state.eta[1])))
        if c.phase is Phase.DONE:
            return
        self.nav.t_s = (t_ns // 1_000_000) / 1000.0  # the tick's milliseconds, as on the wire
        sp = c.update(self.nav)
        self._sp = self._through_the_mapping(sp)
        self._acked = t_ns
        self.ticks += 1
        if c.phase.value == Phase.DONE.value and self.ended is None:  # (update moves the phase: mypy narrowed it)
            self.ended = "flight computer ended the mission (done)"

    def _through_the_mapping(self, sp: ActuatorSetpoints) -> ActuatorSetpoints:
        """What the wire makes of ``sp``: link units to 3 decimals ($HBACT), back, clamped to the limits."""
        new: dict[str, float] = {}
        for fm in self.profile.mapping:
            v = fm.to_setpoint(round(fm.to_link(getattr(sp, fm.setpoint)), 3))
            new[fm.setpoint] = min(max(v, fm.min), fm.max)
        return ActuatorSetpoints(**{**{"pump_cc": sp.pump_cc, "battery_m": sp.battery_m,
                                       "rudder_rad": sp.rudder_rad, "thruster": sp.thruster}, **new})

    # ---- score
    def _truth_ne(self, t_s: float) -> tuple[float, float]:
        if not self._t:
            return (math.nan, math.nan)
        k = min(bisect.bisect_left(self._t, t_s), len(self._t) - 1)
        return self._ne[k]

    def summary(self) -> dict[str, Any]:
        c, ctx = self.controller, self.ctx
        if c is None or ctx is None:
            return {}
        wps = self.mission.waypoints
        details = []
        for i, t in c.waypoints_reached:
            n, e = self._truth_ne(t)
            wn, we, _ = ctx.frame.ned_of(wps[i][0], wps[i][1], 0.0)
            miss = math.hypot(n - float(wn), e - float(we))
            details.append({"index": i, "t_s": t, "true_distance_m": round(miss, 2)})
        dr = []
        for t, lat, lon in c.dr_before_fix:
            n, e = self._truth_ne(t)
            fn, fe, _ = ctx.frame.ned_of(lat, lon, 0.0)
            dr.append(math.hypot(float(fn) - n, float(fe) - e))
        return {
            "streams": {name: {"messages_decoded": k, "decode_errors": 0} for name, k in self.messages.items()},
            "mission": {
                "waypoints_total": len(wps), "waypoints_reached": len(details), "waypoints": details,
                "surfacings": c.surfacings, "gps_fixes": c.gps_fixes_total, "done": c.phase is Phase.DONE,
            },
            "dead_reckoning_error_m": round(max(dr), 2) if dr else None,
            "fc": {"link": "loopback-inprocess", "ticks": self.ticks, "phase": c.phase.value,
                   "dead_reckoning_error_at_fix_m": list(c.dr_error_at_fix_m),
                   "surface_fix_times_s": [t for t, _, _ in c.dr_before_fix],
                   "dead_reckoning_true_error_at_fix_m": [round(x, 3) for x in dr],
                   "current_estimate_ne_m_s": list(c.current_ne)},
        }


def _format_carries_depth(spec: Any) -> bool:
    """Whether the instrument's wire format gives the flight computer a depth (else it has a pressure)."""
    from hil_bridge.codecs.registry import default_registry

    try:
        prof = spec.profile
        codec = default_registry().get(prof.protocol)
        probe = PressureSample(t_ns=0, pressure_dbar=10.0, depth_m=9.9, temperature_c=10.0)
        parser = codec.make_parser(prof.options)
        for m in prof.messages:
            for msg in parser.feed(codec.encoders[m.name](probe, prof.options)):
                d = getattr(msg, "depth_m", None)
                if d is not None and math.isfinite(d):
                    return True
    except Exception:  # a format we cannot probe: take the depth the sample carries
        return True
    return False


IN_PROCESS = True
"""This flight computer runs inside the bridge (no flight software outside waits for the glider)."""


def make_link(spec: RunSpec, fc: FlightComputerSpec) -> FlightComputer:
    """The in-process loopback flight computer of a run (the rig's [mission] is its mission)."""
    from hil_bridge.run.build import initial_setpoints

    if spec.rig.mission is None:
        raise ConfigError(f"{spec.rig.source}: the loopback-inprocess flight computer needs a [mission] table")
    return InProcessLoopback(spec.rig, spec.rig.mission, fc.profile, initial_setpoints(spec))


def inprocess_rig(rig: Rig) -> Rig:
    """``rig`` with its flight computer replaced by the in-process loopback (same mission, same sensors)."""
    import dataclasses

    from hil_bridge.links.profile import load_flight_computer
    from hil_bridge.rig import FlightComputerSpec

    if rig.mission is None:
        raise ConfigError(f"{rig.source}: an in-process loopback run needs a [mission] table")
    prof = load_flight_computer("loopback-inprocess")
    return dataclasses.replace(rig, flight_computer=FlightComputerSpec(prof, "none", False))


def run_inprocess(rig: Rig, options: Any, *, summary_path: Any = None, progress: Any = None,
                  extra_peers: Sequence[Any] = (), ports: bool = False) -> dict[str, Any]:
    """Run ``rig`` with the in-process loopback flight computer; the summary.

    Without ``ports`` the instrument ports are left out (nothing reads them: the flight computer takes
    the samples), so a run is the world, this flight computer, the rig's other peers and ``extra_peers``.
    """
    from hil_bridge.instruments.port import InstrumentPort
    from hil_bridge.run.build import build_run
    from hil_bridge.run.loop import RunLoop

    built = build_run(inprocess_rig(rig), options)
    peers = [p for p in built.peers if ports or not isinstance(p, InstrumentPort)]
    peers.extend(extra_peers)
    duration = options.duration_s if options.duration_s is not None else rig.duration_s
    loop = RunLoop(built.source, peers, built.context, duration_s=duration,
                   lockstep_timeout_s=options.lockstep_timeout_s, summary_path=summary_path, progress=progress,
                   announce_wait=False, wall_clock=options.wall_clock, sleep=options.sleep)
    return loop.run()
