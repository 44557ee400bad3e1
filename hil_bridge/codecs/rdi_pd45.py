"""Teledyne RDI PD4 and PD5: the fixed-size binary DVL outputs (47 and 88 bytes).

``7D``, ``00`` (PD4) or ``01`` (PD5), ``u16 nbytes`` (excluding the checksum), the fields of
:data:`PD4_TABLE` (then :data:`PD5_TABLE`), and a ``u16`` checksum: the sum of bytes ``[0, nbytes)``
mod 65536, as PD0. Velocities are the VEHICLE's motion (unlike PD0 bottom track), in the frame of the
system-configuration bits 7-6. Source: ``shared/specs/protocols.md`` section 2.

Both protocols live in this module (``PROTOCOLS["rdi_pd4"]``, ``PROTOCOLS["rdi_pd5"]``); one parser reads
either, as a stream can carry both.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.rdi_pd0 import (
    BAD,
    FRAMES,
    Field,
    finite_sample,
    options_from_dict_for,
    to_physical,
    to_wire,
    utc_fields,
)
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import DvlSample

__all__ = [
    "ENCODERS_PD4",
    "ENCODERS_PD5",
    "PD4_TABLE",
    "PD5_TABLE",
    "PROTOCOLS",
    "SAMPLE_TYPES",
    "Options",
    "Pd45Message",
    "Pd45Parser",
    "decode",
    "encode_pd4",
    "encode_pd5",
    "make_parser",
    "options_from_dict",
]

BAD32 = -(2**31)
"""Bad marker written for an unknown 32-bit distance made good (UNCONFIRMED: the spec names none)."""
_FREQ_CODES = {75: 0, 150: 1, 300: 2, 600: 3, 1200: 4, 2400: 5}

PD4_TABLE: tuple[Field, ...] = (
    Field("system_config", "B"),  # 4: bits 7-6 frame, 5 tilts, 4 3-beam, 2-0 frequency
    Field("velocity_m_s", "h", n=4, scale=0.001, unit="m/s", bad=BAD),  # 5: bottom X,Y,Z,err (vehicle)
    Field("range_cm", "H", n=4, unit="cm"),  # 13: beam ranges, 0 = bad
    Field("bt_status", "B"),  # 21
    Field("ref_velocity_m_s", "h", n=4, scale=0.001, unit="m/s", bad=BAD),  # 22: vehicle relative to water
    Field("ref_start_m", "H", scale=0.1, unit="m"),  # 30: dm
    Field("ref_end_m", "H", scale=0.1, unit="m"),  # 32
    Field("ref_status", "B"),  # 34
    Field("tofp_hour", "B"),  # 35: time of first ping
    Field("tofp_minute", "B"),  # 36
    Field("tofp_second", "B"),  # 37
    Field("tofp_hundredths", "B"),  # 38
    Field("bit_result", "H"),  # 39
    Field("sound_speed_m_s", "H", unit="m/s"),  # 41
    Field("temperature_c", "h", scale=0.01, unit="degC"),  # 43   (PD4: checksum at 45)
)
PD5_TABLE: tuple[Field, ...] = (
    Field("salinity_ppt", "B", unit="ppt"),  # 45
    Field("depth_m", "H", scale=0.1, unit="m"),  # 46: dm
    Field("pitch_deg", "h", scale=0.01, unit="deg"),  # 48
    Field("roll_deg", "h", scale=0.01, unit="deg"),  # 50
    # 52: the spec says i16, but 0..359.99 deg in 0.01 does not fit one: unsigned, as the leader's heading
    Field("heading_deg", "H", scale=0.01, unit="deg"),
    Field("dmg_bottom_m", "i", n=4, scale=0.1, unit="m", bad=BAD32),  # 54: E,N,U,err dm
    Field("dmg_ref_m", "i", n=4, scale=0.1, unit="m", bad=BAD32),  # 70   (checksum at 86)
)


def _fmt(table: tuple[Field, ...]) -> str:
    return "".join(f"{f.n}{f.code}" if f.n > 1 else f.code for f in table)


_PD4 = struct.Struct("<BBH" + _fmt(PD4_TABLE))
_PD5 = struct.Struct("<BBH" + _fmt(PD4_TABLE) + _fmt(PD5_TABLE))
_F = {f.name: f for f in PD4_TABLE + PD5_TABLE}
NBYTES = {0: _PD4.size, 1: _PD5.size}
"""``nbytes`` (checksum excluded) per kind byte: PD4 45, PD5 86."""
assert NBYTES == {0: 45, 1: 86}


@dataclass(frozen=True)
class Options:
    """PD4/PD5 wire choices."""

    coord_frame: str = "ship"
    tilts_used: bool = True
    three_beam: bool = True
    frequency_khz: int = 600
    pitch_sign: int = 1
    roll_sign: int = 1
    ref_start_m: float = 1.0
    ref_end_m: float = 5.0

    def __post_init__(self) -> None:
        if self.coord_frame not in FRAMES:
            raise ConfigError(f"options.coord_frame: expected one of {', '.join(FRAMES)}, got {self.coord_frame!r}")
        if self.frequency_khz not in _FREQ_CODES:
            raise ConfigError(f"options.frequency_khz: expected one of {sorted(_FREQ_CODES)}, "
                              f"got {self.frequency_khz!r}")
        for name in ("pitch_sign", "roll_sign"):
            if getattr(self, name) not in (1, -1):
                raise ConfigError(f"options.{name}: expected 1 or -1, got {getattr(self, name)!r}")


def options_from_dict(d: Mapping[str, Any], source: str) -> Options:
    opts: Options = options_from_dict_for(Options, d, source)
    return opts


@dataclass(frozen=True, slots=True)
class Pd45Message:
    """A checksum-verified PD4 (``kind`` "PD4") or PD5 message; PD5-only fields are None for PD4."""

    kind: str
    system_config: int
    velocity_m_s: tuple[float, float, float, float]
    range_cm: tuple[int, int, int, int]
    bt_status: int
    ref_velocity_m_s: tuple[float, float, float, float]
    ref_start_m: float
    ref_end_m: float
    ref_status: int
    tofp_hour: int
    tofp_minute: int
    tofp_second: int
    tofp_hundredths: int
    bit_result: int
    sound_speed_m_s: int
    temperature_c: float
    salinity_ppt: int | None = None
    depth_m: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    heading_deg: float | None = None
    dmg_bottom_m: tuple[float, float, float, float] | None = None
    dmg_ref_m: tuple[float, float, float, float] | None = None
    raw: bytes = field(default=b"", repr=False)

    @property
    def coord_frame(self) -> str:
        return FRAMES[self.system_config >> 6 & 0x3]

    @property
    def range_m(self) -> tuple[float, ...]:
        """Beam ranges in metres, nan for 0 (no bottom)."""
        return tuple(c * 0.01 if c else math.nan for c in self.range_cm)


def _checksum(data: bytes | bytearray) -> int:
    return sum(data) & 0xFFFF


def _values(table: tuple[Field, ...], vals: tuple[Any, ...], start: int) -> tuple[dict[str, Any], int]:
    out: dict[str, Any] = {}
    i = start
    for f in table:
        if f.n == 1:
            out[f.name] = to_physical(f, vals[i])
        else:
            out[f.name] = tuple(to_physical(f, v) for v in vals[i : i + f.n])
        i += f.n
    return out, i


def decode(data: bytes, options: Options | None = None) -> Pd45Message:
    """Strict: exactly one checksum-valid PD4 or PD5 message. Raises :class:`DecodeError`."""
    data = bytes(data)
    if len(data) < 4 or data[0] != 0x7D or data[1] not in NBYTES:
        raise DecodeError("no 7D 00 / 7D 01 start")
    kind = data[1]
    nbytes = data[2] | data[3] << 8
    if nbytes != NBYTES[kind]:
        raise DecodeError(f"nbytes {nbytes} is not {NBYTES[kind]}")
    if len(data) != nbytes + 2:
        raise DecodeError("length does not match nbytes")
    if _checksum(data[:nbytes]) != (data[nbytes] | data[nbytes + 1] << 8):
        raise DecodeError("checksum mismatch")
    vals = (_PD4 if kind == 0 else _PD5).unpack_from(data)
    d, i = _values(PD4_TABLE, vals, 3)  # after sync, kind, nbytes
    if kind == 1:
        d5, _ = _values(PD5_TABLE, vals, i)
        d.update(d5)
    return Pd45Message(kind="PD4" if kind == 0 else "PD5", raw=data, **d)


class Pd45Parser(PushParser[Pd45Message]):
    """Push parser for PD4/PD5 streams: ``7D`` + kind + the kind's fixed ``nbytes``, then the checksum."""

    def _next(self, buf: bytearray, pos: int) -> Step[Pd45Message]:
        n = len(buf)
        if buf[pos] != 0x7D:
            nxt = buf.find(b"\x7d", pos + 1)
            return Step((n if nxt < 0 else nxt) - pos)
        if n - pos < 4:
            return Step(0)
        kind = buf[pos + 1]
        if kind not in NBYTES or (buf[pos + 2] | buf[pos + 3] << 8) != NBYTES[kind]:
            return Step(1)  # not a header: resynchronise
        size = NBYTES[kind] + 2
        if n - pos < size:
            return Step(0)
        try:
            return Step(size, decode(bytes(buf[pos : pos + size])))
        except DecodeError as exc:
            return Step(1, error=str(exc))


