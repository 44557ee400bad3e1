"""The actuator line protocol: checksummed ASCII lines between the flight computer and the bridge.

Framing is NMEA 0183's (``$`` body ``*hh`` CR LF, ``hh`` the XOR of the body bytes in two
uppercase hex digits; LF alone and lowercase hex are accepted; the checksum is mandatory). Every
sentence starts with ``HB``. Numbers are plain decimals (``-?digits[.digits]``): no exponents, no
``nan`` or ``inf``, no spaces; anything else rejects the whole line.

Flight computer to bridge::

    $HBACT,<seq>,<t_ms>,<pump_cc>,<battery_mm>,<rudder_deg>,<thruster_pct>*hh

    seq           command counter, 0..4294967295, +1 per command (wraps to 0); gaps are counted,
                  an exact repeat of the previous seq is rejected as a duplicate
    t_ms          simulation time (ms) of the $HBTIM tick this command answers (in lockstep: the
                  control cycle it is for); empty if the flight computer does not track it
    pump_cc       buoyancy pump volume, cc, + = more buoyant
    battery_mm    battery (pitch mass) offset from trim, mm, + = forward (nose down)
    rudder_deg    rudder angle, degrees, + = nose to starboard
    thruster_pct  thruster command, % of full scale, -100..100
    An empty actuator field keeps that actuator's previous setpoint.

    $HBHLO,<version>,<name>,<lockstep>*hh      optional hello: protocol version (1), the flight
                                               software's name, 1 if it answers every $HBTIM
    $HBEND,<t_ms>,<reason>*hh                  the flight computer ends the mission (reason: a short
                                               word such as "done"); the bridge ends the run

Bridge to flight computer::

    $HBTIM,<t_ms>,<mode>*hh    simulation time, once per control cycle (mode R realtime,
                               S speed, M max, L lockstep: the bridge waits for the answer)
    $HBACK,<seq>,<status>*hh   what became of command seq: A accepted, C clamped, R rejected
    $HBSYN,<t_ms>,<port>:<bytes>,...*hh
                               before each $HBTIM: the bytes put on each instrument port so far
                               (cumulative, less stale bytes flushed); a flight computer that reads
                               each port up to its count before deciding is deterministic in lockstep
    $HBEND,<t_ms>,<reason>*hh  the run is over (reason: duration, done, interrupted, error, ...):
                               sent before the ports close

Example: ``$HBACT,17,36000,-250.0,12.50,-5.00,0.0*hh`` asks at t = 36 s for 250 cc pumped out,
battery 12.5 mm forward, rudder 5 degrees to port, thruster off. How link units become setpoints
(scales, limits, clamping) is the flight-computer profile's business, not the protocol's.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

from hil_bridge.codecs.nmea_framing import RawSentence, TypedSentenceParser, frame, split_sentence
from hil_bridge.errors import DecodeError

__all__ = [
    "ACT_FIELDS",
    "PROTOCOL_VERSION",
    "AckStatus",
    "ActuatorCommand",
    "CommandAck",
    "EndOfRun",
    "Hello",
    "LineMessage",
    "LineProtocolParser",
    "PortSync",
    "TimeTick",
    "decode_line",
    "encode",
]

PROTOCOL_VERSION = 1
SEQ_MODULO = 2**32
_DECIMAL = re.compile(r"-?\d{1,9}(\.\d{1,6})?")
_UINT = re.compile(r"\d{1,10}")
_NAME = re.compile(r"[A-Za-z0-9_.\-]{0,32}")


class Field(NamedTuple):
    """One actuator field of ``$HBACT``: its name (= unit), and the decimals the encoder writes."""

    name: str
    decimals: int
    meaning: str


ACT_FIELDS: tuple[Field, ...] = (
    Field("pump_cc", 1, "buoyancy pump volume, cc, + more buoyant"),
    Field("battery_mm", 2, "battery offset from trim, mm, + forward"),
    Field("rudder_deg", 2, "rudder angle, deg, + nose to starboard"),
    Field("thruster_pct", 1, "thruster command, % of full scale"),
)
"""The layout of ``$HBACT`` after seq and t_ms, shared by the encoder and the decoder."""


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """One command from the flight computer, in link units; ``None`` = keep that actuator as it is.

    ``t_ms`` is the simulation time (ms) of the tick the command answers, if the link carries it.
    The CAN link produces the same type (its ``seq`` is the 8-bit cycle counter).
    """

    seq: int
    t_ms: int | None
    pump_cc: float | None = None
    battery_mm: float | None = None
    rudder_deg: float | None = None
    thruster_pct: float | None = None


class TimeTick(NamedTuple):
    """The bridge's simulation time, once per control cycle (``mode``: R, S, M or L)."""

    t_ms: int
    mode: str


class AckStatus(StrEnum):
    ACCEPTED = "A"
    CLAMPED = "C"
    REJECTED = "R"


class CommandAck(NamedTuple):
    seq: int
    status: AckStatus


class Hello(NamedTuple):
    version: int
    name: str
    lockstep: bool


class PortSync(NamedTuple):
    """``$HBSYN``: the bytes put on each instrument port so far, at the tick ``t_ms``."""

    t_ms: int
    counts: tuple[tuple[str, int], ...]


class EndOfRun(NamedTuple):
    """``$HBEND``: the run (bridge to flight computer) or the mission (the other way) is over."""

    t_ms: int
    reason: str


LineMessage = ActuatorCommand | TimeTick | CommandAck | Hello | PortSync | EndOfRun
_PORT = re.compile(r"[A-Za-z0-9_.\-]{1,32}")
_REASON = re.compile(r"[A-Za-z0-9_.\- ]{1,40}")
_MODES = frozenset("RSML")


