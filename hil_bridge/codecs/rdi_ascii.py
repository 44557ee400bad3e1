"""Teledyne RDI PD6: the ASCII DVL output, one ``:XX,...`` line per quantity, CR LF terminated.

Lines (``shared/specs/protocols.md`` section 3): ``:SA`` attitude, ``:TS`` time and environment, ``:RA``
pressure and beam ranges, then water (``W``) and bottom (``B``) track velocities in instrument (``I``),
ship (``S``) and earth (``E``) frames, and distance made good (``D``). Velocities are integer mm/s of the
VEHICLE relative to the water or bottom; status ``A`` good, ``V`` bad (values then -32768). Fields are
fixed width and right-justified; whether the padding is spaces or zeros is :attr:`Options.padding`.
There is no checksum. Each line's layout is ONE row of :data:`LINES` (field formats), used by the encoder
and the parser.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, NamedTuple

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.rdi_pd0 import BAD, finite_sample, options_from_dict_for, utc_fields
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import DvlSample

__all__ = [
    "ENCODERS",
    "LINES",
    "PROTOCOL",
    "SAMPLE_TYPES",
    "LineFormat",
    "Options",
    "Pd6Line",
    "Pd6Parser",
    "decode",
    "encode_line",
    "encode_pd6",
    "make_parser",
    "options_from_dict",
]

PROTOCOL = "rdi_pd6"


class LineFormat(NamedTuple):
    """One PD6 line: its fields as (name, width, decimals, signed); decimals None = integer mm/s."""

    fields: tuple[tuple[str, int, int | None, bool], ...]
    status: bool
    """Ends with an ``A``/``V`` status field."""


_VEL4 = (("x_mm_s", 6, None, True), ("y_mm_s", 6, None, True), ("z_mm_s", 6, None, True),
         ("error_mm_s", 6, None, True))
_VEL3 = (("transverse_mm_s", 6, None, True), ("longitudinal_mm_s", 6, None, True),
         ("normal_mm_s", 6, None, True))
_EARTH = (("east_mm_s", 6, None, True), ("north_mm_s", 6, None, True), ("up_mm_s", 6, None, True))
_DIST = (("east_m", 12, 2, True), ("north_m", 12, 2, True), ("up_m", 12, 2, True), ("range_m", 7, 2, False),
         ("time_s", 6, 2, False))

LINES: Mapping[str, LineFormat] = {
    "SA": LineFormat((("pitch_deg", 6, 2, True), ("roll_deg", 6, 2, True), ("heading_deg", 6, 2, False)),
                     False),
    "TS": LineFormat((("time", 14, None, False), ("salinity_ppt", 4, 1, False),
                      ("temperature_c", 5, 1, True), ("depth_m", 6, 1, False), ("sound_speed_m_s", 6, 1, False),
                      ("bit", 3, None, False)), False),
    # ranges in dm as the spec's table says (the format RRRR.RR carries two decimals of them)
    "RA": LineFormat((("pressure_kpa", 6, 2, False), ("range1_dm", 7, 2, False), ("range2_dm", 7, 2, False),
                      ("range3_dm", 7, 2, False), ("range4_dm", 7, 2, False)), False),
    "WI": LineFormat(_VEL4, True),
    "WS": LineFormat(_VEL3, True),
    "WE": LineFormat(_EARTH, True),
    "WD": LineFormat(_DIST, False),
    "BI": LineFormat(_VEL4, True),
    "BS": LineFormat(_VEL3, True),
    "BE": LineFormat(_EARTH, True),
    "BD": LineFormat(_DIST, False),
}
ORDER = tuple(LINES)
"""The order an instrument sends a PD6 burst in."""


@dataclass(frozen=True)
class Options:
    """PD6 wire choices."""

    padding: str = "space"
    """``space``: right-justified with spaces, sign next to the digits (``  +24``); ``zero``: ``+00024``."""
    lines: tuple[str, ...] = ORDER
    """The lines of a ``PD6`` burst, in order."""
    pitch_sign: int = 1
    roll_sign: int = 1

    def __post_init__(self) -> None:
        if self.padding not in ("space", "zero"):
            raise ConfigError(f"options.padding: expected space or zero, got {self.padding!r}")
        bad = [x for x in self.lines if x not in LINES]
        if bad or not self.lines:
            raise ConfigError(f"options.lines: expected names from {', '.join(ORDER)}, got {bad or '[]'}")
        for name in ("pitch_sign", "roll_sign"):
            if getattr(self, name) not in (1, -1):
                raise ConfigError(f"options.{name}: expected 1 or -1, got {getattr(self, name)!r}")


def options_from_dict(d: Mapping[str, Any], source: str) -> Options:
    opts: Options = options_from_dict_for(Options, d, source)
    return opts


@dataclass(frozen=True, slots=True)
class Pd6Line:
    """One parsed PD6 line: ``kind`` (``SA``, ``BI``...), its values by field name, and the status.

    Velocities are in mm/s as on the wire, with nan for -32768; ``time`` (``:TS``) is the 14-digit string.
    ``valid`` is the ``A``/``V`` status (True for lines without one).
    """

    kind: str
    values: Mapping[str, Any]
    valid: bool
    raw: bytes = field(repr=False)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]


def _num(x: float, width: int, decimals: int | None, signed: bool, zero: bool) -> str:
    """Fixed-width right-justified number (see :attr:`Options.padding`)."""
    sign = "+" if signed else ""
    pad = "0" if zero else ""
    if decimals is None:
        return format(int(x), f"{sign}{pad}{width}d")
    return format(x, f"{sign}{pad}{width}.{decimals}f")


def _mm(v: float) -> int:
    if math.isnan(v):
        return BAD
    return max(min(round(v * 1000.0), 99999), -32767)


def _values(kind: str, s: DvlSample, o: Options) -> tuple[list[Any], bool]:
    """The field values of one line (physical, in the line's units) and its status."""
    if kind == "SA":
        h = s.heading_deg
        h = round(h * 100.0) % 36000 / 100.0 if not math.isnan(h) else 0.0
        return [_n(o.pitch_sign * s.pitch_deg), _n(o.roll_sign * s.roll_deg), h], True
    if kind == "TS":
        y, mo, d, hh, mi, ss, hu = utc_fields(s.utc_ns)
        stamp = f"{y % 100:02d}{mo:02d}{d:02d}{hh:02d}{mi:02d}{ss:02d}{hu:02d}"
        return [stamp, _n(s.salinity_psu), _n(s.temperature_c), _n(s.depth_m), _n(s.sound_speed_m_s), 0], True
    if kind == "RA":
        p = s.pressure_dbar * 10.0  # dbar to kPa
        ranges = [r * 10.0 if s.bottom_valid and r > 0 else 0.0 for r in s.beam_ranges_m]
        return [_n(p), *ranges], True
    track = kind[0]
    valid = s.bottom_valid if track == "B" else s.water_valid
    if kind[1] == "D":
        if track == "W":
            return [0.0, 0.0, 0.0, 0.0, 0.0], True  # the samples carry no water-track distance made good
        e, n, u = (_n(x) for x in s.distance_made_good_earth_m)
        return [e, n, u, _n(s.altitude_m), _n(s.time_since_bottom_s)], True
    frame = {"I": "instrument", "S": "ship", "E": "earth"}[kind[1]]
    vec = getattr(s, f"{'bt' if track == 'B' else 'wt'}_vel_{frame}")
    k = 4 if kind[1] == "I" else 3
    mm = [_mm(v) for v in vec[:k]]
    if not valid or BAD in mm[:3]:
        return [BAD] * k, False
    return mm, True


def _n(x: float) -> float:
    """nan to 0.0 for fields without a bad marker."""
    return 0.0 if math.isnan(x) else x


def encode_line(kind: str, sample: DvlSample, options: Options) -> bytes:
    """One PD6 line (``kind`` a key of :data:`LINES`), CR LF terminated."""
    return _encode_line(kind, finite_sample(sample), options)


def _encode_line(kind: str, sample: DvlSample, options: Options) -> bytes:
    fmt = LINES[kind]
    vals, valid = _values(kind, sample, options)
    zero = options.padding == "zero"
    parts = [f":{kind}"]
    for (_, width, dec, signed), v in zip(fmt.fields, vals, strict=True):
        parts.append(v if isinstance(v, str) else _num(v, width, dec, signed, zero))
    if fmt.status:
        parts.append("A" if valid else "V")
    return (",".join(parts) + "\r\n").encode("ascii")


def encode_pd6(sample: DvlSample, options: Options) -> bytes:
    """A whole PD6 burst: the lines of ``options.lines`` in order."""
    s = finite_sample(sample)
    return b"".join(_encode_line(k, s, options) for k in options.lines)


_NUMBER = re.compile(r"[+-]?\d+(\.\d+)?")


def _parse_line(line: bytes) -> Pd6Line:
    body = line.rstrip(b"\r\n")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError as exc:
        raise DecodeError("non-ASCII byte in PD6 line") from exc
    if not text.startswith(":") or len(text) < 3:
        raise DecodeError("no ':' line start")
    parts = text[1:].split(",")
    kind = parts[0]
    fmt = LINES.get(kind)
    if fmt is None:
        raise DecodeError(f"unknown PD6 line {kind[:4]!r}")
    want = len(fmt.fields) + fmt.status
    if len(parts) - 1 != want:
        raise DecodeError(f":{kind} needs {want} fields, got {len(parts) - 1}")
    values: dict[str, Any] = {}
    for (name, _, dec, _), raw in zip(fmt.fields, parts[1:], strict=False):
        s = raw.strip()
        if name == "time":
            if len(s) != 14 or not s.isdigit():
                raise DecodeError(":TS time is not 14 digits")
            values[name] = s
            continue
        if not _NUMBER.fullmatch(s):
            raise DecodeError(f":{kind} field {name} is not a number: {raw[:12]!r}")
        if dec is None:
            iv = int(s.split(".")[0])
            values[name] = math.nan if iv == BAD and kind[0] in "WB" else iv
        else:
            values[name] = float(s)
    valid = True
    if fmt.status:
        st = parts[-1].strip()
        if st not in ("A", "V"):
            raise DecodeError(f":{kind} status must be A or V")
        valid = st == "A"
    return Pd6Line(kind, MappingProxyType(values), valid, bytes(line))


def decode(data: bytes, options: Options | None = None) -> Pd6Line:
    """Strict: exactly one PD6 line (line ending optional). Raises :class:`DecodeError`."""
    data = bytes(data)
    body = data[:-2] if data.endswith(b"\r\n") else data[:-1] if data.endswith(b"\n") else data
    if b"\n" in body or b"\r" in body:
        raise DecodeError("more than one line")
    return _parse_line(data)


MAX_LINE = 128  # the longest PD6 line (:BD) is 65 bytes


class Pd6Parser(PushParser[Pd6Line]):
    """Push parser for PD6 streams: lines from ``:`` to LF (CR LF or LF alone)."""

    def _next(self, buf: bytearray, pos: int) -> Step[Pd6Line]:
        if buf[pos] != 0x3A:  # ':'
            nxt = buf.find(b":", pos + 1)
            return Step((len(buf) if nxt < 0 else nxt) - pos)
        end = buf.find(b"\n", pos)
        limit = end if end >= 0 else len(buf)
        restart = buf.find(b":", pos + 1, limit)
        if restart >= 0:
            return Step(restart - pos, error="truncated line")
        if end < 0:
            if len(buf) - pos > MAX_LINE:
                return Step(len(buf) - pos, error="overlong line")
            return Step(0)
        try:
            return Step(end + 1 - pos, _parse_line(bytes(buf[pos : end + 1])))
        except DecodeError as exc:
            return Step(end + 1 - pos, error=str(exc))


def make_parser(options: Options | None = None) -> Pd6Parser:
    return Pd6Parser()


def _line_encoder(kind: str) -> Any:
    def enc(sample: DvlSample, options: Options) -> bytes:
        return encode_line(kind, sample, options)

    enc.__name__ = f"encode_{kind.lower()}"
    enc.__doc__ = f"The PD6 :{kind} line."
    return enc


ENCODERS: Mapping[str, Any] = {"PD6": encode_pd6, **{k: _line_encoder(k) for k in LINES}}
SAMPLE_TYPES: Mapping[str, type] = {name: DvlSample for name in ENCODERS}
