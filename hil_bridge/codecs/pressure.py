"""Pressure and depth codecs: Paroscientific Digiquartz, Keller Series 30 bus, Valeport miniIPS, SBE 37.

Each device is one entry of :data:`PROTOCOLS`. Sources: protocols.md section 4; Paroscientific
"Digiquartz Broadband Intelligent Instruments" command set (``*ddsscc``: destination, source,
command; ``P3`` one pressure sample, ``P4`` continuous, ``UN`` units); Keller "Communication protocol
Series 30" (F48 initialise, F73 read a channel as IEEE754 float; CRC-16 as Modbus, i.e. init 0xFFFF,
reflected polynomial 0xA001, but sent HIGH byte first: the published F48 frame to the transparent
address 250 is ``FA 30 04 43`` and Modbus CRC-16 of ``FA 30`` is 0x0443); Valeport miniIPS2 manual
MANUAL-383434403-1 section 6 (``$PIPS``, Valeport Standard and CSV strings, unit characters);
Sea-Bird SBE 37 output format 1 (converted decimal).
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from enum import IntEnum

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.common import (
    LineParser,
    Protocol,
    bounded,
    choice,
    fixed,
    options_reader,
    parse_number,
    sentence,
    strict,
    text_line,
)
from hil_bridge.codecs.nmea_framing import checksum
from hil_bridge.errors import DecodeError
from sim_core.samples import CtdSample, PressureSample

__all__ = [
    "PROTOCOLS",
    "CtdLine",
    "DigiquartzOptions",
    "DigiquartzReading",
    "KellerFrame",
    "KellerFunction",
    "KellerOptions",
    "KellerParser",
    "MiniIpsOptions",
    "MiniIpsReading",
    "Sbe37Options",
    "keller_crc",
]

NAN = math.nan
STANDARD_ATMOSPHERE_DBAR = 10.1325

# ---------------------------------------------------------------------------------------------
# Paroscientific Digiquartz

# the UN command's unit codes and what one dbar is in each (Paroscientific manual, "UN" command)
DIGIQUARTZ_UNITS: Mapping[str, float] = {
    "psia": 1.450377377,  # 1 dbar = 10 kPa = 1.450377 psi
    "hpa": 100.0,
    "bar": 0.1,
    "kpa": 10.0,
    "mpa": 0.01,
    "inhg": 2.952998751,
    "mmhg": 75.00615613,
    "mh2o": 1.019716213,
}


@dataclass(frozen=True)
class DigiquartzOptions:
    """Digiquartz wire variants."""

    address: int = bounded(1, 1, 98)
    """The unit's ID (``*0100P3`` is addressed to 01; 99 is the global address)."""
    units: str = choice("psia", tuple(DIGIQUARTZ_UNITS))
    decimals: int = bounded(4, 0, 6)


@dataclass(frozen=True, slots=True)
class DigiquartzReading:
    """A ``*ddss`` + value reply. ``absolute_dbar`` is the value converted back from the units."""

    destination: int
    source: int
    value: float
    absolute_dbar: float
    raw: bytes

    @property
    def pressure_dbar(self) -> float:
        """Sea pressure, assuming a standard atmosphere (the instrument reads absolute pressure)."""
        return self.absolute_dbar - STANDARD_ATMOSPHERE_DBAR


def _digiquartz_reply(sample: PressureSample, opt: DigiquartzOptions, dest: int) -> bytes:
    value = sample.absolute_dbar * DIGIQUARTZ_UNITS[opt.units]
    return f"*{dest:02d}{opt.address:02d}{value:.{opt.decimals}f}\r\n".encode("ascii")


def encode_digiquartz(sample: PressureSample, opt: DigiquartzOptions) -> bytes:
    """One ``*0001`` + pressure line (what P3 answers and what P4 repeats), addressed to the host 00."""
    return _digiquartz_reply(sample, opt, 0)


_DQ_REPLY = re.compile(r"\*(\d\d)(\d\d)(-?\d+(\.\d+)?)")
_DQ_REQUEST = re.compile(rb"\*(\d\d)(\d\d)(P3|P4)\r?\n?")


def _digiquartz_line(opt: DigiquartzOptions) -> Callable[[bytes], DigiquartzReading]:
    def decode_line(line: bytes) -> DigiquartzReading:
        if not line.endswith(b"\r\n"):
            raise DecodeError("Digiquartz reply must end CR LF")
        mt = _DQ_REPLY.fullmatch(text_line(line))
        if mt is None:
            raise DecodeError("not a Digiquartz *ddss reply")
        value = float(mt.group(3))
        return DigiquartzReading(
            int(mt.group(1)), int(mt.group(2)), value, value / DIGIQUARTZ_UNITS[opt.units], line
        )

    return decode_line


