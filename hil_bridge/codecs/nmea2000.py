"""NMEA 2000 on CAN: PGNs 129025, 129026, 127250, 128267, 130311 and the fast-packet 129029.

Encoders return lists of python-can ``can.Message`` (29-bit identifiers, ``is_extended_id=True``);
the parser is fed ``can.Message`` objects, not bytes, and reassembles fast packets.

Layouts are canboat's (the field tables below match ``canboat.json`` as shipped inside the
``nmea2000`` package: bit offset, length, signedness, resolution). Every field is little-endian;
reserved bits are sent as 1; a value that is not available is the field's maximum (all ones for
unsigned, 0x7F.. for signed), and a valid value is clamped below the top 2 codes, which NMEA 2000
reserves ("out of range", "reserved") on fields of 8 bits or more.

CAN identifier (protocols.md section 6): priority bits 28-26, reserved 25, data page 24, PF 23-16,
PS 15-8, source 7-0; for PDU2 (PF >= 240) it is ``prio << 26 | PGN << 8 | src``; every PGN here is
PDU2 and broadcast.

Sequence identifiers (SID) and the fast-packet sequence counter come from the sample time (one per
100 ms step), so that the encoder stays pure and messages of one epoch share a SID.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import can

from hil_bridge.codecs.base import ParserStats
from hil_bridge.codecs.common import bounded, choice, options_reader
from hil_bridge.errors import DecodeError
from sim_core.samples import AltimeterSample, CtdSample, GpsSample, HeadingSample

__all__ = [
    "ENCODERS",
    "FAST_PACKET_PGNS",
    "LAYOUTS",
    "PROTOCOL",
    "SAMPLE_TYPES",
    "FastPacketParser",
    "N2kField",
    "N2kMessage",
    "Options",
    "can_id",
    "decode",
    "encode_fields",
    "make_parser",
    "options_from_dict",
    "split_can_id",
]

PROTOCOL = "nmea2000"
NAN = math.nan
_NS_PER_DAY = 86_400 * 1_000_000_000


class N2kField(NamedTuple):
    """One field of a PGN: canboat name, bit offset and length, signed, resolution (wire units)."""

    name: str
    offset: int
    bits: int
    signed: bool = False
    scale: float = 1.0


def _f(name: str, offset: int, bits: int, signed: bool = False, scale: float = 1.0) -> N2kField:
    return N2kField(name, offset, bits, signed, scale)


# one table per PGN, shared by encoder and decoder: (fields, payload bytes, default priority)
LAYOUTS: Mapping[int, tuple[tuple[N2kField, ...], int, int]] = {
    129025: (  # Position, Rapid Update
        (_f("latitude", 0, 32, True, 1e-7), _f("longitude", 32, 32, True, 1e-7)),  # deg
        8,
        2,
    ),
    129026: (  # COG & SOG, Rapid Update
        (
            _f("sid", 0, 8),
            _f("cogReference", 8, 2),  # 0 true, 1 magnetic
            _f("cog", 16, 16, False, 1e-4),  # rad
            _f("sog", 32, 16, False, 0.01),  # m/s
        ),
        8,
        2,
    ),
    127250: (  # Vessel Heading
        (
            _f("sid", 0, 8),
            _f("heading", 8, 16, False, 1e-4),  # rad
            _f("deviation", 24, 16, True, 1e-4),  # rad
            _f("variation", 40, 16, True, 1e-4),  # rad
            _f("reference", 56, 2),  # 0 true, 1 magnetic
        ),
        8,
        2,
    ),
    128267: (  # Water Depth
        (
            _f("sid", 0, 8),
            _f("depth", 8, 32, False, 0.01),  # m below the transducer
            _f("offset", 40, 16, True, 0.001),  # m: + transducer to waterline, - transducer to keel
            _f("range", 56, 8, False, 10.0),  # m: the sounder's range setting
        ),
        8,
        3,
    ),
    130311: (  # Environmental Parameters
        (
            _f("sid", 0, 8),
            _f("temperatureSource", 8, 6),  # 0 sea temperature
            _f("humiditySource", 14, 2),
            _f("temperature", 16, 16, False, 0.01),  # K
            _f("humidity", 32, 16, True, 0.004),  # %
            _f("atmosphericPressure", 48, 16, False, 100.0),  # Pa
        ),
        8,
        5,
    ),
    129029: (  # GNSS Position Data (fast packet; no reference-station entries)
        (
            _f("sid", 0, 8),
            _f("date", 8, 16),  # days since 1970-01-01
            _f("time", 24, 32, False, 1e-4),  # s since midnight
            _f("latitude", 56, 64, True, 1e-16),  # deg
            _f("longitude", 120, 64, True, 1e-16),  # deg
            _f("altitude", 184, 64, True, 1e-6),  # m
            _f("gnssType", 248, 4),  # 0 GPS
            _f("method", 252, 4),  # 0 no fix, 1 GNSS, 2 DGNSS, 3 precise, 4 RTK fixed, 5 RTK float, 6 DR
            _f("integrity", 256, 2),
            _f("numberOfSvs", 264, 8),
            _f("hdop", 272, 16, True, 0.01),
            _f("pdop", 288, 16, True, 0.01),
            _f("geoidalSeparation", 304, 32, True, 0.01),  # m
            _f("referenceStations", 336, 8),
        ),
        43,
        3,
    ),
}

FAST_PACKET_PGNS = frozenset({129029})

# ---------------------------------------------------------------------------------------------
# identifiers and bit packing


def can_id(pgn: int, priority: int, source: int, destination: int = 0xFF) -> int:
    """The 29-bit identifier. PDU1 PGNs (PF < 240) carry the destination in PS."""
    pf = (pgn >> 8) & 0xFF
    if pf < 240:
        pgn = (pgn & 0x3FF00) | destination
    return (priority & 0x7) << 26 | (pgn & 0x3FFFF) << 8 | (source & 0xFF)


def split_can_id(ident: int) -> tuple[int, int, int, int]:
    """``(pgn, priority, source, destination)`` of a 29-bit identifier."""
    priority = (ident >> 26) & 0x7
    pgn = (ident >> 8) & 0x3FFFF
    source = ident & 0xFF
    if (pgn >> 8) & 0xFF < 240:
        return pgn & 0x3FF00, priority, source, pgn & 0xFF
    return pgn, priority, source, 0xFF


def _limits(f: N2kField) -> tuple[int, int, int]:
    """(lowest valid, highest valid, not-available) raw values."""
    if f.signed:
        na = (1 << (f.bits - 1)) - 1
        lo = -(1 << (f.bits - 1))
    else:
        na = (1 << f.bits) - 1
        lo = 0
    hi = na - 2 if f.bits >= 8 else na - 1
    return lo, hi, na


def _scaled(raw: int, scale: float) -> float | int:
    if scale == 1.0:
        return raw
    inv = round(1.0 / scale)
    # dividing by the exact integer 1e16 rounds once; multiplying by the inexact 1e-16 rounds twice
    return raw / inv if inv > 1 and abs(1.0 / inv - scale) < 1e-12 * scale else raw * scale


def encode_fields(pgn: int, values: Mapping[str, float | int | None]) -> bytes:
    """Pack physical ``values`` (wire units, None/nan = not available) into the PGN's payload."""
    fields, nbytes, _ = LAYOUTS[pgn]
    word = (1 << (8 * nbytes)) - 1  # reserved and absent fields: all ones
    for f in fields:
        lo, hi, na = _limits(f)
        v = values.get(f.name)
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            raw = na
        else:
            raw = min(max(round(v / f.scale), lo), hi)  # (v / 1e-4 is within an ulp of v * 1e4)
        mask = (1 << f.bits) - 1
        word &= ~(mask << f.offset)
        word |= (raw & mask) << f.offset
    return word.to_bytes(nbytes, "little")


