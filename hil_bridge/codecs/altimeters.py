"""Altimeter codecs: Tritech PA200/PA500, Valeport VA500 ``$PRVAT``, Benthos PSA-916.

(NMEA DBT/DPT live in the NMEA 0183 codec.) Each device is one entry of :data:`PROTOCOLS`.

The helpers the line-oriented codecs share live in :mod:`hil_bridge.codecs.common`.

Sources: Tritech Altimeter Product Manual 0286-SOM-00001 issue 09 (output strings 2P3/3P2/3P3,
``$PADBT``, switch table: interrogate character ``Z`` or ``A``-``H``, addressed replies prefixed by
the address letter, output if no echo "zero" or "maximum"); protocols.md section 4 (VA500 vector,
PSA-916 format).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from hil_bridge.codecs.common import (
    LineParser,
    Protocol,
    bounded,
    checked_options,
    choice,
    fixed,
    options_reader,
    parse_number,
    sentence,
    strict,
    text_line,
)
from hil_bridge.codecs.nmea_framing import frame
from hil_bridge.errors import DecodeError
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