def make_digiquartz_parser(options: DigiquartzOptions | None = None) -> LineParser[DigiquartzReading]:
    return LineParser(_digiquartz_line(options or DigiquartzOptions()), sync=b"*")


def decode_digiquartz(data: bytes, options: DigiquartzOptions | None = None) -> DigiquartzReading:
    return strict(make_digiquartz_parser(options), data)


def answer_digiquartz(request: bytes, sample: PressureSample, options: DigiquartzOptions) -> bytes | None:
    """Reply to ``*ddssP3`` / ``*ddssP4`` sent to this unit's ID or the global ID 99.

    The reply goes back to the requester: destination = the request's source. For P4 this is the
    first line of the continuous stream; the scheduler repeats ``P4`` at the profile's rate.
    """
    mt = _DQ_REQUEST.fullmatch(request)
    if mt is None:
        return None
    dest, src = int(mt.group(1)), int(mt.group(2))
    if dest not in (options.address, 99):
        return None
    return _digiquartz_reply(sample, options, src)


# ---------------------------------------------------------------------------------------------
# Keller Series 30 bus


def _crc16_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0xA001 if c & 1 else c >> 1
        table.append(c)
    return tuple(table)


_CRC16 = _crc16_table()


def keller_crc(data: bytes) -> int:
    """Keller bus CRC-16: Modbus's (init 0xFFFF, reflected poly 0xA001); Keller sends it high byte first."""
    crc = 0xFFFF
    for b in data:
        crc = (crc >> 8) ^ _CRC16[(crc ^ b) & 0xFF]
    return crc


def _with_crc(body: bytes) -> bytes:
    return body + keller_crc(body).to_bytes(2, "big")


class KellerFunction(IntEnum):
    F48_INIT = 48
    F73_READ = 73


class KellerChannel(IntEnum):
    """F73 channel numbers (Keller Series 30 protocol)."""

    CH0 = 0
    P1 = 1
    P2 = 2
    T = 3
    TOB1 = 4
    TOB2 = 5


KELLER_TRANSPARENT_ADDRESS = 250
"""Every device answers on 250 whatever its own address (used to find a single device on the bus)."""

# one row per frame: (function, is_reply) -> total length including the CRC; the parser tries them
_KELLER_LENGTHS: Mapping[tuple[int, bool], int] = {
    (KellerFunction.F48_INIT, False): 4,  # addr 48 CRC CRC
    (KellerFunction.F48_INIT, True): 10,  # addr 48 class group year week buffer status CRC CRC
    (KellerFunction.F73_READ, False): 5,  # addr 73 channel CRC CRC
    (KellerFunction.F73_READ, True): 9,  # addr 73 B3 B2 B1 B0 status CRC CRC
}
_KELLER_EXCEPTION_LENGTH = 5  # addr (function | 0x80) code CRC CRC
_KELLER_CODES = re.compile(rb"[\x30\x49\xb0\xc9]")  # 48, 73 and their exception forms


@dataclass(frozen=True)
class KellerOptions:
    """Keller Series 30 device settings."""

    address: int = bounded(1, 1, 250)
    pressure_reference: str = choice("absolute", ("absolute", "sea"))
    """PAA sensors read absolute pressure, PR/PA (gauge) ones sea pressure."""
    channel: int = choice(1, tuple(int(c) for c in KellerChannel))
    """The channel the F73 encoder sends (the answer uses the channel asked for)."""
    device_class: int = bounded(5, 0, 255)
    """F48 reply: class 5 = Series 30 digital transmitter."""
    device_group: int = bounded(20, 0, 255)
    firmware_year: int = bounded(10, 0, 255)
    firmware_week: int = bounded(20, 0, 255)
    status: int = bounded(0, 0, 255)
    """The STAT byte sent with every reply (0: no error flags)."""


