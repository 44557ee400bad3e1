"""The bridge side of an actuator link: a transport, its codec and an :class:`ActuatorInput`, together.

The run loop makes one with :func:`make_actuator_link` and calls, every block::

    link.send_tick(t_sim_ns)          # at each control-cycle boundary: time to the flight computer
    verdicts = link.service(t_sim_ns) # read, decode, check, apply; acks back (line protocol)
    vehicle.set_setpoints(link.setpoints)
    link.check_watchdog(t_sim_ns)     # failsafe when commands stop

In lockstep, ``pacer = attach_lockstep(link)`` builds the :class:`~hil_bridge.timing.LockstepPacer`
that waits on this link: every accepted command that names a cycle is reported to it, and its
poll callback services the link.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import Counter
from typing import Any

from hil_bridge.errors import ConfigError, DecodeError
from hil_bridge.links.actuators import ActuatorInput, Verdict, WatchdogEvent
from hil_bridge.links.can_actuators import CanActuatorCodec
from hil_bridge.links.line_protocol import (
    ActuatorCommand,
    CommandAck,
    EndOfRun,
    Hello,
    LineProtocolParser,
    PortSync,
    TimeTick,
    encode,
)
from hil_bridge.links.profile import FlightComputerProfile, LinkKind
from hil_bridge.timing import LockstepPacer, Mode
from hil_bridge.transports.base import Transport
from hil_bridge.transports.can_bus import CanFrame
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = [
    "MODE_LETTERS",
    "ActuatorLink",
    "CanActuatorLink",
    "LineActuatorLink",
    "attach_lockstep",
    "make_actuator_link",
]

MODE_LETTERS = {Mode.REALTIME: "R", Mode.SPEED: "S", Mode.MAX: "M", Mode.LOCKSTEP: "L"}
NS_PER_MS = 1_000_000


class ActuatorLink(ABC):
    """Link-independent part: the actuator input, the lockstep hook, the summary."""

    def __init__(self, transport: Transport[Any], profile: FlightComputerProfile, mode: Mode, *,
                 pacer: LockstepPacer | None = None, initial: ActuatorSetpoints | None = None,
                 t0_ns: int = 0) -> None:
        self.transport = transport
        self.profile = profile
        self.mode = mode
        self.pacer = pacer
        self.input = ActuatorInput(profile, initial, t0_ns)
        self.hello: Hello | None = None
        self.acked_ns: int | None = None
        """The latest control-cycle time a command answered (whatever became of its values)."""
        self.heard = False
        """Whether a valid message (hello or command) has arrived yet."""
        self.end_request: EndOfRun | None = None
        """The flight computer's ``$HBEND``, once it has ended its mission."""

    @property
    def setpoints(self) -> ActuatorSetpoints:
        return self.input.setpoints

    @abstractmethod
    def send_tick(self, t_sim_ns: int) -> bool:
        """Tell the flight computer the simulation time (once per control cycle); whether it was sent."""

    @abstractmethod
    def service(self, t_sim_ns: int) -> list[Verdict]:
        """Read and apply every waiting command (never raises on bad input)."""

    def check_watchdog(self, t_sim_ns: int) -> WatchdogEvent | None:
        return self.input.check(t_sim_ns)

    def poll(self, timeout_s: float, t_sim_ns: int) -> None:
        """Wait up to ``timeout_s`` for input, then service it (the lockstep pacer's poll callback)."""
        import select

        fd = self.transport.fileno()
        self.transport.pump()
        if fd is not None:
            select.select([fd], [], [], timeout_s)
        self.transport.pump()
        self.service(t_sim_ns)

    def _handle(self, cmd: ActuatorCommand, t_sim_ns: int) -> Verdict:
        v = self.input.apply(cmd, t_sim_ns)
        self.heard = True
        if cmd.t_ms is not None:
            # the flight computer answered this cycle, even if its values were rejected: lockstep
            # moves on (with the previous setpoints) rather than stalling into a timeout
            t = cmd.t_ms * NS_PER_MS
            if self.acked_ns is None or t > self.acked_ns:
                self.acked_ns = t
            if self.pacer is not None:
                self.pacer.command_received(t)
        return v

    def send_end(self, t_sim_ns: int, reason: str) -> bool:
        """Tell the flight computer the run is over (where the link can say so); whether it was sent."""
        return False

    def summary(self) -> dict[str, object]:
        return {**self.input.summary(), "link": self.transport.status()}