def make_parser(options: Options | None = None) -> Pd45Parser:
    return Pd45Parser()


def _mm(x: float) -> int:
    if math.isnan(x):
        return BAD
    return max(min(round(x * 1000.0), 32767), -32767)


def _wire_values(s: DvlSample, o: Options, kind: int) -> list[Any]:
    s = finite_sample(s)  # infinities become bad markers (this encoder is not on a hot path)
    frame = o.coord_frame
    sysconf = (FRAMES.index(frame) << 6 | o.tilts_used << 5 | o.three_beam << 4 | _FREQ_CODES[o.frequency_khz])
    bt = getattr(s, f"bt_vel_{frame}") if s.bottom_valid else (math.nan,) * 4
    wt = getattr(s, f"wt_vel_{frame}", (math.nan,) * 4) if s.water_valid else (math.nan,) * 4
    rng = [min(round(r * 100.0), 65535) if s.bottom_valid and r > 0 else 0 for r in s.beam_ranges_m]
    # status: one bit per beam without a bottom (bits 0-3); UNCONFIRMED against a manual, 0 = all good
    bt_status = sum(1 << i for i, r in enumerate(rng) if r == 0)
    ref_status = 0 if s.water_valid else 0x0F
    _, _, _, hour, minute, second, hund = utc_fields(s.utc_ns)
    vals: list[Any] = [0x7D, kind, NBYTES[kind], sysconf, *(_mm(v) for v in bt), *rng, bt_status,
                       *(_mm(v) for v in wt)]
    vals += [to_wire(_F["ref_start_m"], o.ref_start_m), to_wire(_F["ref_end_m"], o.ref_end_m), ref_status,
             hour, minute, second, hund, 0,
             to_wire(_F["sound_speed_m_s"], 1500.0 if math.isnan(s.sound_speed_m_s) else s.sound_speed_m_s),
             to_wire(_F["temperature_c"], s.temperature_c)]
    if kind == 1:
        dmg = s.distance_made_good_earth_m
        vals += [to_wire(_F["salinity_ppt"], 0.0 if math.isnan(s.salinity_psu) else s.salinity_psu),
                 to_wire(_F["depth_m"], s.depth_m),
                 to_wire(_F["pitch_deg"], o.pitch_sign * s.pitch_deg),
                 to_wire(_F["roll_deg"], o.roll_sign * s.roll_deg),
                 round(s.heading_deg * 100.0) % 36000 if not math.isnan(s.heading_deg) else 0,
                 *(to_wire(_F["dmg_bottom_m"], x) for x in (*dmg, 0.0 if not math.isnan(dmg[0]) else math.nan)),
                 BAD32, BAD32, BAD32, BAD32]  # no distance made good relative to the water in the samples
    return vals