@dataclass(frozen=True, slots=True)
class KellerFrame:
    """One CRC-verified Keller bus frame, request or reply.

    ``value`` is the F73 float (bar for P1/P2, degC for T/TOB1/TOB2), ``channel`` the channel an F73
    request asks for, ``exception`` the error code of an exception reply.
    """

    address: int
    function: int
    is_reply: bool
    raw: bytes
    channel: int | None = None
    value: float = NAN
    status: int | None = None
    device: tuple[int, int, int, int, int] | None = None
    """F48 reply: class, group, firmware year, firmware week, buffer size."""
    exception: int | None = None
    pressure_dbar: float = NAN
    """F73 reply read as ``options.channel`` says: sea pressure (P1/CH0), nan for other channels."""
    temperature_c: float = NAN
    """F73 reply of a temperature channel (T, TOB1, TOB2)."""


def _keller_value(sample: PressureSample, channel: int, opt: KellerOptions) -> float:
    if channel in (KellerChannel.P1, KellerChannel.CH0):
        dbar = sample.absolute_dbar if opt.pressure_reference == "absolute" else sample.pressure_dbar
        return dbar / 10.0  # bar
    if channel == KellerChannel.P2:
        return sample.atmosphere_dbar / 10.0
    return sample.temperature_c


def encode_keller_f73(sample: PressureSample, opt: KellerOptions, channel: int | None = None) -> bytes:
    """F73 reply ``addr 73 B3 B2 B1 B0 STAT CRC_H CRC_L`` (IEEE754 single, big-endian)."""
    ch = opt.channel if channel is None else channel
    body = struct.pack(">BBfB", opt.address, KellerFunction.F73_READ, _keller_value(sample, ch, opt), opt.status)
    return _with_crc(body)


def encode_keller_f48(sample: PressureSample, opt: KellerOptions) -> bytes:
    """F48 reply ``addr 48 class group year week buffer STAT CRC_H CRC_L``."""
    body = bytes(
        [
            opt.address,
            KellerFunction.F48_INIT,
            opt.device_class,
            opt.device_group,
            opt.firmware_year,
            opt.firmware_week,
            10,  # receive buffer size in bytes
            opt.status,
        ]
    )
    return _with_crc(body)


def keller_request(address: int, function: int, channel: int | None = None) -> bytes:
    """A master's request frame (what a flight computer sends): ``addr F [channel] CRC_H CRC_L``."""
    body = bytes([address, function]) if channel is None else bytes([address, function, channel])
    return _with_crc(body)


def _keller_frame(data: bytes, is_reply: bool) -> KellerFrame:
    addr, fn = data[0], data[1]
    if fn & 0x80:
        return KellerFrame(addr, fn & 0x7F, True, data, exception=data[2])
    if fn == KellerFunction.F48_INIT:
        if not is_reply:
            return KellerFrame(addr, fn, False, data)
        return KellerFrame(addr, fn, True, data, status=data[7], device=(data[2], data[3], data[4], data[5], data[6]))
    if not is_reply:
        return KellerFrame(addr, fn, False, data, channel=data[2])
    (value,) = struct.unpack(">f", data[2:6])
    return KellerFrame(addr, fn, True, data, value=value, status=data[6])


def _interpret(frame: KellerFrame, opt: KellerOptions | None) -> KellerFrame:
    """Fill the sample-unit fields of an F73 reply: the reply does not name its channel, the options do."""
    if opt is None or not frame.is_reply or frame.function != KellerFunction.F73_READ or frame.exception is not None:
        return frame
    if opt.channel in (KellerChannel.P1, KellerChannel.CH0):
        dbar = frame.value * 10.0
        if opt.pressure_reference == "absolute":
            dbar -= STANDARD_ATMOSPHERE_DBAR
        return replace(frame, pressure_dbar=dbar)
    if opt.channel in (KellerChannel.T, KellerChannel.TOB1, KellerChannel.TOB2):
        return replace(frame, temperature_c=frame.value)
    return frame