class LineActuatorLink(ActuatorLink):
    """The checksummed ASCII line protocol on a byte transport (pty, serial, tcp, udp)."""

    def __init__(self, *args: Any, ack: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.parser = LineProtocolParser()
        self.ack = ack
        self._errors_seen: Counter[str] = Counter()

    def send_tick(self, t_sim_ns: int) -> bool:
        self.transport.pump()  # notice a peer that has just opened the port
        return self.transport.send(encode(TimeTick(t_sim_ns // NS_PER_MS, MODE_LETTERS[self.mode])))

    def send_sync(self, t_sim_ns: int, counts: tuple[tuple[str, int], ...]) -> bool:
        """``$HBSYN``: the bytes each instrument port got so far, before the tick at ``t_sim_ns``."""
        return self.transport.send(encode(PortSync(t_sim_ns // NS_PER_MS, counts)))

    def send_end(self, t_sim_ns: int, reason: str) -> bool:
        return self.transport.send(encode(EndOfRun(t_sim_ns // NS_PER_MS, reason)))

    def service(self, t_sim_ns: int) -> list[Verdict]:
        out: list[Verdict] = []
        while (data := self.transport.recv()) is not None:
            for msg in self.parser.feed(data):
                if isinstance(msg, ActuatorCommand):
                    v = self._handle(msg, t_sim_ns)
                    out.append(v)
                    if self.ack:
                        self.transport.send(encode(CommandAck(msg.seq, v.status)))
                elif isinstance(msg, Hello):
                    self.hello = msg
                    self.heard = True
                elif isinstance(msg, EndOfRun):
                    self.end_request = msg
                    self.heard = True
                else:  # a bridge-to-FC sentence coming back: not a command
                    self.input.reject(f"unexpected {type(msg).__name__}")
            # lines the parser threw away (checksum, NaN, garbage fields) were commands we could not use
            errors = self.parser.stats.errors
            if errors != self._errors_seen:
                for reason, n in (errors - self._errors_seen).items():
                    for _ in range(n):
                        self.input.reject(reason)
                self._errors_seen = Counter(errors)
        return out


class CanActuatorLink(ActuatorLink):
    """DBC-described frames on a CAN transport."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        assert self.profile.can is not None
        self.codec = CanActuatorCodec(self.profile.can)

    def send_tick(self, t_sim_ns: int) -> bool:
        self.transport.pump()
        frame = self.codec.encode_tick(t_sim_ns // NS_PER_MS, MODE_LETTERS[self.mode])
        return self.transport.send(frame)

    def send_end(self, t_sim_ns: int, reason: str) -> bool:
        """The ``BridgeEnd`` frame (CAN's ``$HBEND``) where the DBC defines it."""
        frame = self.codec.encode_end(t_sim_ns // NS_PER_MS, reason)
        return frame is not None and self.transport.send(frame)

    def service(self, t_sim_ns: int) -> list[Verdict]:
        out: list[Verdict] = []
        while (frame := self.transport.recv()) is not None:
            if not isinstance(frame, CanFrame) or frame.can_id != self.codec.command_id:
                continue  # other traffic on the bus (instruments) is not ours to judge
            try:
                cmd = self.codec.decode_command(frame)
            except DecodeError as exc:
                self.input.reject(str(exc))
                continue
            out.append(self._handle(cmd, t_sim_ns))
        return out


def make_actuator_link(transport: Transport[Any], profile: FlightComputerProfile, mode: Mode, *,
                       pacer: LockstepPacer | None = None, initial: ActuatorSetpoints | None = None,
                       t0_ns: int = 0) -> ActuatorLink:
    """The link class the profile's ``link`` names, on ``transport``."""
    kinds: dict[LinkKind, type[ActuatorLink]] = {LinkKind.LINE: LineActuatorLink, LinkKind.CAN: CanActuatorLink}
    cls = kinds.get(profile.link)
    if cls is None:  # the autopilot links (px4, ardupilot_json) are peers of the run loop (hil_bridge/run)
        raise ConfigError(f"{profile.source}: link {profile.link.value!r} is a flight-computer peer of the run loop, "
                          f"not an actuator link of this runner")
    return cls(transport, profile, mode, pacer=pacer, initial=initial, t0_ns=t0_ns)


def attach_lockstep(link: ActuatorLink, *, timeout_s: float = 10.0) -> LockstepPacer:
    """A lockstep pacer on the profile's control period that services ``link`` while it waits.

    The link reports each accepted command's cycle to the pacer; the pacer's ``poll`` is the
    link's own :meth:`ActuatorLink.poll`. (Other transports are the run loop's to pump.)
    """
    pacer: LockstepPacer

    def poll(timeout: float) -> None:
        link.poll(timeout, pacer.t_sim_ns)

    pacer = LockstepPacer(link.profile.control_period_ns, poll, timeout_s=timeout_s)
    link.pacer = pacer
    return pacer
