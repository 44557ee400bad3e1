"""From flight-computer commands to actuator setpoints: checks, clamping, counting, and the watchdog.

:class:`ActuatorInput` is link-independent: the line protocol and the CAN link both hand it
:class:`~hil_bridge.links.line_protocol.ActuatorCommand` objects (link units), and report
malformed input they could not even decode with :meth:`ActuatorInput.reject`. Nothing here
raises on bad input: each command is accepted, clamped (counted) or rejected (counted, with its
reason), and the first few of each kind of problem are logged.

The watchdog runs on simulation time: :meth:`ActuatorInput.check` (called by the run loop every
block) applies the profile's failsafe once ``watchdog_timeout_s`` of simulation time has passed
since the last accepted command (or since the start, if none came), logs it and records a
:class:`WatchdogEvent`. The next accepted command hands control back (also logged).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass, field, replace

from hil_bridge.links.line_protocol import SEQ_MODULO, AckStatus, ActuatorCommand
from hil_bridge.links.profile import Failsafe, FlightComputerProfile, LinkKind, OutOfRange
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["ActuatorInput", "CommandCounts", "Verdict", "WatchdogEvent"]

log = logging.getLogger("hil_bridge.links")
_LOG_FIRST = 5  # problems logged at WARNING per reason; the rest at DEBUG (all counted)


@dataclass
class CommandCounts:
    """``received`` = accepted + rejected; ``clamped`` counts accepted commands with a value limited."""

    received: int = 0
    accepted: int = 0
    rejected: int = 0
    clamped: int = 0
    seq_gaps: int = 0
    reasons: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, object]:
        return {"received": self.received, "accepted": self.accepted, "rejected": self.rejected,
                "clamped": self.clamped, "seq_gaps": self.seq_gaps, "reasons": dict(self.reasons)}


@dataclass(frozen=True, slots=True)
class WatchdogEvent:
    """The failsafe fired at ``t_ns`` (simulation) after ``silent_ns`` without a valid command."""

    t_ns: int
    silent_ns: int
    failsafe: Failsafe
    setpoints: ActuatorSetpoints


@dataclass(frozen=True, slots=True)
class Verdict:
    """What :meth:`ActuatorInput.apply` made of one command (``reason`` for rejected or clamped ones)."""

    status: AckStatus
    setpoints: ActuatorSetpoints
    reason: str = ""


class ActuatorInput:
    """Turns commands into :class:`ActuatorSetpoints` under one flight-computer profile."""

    def __init__(self, profile: FlightComputerProfile, initial: ActuatorSetpoints | None = None,
                 t0_ns: int = 0) -> None:
        self.profile = profile
        self.setpoints = initial or ActuatorSetpoints()
        self.counts = CommandCounts()
        self.events: list[WatchdogEvent] = []
        self.failsafe_active = False
        self.last_valid_ns = t0_ns
        self.last_seq: int | None = None
        self.last_t_ms: int | None = None

    # ------------------------------------------------------------------ commands
    def reject(self, reason: str) -> None:
        """Count a command that could not be used (malformed, checksum, NaN, out of range...)."""
        self.counts.received += 1
        self.counts.rejected += 1
        self._note(reason)

    def apply(self, cmd: ActuatorCommand, t_sim_ns: int) -> Verdict:
        """Check, map and limit one command received at simulation time ``t_sim_ns``."""
        if self.last_seq is not None and cmd.seq == self.last_seq:
            self.reject("duplicate seq")
            return Verdict(AckStatus.REJECTED, self.setpoints, "duplicate seq")
        new: dict[str, float] = {}
        clamped: list[str] = []
        for m in self.profile.mapping:
            raw = getattr(cmd, m.field)
            if raw is None:
                continue
            if not math.isfinite(raw):
                reason = f"{m.field} not finite"
                self.reject(reason)
                return Verdict(AckStatus.REJECTED, self.setpoints, reason)
            v = m.to_setpoint(raw)
            if not m.min <= v <= m.max:
                if self.profile.out_of_range is OutOfRange.REJECT:
                    reason = f"{m.field} out of range"
                    self.reject(reason)
                    return Verdict(AckStatus.REJECTED, self.setpoints, reason)
                v = min(max(v, m.min), m.max)
                clamped.append(m.field)
            new[m.setpoint] = v
        c = self.counts
        c.received += 1
        c.accepted += 1
        # the line protocol counts to 2^32, the CAN frame's cycle counter to 2^8
        modulo = 256 if self.profile.link is LinkKind.CAN else SEQ_MODULO
        if self.last_seq is not None and cmd.seq != (self.last_seq + 1) % modulo:
            c.seq_gaps += 1
        self.last_seq = cmd.seq
        if cmd.t_ms is not None:
            self.last_t_ms = cmd.t_ms
        self.setpoints = replace(self.setpoints, **new)
        self.last_valid_ns = t_sim_ns
        if self.failsafe_active:
            self.failsafe_active = False
            log.warning("flight computer %s: commands resumed at t=%.3f s; failsafe released",
                        self.profile.name, t_sim_ns / 1e9)
        if clamped:
            c.clamped += 1
            reason = "clamped " + ", ".join(clamped)
            self._note(reason)
            return Verdict(AckStatus.CLAMPED, self.setpoints, reason)
        return Verdict(AckStatus.ACCEPTED, self.setpoints)

    # ------------------------------------------------------------------ watchdog
    def check(self, t_sim_ns: int) -> WatchdogEvent | None:
        """Fire the failsafe if commands have stopped for the profile's timeout; the event, or ``None``."""
        silent = t_sim_ns - self.last_valid_ns
        if self.failsafe_active or silent < self.profile.watchdog_timeout_ns:
            return None
        self.failsafe_active = True
        self.setpoints = self.failsafe_setpoints()
        ev = WatchdogEvent(t_sim_ns, silent, self.profile.failsafe, self.setpoints)
        self.events.append(ev)
        sp = self.setpoints
        log.warning("flight computer %s: no valid command for %.1f s at t=%.3f s: failsafe %s (pump %+.0f cc, "
                    "thruster %+.2f)", self.profile.name, silent / 1e9, t_sim_ns / 1e9, self.profile.failsafe.value,
                    sp.pump_cc, sp.thruster)
        return ev

    def failsafe_setpoints(self) -> ActuatorSetpoints:
        """What the failsafe commands: the last setpoints (hold), or pump full up and thruster off (surface)."""
        if self.profile.failsafe is Failsafe.HOLD:
            return self.setpoints
        return replace(self.setpoints, pump_cc=self.profile.field_map("pump_cc").max, thruster=0.0)

    def summary(self) -> dict[str, object]:
        """The run summary's ``actuator_commands`` and ``watchdog_events`` parts."""
        return {"actuator_commands": self.counts.as_dict(), "watchdog_events": len(self.events)}

    def _note(self, reason: str) -> None:
        self.counts.reasons[reason] += 1
        level = logging.WARNING if self.counts.reasons[reason] <= _LOG_FIRST else logging.DEBUG
        log.log(level, "flight computer %s: actuator command: %s", self.profile.name, reason)