class KellerParser(PushParser[KellerFrame]):
    """Bus sniffer for Keller frames, requests and replies.

    Frames have no delimiter: at each position the candidate lengths of the function code are tried,
    shortest first, and the first whose CRC matches wins; a position where none matches is one byte of
    garbage (the 1/65536 chance of a false CRC match on noise is inherent to the bus protocol).
    """

    def __init__(self, options: KellerOptions | None = None) -> None:
        super().__init__()
        self.options = options

    def _next(self, buf: bytearray, pos: int) -> Step[KellerFrame]:
        avail = len(buf) - pos
        if avail < 2:
            return Step(0)
        fn = buf[pos + 1]
        cands = sorted((n, reply) for (f, reply), n in _KELLER_LENGTHS.items() if f == fn)
        if fn & 0x80 and fn & 0x7F in (KellerFunction.F48_INIT, KellerFunction.F73_READ):
            cands = [(_KELLER_EXCEPTION_LENGTH, True)]
        if not cands:
            # skip straight to the next byte that could be a frame's address (one before a known code)
            mt = _KELLER_CODES.search(buf, pos + 2)
            return Step((mt.start() - 1 if mt else len(buf) - 1) - pos)
        for n, reply in cands:
            if avail < n:
                return Step(0)  # wait: a longer frame may still complete
            chunk = bytes(buf[pos : pos + n])
            if keller_crc(chunk[:-2]) == int.from_bytes(chunk[-2:], "big"):
                return Step(n, _interpret(_keller_frame(chunk, reply), self.options))
        return Step(1, error="crc mismatch")


def make_keller_parser(options: KellerOptions | None = None) -> KellerParser:
    return KellerParser(options)


def decode_keller(data: bytes, options: KellerOptions | None = None) -> KellerFrame:
    """Exactly one Keller frame, CRC checked; DecodeError otherwise."""
    data = bytes(data)
    if len(data) < 4:
        raise DecodeError("Keller frame too short")
    if keller_crc(data[:-2]) != int.from_bytes(data[-2:], "big"):
        raise DecodeError("crc mismatch")
    fn = data[1]
    if fn & 0x80:
        if fn & 0x7F not in (KellerFunction.F48_INIT, KellerFunction.F73_READ) or len(data) != 5:
            raise DecodeError("bad Keller exception frame")
        return _keller_frame(data, True)
    for (f, reply), n in _KELLER_LENGTHS.items():
        if f == fn and n == len(data):
            return _interpret(_keller_frame(data, reply), options)
    raise DecodeError(f"unknown Keller function {fn} with length {len(data)}")


def answer_keller(request: bytes, sample: PressureSample, options: KellerOptions) -> bytes | None:
    """Reply to F48 / F73 requests for this address (or 250); None for others or a bad CRC.

    An unknown channel gets exception 2 (illegal data address), as the device does; a frame that is
    not a valid request for us gets silence (a bus slave never answers a corrupt frame).
    """
    try:
        frame = decode_keller(request)
    except DecodeError:
        return None
    if frame.is_reply or frame.address not in (options.address, KELLER_TRANSPARENT_ADDRESS):
        return None
    if frame.function == KellerFunction.F48_INIT:
        return encode_keller_f48(sample, options)
    if frame.channel not in tuple(int(c) for c in KellerChannel):
        return _with_crc(bytes([options.address, KellerFunction.F73_READ | 0x80, 2]))
    return encode_keller_f73(sample, options, frame.channel)


# ---------------------------------------------------------------------------------------------
# Valeport miniIPS

# unit characters (#018) and what one dbar (or one metre of depth) is in each
_MINIIPS_UNITS: Mapping[str, tuple[str, float]] = {
    "m": ("pressure", 100.0),  # mBar
    "d": ("pressure", 1.0),  # dBar (the instrument's default)
    "B": ("pressure", 0.1),  # Bar
    "M": ("depth", 1.0),  # metres of sea water
    "f": ("depth", 1.0 / 0.3048),  # feet
    "P": ("pressure", 1.450377377),  # psi
}


@dataclass(frozen=True)
class MiniIpsOptions:
    """miniIPS / miniIPS2 output settings."""

    units: str = choice("d", tuple(_MINIIPS_UNITS))
    show_units: bool = True
    """#020: with it off, the manual's strings drop the unit (``$PIPS,0001.00,*19``)."""


@dataclass(frozen=True, slots=True)
class MiniIpsReading:
    """A miniIPS value in its units; ``pressure_dbar`` or ``depth_m`` is set depending on them."""

    kind: str
    value: float
    unit: str
    raw: bytes
    std_dev: float = NAN
    pressure_dbar: float = NAN
    depth_m: float = NAN


def _miniips_value(sample: PressureSample, opt: MiniIpsOptions) -> float:
    what, scale = _MINIIPS_UNITS[opt.units]
    return (sample.depth_m if what == "depth" else sample.pressure_dbar) * scale


