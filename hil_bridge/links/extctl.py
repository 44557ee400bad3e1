"""Slocum extctl: the serial protocol between a Slocum glider's flight computer and a backseat computer.

RS-232, 9600 8N1 by default (``baud`` in ``extctl.ini``). Sentences are NMEA-framed,
``$<body>*HH`` CR LF with ``HH`` the XOR of the body (uppercase; some implementations write and
accept lowercase: ``lowercase=True`` on the encoder; the parser accepts both). The parser
resynchronises on the last ``$`` of a damaged line. Messages (``shared/specs/protocols.md`` s. 7):

Glider to backseat

* ``$HI*01``: the glider starts talking to the backseat (the behaviour began).
* ``$BY*1B``: the glider stops (the behaviour ended).
* ``$SD,i:v,i:v,...*HH``: sensor values, ``i`` the index of an ``is`` (or ``mp``) sensor.

Backseat to glider

* ``$SW,i:v[,i:v...]*HH``: write sensors (indices of the ``os`` section).
* ``$MD,mask,value*HH``: set the mission-mode bits in ``mask`` to those of ``value``.
* ``$FR,name*HH`` file read, answered ``$FI,<base64>*HH``; ``$FW``/``$FO``/``$FC`` file writes
  (kept as :class:`FileOp` with their raw fields: their contents are the file's business).

Sensor indices come from ``extctl.ini``: the section markers ``mp`` (mission parameters),
``os`` (output sensors: written by the backseat) and ``is`` (input sensors: reported by the
glider) each stand alone on a line, the sensors one per line (``name [unit]``, ``#`` comments)
numbered from 0 continuously across the sections in file order; ``baud`` and ``packet_size``
are each followed by their value on the next line. Values in Slocum units: latitude and
longitude as DDMM.MMMM (:func:`deg_to_ddmm`), angles in radians, pitch positive nose up.
"""

from __future__ import annotations

import base64
import binascii
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

from hil_bridge.codecs.nmea_framing import RawSentence, TypedSentenceParser, frame, split_sentence
from hil_bridge.errors import ConfigError, DecodeError

__all__ = [
    "ExtctlConfig",
    "ExtctlMessage",
    "ExtctlParser",
    "ExtctlSensor",
    "FileChunk",
    "FileOp",
    "FileRead",
    "Goodbye",
    "Hello",
    "ModeBits",
    "SensorData",
    "SensorWrite",
    "ddmm_to_deg",
    "decode",
    "deg_to_ddmm",
    "encode",
    "parse_extctl_ini",
]

SECTIONS = ("mp", "os", "is")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_PAIR = re.compile(r"(\d{1,4}):(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)")


@dataclass(frozen=True, slots=True)
class ExtctlSensor:
    """One sensor line of ``extctl.ini``: its index, name, unit and section."""

    index: int
    name: str
    unit: str
    section: str


@dataclass(frozen=True)
class ExtctlConfig:
    """The sensors of an ``extctl.ini``, by index and by name, and its serial settings."""

    sensors: tuple[ExtctlSensor, ...]
    baud: int = 9600
    packet_size: int = 600

    def index(self, name: str) -> int:
        for s in self.sensors:
            if s.name == name:
                return s.index
        raise KeyError(name)

    def sensor(self, index: int) -> ExtctlSensor:
        if 0 <= index < len(self.sensors):
            return self.sensors[index]
        raise KeyError(index)

    def section(self, section: str) -> tuple[ExtctlSensor, ...]:
        return tuple(s for s in self.sensors if s.section == section)


def parse_extctl_ini(text: str, source: str = "extctl.ini") -> ExtctlConfig:
    """Parse an ``extctl.ini``. Raises :class:`ConfigError` naming the file and line."""
    sensors: list[ExtctlSensor] = []
    section: str | None = None
    settings = {"baud": 9600, "packet_size": 600}
    expecting: str | None = None
    for no, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if expecting is not None:
            if not line.isdigit() or int(line) <= 0:
                raise ConfigError(f"{source}:{no}: {expecting}: expected a positive integer, got {line!r}")
            settings[expecting] = int(line)
            expecting = None
            continue
        words = line.split()
        if len(words) == 1 and words[0] in SECTIONS:
            section = words[0]
            continue
        if len(words) == 1 and words[0] in settings:
            expecting = words[0]
            continue
        if section is None:
            raise ConfigError(f"{source}:{no}: sensor {words[0]!r} before any section (mp, os, is)")
        if len(words) > 2 or not _NAME.fullmatch(words[0]):
            raise ConfigError(f"{source}:{no}: expected 'name [unit]', got {line!r}")
        if any(s.name == words[0] for s in sensors):
            raise ConfigError(f"{source}:{no}: sensor {words[0]!r} listed twice")
        sensors.append(ExtctlSensor(len(sensors), words[0], words[1] if len(words) == 2 else "", section))
    if expecting is not None:
        raise ConfigError(f"{source}: {expecting}: the value line is missing")
    return ExtctlConfig(tuple(sensors), settings["baud"], settings["packet_size"])


# ---------------------------------------------------------------------- messages
class Hello(NamedTuple):
    """``$HI``: the glider starts the backseat session."""


class Goodbye(NamedTuple):
    """``$BY``: the glider ends it."""


