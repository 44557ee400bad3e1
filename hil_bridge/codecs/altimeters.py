"""Altimeter codecs: Tritech PA200/PA500, Valeport VA500 ``$PRVAT``, Benthos PSA-916.

(NMEA DBT/DPT live in the NMEA 0183 codec.) Each device is one entry of :data:`PROTOCOLS`.

This module also holds the small helpers the other instrument codecs of issue 4 share (pressure,
USBL, Water Linked, Nortek): the :class:`Protocol` namespace, the checked ``options_from_dict``, a
line push parser and strict number parsing. They sit here rather than in a shared module only because
of file ownership while the codecs were written in parallel; moving them to ``base.py`` is mechanical.

Sources: Tritech Altimeter Product Manual 0286-SOM-00001 issue 09 (output strings 2P3/3P2/3P3,
``$PADBT``, switch table: interrogate character ``Z`` or ``A``-``H``, addressed replies prefixed by
the address letter, output if no echo "zero" or "maximum"); protocols.md section 4 (VA500 vector,
PSA-916 format).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.nmea_framing import RawSentence, frame, split_sentence
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import AltimeterSample

__all__ = [
    "PROTOCOLS",
    "AltimeterReading",
    "BenthosOptions",
    "LineParser",
    "Protocol",
    "TritechOptions",
    "Va500Options",
    "checked_options",
    "fixed",
    "parse_number",
]

M = TypeVar("M")

# ---------------------------------------------------------------------------------------------
# shared helpers


@dataclass(frozen=True)
class Protocol:
    """One protocol's codec namespace, the shape ``codec_contract.md`` asks for."""

    name: str
    Options: type
    options_from_dict: Callable[[Mapping[str, Any], str], Any]
    ENCODERS: Mapping[str, Callable[[Any, Any], Any]]
    SAMPLE_TYPES: Mapping[str, type]
    make_parser: Callable[..., Any]
    decode: Callable[..., Any]
    answer: Callable[[bytes, Any, Any], bytes | None] | None = None


def choice(default: Any, choices: tuple[Any, ...]) -> Any:
    """A dataclass field whose value must be one of ``choices``."""
    return field(default=default, metadata={"choices": choices})


def bounded(default: float, lo: float, hi: float) -> Any:
    """A numeric dataclass field that must lie in ``[lo, hi]``."""
    return field(default=default, metadata={"range": (lo, hi)})


def _check_value(value: Any, f: dataclasses.Field[Any], where: str) -> Any:
    default = f.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        value = float(value)
    elif isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"{where}: expected a string, got {value!r}")
    choices = f.metadata.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{where}: expected one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    rng = f.metadata.get("range")
    if rng is not None and not rng[0] <= value <= rng[1]:
        raise ConfigError(f"{where}: expected {rng[0]} to {rng[1]}, got {value!r}")
    return value