def encode_pips(sample: PressureSample, opt: MiniIpsOptions) -> bytes:
    """``$PIPS,xxxx.xx,y*zz``.

    Without the unit character the manual's example ``$PIPS,0001.00,*19`` keeps the comma but its
    checksum covers only ``PIPS,0001.00`` (0x19; with the comma it would be 0x35): emulated as printed.
    """
    value = fixed(_miniips_value(sample, opt), 4, 2)
    if opt.show_units:
        body = f"PIPS,{value},{opt.units}"
        return f"${body}*{checksum(body.encode('ascii')):02X}\r\n".encode("ascii")
    body = f"PIPS,{value}"
    return f"${body},*{checksum(body.encode('ascii')):02X}\r\n".encode("ascii")


def encode_miniips_standard(sample: PressureSample, opt: MiniIpsOptions) -> bytes:
    """Valeport Standard (#013;7): ``xxxx.xxx,y,z.zzz`` (value, unit, standard deviation)."""
    value = fixed(_miniips_value(sample, opt), 4, 3)
    unit = f",{opt.units}" if opt.show_units else ""
    return f"{value}{unit},0.000\r\n".encode("ascii")


def encode_miniips_csv(sample: PressureSample, opt: MiniIpsOptions) -> bytes:
    """Valeport CSV (#013;0): ``xxxx.xxx,y``."""
    value = fixed(_miniips_value(sample, opt), 4, 3)
    return f"{value},{opt.units}\r\n".encode("ascii")


def _miniips_reading(
    kind: str, value: float, unit: str, raw: bytes, opt: MiniIpsOptions, *, sd: float
) -> MiniIpsReading:
    u = unit or opt.units
    if u not in _MINIIPS_UNITS:
        raise DecodeError(f"miniIPS: unknown unit {u[:3]!r}")
    what, scale = _MINIIPS_UNITS[u]
    if what == "depth":
        return MiniIpsReading(kind, value, u, raw, sd, depth_m=value / scale)
    return MiniIpsReading(kind, value, u, raw, sd, pressure_dbar=value / scale)


def _miniips_line(opt: MiniIpsOptions) -> Callable[[bytes], MiniIpsReading]:
    def decode_line(line: bytes) -> MiniIpsReading:
        if line.startswith(b"$"):
            body = line.rstrip(b"\r\n")
            # the unit-less form's checksum leaves out the trailing comma (see encode_pips)
            if re.fullmatch(rb"\$PIPS,[-0-9.]+,\*[0-9A-F]{2}", body):
                star = body.rindex(b"*")
                if int(body[star + 1 :], 16) != checksum(body[1 : star - 1]):
                    raise DecodeError("checksum mismatch")
                value = parse_number(body[6 : star - 1], "PIPS value")
                return _miniips_reading("PIPS", value, "", line, opt, sd=NAN)
            s = sentence(line, "PIPS", 2)
            return _miniips_reading("PIPS", parse_number(s.fields[0], "PIPS value"), s.fields[1], line, opt, sd=NAN)
        if not line.endswith(b"\r\n"):
            raise DecodeError("miniIPS line must end CR LF")
        parts = text_line(line).split(",")
        if len(parts) == 3:
            kind, unit, sd = "STANDARD", parts[1], parse_number(parts[2], "miniIPS std dev")
        elif len(parts) == 2 and not parts[1][:1].isdigit():
            kind, unit, sd = "CSV", parts[1], NAN
        elif len(parts) == 2:
            kind, unit, sd = "STANDARD", "", parse_number(parts[1], "miniIPS std dev")
        else:
            raise DecodeError("not a miniIPS line")
        if len(unit) > 1:
            raise DecodeError("miniIPS: bad unit field")
        return _miniips_reading(kind, parse_number(parts[0], "miniIPS value"), unit, line, opt, sd=sd)

    return decode_line


def make_miniips_parser(options: MiniIpsOptions | None = None) -> LineParser[MiniIpsReading]:
    return LineParser(_miniips_line(options or MiniIpsOptions()))


def decode_miniips(data: bytes, options: MiniIpsOptions | None = None) -> MiniIpsReading:
    return strict(make_miniips_parser(options), data)


# ---------------------------------------------------------------------------------------------
# Sea-Bird SBE 37 (CTD-style line)


@dataclass(frozen=True)
class Sbe37Options:
    """SBE 37 output format 1 (converted engineering units) settings."""

    conductivity_units: str = choice("S/m", ("S/m", "mS/cm"))
    salinity: bool = False
    """OutputSal=Y adds salinity (PSU)."""
    sound_speed: bool = False
    """OutputSV=Y adds sound speed (m/s)."""
    padded: bool = False
    """Right-justify the fields in their SBE widths (``tttt.tttt, cc.ccccc, pppp.ppp``)."""