def decode_fields(pgn: int, payload: bytes) -> dict[str, float | int | None]:
    """Unpack a payload; not-available values become None, scaled fields floats in wire units."""
    fields, nbytes, _ = LAYOUTS[pgn]
    if len(payload) < nbytes:
        raise DecodeError(f"PGN {pgn}: {len(payload)} bytes, expected {nbytes}")
    word = int.from_bytes(payload[:nbytes], "little")
    out: dict[str, float | int | None] = {}
    for f in fields:
        raw = (word >> f.offset) & ((1 << f.bits) - 1)
        if f.signed and raw >= 1 << (f.bits - 1):
            raw -= 1 << f.bits
        _, hi, na = _limits(f)
        if raw == na:
            out[f.name] = None
        elif raw > hi:
            raise DecodeError(f"PGN {pgn}: {f.name} holds a reserved/out-of-range code")
        else:
            out[f.name] = _scaled(raw, f.scale)
    return out


# ---------------------------------------------------------------------------------------------
# options, messages


@dataclass(frozen=True)
class Options:
    """NMEA 2000 node settings."""

    source_address: int = bounded(0x23, 0, 251)
    priority: int = bounded(-1, -1, 7)
    """-1: each PGN's default priority (129025/129026/127250: 2, 128267/129029: 3, 130311: 5)."""
    heading_reference: str = choice("true", ("true", "magnetic"))
    depth_offset_m: float = bounded(0.0, -32.0, 32.0)
    """128267 offset: + distance transducer to waterline, - transducer to keel."""
    depth_range_m: float = bounded(-1.0, -1.0, 2540.0)
    """128267 range setting; -1 = not available."""
    gnss_type: int = bounded(0, 0, 8)
    """129029: 0 GPS, 1 GLONASS, 2 GPS+GLONASS, ..."""
    temperature_source: int = bounded(0, 0, 63)
    """130311: 0 sea temperature."""


