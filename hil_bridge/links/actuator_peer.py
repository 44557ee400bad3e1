"""The actuator line protocol and the DBC frames as a flight-computer peer of the run loop.

Per control cycle the peer sends the tick (``$HBTIM``, or the ``BridgeTime`` frame), preceded on the
line protocol by ``$HBSYN`` (the bytes every instrument port got so far); it reads the commands,
acknowledges them, keeps the setpoints and the watchdog (:class:`~hil_bridge.links.actuators.ActuatorInput`),
and holds the loop in lockstep until the command for the cycle has arrived, and in max mode while the
flight computer trails by more than :data:`MAX_LAG_CYCLES`. At the end of the run it sends ``$HBEND``
(CAN: a ``BridgeTime`` frame with mode 4); a flight computer's own ``$HBEND`` ends the run.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any, ClassVar

from hil_bridge.links.actuator_link import ActuatorLink, LineActuatorLink, make_actuator_link
from hil_bridge.links.actuators import WatchdogEvent
from hil_bridge.run.peer import CycleState, FlightComputer, Hold, RunContext
from hil_bridge.timing import Mode
from sim_core.vehicles.base import ActuatorSetpoints

if TYPE_CHECKING:
    from hil_bridge.rig import FlightComputerSpec
    from hil_bridge.run.registry import RunSpec

__all__ = ["MAX_LAG_CYCLES", "ActuatorLinkPeer", "describe_watchdog", "make_link"]

NS = 1_000_000_000
MAX_LAG_CYCLES = 2
"""In max mode, the flight computer's commands may trail the simulation by at most this many cycles."""
PORT_NAME = "flight_computer"


def describe_watchdog(ev: WatchdogEvent) -> str:
    """The watchdog event as a sentence for the operator."""
    sp = ev.setpoints
    return (f"watchdog: no valid command for {ev.silent_ns / NS:.0f} s at t={ev.t_ns / NS:.0f} s: "
            f"failsafe {ev.failsafe.value} (pump {sp.pump_cc:+.0f} cc, battery {sp.battery_m * 1000:+.1f} mm, "
            f"rudder {sp.rudder_rad:+.2f} rad, thruster {sp.thruster:+.2f})")


class ActuatorLinkPeer(FlightComputer):
    """A line-protocol or CAN flight computer (see the module docstring)."""

    kind: ClassVar[str] = "flight_computer"

    def __init__(self, fc: FlightComputerSpec, *, wait_for_first_message: bool, initial: ActuatorSetpoints) -> None:
        super().__init__(PORT_NAME)
        self.fc = fc
        self.wait = wait_for_first_message
        self.initial = initial
        self.link: ActuatorLink | None = None
        self.watchdog_events: list[dict[str, Any]] = []
        self.unresponsive = False
        self.lag_waits = 0

    @property
    def actuator_link(self) -> ActuatorLink:
        if self.link is None:
            raise RuntimeError("flight-computer link not open")
        return self.link

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        transport = ctx.open_port(PORT_NAME, self.fc.port)
        self.link = make_actuator_link(transport, self.fc.profile, ctx.mode, initial=self.initial, t0_ns=ctx.t0_ns)

    def ready(self) -> bool:
        link = self.actuator_link
        link.service(self.context.t0_ns)
        return not self.wait or link.heard

    @property
    def setpoints(self) -> ActuatorSetpoints:
        return self.actuator_link.setpoints

    @property
    def acked_ns(self) -> int | None:
        return self.actuator_link.acked_ns

    def service(self, t_ns: int) -> None:
        link = self.actuator_link
        link.transport.pump()
        link.service(t_ns)
        if link.end_request is not None and self.ended is None:
            self.ended = f"flight computer ended the mission ({link.end_request.reason})"

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        link = self.actuator_link
        if isinstance(link, LineActuatorLink):
            ctx = self.context
            counts = tuple((name, t.delivered()) for name, t in ctx.ports.items() if name != PORT_NAME)
            link.send_sync(t_ns, counts)
        link.send_tick(t_ns)

    def holds(self, t_ns: int) -> Hold | None:
        ctx = self.context
        acked = self.acked_ns
        if ctx.mode is Mode.LOCKSTEP:
            if acked is None or acked < t_ns:
                return Hold("lockstep", f"no actuator command for the control cycle at t={t_ns / NS:.3f} s")
            return None
        if ctx.mode is Mode.MAX:
            want = t_ns - MAX_LAG_CYCLES * ctx.period_ns
            if want <= ctx.t0_ns or (acked is not None and acked >= want):
                self.unresponsive = False
                return None
            if not self.unresponsive:
                return Hold("lag", f"the flight computer trails by more than {MAX_LAG_CYCLES} cycles")
        return None

    def release(self, hold: Hold) -> None:
        if hold.kind == "lag":
            self.lag_waits += 1
            self.unresponsive = True
            self.context.log(f"t={self.context.sim_clock() / NS:.0f} s: the flight computer stopped answering; "
                             "flying on without it")

    def check_watchdog(self, t_ns: int) -> str | None:
        ev = self.actuator_link.check_watchdog(t_ns)
        if ev is None:
            return None
        self.watchdog_events.append({"t_s": t_ns / NS, "t_ns": ev.t_ns, "silent_ns": ev.silent_ns,
                                     "failsafe": ev.failsafe.value, "setpoints": {
                                         "pump_cc": ev.setpoints.pump_cc, "battery_m": ev.setpoints.battery_m,
                                         "rudder_rad": ev.setpoints.rudder_rad, "thruster": ev.setpoints.thruster}})
        return describe_watchdog(ev)

    def waitables(self) -> list[int]:
        fd = self.actuator_link.transport.fileno()
        return [fd] if fd is not None else []

    def on_end(self, t_ns: int, reason: str) -> None:
        if self.link is not None and self.link.transport.is_open:
            word = re.sub(r"[^A-Za-z0-9_.\- ]", "", reason)[:40].strip() or "end"
            self.link.send_end(t_ns, word)
            self.link.transport.pump()

    def summary(self) -> dict[str, Any]:
        link = self.actuator_link
        out: dict[str, Any] = {"actuator_commands": dict(link.input.counts.as_dict()),
                               "watchdog_events": self.watchdog_events, "lag_waits": self.lag_waits}
        if link.hello is not None:
            out["flight_computer"] = {"name": link.hello.name, "version": link.hello.version,
                                      "lockstep": link.hello.lockstep}
        return out

    def close(self) -> None:
        if self.link is not None:
            self.link.transport.close()


def make_link(spec: RunSpec, fc: FlightComputerSpec) -> FlightComputer:
    """The line or CAN link of ``fc`` (its profile's ``link``)."""
    from hil_bridge.run.build import initial_setpoints

    wait = fc.loopback or spec.options.wait_for_fc
    return ActuatorLinkPeer(fc, wait_for_first_message=wait, initial=initial_setpoints(spec))