def encode_pd4(sample: DvlSample, options: Options) -> bytes:
    """One PD4 message (vehicle motion over the bottom and relative to the water reference layer)."""
    body = _PD4.pack(*_wire_values(sample, options, 0))
    return body + struct.pack("<H", _checksum(body))


def encode_pd5(sample: DvlSample, options: Options) -> bytes:
    """One PD5 message: PD4 plus salinity, depth, attitude and distance made good."""
    body = _PD5.pack(*_wire_values(sample, options, 1))
    return body + struct.pack("<H", _checksum(body))


ENCODERS_PD4 = {"PD4": encode_pd4}
ENCODERS_PD5 = {"PD5": encode_pd5}
SAMPLE_TYPES = {"PD4": DvlSample, "PD5": DvlSample}

PROTOCOLS: Mapping[str, SimpleNamespace] = {
    "rdi_pd4": SimpleNamespace(Options=Options, options_from_dict=options_from_dict, ENCODERS=ENCODERS_PD4,
                               SAMPLE_TYPES={"PD4": DvlSample}, make_parser=make_parser, decode=decode),
    "rdi_pd5": SimpleNamespace(Options=Options, options_from_dict=options_from_dict, ENCODERS=ENCODERS_PD5,
                               SAMPLE_TYPES={"PD5": DvlSample}, make_parser=make_parser, decode=decode),
}