options_from_dict = options_reader(Options)


@dataclass(frozen=True, slots=True)
class N2kMessage:
    """One decoded PGN. ``values`` are in sample units: degrees, m, m/s, degC, Pa, UTC ns; None = n/a."""

    pgn: int
    priority: int
    source: int
    destination: int
    values: Mapping[str, float | int | None]
    raw: bytes
    """The reassembled payload."""
    frames: int = 1


_DEG = 180.0 / math.pi


def _rad(deg: float) -> float | None:
    return math.radians(deg) if math.isfinite(deg) else None


def _sid(t_ns: int) -> int:
    return (t_ns // 100_000_000) % 253  # 253-255 are reserved / not available


def _fast_frames(payload: bytes, seq: int) -> list[bytes]:
    """Fast packet: frame 0 ``[seq<<5|0, len, 6 bytes]``, frame n ``[seq<<5|n, 7 bytes]``, 0xFF pad."""
    chunks = [bytes([seq << 5, len(payload)]) + payload[:6]]
    rest = payload[6:]
    n = 1
    while rest:
        chunks.append(bytes([seq << 5 | n]) + rest[:7])
        rest = rest[7:]
        n += 1
    return [c.ljust(8, b"\xff") for c in chunks]


def _messages(pgn: int, payload: bytes, opt: Options, t_ns: int) -> list[can.Message]:
    prio = LAYOUTS[pgn][2] if opt.priority < 0 else opt.priority
    ident = can_id(pgn, prio, opt.source_address)
    frames = _fast_frames(payload, (t_ns // 100_000_000) % 8) if pgn in FAST_PACKET_PGNS else [payload]
    ts = t_ns / 1e9
    return [can.Message(timestamp=ts, arbitration_id=ident, is_extended_id=True, data=d) for d in frames]


def encode_129025(sample: GpsSample, opt: Options) -> list[can.Message]:
    ok = sample.valid
    payload = encode_fields(
        129025, {"latitude": sample.lat_deg if ok else None, "longitude": sample.lon_deg if ok else None}
    )
    return _messages(129025, payload, opt, sample.t_ns)


def encode_129026(sample: GpsSample, opt: Options) -> list[can.Message]:
    ok = sample.valid
    payload = encode_fields(
        129026,
        {
            "sid": _sid(sample.t_ns),
            "cogReference": 0,
            "cog": _rad(sample.cog_deg % 360.0) if ok else None,
            "sog": sample.sog_m_s if ok else None,
        },
    )
    return _messages(129026, payload, opt, sample.t_ns)


def encode_127250(sample: HeadingSample, opt: Options) -> list[can.Message]:
    mag = opt.heading_reference == "magnetic"
    heading = sample.heading_mag_deg if mag else sample.heading_true_deg
    payload = encode_fields(
        127250,
        {
            "sid": _sid(sample.t_ns),
            "heading": _rad(heading % 360.0),
            "deviation": _rad(sample.deviation_deg),
            "variation": _rad(sample.variation_deg),
            "reference": 1 if mag else 0,
        },
    )
    return _messages(127250, payload, opt, sample.t_ns)


def encode_128267(sample: AltimeterSample, opt: Options) -> list[can.Message]:
    payload = encode_fields(
        128267,
        {
            "sid": _sid(sample.t_ns),
            "depth": sample.range_m if sample.valid else None,
            "offset": opt.depth_offset_m,
            "range": opt.depth_range_m if opt.depth_range_m >= 0 else None,
        },
    )
    return _messages(128267, payload, opt, sample.t_ns)


def encode_130311(sample: CtdSample, opt: Options) -> list[can.Message]:
    payload = encode_fields(
        130311,
        {
            "sid": _sid(sample.t_ns),
            "temperatureSource": opt.temperature_source,
            "humiditySource": None,
            "temperature": sample.temperature_c + 273.15,
            "humidity": None,
            "atmosphericPressure": None,
        },
    )
    return _messages(130311, payload, opt, sample.t_ns)


def encode_129029(sample: GpsSample, opt: Options) -> list[can.Message]:
    ok = sample.valid
    # round to the 1e-4 s grid BEFORE splitting, so that 23:59:59.99996 carries into the next day
    day, ticks = divmod(round(sample.utc_ns / 100_000), 864_000_000)
    payload = encode_fields(
        129029,
        {
            "sid": _sid(sample.t_ns),
            "date": day,
            "time": ticks / 1e4,
            "latitude": sample.lat_deg if ok else None,
            "longitude": sample.lon_deg if ok else None,
            "altitude": sample.alt_msl_m if ok else None,
            "gnssType": opt.gnss_type,
            "method": min(sample.fix_quality, 8),
            "integrity": 0,
            "numberOfSvs": sample.num_sats,
            "hdop": sample.hdop,
            "pdop": sample.pdop,
            "geoidalSeparation": sample.geoid_sep_m,
            "referenceStations": 0,
        },
    )
    return _messages(129029, payload, opt, sample.t_ns)


ENCODERS: Mapping[str, Callable[[Any, Options], list[can.Message]]] = {
    "129025": encode_129025,
    "129026": encode_129026,
    "127250": encode_127250,
    "128267": encode_128267,
    "130311": encode_130311,
    "129029": encode_129029,
}
SAMPLE_TYPES: Mapping[str, type] = {
    "129025": GpsSample,
    "129026": GpsSample,
    "127250": HeadingSample,
    "128267": AltimeterSample,
    "130311": CtdSample,
    "129029": GpsSample,
}

# wire units -> sample units, per field name
_TO_SAMPLE: Mapping[str, Callable[[float], float]] = {
    "cog": lambda v: v * _DEG,
    "heading": lambda v: v * _DEG,
    "deviation": lambda v: v * _DEG,
    "variation": lambda v: v * _DEG,
    "temperature": lambda v: v - 273.15,
}


def _to_message(pgn: int, prio: int, src: int, dst: int, payload: bytes, *, frames: int) -> N2kMessage:
    wire = decode_fields(pgn, payload)
    values: dict[str, float | int | None] = {}
    for k, v in wire.items():
        conv = _TO_SAMPLE.get(k)
        values[k] = conv(v) if conv is not None and v is not None else v
    if pgn == 129029 and wire["date"] is not None and wire["time"] is not None:
        values["utc_ns"] = int(wire["date"]) * _NS_PER_DAY + round(float(wire["time"]) * 1e9)
    return N2kMessage(pgn, prio, src, dst, values, bytes(payload[: LAYOUTS[pgn][1]]), frames)


# ---------------------------------------------------------------------------------------------
# parser


@dataclass
class _Assembly:
    total: int
    data: bytearray
    next_frame: int
    frames: int = 1


@dataclass
class FastPacketParser:
    """Push parser over CAN frames: single-frame PGNs pass straight through, fast packets reassemble.

    Assemblies are keyed by (source, PGN, sequence counter), so interleaved transfers from several
    nodes (or two overlapping transfers of one node) complete independently. A frame that skips an
    index drops its transfer ("fast packet frame lost"); a continuation with no start is counted
    ("fast packet without start"); a new start on a busy key abandons the old transfer ("fast packet
    incomplete"). Frames of other PGNs and standard (11-bit) frames are counted and ignored.
    """

    stats: ParserStats = field(default_factory=ParserStats)
    max_assemblies: int = 64
    _open: dict[tuple[int, int, int], _Assembly] = field(default_factory=dict)

    def feed(self, frames: can.Message | Sequence[can.Message]) -> list[N2kMessage]:
        """Take one frame or several; returns the messages they complete. Never raises on bad frames."""
        batch = [frames] if isinstance(frames, can.Message) else frames
        out: list[N2kMessage] = []
        for msg in batch:
            self.stats.bytes_in += len(msg.data)
            try:
                m = self._frame(msg)
            except DecodeError as exc:
                self.stats.errors[str(exc)] += 1
                continue
            if m is not None:
                self.stats.messages += 1
                out.append(m)
        return out

    def flush(self) -> int:
        """Abandon every transfer in progress; returns how many there were."""
        n = len(self._open)
        self.stats.errors["fast packet incomplete"] += n
        self._open.clear()
        return n

    def _frame(self, msg: can.Message) -> N2kMessage | None:
        if not msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            raise DecodeError("not an NMEA 2000 frame")
        pgn, prio, src, dst = split_can_id(msg.arbitration_id)
        if pgn not in LAYOUTS:
            self.stats.bytes_dropped += len(msg.data)
            return None
        data = bytes(msg.data)
        if pgn not in FAST_PACKET_PGNS:
            return _to_message(pgn, prio, src, dst, data, frames=1)
        if not data:
            raise DecodeError("empty fast packet frame")
        seq, idx = data[0] >> 5, data[0] & 0x1F
        key = (src, pgn, seq)
        if idx == 0:
            if len(data) < 2:
                raise DecodeError("short fast packet start")
            if key in self._open:
                del self._open[key]
                self.stats.errors["fast packet incomplete"] += 1
            if len(self._open) >= self.max_assemblies:
                self._open.pop(next(iter(self._open)))
                self.stats.errors["fast packet incomplete"] += 1
            total = data[1]
            if total < LAYOUTS[pgn][1] or total > 223:
                raise DecodeError("bad fast packet length")
            asm = _Assembly(total, bytearray(data[2:8]), 1)
        else:
            maybe = self._open.pop(key, None)
            if maybe is None:
                raise DecodeError("fast packet without start")
            asm = maybe
            if idx != asm.next_frame:
                raise DecodeError("fast packet frame lost")
            asm.data += data[1:8]
            asm.next_frame += 1
            asm.frames += 1
        if len(asm.data) >= asm.total:
            return _to_message(pgn, prio, src, dst, bytes(asm.data[: asm.total]), frames=asm.frames)
        self._open[key] = asm
        return None


def make_parser(options: Options | None = None) -> FastPacketParser:
    """A frame-fed parser (``feed(can.Message | list)``), not a byte PushParser: CAN has no byte stream."""
    return FastPacketParser()


def decode(data: can.Message | Sequence[can.Message], options: Options | None = None) -> N2kMessage:
    """Exactly one message from one frame (or the frames of one fast packet); DecodeError otherwise."""
    frames = [data] if isinstance(data, can.Message) else list(data)
    p = FastPacketParser()
    out = p.feed(frames)
    if p.stats.error_count:
        raise DecodeError(next(iter(p.stats.errors)))
    if len(out) != 1 or p._open or p.stats.bytes_dropped:
        raise DecodeError(f"expected exactly one NMEA 2000 message, got {len(out)}")
    return out[0]