def checked_options(cls: type[M], d: Mapping[str, Any], source: str) -> M:
    """Build the options dataclass ``cls`` from a profile table, one clear ConfigError per bad key."""
    if not isinstance(d, Mapping):
        raise ConfigError(f"{source}: options: expected a table, got {type(d).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, value in d.items():
        f = fields.get(key)
        if f is None:
            raise ConfigError(f"{source}: options.{key}: expected one of {', '.join(fields)}")
        kwargs[key] = _check_value(value, f, f"{source}: options.{key}")
    return cls(**kwargs)


def options_reader(cls: type[M]) -> Callable[[Mapping[str, Any], str], M]:
    def from_dict(d: Mapping[str, Any], source: str) -> M:
        return checked_options(cls, d, source)

    from_dict.__doc__ = f"``{cls.__name__}`` from a profile's options table (ConfigError if invalid)."
    return from_dict


_NUMBER = re.compile(rb"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")


def parse_number(text: bytes | str, what: str) -> float:
    """A decimal number as the instruments print it; DecodeError otherwise (no ``nan``, ``_``, spaces)."""
    raw = text.encode("ascii", "replace") if isinstance(text, str) else text
    if not _NUMBER.fullmatch(raw):
        raise DecodeError(f"bad {what}: {raw[:20]!r}")
    return float(raw)


def parse_int(text: bytes | str, what: str) -> int:
    raw = text.encode("ascii", "replace") if isinstance(text, str) else text
    if not re.fullmatch(rb"[+-]?\d{1,19}", raw):
        raise DecodeError(f"bad {what}: {raw[:20]!r}")
    return int(raw)


def fixed(x: float, int_digits: int, decimals: int) -> str:
    """``x`` zero-padded to ``int_digits`` before the point; a minus sign adds one character.

    Rounds first, so that -0.0004 prints as ``000.000`` (no negative zero on the wire).
    """
    s = f"{abs(x):0{int_digits + 1 + decimals if decimals else int_digits}.{decimals}f}"
    return "-" + s if x < 0 and float(s) != 0.0 else s


class LineParser(PushParser[M], Generic[M]):
    """Push parser for LF-terminated lines (CR LF or LF), each turned into a message by ``decode_line``.

    With ``sync`` (e.g. ``b"$"``) bytes before a start character are dropped as garbage, and (unless
    ``restart`` is off, as for JSON whose start character nests) a new start character inside a line
    cuts the line before it (a truncated sentence) so that the next one still parses.
    """

    def __init__(
        self,
        decode_line: Callable[[bytes], M],
        *,
        sync: bytes = b"",
        max_line: int = 256,
        restart: bool = True,
        terminator: bytes = b"\n",
    ) -> None:
        super().__init__()
        self._end = terminator
        self._decode_line = decode_line
        self._sync = sync
        self._max_line = max_line
        self._restart = restart and bool(sync)

    def _next(self, buf: bytearray, pos: int) -> Step[M]:
        n = len(buf)
        sync = self._sync
        if sync and buf[pos] not in sync:
            starts = [i for i in (buf.find(s, pos) for s in sync) if i >= 0]
            return Step((min(starts) if starts else n) - pos)
        end = buf.find(self._end, pos)
        if self._restart:
            stop = end if end >= 0 else n
            if len(sync) == 1:  # the common case, without building a list
                restart = buf.find(sync, pos + 1, stop)
                if restart >= 0:
                    return Step(restart - pos, error="truncated sentence")
            else:
                restarts = [i for i in (buf.find(s, pos + 1, stop) for s in sync) if i >= 0]
                if restarts:
                    return Step(min(restarts) - pos, error="truncated sentence")
        if end < 0:
            if n - pos > self._max_line:
                return Step(n - pos, error="overlong line")
            return Step(0)
        line = bytes(buf[pos : end + 1])
        try:
            return Step(end + 1 - pos, self._decode_line(line))
        except DecodeError as exc:
            return Step(end + 1 - pos, error=str(exc))


def strict(parser: PushParser[M], data: bytes) -> M:
    """Exactly one message in ``data`` (a complete line), or DecodeError."""
    msgs = parser.feed(bytes(data))
    leftover = parser.flush()
    if parser.stats.error_count:
        raise DecodeError(next(iter(parser.stats.errors)))
    if len(msgs) != 1 or leftover or parser.stats.bytes_dropped:
        raise DecodeError(f"expected exactly one message, got {len(msgs)} (and {leftover} stray bytes)")
    return msgs[0]


def text_line(line: bytes) -> str:
    """The printable ASCII text of a line without its CR LF; DecodeError otherwise."""
    body = line.rstrip(b"\n").rstrip(b"\r")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError as exc:
        raise DecodeError("non-ASCII byte in line") from exc
    if not text.isprintable():
        raise DecodeError("control character in line")
    return text


def sentence(line: bytes, address: str, nfields: int | tuple[int, ...]) -> RawSentence:
    """A checksum-verified ``$address,...`` sentence with ``nfields`` fields."""
    s = split_sentence(line)
    # every instrument here prints upper-case hex; insisting on it makes a flipped case bit (0x20) in
    # the checksum field a rejected corruption instead of an accepted spelling of the same value
    star = s.raw.rfind(b"*")
    if not all(c in b"0123456789ABCDEF" for c in s.raw[star + 1 :]):
        raise DecodeError("checksum not upper-case hex")
    if s.address != address:
        raise DecodeError(f"not a {address} sentence: {s.address[:10]!r}")
    counts = (nfields,) if isinstance(nfields, int) else nfields
    if len(s.fields) not in counts:
        raise DecodeError(f"{address}: expected {counts[0]} fields, got {len(s.fields)}")
    return s


# ---------------------------------------------------------------------------------------------
# messages

NAN = math.nan
STANDARD_ATMOSPHERE_DBAR = 10.1325


@dataclass(frozen=True, slots=True)
class AltimeterReading:
    """One altimeter output: range along the beam (m, nan when there is no echo)."""

    range_m: float
    valid: bool
    raw: bytes
    kind: str = "RANGE"
    """The message name it came from (``RANGE``, ``PADBT``, ``PRVAT``)."""
    address: str = ""
    """Tritech addressed mode: the unit's letter ``A``-``H``; empty otherwise."""
    pressure_dbar: float = NAN
    """VA500: sea pressure in dbar (a standard atmosphere taken off when the wire carries absolute)."""


# ---------------------------------------------------------------------------------------------
# Tritech PA200 / PA500

# digits before and after the point of each output-string variant (Tritech manual section 4)
_TRITECH_DIGITS: Mapping[str, tuple[int, int]] = {"2P3": (2, 3), "3P2": (3, 2), "3P3": (3, 3)}
_M_PER_FT = 0.3048
_M_PER_FATHOM = 1.8288


@dataclass(frozen=True)
class TritechOptions:
    """Tritech PA200/PA500 wire variants (set by SW1 on the real unit)."""

    digits: str = choice("3P3", tuple(_TRITECH_DIGITS))
    address: str = choice("", ("", "A", "B", "C", "D", "E", "F", "G", "H"))
    """Empty: answers the interrogate character ``Z``; a letter: addressed mode, answers only it."""
    no_echo: str = choice("zero", ("zero", "maximum"))
    """What the unit prints when it gets no echo: 0 or its maximum range."""
    max_range_m: float = bounded(50.0, 0.1, 999.0)
    """The unit's range setting (PA500: 50 m; PA200 variants 10-100 m)."""
    nmea_decimals: int = bounded(2, 1, 3)


def _tritech_value(sample: AltimeterSample, opt: TritechOptions) -> float:
    ok = sample.valid and math.isfinite(sample.range_m) and 0.0 <= sample.range_m <= opt.max_range_m
    if not ok:
        return 0.0 if opt.no_echo == "zero" else opt.max_range_m
    return sample.range_m


def encode_tritech_range(sample: AltimeterSample, opt: TritechOptions) -> bytes:
    """``[A]xxx.xxxm`` CR LF in the chosen digits variant."""
    ints, decs = _TRITECH_DIGITS[opt.digits]
    value = min(_tritech_value(sample, opt), 10.0**ints - 10.0**-decs)
    return f"{opt.address}{fixed(value, ints, decs)}m\r\n".encode("ascii")


def encode_padbt(sample: AltimeterSample, opt: TritechOptions) -> bytes:
    """``$PADBT,feet,f,metres,M,fathoms,F*hh``; empty values when there is no echo."""
    d = opt.nmea_decimals
    if sample.valid and math.isfinite(sample.range_m) and sample.range_m >= 0:
        m = sample.range_m
        vals = (f"{m / _M_PER_FT:.{d}f}", f"{m:.{d}f}", f"{m / _M_PER_FATHOM:.{d}f}")
    else:
        vals = ("", "", "")
    return frame(f"PADBT,{vals[0]},f,{vals[1]},M,{vals[2]},F")


def _tritech_line(opt: TritechOptions) -> Callable[[bytes], AltimeterReading]:
    ints, decs = _TRITECH_DIGITS[opt.digits]
    pattern = re.compile(rf"([A-H]?)(\d{{{ints}}}\.\d{{{decs}}})m")

    def decode_line(line: bytes) -> AltimeterReading:
        if line.startswith(b"$"):
            s = sentence(line, "PADBT", 6)
            f = s.fields
            if f[1] != "f" or f[3] != "M" or f[5] != "F":
                raise DecodeError("PADBT: bad unit fields")
            if f[2] == "":
                return AltimeterReading(NAN, False, line, "PADBT")
            return AltimeterReading(parse_number(f[2], "PADBT metres"), True, line, "PADBT")
        if not line.endswith(b"\r\n"):
            raise DecodeError("Tritech line must end CR LF")
        text = text_line(line)
        mt = pattern.fullmatch(text)
        if mt is None:
            raise DecodeError(f"not a Tritech {opt.digits} range line: {text[:20]!r}")
        value = float(mt.group(2))
        no_echo = value == 0.0 if opt.no_echo == "zero" else value >= opt.max_range_m
        return AltimeterReading(NAN if no_echo else value, not no_echo, line, "RANGE", mt.group(1))

    return decode_line


def make_tritech_parser(options: TritechOptions | None = None) -> LineParser[AltimeterReading]:
    return LineParser(_tritech_line(options or TritechOptions()))


def decode_tritech(data: bytes, options: TritechOptions | None = None) -> AltimeterReading:
    return strict(make_tritech_parser(options), data)


def answer_tritech(request: bytes, sample: AltimeterSample, options: TritechOptions) -> bytes | None:
    """The reply to an interrogation: ``Z`` (unaddressed) or the unit's own letter (addressed).

    The unit reacts to the single character; a trailing CR/LF from a terminal is tolerated.
    """
    cmd = request.rstrip(b"\r\n")
    wanted = (options.address or "Z").encode("ascii")
    return encode_tritech_range(sample, options) if cmd == wanted else None


# ---------------------------------------------------------------------------------------------
# Valeport VA500


@dataclass(frozen=True)
class Va500Options:
    """Valeport VA500 ``$PRVAT`` variants."""

    pressure_reference: str = choice("absolute", ("absolute", "sea"))
    """The spec vector (``0010.073,dBar`` at 0.115 m in air) shows absolute pressure."""
    no_echo_m: float = bounded(0.0, 0.0, 99.999)
    """Altitude printed with no echo (UNCONFIRMED: the manual at hand does not say)."""
    max_range_m: float = bounded(50.0, 0.1, 99.999)


def encode_prvat(sample: AltimeterSample, opt: Va500Options) -> bytes:
    """``$PRVAT,xx.xxx,M,xxxx.xxx,dBar*hh``: altitude m, pressure dBar."""
    ok = sample.valid and math.isfinite(sample.range_m) and 0.0 <= sample.range_m <= opt.max_range_m
    alt = sample.range_m if ok else opt.no_echo_m
    p = sample.pressure_dbar
    if math.isfinite(p) and opt.pressure_reference == "absolute":
        p += STANDARD_ATMOSPHERE_DBAR
    pres = fixed(min(p, 9999.999), 4, 3) if math.isfinite(p) else fixed(0.0, 4, 3)
    return frame(f"PRVAT,{fixed(min(alt, 99.999), 2, 3)},M,{pres},dBar")


def _va500_line(opt: Va500Options) -> Callable[[bytes], AltimeterReading]:
    def decode_line(line: bytes) -> AltimeterReading:
        s = sentence(line, "PRVAT", 4)
        f = s.fields
        if f[1] != "M" or f[3] != "dBar":
            raise DecodeError("PRVAT: bad unit fields")
        alt = parse_number(f[0], "PRVAT altitude")
        pres = parse_number(f[2], "PRVAT pressure")
        if opt.pressure_reference == "absolute":
            pres -= STANDARD_ATMOSPHERE_DBAR  # back to sea pressure, the sample's quantity
        ok = alt != opt.no_echo_m
        return AltimeterReading(alt if ok else NAN, ok, line, "PRVAT", pressure_dbar=pres)

    return decode_line


def make_va500_parser(options: Va500Options | None = None) -> LineParser[AltimeterReading]:
    return LineParser(_va500_line(options or Va500Options()), sync=b"$")


def decode_va500(data: bytes, options: Va500Options | None = None) -> AltimeterReading:
    return strict(make_va500_parser(options), data)


# ---------------------------------------------------------------------------------------------
# Benthos PSA-916


@dataclass(frozen=True)
class BenthosOptions:
    """Benthos PSA-916 ``Rxx.xx`` variants."""

    no_echo_m: float = bounded(0.0, 0.0, 99.99)
    """Range printed with no echo or out of the 0.80-99.99 m span (UNCONFIRMED)."""


_BENTHOS_MIN_M = 0.80
_BENTHOS_MAX_M = 99.99
_BENTHOS = re.compile(r"R(\d\d\.\d\d)")


def encode_benthos(sample: AltimeterSample, opt: BenthosOptions) -> bytes:
    """``Rxx.xx`` CR LF, metres."""
    r = sample.range_m
    # round before the span check so that 99.994 (prints 99.99) is in span and 99.996 is not
    ok = sample.valid and math.isfinite(r) and _BENTHOS_MIN_M <= round(r, 2) <= _BENTHOS_MAX_M
    return f"R{fixed(r if ok else opt.no_echo_m, 2, 2)}\r\n".encode("ascii")


def _benthos_line(opt: BenthosOptions) -> Callable[[bytes], AltimeterReading]:
    def decode_line(line: bytes) -> AltimeterReading:
        if not line.endswith(b"\r\n"):
            raise DecodeError("PSA-916 line must end CR LF")
        mt = _BENTHOS.fullmatch(text_line(line))
        if mt is None:
            raise DecodeError("not a PSA-916 range line")
        r = float(mt.group(1))
        ok = r != opt.no_echo_m and r >= _BENTHOS_MIN_M
        return AltimeterReading(r if ok else NAN, ok, line)

    return decode_line


def make_benthos_parser(options: BenthosOptions | None = None) -> LineParser[AltimeterReading]:
    return LineParser(_benthos_line(options or BenthosOptions()), sync=b"R")


def decode_benthos(data: bytes, options: BenthosOptions | None = None) -> AltimeterReading:
    return strict(make_benthos_parser(options), data)


PROTOCOLS: Mapping[str, Protocol] = {
    "tritech_pa500": Protocol(
        "tritech_pa500",
        TritechOptions,
        options_reader(TritechOptions),
        {"RANGE": encode_tritech_range, "PADBT": encode_padbt},
        {"RANGE": AltimeterSample, "PADBT": AltimeterSample},
        make_tritech_parser,
        decode_tritech,
        answer_tritech,
    ),
    "valeport_va500": Protocol(
        "valeport_va500",
        Va500Options,
        options_reader(Va500Options),
        {"PRVAT": encode_prvat},
        {"PRVAT": AltimeterSample},
        make_va500_parser,
        decode_va500,
    ),
    "benthos_psa916": Protocol(
        "benthos_psa916",
        BenthosOptions,
        options_reader(BenthosOptions),
        {"RANGE": encode_benthos},
        {"RANGE": AltimeterSample},
        make_benthos_parser,
        decode_benthos,
    ),
}