@dataclass(frozen=True, slots=True)
class CtdLine:
    """One SBE 37 line in sample units (conductivity S/m whatever the wire units)."""

    temperature_c: float
    conductivity_s_m: float
    pressure_dbar: float
    raw: bytes
    salinity_psu: float = NAN
    sound_speed_m_s: float = NAN


# (field, decimals, padded width): one row per column, shared by encoder and decoder
_SBE_COLUMNS: tuple[tuple[str, int, int], ...] = (
    ("temperature_c", 4, 9),
    ("conductivity_s_m", 5, 9),
    ("pressure_dbar", 3, 9),
    ("salinity_psu", 4, 9),
    ("sound_speed_m_s", 3, 9),
)


def _sbe_columns(opt: Sbe37Options) -> tuple[tuple[str, int, int], ...]:
    cols = _SBE_COLUMNS[:3]
    if opt.salinity:
        cols += (_SBE_COLUMNS[3],)
    if opt.sound_speed:
        cols += (_SBE_COLUMNS[4],)
    return cols


def encode_sbe37(sample: CtdSample, opt: Sbe37Options) -> bytes:
    """``tt.tttt, c.ccccc, p.ppp[, s.ssss][, v.vvv]`` CR LF."""
    scale = 10.0 if opt.conductivity_units == "mS/cm" else 1.0
    out = []
    for name, dec, width in _sbe_columns(opt):
        v = getattr(sample, name) * (scale if name == "conductivity_s_m" else 1.0)
        v = 0.0 if not math.isfinite(v) else v
        s = f"{v:.{dec}f}"
        if s.startswith("-") and float(s) == 0.0:
            s = s[1:]
        out.append(s.rjust(width) if opt.padded else s)
    return (", ".join(out) + "\r\n").encode("ascii")


def _sbe_line(opt: Sbe37Options) -> Callable[[bytes], CtdLine]:
    cols = _sbe_columns(opt)
    scale = 10.0 if opt.conductivity_units == "mS/cm" else 1.0

    def decode_line(line: bytes) -> CtdLine:
        if not line.endswith(b"\r\n"):
            raise DecodeError("SBE 37 line must end CR LF")
        parts = text_line(line).split(",")
        if len(parts) != len(cols):
            raise DecodeError(f"SBE 37: expected {len(cols)} columns, got {len(parts)}")
        vals = {name: parse_number(p.strip(" "), name) for (name, _, _), p in zip(cols, parts, strict=True)}
        vals["conductivity_s_m"] /= scale
        return CtdLine(raw=line, **vals)

    return decode_line


def make_sbe37_parser(options: Sbe37Options | None = None) -> LineParser[CtdLine]:
    return LineParser(_sbe_line(options or Sbe37Options()))


def decode_sbe37(data: bytes, options: Sbe37Options | None = None) -> CtdLine:
    return strict(make_sbe37_parser(options), data)


PROTOCOLS: Mapping[str, Protocol] = {
    "paroscientific_digiquartz": Protocol(
        "paroscientific_digiquartz",
        DigiquartzOptions,
        options_reader(DigiquartzOptions),
        {"P3": encode_digiquartz, "P4": encode_digiquartz},
        {"P3": PressureSample, "P4": PressureSample},
        make_digiquartz_parser,
        decode_digiquartz,
        answer_digiquartz,
    ),
    "keller_s30": Protocol(
        "keller_s30",
        KellerOptions,
        options_reader(KellerOptions),
        {"F73": encode_keller_f73, "F48": encode_keller_f48},
        {"F73": PressureSample, "F48": PressureSample},
        make_keller_parser,
        decode_keller,
        answer_keller,
    ),
    "valeport_miniips": Protocol(
        "valeport_miniips",
        MiniIpsOptions,
        options_reader(MiniIpsOptions),
        {"PIPS": encode_pips, "STANDARD": encode_miniips_standard, "CSV": encode_miniips_csv},
        {"PIPS": PressureSample, "STANDARD": PressureSample, "CSV": PressureSample},
        make_miniips_parser,
        decode_miniips,
    ),
    "seabird_sbe37": Protocol(
        "seabird_sbe37",
        Sbe37Options,
        options_reader(Sbe37Options),
        {"CTD": encode_sbe37},
        {"CTD": CtdSample},
        make_sbe37_parser,
        decode_sbe37,
    ),
}