class SensorData(NamedTuple):
    """``$SD``: (index, value) pairs from the glider."""

    values: tuple[tuple[int, float], ...]

    def named(self, config: ExtctlConfig) -> dict[str, float]:
        """The values by sensor name (unknown indices raise :class:`KeyError`)."""
        return {config.sensor(i).name: v for i, v in self.values}


class SensorWrite(NamedTuple):
    """``$SW``: (index, value) pairs the backseat writes."""

    values: tuple[tuple[int, float], ...]

    @classmethod
    def from_names(cls, config: ExtctlConfig, values: Mapping[str, float]) -> SensorWrite:
        return cls(tuple((config.index(k), float(v)) for k, v in values.items()))


class ModeBits(NamedTuple):
    """``$MD``: set the mission-mode bits selected by ``mask`` to those of ``value``."""

    mask: int
    value: int


class FileRead(NamedTuple):
    """``$FR``: the backseat asks for a file."""

    name: str


class FileChunk(NamedTuple):
    """``$FI``: file contents, base64 on the wire."""

    data: bytes


class FileOp(NamedTuple):
    """``$FW``, ``$FO``, ``$FC``: file-write operations, kept raw."""

    kind: str
    fields: tuple[str, ...]


ExtctlMessage = Hello | Goodbye | SensorData | SensorWrite | ModeBits | FileRead | FileChunk | FileOp
_FILE_OPS = frozenset({"FW", "FO", "FC"})


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        raise ValueError(f"extctl cannot carry {v!r}")
    return format(v, ".10g")


def _pairs(values: tuple[tuple[int, float], ...]) -> str:
    return ",".join(f"{int(i)}:{_fmt(v)}" for i, v in values)


def encode(msg: ExtctlMessage, *, lowercase: bool = False) -> bytes:
    """One sentence, CR LF terminated. Raises :class:`ValueError` for values extctl cannot carry."""
    if isinstance(msg, Hello):
        body = "HI"
    elif isinstance(msg, Goodbye):
        body = "BY"
    elif isinstance(msg, SensorData):
        body = "SD," + _pairs(msg.values)
    elif isinstance(msg, SensorWrite):
        if not msg.values:
            raise ValueError("$SW needs at least one value")
        body = "SW," + _pairs(msg.values)
    elif isinstance(msg, ModeBits):
        body = f"MD,{int(msg.mask)},{int(msg.value)}"
    elif isinstance(msg, FileRead):
        body = f"FR,{msg.name}"
    elif isinstance(msg, FileChunk):
        body = "FI," + base64.b64encode(msg.data).decode("ascii")
    else:
        body = ",".join((msg.kind, *msg.fields))
    return frame(body, lowercase=lowercase)


def _decode_pairs(fields: tuple[str, ...], kind: str) -> tuple[tuple[int, float], ...]:
    out = []
    for f in fields:
        m = _PAIR.fullmatch(f)
        if m is None:
            raise DecodeError(f"{kind}: expected index:value")
        out.append((int(m.group(1)), float(m.group(2))))
    return tuple(out)


def _from_sentence(s: RawSentence) -> ExtctlMessage:
    a, f = s.address, s.fields
    if a in ("HI", "BY"):
        if f:
            raise DecodeError(f"{a}: takes no fields")
        return Hello() if a == "HI" else Goodbye()
    if a == "SD":
        return SensorData(_decode_pairs(f, "SD") if f != ("",) else ())
    if a == "SW":
        if not f or f == ("",):
            raise DecodeError("SW: expected index:value pairs")
        return SensorWrite(_decode_pairs(f, "SW"))
    if a == "MD":
        if len(f) != 2 or not all(x.isdigit() for x in f):
            raise DecodeError("MD: expected mask,value integers")
        return ModeBits(int(f[0]), int(f[1]))
    if a == "FR":
        if len(f) != 1 or not f[0]:
            raise DecodeError("FR: expected a file name")
        return FileRead(f[0])
    if a == "FI":
        if len(f) != 1:
            raise DecodeError("FI: expected one base64 field")
        try:
            return FileChunk(base64.b64decode(f[0], validate=True))
        except (binascii.Error, ValueError) as exc:
            raise DecodeError("FI: bad base64") from exc
    if a in _FILE_OPS:
        return FileOp(a, f)
    raise DecodeError("unknown extctl sentence")


def decode(line: bytes) -> ExtctlMessage:
    """Strictly decode one sentence. Raises :class:`DecodeError`."""
    return _from_sentence(split_sentence(line, starts=b"$"))


class ExtctlParser(TypedSentenceParser[ExtctlMessage]):
    """Push parser for extctl sentences (either direction); bad ones counted in ``stats.errors``."""

    def __init__(self) -> None:
        super().__init__(_from_sentence)


def deg_to_ddmm(deg: float) -> float:
    """Decimal degrees to Slocum DDMM.MMMM (sign kept: -41.5 -> -4130.0)."""
    a = abs(deg)
    d = math.floor(a)
    return math.copysign(d * 100 + (a - d) * 60, deg)


def ddmm_to_deg(ddmm: float) -> float:
    """Slocum DDMM.MMMM to decimal degrees."""
    a = abs(ddmm)
    d = math.floor(a / 100)
    return math.copysign(d + (a - d * 100) / 60, ddmm)