def _fmt(value: float | None, decimals: int) -> str:
    if value is None:
        return ""
    text = f"{value:.{decimals}f}"
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no "-0.0"


def encode(msg: LineMessage) -> bytes:
    """The sentence for one message, CR LF terminated. Raises :class:`ValueError` for values it cannot carry."""
    if isinstance(msg, ActuatorCommand):
        if not 0 <= msg.seq < SEQ_MODULO:
            raise ValueError(f"seq out of range: {msg.seq}")
        parts = [str(msg.seq), "" if msg.t_ms is None else str(int(msg.t_ms))]
        for f in ACT_FIELDS:
            v = getattr(msg, f.name)
            if v is not None and not (abs(v) < 1e9):  # also catches NaN
                raise ValueError(f"{f.name} cannot be sent: {v!r}")
            parts.append(_fmt(v, f.decimals))
        return frame("HBACT," + ",".join(parts))
    if isinstance(msg, TimeTick):
        if msg.mode not in _MODES:
            raise ValueError(f"mode must be one of R, S, M, L: {msg.mode!r}")
        return frame(f"HBTIM,{int(msg.t_ms)},{msg.mode}")
    if isinstance(msg, CommandAck):
        return frame(f"HBACK,{msg.seq},{AckStatus(msg.status).value}")
    if isinstance(msg, PortSync):
        for name, n in msg.counts:
            if not _PORT.fullmatch(name) or n < 0:
                raise ValueError(f"HBSYN port must be up to 32 of [A-Za-z0-9_.-] with a count >= 0: {name!r}:{n}")
        return frame(",".join(["HBSYN", str(int(msg.t_ms)), *(f"{n}:{int(b)}" for n, b in msg.counts)]))
    if isinstance(msg, EndOfRun):
        if not _REASON.fullmatch(msg.reason):
            raise ValueError(f"HBEND reason must be up to 40 of [A-Za-z0-9_.- ]: {msg.reason!r}")
        return frame(f"HBEND,{int(msg.t_ms)},{msg.reason}")
    if not _NAME.fullmatch(msg.name):
        raise ValueError(f"hello name must be up to 32 of [A-Za-z0-9_.-]: {msg.name!r}")
    return frame(f"HBHLO,{msg.version},{msg.name},{1 if msg.lockstep else 0}")


def _decimal(text: str, name: str) -> float | None:
    if text == "":
        return None
    if not _DECIMAL.fullmatch(text):
        raise DecodeError(f"HBACT {name}: not a plain decimal")
    return float(text)


def _uint(text: str, name: str, *, optional: bool = False) -> int | None:
    if text == "" and optional:
        return None
    if not _UINT.fullmatch(text) or int(text) >= SEQ_MODULO:
        raise DecodeError(f"{name}: not an unsigned 32-bit integer")
    return int(text)


def _from_sentence(s: RawSentence) -> LineMessage:
    f = s.fields
    if s.address == "HBACT":
        if len(f) != 2 + len(ACT_FIELDS):
            raise DecodeError(f"HBACT: expected {2 + len(ACT_FIELDS)} fields")
        seq = _uint(f[0], "HBACT seq")
        assert seq is not None
        values = {fd.name: _decimal(f[2 + i], fd.name) for i, fd in enumerate(ACT_FIELDS)}
        return ActuatorCommand(seq, _uint(f[1], "HBACT t_ms", optional=True), **values)
    if s.address == "HBTIM":
        if len(f) != 2 or f[1] not in _MODES:
            raise DecodeError("HBTIM: expected t_ms and a mode R/S/M/L")
        t = _uint(f[0], "HBTIM t_ms")
        assert t is not None
        return TimeTick(t, f[1])
    if s.address == "HBACK":
        if len(f) != 2 or f[1] not in ("A", "C", "R"):
            raise DecodeError("HBACK: expected seq and a status A/C/R")
        seq = _uint(f[0], "HBACK seq")
        assert seq is not None
        return CommandAck(seq, AckStatus(f[1]))
    if s.address == "HBHLO":
        if len(f) != 3 or f[2] not in ("0", "1") or not _NAME.fullmatch(f[1]):
            raise DecodeError("HBHLO: expected version, name, lockstep 0/1")
        v = _uint(f[0], "HBHLO version")
        assert v is not None
        return Hello(v, f[1], f[2] == "1")
    if s.address == "HBSYN":
        t = _uint(f[0] if f else "", "HBSYN t_ms")
        assert t is not None
        counts = []
        for item in f[1:]:
            name, sep, n = item.partition(":")
            if not sep or not _PORT.fullmatch(name) or not _UINT.fullmatch(n):
                raise DecodeError("HBSYN: expected t_ms and port:bytes pairs")
            counts.append((name, int(n)))
        return PortSync(t, tuple(counts))
    if s.address == "HBEND":
        if len(f) != 2 or not _REASON.fullmatch(f[1]):
            raise DecodeError("HBEND: expected t_ms and a reason")
        t = _uint(f[0], "HBEND t_ms", optional=True)
        return EndOfRun(0 if t is None else t, f[1])
    raise DecodeError("unknown sentence")


def decode_line(line: bytes) -> LineMessage:
    """Strictly decode one sentence (with or without CR LF). Raises :class:`DecodeError`."""
    return _from_sentence(split_sentence(line, starts=b"$"))


class LineProtocolParser(TypedSentenceParser[LineMessage]):
    """Push parser yielding :data:`LineMessage` objects; bad lines are counted in ``stats.errors``.

    Framing and resynchronisation are :class:`SentenceParser`'s (one instance does the splitting);
    this class turns each verified sentence into its typed message.
    """

    def __init__(self) -> None:
        super().__init__(_from_sentence)
