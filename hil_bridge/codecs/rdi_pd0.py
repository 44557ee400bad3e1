"""Teledyne RDI PD0: the binary ensemble of Workhorse, Explorer and Pathfinder DVLs/ADCPs.

An ensemble is ``7F 7F``, ``u16 nbytes`` (from byte 0 up to, not including, the checksum), a spare byte,
the number of data types N, N ``u16`` offsets from byte 0, then the blocks (fixed leader, variable
leader, velocity, correlation, echo intensity, percent good, status, bottom track, and IDs this module
does not know, such as 0x2000), and a ``u16`` checksum: the sum of bytes ``[0, nbytes)`` mod 65536.
A Workhorse adds 2 reserved bytes after the last block, inside ``nbytes``. Every field is little-endian.
Source: ``shared/specs/protocols.md`` section 2 ([PF19], [OOI], [DOLFYN]) and the real glider captures.

Each block layout is ONE table of :class:`Field` rows (name, struct code, count, scale, unit, bad
marker), shared by the decoder, the re-encoder :func:`encode_ensemble` and the fast sample encoder
:func:`encode_pd0`. The fast encoder compiles, once per :class:`Options`, an ensemble template (header,
fixed leader and other constant blocks as bytes) and per-block structs generated from the tables, with
each ping-invariant field folded into constant or pad bytes (:func:`_compile`); it writes exactly the
bytes of the table-driven path (tests/hil_bridge/codecs/rdi/test_rdi_pd0_fast.py).

Firmware generations truncate the leaders (58-byte fixed leader without the beam angle; 46-, 60-, 65-
and 77-byte variable leaders): a layout is the longest prefix of its table that fits.

Signs: PD0 bottom-track velocity is the BOTTOM moving relative to the instrument, so :func:`encode_pd0`
negates the vehicle velocity a :class:`~sim_core.samples.DvlSample` carries. Water-profile cells are
written as the sample holds them (water velocity as the instrument measures it, frame per EX).
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from enum import IntEnum
from functools import lru_cache
from itertools import product
from operator import attrgetter
from typing import Any, NamedTuple

import numpy as np

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import DvlSample

__all__ = [
    "BOTTOM_TRACK",
    "ENCODERS",
    "FIXED_LEADER",
    "FRAMES",
    "PROTOCOL",
    "SAMPLE_TYPES",
    "VARIABLE_LEADER",
    "VARIANTS",
    "BlockId",
    "BottomTrack",
    "Field",
    "FixedLeader",
    "Options",
    "Pd0Ensemble",
    "Pd0Parser",
    "VariableLeader",
    "Variant",
    "checksum",
    "decode",
    "encode_ensemble",
    "encode_pd0",
    "finite_sample",
    "make_parser",
    "options_from_dict",
    "options_from_dict_for",
    "to_physical",
    "to_wire",
    "utc_fields",
]

PROTOCOL = "rdi_pd0"
BAD = -32768
"""The PD0 bad-value marker for signed 16-bit velocities."""


class BlockId(IntEnum):
    """PD0 data type IDs (the u16 at the start of each block)."""

    FIXED_LEADER = 0x0000
    VARIABLE_LEADER = 0x0080
    VELOCITY = 0x0100
    CORRELATION = 0x0200
    ECHO_INTENSITY = 0x0300
    PERCENT_GOOD = 0x0400
    STATUS = 0x0500
    BOTTOM_TRACK = 0x0600


class Field(NamedTuple):
    """One row of a block table. ``physical = wire * scale`` (``scale`` None: the integer as is)."""

    name: str
    code: str
    n: int = 1
    scale: float | None = None
    unit: str = ""
    bad: int | None = None


# Offsets in the comments are from the start of the block (the 2-byte ID is byte 0), as in the spec.
FIXED_LEADER: tuple[Field, ...] = (
    Field("fw_version", "B"),  # 2
    Field("fw_revision", "B"),  # 3
    Field("system_config", "H"),  # 4: frequency, beam pattern, facing, beam angle, Janus (see properties)
    Field("sim_flag", "B"),  # 6: 0 real, 1 simulated
    Field("lag_length", "B"),  # 7
    Field("beams", "B"),  # 8
    Field("cells", "B"),  # 9
    Field("pings_per_ensemble", "H"),  # 10
    Field("cell_size_m", "H", scale=0.01, unit="m"),  # 12: cm on the wire
    Field("blank_m", "H", scale=0.01, unit="m"),  # 14
    Field("signal_mode", "B"),  # 16
    Field("low_corr_threshold", "B"),  # 17
    Field("code_reps", "B"),  # 18
    Field("pg_min", "B"),  # 19
    Field("error_velocity_max_m_s", "H", scale=0.001, unit="m/s"),  # 20: mm/s
    Field("tpp_minutes", "B"),  # 22
    Field("tpp_seconds", "B"),  # 23
    Field("tpp_hundredths", "B"),  # 24
    Field("coord_transform", "B"),  # 25: EX
    Field("heading_alignment_deg", "h", scale=0.01, unit="deg"),  # 26
    Field("heading_bias_deg", "h", scale=0.01, unit="deg"),  # 28
    Field("sensor_source", "B"),  # 30: EZ (layout per firmware, see EZ_LAYOUTS)
    Field("sensors_available", "B"),  # 31
    Field("bin1_distance_m", "H", scale=0.01, unit="m"),  # 32
    Field("xmit_pulse_length_m", "H", scale=0.01, unit="m"),  # 34
    Field("ref_layer_start", "B"),  # 36: cells
    Field("ref_layer_end", "B"),  # 37
    Field("false_target_threshold", "B"),  # 38
    Field("spare1", "B"),  # 39 (OOI: low-latency trigger)
    Field("xmit_lag_m", "H", scale=0.01, unit="m"),  # 40
    Field("cpu_serial", "8s"),  # 42
    Field("bandwidth", "H"),  # 50
    Field("power", "B"),  # 52
    Field("spare2", "B"),  # 53
    Field("serial_number", "I"),  # 54
    Field("beam_angle_deg", "B", unit="deg"),  # 58: Workhorse and recent Explorer only (59-byte leader)
)

VARIABLE_LEADER: tuple[Field, ...] = (
    Field("ensemble_lsb", "H"),  # 2
    Field("rtc_year", "B"),  # 4: two digits
    Field("rtc_month", "B"),  # 5
    Field("rtc_day", "B"),  # 6
    Field("rtc_hour", "B"),  # 7
    Field("rtc_minute", "B"),  # 8
    Field("rtc_second", "B"),  # 9
    Field("rtc_hundredths", "B"),  # 10
    Field("ensemble_msb", "B"),  # 11: ensemble = lsb + 65536 * msb
    Field("bit_result", "H"),  # 12
    Field("sound_speed_m_s", "H", unit="m/s"),  # 14
    Field("depth_m", "H", scale=0.1, unit="m"),  # 16: dm
    Field("heading_deg", "H", scale=0.01, unit="deg"),  # 18
    Field("pitch_deg", "h", scale=0.01, unit="deg"),  # 20
    Field("roll_deg", "h", scale=0.01, unit="deg"),  # 22
    Field("salinity_ppt", "H", unit="ppt"),  # 24
    Field("temperature_c", "h", scale=0.01, unit="degC"),  # 26
    Field("mpt_minutes", "B"),  # 28: pre-ping wait
    Field("mpt_seconds", "B"),  # 29
    Field("mpt_hundredths", "B"),  # 30
    Field("heading_std_deg", "B", unit="deg"),  # 31
    Field("pitch_std_deg", "B", scale=0.1, unit="deg"),  # 32
    Field("roll_std_deg", "B", scale=0.1, unit="deg"),  # 33
    Field("adc", "B", n=8),  # 34: xmit current, xmit voltage, ambient temp, p+, p-, att temp, att, contam.
    Field("error_status", "I"),  # 42  (46-byte ExplorerDVL fw 19.13 leader ends here)
    Field("reserved", "H"),  # 46
    Field("pressure_dbar", "i", scale=0.001, unit="dbar"),  # 48: daPa, signed in real files
    Field("pressure_variance_dbar", "I", scale=0.001, unit="dbar"),  # 52
    Field("spare", "B"),  # 56
    Field("rtc_century", "B"),  # 57: Y2K clock
    Field("y2k_year", "B"),  # 58
    Field("y2k_month", "B"),  # 59  (60-byte glider Explorer fw 34.x leader ends here)
    Field("y2k_day", "B"),  # 60
    Field("y2k_hour", "B"),  # 61
    Field("y2k_minute", "B"),  # 62
    Field("y2k_second", "B"),  # 63
    Field("y2k_hundredths", "B"),  # 64  (65-byte Workhorse leader ends here)
    # 65..76 Pathfinder health, leak counts, transmit voltage/current, impedance: layout UNCONFIRMED,
    # carried as opaque bytes.
    Field("pathfinder_health", "12s"),
)

BOTTOM_TRACK: tuple[Field, ...] = (
    Field("pings", "H"),  # 2
    Field("reacquire_delay", "H"),  # 4
    Field("corr_min", "B"),  # 6
    Field("amp_min", "B"),  # 7
    Field("pg_min", "B"),  # 8
    Field("mode", "B"),  # 9
    Field("error_velocity_max_m_s", "H", scale=0.001, unit="m/s"),  # 10
    Field("reserved1", "4s"),  # 12
    Field("range_lsb_cm", "H", n=4, unit="cm"),  # 16: low 16 bits; 0 = bad
    Field("velocity_m_s", "h", n=4, scale=0.001, unit="m/s", bad=BAD),  # 24: bottom relative to DVL
    Field("correlation", "B", n=4),  # 32
    Field("eval_amp", "B", n=4),  # 36
    Field("percent_good", "B", n=4),  # 40
    Field("ref_layer_min_m", "H", scale=0.1, unit="m"),  # 44: dm
    Field("ref_layer_near_m", "H", scale=0.1, unit="m"),  # 46
    Field("ref_layer_far_m", "H", scale=0.1, unit="m"),  # 48
    Field("ref_velocity_m_s", "h", n=4, scale=0.001, unit="m/s", bad=BAD),  # 50
    Field("ref_correlation", "B", n=4),  # 58
    Field("ref_echo", "B", n=4),  # 62
    Field("ref_percent_good", "B", n=4),  # 66
    Field("max_depth_m", "H", scale=0.1, unit="m"),  # 70
    Field("rssi", "B", n=4),  # 72
    Field("gain", "B"),  # 76
    Field("range_msb", "B", n=4),  # 77: range = msb << 16 | lsb (cm)   (81 bytes: Explorer, Pathfinder)
    Field("reserved_tail", "4s"),  # 81: Workhorse 85-byte block, UNCONFIRMED (Options.bottom_track_bytes)
)


def _code_size(f: Field) -> int:
    return struct.calcsize("<" + _fmt(f))


def _fmt(f: Field) -> str:
    return f"{f.n}{f.code}" if f.n > 1 else f.code


_LIMITS = {"B": (0, 255), "b": (-128, 127), "H": (0, 65535), "h": (-32768, 32767),
           "I": (0, 2**32 - 1), "i": (-(2**31), 2**31 - 1)}


class _Layout:
    """A table prefix compiled to one struct (the fields that fit in ``length`` bytes after the ID)."""

    def __init__(self, table: tuple[Field, ...], length: int) -> None:
        used, n = [], 2
        for f in table:
            size = _code_size(f)
            if n + size > length:
                break
            used.append(f)
            n += size
        self.fields = tuple(used)
        self.length = n  # block bytes the table covers, ID included
        self.struct = struct.Struct("<" + "".join(_fmt(f) for f in used))
        # (name, index in the unpacked tuple, count, scale, bad marker): to_physical's rules, unrolled
        plan, i = [], 0
        for f in used:
            plan.append((f.name, i, f.n, f.scale, f.bad))
            i += f.n
        self._plan = tuple(plan)

    def decode(self, buf: bytes | bytearray, off: int) -> dict[str, Any]:
        # the same values as to_physical field by field, without a call per value (the decoder's hot spot)
        vals = self.struct.unpack_from(buf, off + 2)
        out: dict[str, Any] = {}
        nan = math.nan
        for name, i, n, scale, bad in self._plan:
            if n == 1:
                v = vals[i]
                if bad is not None and v == bad:
                    out[name] = nan
                else:
                    out[name] = v if scale is None else v * scale
            else:
                seg = vals[i : i + n]
                if bad is None:
                    out[name] = seg if scale is None else tuple(v * scale for v in seg)
                elif scale is None:
                    out[name] = tuple(nan if v == bad else v for v in seg)
                else:
                    out[name] = tuple(nan if v == bad else v * scale for v in seg)
        return out

    def encode(self, block_id: int, obj: Any) -> bytes:
        vals: list[Any] = []
        for f in self.fields:
            v = getattr(obj, f.name)
            if f.n == 1:
                vals.append(to_wire(f, v))
            else:
                vals.extend(to_wire(f, x) for x in v)
        return struct.pack("<H", block_id) + self.struct.pack(*vals)


def to_physical(f: Field, raw: Any) -> Any:
    """Wire integer to the physical value of row ``f`` (nan for its bad marker)."""
    if f.bad is not None and raw == f.bad:
        return math.nan
    if f.scale is None:
        return raw
    return raw * f.scale


def to_wire(f: Field, v: Any) -> Any:
    """Physical value to the clipped wire integer of row ``f`` (nan to its bad marker, else 0)."""
    if f.code.endswith("s"):
        return bytes(v)
    lo, hi = _LIMITS[f.code]
    if isinstance(v, float):
        if math.isnan(v):
            return f.bad if f.bad is not None else 0
        if math.isinf(v):
            return hi if v > 0 else lo
        x = round(v if f.scale is None else v / f.scale)
    else:
        x = int(v) if f.scale is None else round(v / f.scale)
    return min(max(x, lo), hi)


@lru_cache(maxsize=64)  # a pure memo of compiled structs, not state: same input, same layout
def _layout(table_name: str, length: int) -> _Layout:
    return _Layout(_TABLES[table_name], length)


_TABLES = {"fixed": FIXED_LEADER, "variable": VARIABLE_LEADER, "bottom": BOTTOM_TRACK}
_MIN_LENGTH = {"fixed": 58, "variable": 46, "bottom": 81}
"""The shortest block each decoder accepts: everything up to the serial number / error status / range MSB."""

# ---------------------------------------------------------------------------------------------- variants


class Variant(NamedTuple):
    """Layout facts of one instrument generation (defaults for :class:`Options`)."""

    fixed_leader_bytes: int
    variable_leader_bytes: int
    bottom_track_bytes: int
    reserved_bytes: int
    ez_layout: str
    firmware: tuple[int, int]


VARIANTS: Mapping[str, Variant] = {
    # Workhorse: 59/65, 2 reserved bytes before the checksum; 85-byte bottom track is UNCONFIRMED.
    "workhorse": Variant(59, 65, 85, 2, "workhorse", (51, 41)),
    # recent Explorer: 59-byte fixed leader; variable leader length and EZ layout UNCONFIRMED (options).
    "explorer": Variant(59, 65, 81, 0, "pathfinder", (9, 30)),
    # glider Explorer firmware 34.x, as in the real captures: 58/60, no reserved bytes.
    "explorer_fw34": Variant(58, 60, 81, 0, "pathfinder", (34, 12)),
    # ExplorerDVL firmware 19.13 (adcp_auv_3.pd0): 59/46, no reserved bytes, Workhorse EZ layout.
    "explorer_dvl_fw19": Variant(59, 46, 81, 0, "workhorse", (19, 13)),
    "pathfinder": Variant(58, 77, 81, 0, "pathfinder", (10, 16)),
}
"""Firmware numbers other than 34.12 and 19.13 (seen in the real files) and 51.41 are placeholders:
a profile that cares sets ``Options.firmware``."""

EZ_LAYOUTS: Mapping[str, Mapping[str, int]] = {
    # bit per sensor in EZ / sensors-available. Workhorse EZcdhprst one bit lower than the Pathfinder guide.
    "workhorse": {"sound_speed": 6, "depth": 5, "heading": 4, "pitch": 3, "roll": 2, "salinity": 1,
                  "temperature": 0},
    "pathfinder": {"sound_speed": 7, "depth": 6, "heading": 5, "pitch": 4, "roll": 3, "salinity": 2,
                   "temperature": 1, "temperature_eu": 0},
}

FRAMES = ("beam", "instrument", "ship", "earth")
"""EX bits 4-3, in order."""
_FREQ_CODES = {75: 0, 150: 1, 300: 2, 600: 3, 1200: 4, 2400: 5}
_ANGLE_CODES = {15: 0, 20: 1, 30: 2}
BLOCK_NAMES: Mapping[str, BlockId] = {
    "fixed": BlockId.FIXED_LEADER, "variable": BlockId.VARIABLE_LEADER, "velocity": BlockId.VELOCITY,
    "correlation": BlockId.CORRELATION, "echo": BlockId.ECHO_INTENSITY, "percent_good": BlockId.PERCENT_GOOD,
    "status": BlockId.STATUS, "bottom_track": BlockId.BOTTOM_TRACK,
}
_DEFAULT_SENSORS = ("sound_speed", "heading", "pitch", "roll", "temperature")


@dataclass(frozen=True)
class Options:
    """Every PD0 wire variant a profile may choose. ``None`` means "the variant's default"."""

    variant: str = "workhorse"
    coord_frame: str = "earth"
    """EX frame of velocities: beam, instrument, ship, earth."""
    tilts_used: bool = True
    three_beam: bool = True
    bin_mapping: bool = True
    cells: int = 20
    cell_size_m: float = 1.0
    blank_m: float = 0.5
    bin1_distance_m: float | None = None
    """Centre of cell 1 from the transducer; default blank + cell size (an approximation)."""
    xmit_pulse_length_m: float | None = None
    """Default: the cell size."""
    beam_angle_deg: int = 30
    frequency_khz: int = 600
    convex: bool = True
    up_facing: bool = False
    serial_number: int = 0
    firmware: tuple[int, int] | None = None
    pings_per_ensemble: int = 1
    bt_pings: int = 1
    ez_layout: str | None = None
    """EZ / sensors-available bit layout: ``workhorse`` or ``pathfinder`` (per firmware; real files differ)."""
    sensor_source: tuple[str, ...] = _DEFAULT_SENSORS
    sensors_available: tuple[str, ...] = _DEFAULT_SENSORS
    heading_alignment_deg: float = 0.0
    heading_bias_deg: float = 0.0
    pitch_sign: int = 1
    """+1: the instrument's pitch is the sample's (nose-up positive); -1 for a mounting that reverses it."""
    roll_sign: int = 1
    blocks: tuple[str, ...] = ("fixed", "variable", "velocity", "correlation", "echo", "percent_good",
                               "bottom_track")
    fixed_leader_bytes: int | None = None
    variable_leader_bytes: int | None = None
    bottom_track_bytes: int | None = None
    reserved_bytes: int | None = None
    correlation_counts: int = 120
    """Correlation written for a good cell/beam (0 for a bad one)."""
    echo_counts: int = 60
    bt_correlation_counts: int = 220
    bt_amplitude_counts: int = 80
    max_ensemble_bytes: int = 8192
    """Parser: a header claiming more is garbage (bounds the wait for a false 7F 7F)."""

    def __post_init__(self) -> None:
        _check(self.variant in VARIANTS, "variant", f"one of {', '.join(VARIANTS)}", self.variant)
        _check(self.coord_frame in FRAMES, "coord_frame", f"one of {', '.join(FRAMES)}", self.coord_frame)
        _check(1 <= self.cells <= 255, "cells", "1..255", self.cells)
        for name in ("cell_size_m", "blank_m"):
            v = getattr(self, name)
            _check(0 <= v <= 655.35, name, "0..655.35 m", v)
        _check(0 < self.beam_angle_deg < 90, "beam_angle_deg", "1..89 deg", self.beam_angle_deg)
        _check(self.frequency_khz in _FREQ_CODES, "frequency_khz", f"one of {sorted(_FREQ_CODES)}",
               self.frequency_khz)
        _check(0 <= self.serial_number < 2**32, "serial_number", "a u32", self.serial_number)
        for name in ("bin1_distance_m", "xmit_pulse_length_m"):
            v = getattr(self, name)
            _check(v is None or (isinstance(v, int | float) and not isinstance(v, bool) and 0 <= v <= 655.35),
                   name, "0..655.35 m (or absent)", v)
        fw = self.firmware
        _check(fw is None or (isinstance(fw, tuple) and len(fw) == 2
                              and all(isinstance(x, int) and 0 <= x <= 255 for x in fw)),
               "firmware", "[version, revision], each 0..255", fw)
        for name in ("pings_per_ensemble", "bt_pings"):
            _check(0 <= getattr(self, name) <= 65535, name, "0..65535", getattr(self, name))
        _check(self.ez_layout is None or self.ez_layout in EZ_LAYOUTS, "ez_layout", "workhorse or pathfinder",
               self.ez_layout)
        layout = EZ_LAYOUTS[self.resolved_ez_layout]
        for name in ("sensor_source", "sensors_available"):
            bad = [s for s in getattr(self, name) if s not in layout]
            _check(not bad, name, f"names from {', '.join(layout)}", bad)
        _check(self.pitch_sign in (1, -1), "pitch_sign", "1 or -1", self.pitch_sign)
        _check(self.roll_sign in (1, -1), "roll_sign", "1 or -1", self.roll_sign)
        bad_blocks = [b for b in self.blocks if b not in BLOCK_NAMES]
        _check(not bad_blocks and len(set(self.blocks)) == len(self.blocks) and bool(self.blocks), "blocks",
               f"distinct names from {', '.join(BLOCK_NAMES)}", self.blocks)
        _check(self.fixed_leader_bytes in (None, 58, 59), "fixed_leader_bytes", "58 or 59",
               self.fixed_leader_bytes)
        _check(self.variable_leader_bytes in (None, 46, 60, 65, 77), "variable_leader_bytes",
               "46, 60, 65 or 77", self.variable_leader_bytes)
        _check(self.bottom_track_bytes in (None, 81, 85), "bottom_track_bytes", "81 or 85",
               self.bottom_track_bytes)
        _check(self.reserved_bytes in (None, 0, 2), "reserved_bytes", "0 or 2", self.reserved_bytes)
        for name in ("correlation_counts", "echo_counts", "bt_correlation_counts", "bt_amplitude_counts"):
            _check(0 <= getattr(self, name) <= 255, name, "0..255", getattr(self, name))
        _check(256 <= self.max_ensemble_bytes <= 65535, "max_ensemble_bytes", "256..65535",
               self.max_ensemble_bytes)

    @property
    def _variant(self) -> Variant:
        return VARIANTS[self.variant]

    @property
    def resolved_ez_layout(self) -> str:
        return self.ez_layout or VARIANTS[self.variant].ez_layout

    def resolved(self, name: str) -> Any:
        """An option with the variant's default filled in (``fixed_leader_bytes``, ``firmware``, ...)."""
        v = getattr(self, name)
        return getattr(self._variant, name) if v is None else v


def _check(cond: bool, key: str, expected: str, got: Any) -> None:
    if not cond:
        raise ConfigError(f"options.{key}: expected {expected}, got {got!r}")


def options_from_dict_for(cls: type, d: Mapping[str, Any], source: str) -> Any:
    """Build the frozen options dataclass ``cls`` from a profile mapping; one-line ConfigError otherwise.

    Lists become tuples (TOML has no tuples); a value of the wrong type is rejected by name.
    """
    known = {f.name: f for f in fields(cls)}
    kw: dict[str, Any] = {}
    for key, value in d.items():
        if key not in known:
            raise ConfigError(f"{source}: options.{key}: expected one of {', '.join(sorted(known))}")
        default = known[key].default
        if isinstance(value, list):
            kw[key] = value = tuple(value)  # noqa: PLW2901 - TOML arrays become tuples
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ConfigError(f"{source}: options.{key}: expected true or false, got {value!r}")
        if isinstance(default, int) and not isinstance(default, bool) and (
            not isinstance(value, int) or isinstance(value, bool)
        ):
            raise ConfigError(f"{source}: options.{key}: expected an integer, got {value!r}")
        if isinstance(default, float) and (not isinstance(value, int | float) or isinstance(value, bool)):
            raise ConfigError(f"{source}: options.{key}: expected a number, got {value!r}")
        if isinstance(default, float):
            value = float(value)  # noqa: PLW2901
        if isinstance(default, str) and not isinstance(value, str):
            raise ConfigError(f"{source}: options.{key}: expected a string, got {value!r}")
        kw[key] = value
    try:
        return cls(**kw)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: options: {exc}") from None


def options_from_dict(d: Mapping[str, Any], source: str) -> Options:
    """:class:`Options` from a profile's ``options`` table."""
    opts: Options = options_from_dict_for(Options, d, source)
    return opts


# ---------------------------------------------------------------------------------------------- messages


@dataclass(frozen=True, slots=True)
class FixedLeader:
    """The fixed leader (configuration), values in the units of their names; see :data:`FIXED_LEADER`."""

    fw_version: int
    fw_revision: int
    system_config: int
    sim_flag: int
    lag_length: int
    beams: int
    cells: int
    pings_per_ensemble: int
    cell_size_m: float
    blank_m: float
    signal_mode: int
    low_corr_threshold: int
    code_reps: int
    pg_min: int
    error_velocity_max_m_s: float
    tpp_minutes: int
    tpp_seconds: int
    tpp_hundredths: int
    coord_transform: int
    heading_alignment_deg: float
    heading_bias_deg: float
    sensor_source: int
    sensors_available: int
    bin1_distance_m: float
    xmit_pulse_length_m: float
    ref_layer_start: int
    ref_layer_end: int
    false_target_threshold: int
    spare1: int
    xmit_lag_m: float
    cpu_serial: bytes
    bandwidth: int
    power: int
    spare2: int
    serial_number: int
    beam_angle_deg: int | None = None
    """Absent from 58-byte leaders (Pathfinder, glider Explorer fw 34.x)."""

    @property
    def frequency_khz(self) -> int | None:
        code = self.system_config & 0x7
        return {v: k for k, v in _FREQ_CODES.items()}.get(code)

    @property
    def up_facing(self) -> bool:
        return bool(self.system_config & 0x80)

    @property
    def convex(self) -> bool:
        return bool(self.system_config & 0x08)

    @property
    def system_beam_angle_deg(self) -> int | None:
        """Beam angle from the system configuration (None: "other")."""
        return {0: 15, 1: 20, 2: 30}.get((self.system_config >> 8) & 0x3)

    @property
    def coord_frame(self) -> str:
        return FRAMES[(self.coord_transform >> 3) & 0x3]

    def sensors(self, layout: str, available: bool = False) -> tuple[str, ...]:
        """The EZ (or sensors-available) bits as sensor names, in the firmware's ``layout``."""
        byte = self.sensors_available if available else self.sensor_source
        return tuple(name for name, bit in EZ_LAYOUTS[layout].items() if byte >> bit & 1)


@dataclass(frozen=True, slots=True)
class VariableLeader:
    """The variable leader (per-ensemble state); see :data:`VARIABLE_LEADER`. Truncated fields are None."""

    ensemble_lsb: int
    rtc_year: int
    rtc_month: int
    rtc_day: int
    rtc_hour: int
    rtc_minute: int
    rtc_second: int
    rtc_hundredths: int
    ensemble_msb: int
    bit_result: int
    sound_speed_m_s: int
    depth_m: float
    heading_deg: float
    pitch_deg: float
    roll_deg: float
    salinity_ppt: int
    temperature_c: float
    mpt_minutes: int
    mpt_seconds: int
    mpt_hundredths: int
    heading_std_deg: int
    pitch_std_deg: float
    roll_std_deg: float
    adc: tuple[int, ...]
    error_status: int
    reserved: int | None = None
    pressure_dbar: float | None = None
    pressure_variance_dbar: float | None = None
    spare: int | None = None
    rtc_century: int | None = None
    y2k_year: int | None = None
    y2k_month: int | None = None
    y2k_day: int | None = None
    y2k_hour: int | None = None
    y2k_minute: int | None = None
    y2k_second: int | None = None
    y2k_hundredths: int | None = None
    pathfinder_health: bytes | None = None

    @property
    def ensemble(self) -> int:
        """The full ensemble number (the u16 plus 65536 times the MSB byte)."""
        return self.ensemble_lsb + (self.ensemble_msb << 16)

    @property
    def year(self) -> int:
        """Four-digit year: from the Y2K clock when present and complete, else 2000 + two digits."""
        if self.rtc_century is not None and self.y2k_year is not None and self.y2k_day is not None:
            return self.rtc_century * 100 + self.y2k_year
        return 2000 + self.rtc_year


@dataclass(frozen=True, slots=True)
class BottomTrack:
    """The bottom-track block; see :data:`BOTTOM_TRACK`. Velocity is the bottom relative to the DVL."""

    pings: int
    reacquire_delay: int
    corr_min: int
    amp_min: int
    pg_min: int
    mode: int
    error_velocity_max_m_s: float
    reserved1: bytes
    range_lsb_cm: tuple[int, int, int, int]
    velocity_m_s: tuple[float, float, float, float]
    correlation: tuple[int, int, int, int]
    eval_amp: tuple[int, int, int, int]
    percent_good: tuple[int, int, int, int]
    ref_layer_min_m: float
    ref_layer_near_m: float
    ref_layer_far_m: float
    ref_velocity_m_s: tuple[float, float, float, float]
    ref_correlation: tuple[int, int, int, int]
    ref_echo: tuple[int, int, int, int]
    ref_percent_good: tuple[int, int, int, int]
    max_depth_m: float
    rssi: tuple[int, int, int, int]
    gain: int
    range_msb: tuple[int, int, int, int]
    reserved_tail: bytes | None = None

    @property
    def range_cm(self) -> tuple[int, ...]:
        """Slant range per beam in cm (MSB << 16 | LSW); 0 = no bottom."""
        return tuple(lsb | msb << 16 for lsb, msb in zip(self.range_lsb_cm, self.range_msb, strict=True))

    @property
    def range_m(self) -> tuple[float, ...]:
        """Slant range per beam in metres, nan where the beam has no bottom."""
        return tuple(c * 0.01 if c else math.nan for c in self.range_cm)

    @property
    def vehicle_velocity_m_s(self) -> tuple[float, ...]:
        """The vehicle's motion over the bottom (the wire's bottom velocity negated; nan stays nan)."""
        return tuple(-v for v in self.velocity_m_s)


Cells4 = tuple[tuple[int, int, int, int], ...]


@dataclass(frozen=True, slots=True)
class Pd0Ensemble:
    """One checksum-verified PD0 ensemble, every block decoded.

    ``velocity_m_s`` holds cells x 4 values (nan = -32768 bad), the others cells x 4 counts. ``block_ids``
    keeps the order of the offset table; ``unknown`` the blocks this module does not decode (ID, bytes
    after the ID); ``padding`` per block (same order) the bytes of its span beyond its table; ``reserved``
    the bytes between the last block and the checksum (2 on a Workhorse).
    """

    fixed: FixedLeader | None
    variable: VariableLeader | None
    velocity_m_s: tuple[tuple[float, float, float, float], ...] | None
    correlation: Cells4 | None
    echo_intensity: Cells4 | None
    percent_good: Cells4 | None
    status: Cells4 | None
    bottom_track: BottomTrack | None
    unknown: tuple[tuple[int, bytes], ...]
    block_ids: tuple[int, ...]
    padding: tuple[bytes, ...]
    reserved: bytes
    spare: int
    checksum: int
    raw: bytes = field(repr=False)

    @property
    def ensemble(self) -> int | None:
        return None if self.variable is None else self.variable.ensemble


def _check_tables() -> None:
    """Each dataclass mirrors its table, field for field and in order (the one-table rule)."""
    for cls, table in ((FixedLeader, FIXED_LEADER), (VariableLeader, VARIABLE_LEADER),
                       (BottomTrack, BOTTOM_TRACK)):
        names = tuple(f.name for f in fields(cls))
        if names != tuple(f.name for f in table):
            raise AssertionError(f"{cls.__name__} does not mirror its table")


_check_tables()

# ---------------------------------------------------------------------------------------------- decoding


def checksum(data: bytes | bytearray | memoryview) -> int:
    """The PD0 / PD4 / PD5 checksum: sum of the bytes mod 65536.

    Computed with zlib's Adler-32 over 256-byte chunks: its low half is 1 + the chunk's byte sum mod
    65521, and 256 * 255 + 1 < 65521, so each chunk's sum comes out exact (a fifth of a numpy reduction's
    time for a 600-byte ensemble, a tenth of ``sum()``'s).
    """
    mv = memoryview(data).cast("B")
    adler32 = zlib.adler32
    total = 0
    for i in range(0, len(mv), 256):
        total += (adler32(mv[i : i + 256]) & 0xFFFF) - 1  # each chunk's A starts at 1
    return total & 0xFFFF


_PROFILE = {BlockId.VELOCITY: "h", BlockId.CORRELATION: "B", BlockId.ECHO_INTENSITY: "B",
            BlockId.PERCENT_GOOD: "B", BlockId.STATUS: "B"}
_KNOWN_TABLE = {BlockId.FIXED_LEADER: "fixed", BlockId.VARIABLE_LEADER: "variable",
                BlockId.BOTTOM_TRACK: "bottom"}
_NATURAL = {"fixed": (58, 59), "variable": (46, 60, 65, 77), "bottom": (81, 85)}


def _header(buf: bytes | bytearray, pos: int, avail: int) -> tuple[int, tuple[int, ...]]:
    """``(nbytes, offsets)`` of the ensemble at ``pos``; DecodeError if the header cannot be one."""
    if avail < 6:
        raise DecodeError("truncated header")
    if buf[pos] != 0x7F or buf[pos + 1] != 0x7F:
        raise DecodeError("no 7F 7F ensemble start")
    nbytes = buf[pos + 2] | buf[pos + 3] << 8
    n = buf[pos + 5]
    hdr = 6 + 2 * n
    if n == 0 or nbytes < hdr + 2:
        raise DecodeError("bad header (number of data types / nbytes)")
    if avail < hdr:
        raise DecodeError("truncated header")
    offsets = struct.unpack_from(f"<{n}H", buf, pos + 6)
    if min(offsets) < hdr or max(offsets) + 2 > nbytes or len(set(offsets)) != n:
        raise DecodeError("block offset outside the ensemble")
    return nbytes, offsets


_BLOCK_IDS: dict[int, BlockId] = {b.value: b for b in BlockId}


def _decode_ensemble(data: bytes) -> Pd0Ensemble:
    """Decode one complete ensemble (``data`` is exactly nbytes + 2 bytes)."""
    nbytes, offsets = _header(data, 0, len(data))
    if len(data) != nbytes + 2:
        raise DecodeError("length does not match nbytes")
    ck = data[nbytes] | data[nbytes + 1] << 8
    if checksum(memoryview(data)[:nbytes]) != ck:
        raise DecodeError("checksum mismatch")
    order = sorted(range(len(offsets)), key=lambda i: offsets[i])
    spans = {}
    for k, i in enumerate(order):
        end = offsets[order[k + 1]] if k + 1 < len(order) else nbytes
        spans[i] = (offsets[i], end)
    ids = tuple(data[o] | data[o + 1] << 8 for o in offsets)
    if len(set(ids)) != len(ids):
        raise DecodeError("duplicate block ID")
    parts: dict[str, Any] = {}
    padding: list[bytes] = [b""] * len(ids)
    unknown: list[tuple[int, bytes]] = []
    reserved = b""
    last = order[-1]
    fixed: FixedLeader | None = None
    # the fixed leader first: the profile blocks need its cell count
    sequence = sorted(range(len(ids)), key=lambda i: ids[i] != 0x0000)  # BlockId.FIXED_LEADER
    for i in sequence:
        bid = ids[i]
        start, end = spans[i]
        span = end - start
        bkey = _BLOCK_IDS.get(bid)  # a dict lookup: BlockId(bid) costs an enum call and an exception path
        if bkey is None:
            unknown.append((bid, bytes(data[start + 2 : end])))
            continue
        if bkey in _KNOWN_TABLE:
            name = _KNOWN_TABLE[bkey]
            natural = max((n for n in _NATURAL[name] if n <= span), default=span)
            if i == last and span - natural == 2:
                reserved = bytes(data[end - 2 : end])
                span -= 2
            if span < _MIN_LENGTH[name]:
                raise DecodeError(f"{name} block too short ({span} bytes)")
            lay = _layout(name, span)
            values = lay.decode(data, start)
            padding[i] = bytes(data[start + lay.length : start + span])
            if name == "fixed":
                fixed = FixedLeader(**values)
                parts["fixed"] = fixed
            elif name == "variable":
                parts["variable"] = VariableLeader(**values)
            else:
                parts["bottom_track"] = BottomTrack(**values)
        else:
            if fixed is None:
                raise DecodeError("profile block without a fixed leader")
            if fixed.beams != 4:
                raise DecodeError(f"{fixed.beams}-beam profiles are not supported")
            code = _PROFILE[bkey]
            size = 2 + fixed.cells * 4 * (2 if code == "h" else 1)
            if span < size:
                raise DecodeError(f"block 0x{bid:04X} shorter than its cells")
            if i == last and span - size == 2:
                reserved = bytes(data[end - 2 : end])
                span -= 2
            vals = struct.unpack_from(f"<{fixed.cells * 4}{code}", data, start + 2)
            padding[i] = bytes(data[start + size : start + span])
            # zip over one iterator four times groups the flat values by cell (beams 1-4) at C speed
            if code == "h":
                nan = math.nan
                it = iter([nan if v == BAD else v * 0.001 for v in vals])
                parts["velocity_m_s"] = tuple(zip(it, it, it, it, strict=True))
            else:
                it_i = iter(vals)
                cells_i = tuple(zip(it_i, it_i, it_i, it_i, strict=True))
                key = {BlockId.CORRELATION: "correlation", BlockId.ECHO_INTENSITY: "echo_intensity",
                       BlockId.PERCENT_GOOD: "percent_good", BlockId.STATUS: "status"}[bkey]
                parts[key] = cells_i
    return Pd0Ensemble(
        fixed=parts.get("fixed"),
        variable=parts.get("variable"),
        velocity_m_s=parts.get("velocity_m_s"),
        correlation=parts.get("correlation"),
        echo_intensity=parts.get("echo_intensity"),
        percent_good=parts.get("percent_good"),
        status=parts.get("status"),
        bottom_track=parts.get("bottom_track"),
        unknown=tuple(unknown),
        block_ids=ids,
        padding=tuple(padding),
        reserved=reserved,
        spare=data[4],
        checksum=ck,
        raw=bytes(data),
    )


def decode(data: bytes, options: Options | None = None) -> Pd0Ensemble:
    """Strict: ``data`` must be exactly one checksum-valid ensemble. Raises :class:`DecodeError`."""
    try:
        return _decode_ensemble(bytes(data))
    except DecodeError:
        raise
    except (struct.error, IndexError, ValueError, TypeError) as exc:  # belt and braces for odd layouts
        raise DecodeError(f"malformed ensemble: {exc}") from exc


class Pd0Parser(PushParser[Pd0Ensemble]):
    """Push parser for a PD0 stream: resynchronises on ``7F 7F`` and counts rejected ensembles.

    A candidate whose header cannot be an ensemble (no data types, offsets outside ``nbytes``, ``nbytes``
    above ``max_ensemble_bytes``) is garbage (dropped bytes); a complete ensemble that fails its checksum
    or its blocks is an error, and the search resumes one byte later, so a corrupted ``nbytes`` never
    swallows the good ensembles behind it.
    """

    max_buffer = 65536 + 16

    def __init__(self, options: Options | None = None) -> None:
        super().__init__()
        self.max_bytes = (options or Options()).max_ensemble_bytes

    def _next(self, buf: bytearray, pos: int) -> Step[Pd0Ensemble]:
        n = len(buf)
        if buf[pos] != 0x7F or (pos + 1 < n and buf[pos + 1] != 0x7F):
            nxt = buf.find(b"\x7f\x7f", pos + 1)
            if nxt < 0:
                # keep a trailing 7F: it may be the first half of a start
                keep = 1 if buf[-1] == 0x7F else 0
                return Step(max(n - pos - keep, 1) if n - pos - keep > 0 else 0)
            return Step(nxt - pos)
        avail = n - pos
        if avail < 6 or avail < 6 + 2 * buf[pos + 5]:
            return Step(0)
        try:
            nbytes, _ = _header(buf, pos, avail)
        except DecodeError:
            return Step(1)
        if nbytes > self.max_bytes:
            return Step(1)
        if avail < nbytes + 2:
            return Step(0)
        try:
            return Step(nbytes + 2, _decode_ensemble(bytes(buf[pos : pos + nbytes + 2])))
        except DecodeError as exc:
            return Step(1, error=str(exc))
        except (struct.error, IndexError, ValueError, TypeError) as exc:
            return Step(1, error=f"malformed ensemble: {type(exc).__name__}")


def make_parser(options: Options | None = None) -> Pd0Parser:
    return Pd0Parser(options)


# ---------------------------------------------------------------------------------------------- encoding


def _assemble(blocks: Sequence[bytes], reserved: bytes, spare: int = 0, order: Sequence[int] | None = None,
              ) -> bytes:
    """Header + blocks (laid out in sequence) + reserved + checksum. ``order`` permutes the offset table."""
    n = len(blocks)
    hdr = 6 + 2 * n
    offsets, pos = [], hdr
    for b in blocks:
        offsets.append(pos)
        pos += len(b)
    nbytes = pos + len(reserved)
    table = offsets if order is None else [offsets[k] for k in order]
    body = struct.pack(f"<BBHBB{n}H", 0x7F, 0x7F, nbytes, spare, n, *table) + b"".join(blocks) + reserved
    return body + struct.pack("<H", checksum(body))


def encode_ensemble(ens: Pd0Ensemble) -> bytes:
    """Re-encode a decoded ensemble from its typed fields (byte-exact for contiguous, in-order blocks)."""
    ids = ens.block_ids
    unknown = dict(ens.unknown)
    blocks: list[bytes] = []
    fixed = ens.fixed
    for i, bid in enumerate(ids):
        if bid == BlockId.FIXED_LEADER and fixed is not None:
            body = _layout("fixed", 59 if fixed.beam_angle_deg is not None else 58).encode(bid, fixed)
        elif bid == BlockId.VARIABLE_LEADER and ens.variable is not None:
            body = _encode_table_obj("variable", bid, ens.variable)
        elif bid == BlockId.BOTTOM_TRACK and ens.bottom_track is not None:
            body = _encode_table_obj("bottom", bid, ens.bottom_track)
        elif bid == BlockId.VELOCITY and ens.velocity_m_s is not None:
            flat = [BAD if math.isnan(v) else round(v * 1000) for c in ens.velocity_m_s for v in c]
            body = struct.pack(f"<H{len(flat)}h", bid, *flat)
        elif bid in _PROFILE and bid != BlockId.VELOCITY:
            cells = {BlockId.CORRELATION: ens.correlation, BlockId.ECHO_INTENSITY: ens.echo_intensity,
                     BlockId.PERCENT_GOOD: ens.percent_good, BlockId.STATUS: ens.status}[BlockId(bid)]
            flat_i = [v for c in (cells or ()) for v in c]
            body = struct.pack(f"<H{len(flat_i)}B", bid, *flat_i)
        else:
            body = struct.pack("<H", bid) + unknown.get(bid, b"")
        blocks.append(body + ens.padding[i])
    return _assemble(blocks, ens.reserved, ens.spare)


def _encode_table_obj(name: str, bid: int, obj: Any) -> bytes:
    """Encode a leader/bottom-track object with the longest table prefix whose fields it has."""
    n = 2
    for f in _TABLES[name]:
        if getattr(obj, f.name) is None:
            break
        n += _code_size(f)
    return _layout(name, n).encode(bid, obj)


class _Compiled(NamedTuple):
    """A block table compiled for one ping-by-ping use: every field whose wire value is the same on every
    ping is folded into constant bytes (``Nx`` pad when zero, else one ``Ns`` argument), the rest stay
    struct codes. ``args`` names the pack arguments in order: a field name, or ``"<const>"``."""

    struct: struct.Struct
    args: tuple[str, ...]
    consts: tuple[bytes, ...]


def _compile(layout: _Layout, const: Mapping[str, Any]) -> _Compiled:
    """Compile ``layout`` with the wire values ``const`` (field name -> int, tuple of ints or bytes) fixed.

    The fast encoder is generated from the same table rows as the decoder and :func:`encode_ensemble`;
    only which fields are constant is stated per use, and :func:`_expect` checks the argument order the
    hand-written hot path supplies against the table.
    """
    fmt, args, consts = ["<"], [], []
    run: list[bytes] = []

    def flush() -> None:
        if run:
            chunk = b"".join(run)
            run.clear()
            if any(chunk):
                fmt.append(f"{len(chunk)}s")
                args.append("<const>")
                consts.append(chunk)
            else:
                fmt.append(f"{len(chunk)}x")

    for f in layout.fields:
        if f.name in const:
            v = const[f.name]
            vals = (v,) if f.n == 1 else tuple(v)
            run.append(struct.pack("<" + _fmt(f), *vals))
        else:
            flush()
            fmt.append(_fmt(f))
            args.append(f.name)
    flush()
    return _Compiled(struct.Struct("".join(fmt)), tuple(args), tuple(consts))


def _expect(c: _Compiled, args: tuple[str, ...]) -> _Compiled:
    """``c``, after checking that its pack arguments are ``args`` (the order the hot path is written in)."""
    if c.args != args:
        raise AssertionError(f"PD0 fast path out of step with its table: {c.args} != {args}")
    return c


class _Plan(NamedTuple):
    """What :func:`encode_pd0` precomputes once per :class:`Options` (all that does not change per ping).

    ``template`` is the ensemble as a list of byte strings (header, constant blocks, block IDs); the
    ``i_*`` indices are the slots each ping fills (-1: block absent).
    """

    template: list[bytes]
    const_sum: int
    """Byte sum of the template's constant parts; -2**40 when a per-ping part may exceed 256 bytes."""
    n_slots: int
    i_vl: int
    i_vel: int
    i_corr: int
    i_pg: int
    i_bt: int
    vl: struct.Struct
    vl_tail: int
    bt: struct.Struct
    bt_consts: tuple[bytes, bytes]
    bt_struct: struct.Struct
    frame: str
    cells: int
    cells_pack: Callable[[Sequence[Sequence[float]]], bytes]
    mask_struct: struct.Struct
    good_mask: bytes
    corr_table: bytes
    corr_good: bytes
    pg_good: bytes
    bt_get: Callable[[DvlSample], tuple[float, float, float, float]]
    bt_head: tuple[Any, ...]
    bt_ref: tuple[int, ...]
    bt_tail: tuple[bytes, ...]
    bt_counts: tuple[int, int]
    bt_lost: list[Any]
    pitch_100: float
    """100.0 times the pitch sign: degrees to the wire's 0.01 deg with the mounting's sign."""
    roll_100: float


def _fixed_values(o: Options) -> FixedLeader:
    layout = EZ_LAYOUTS[o.resolved_ez_layout]
    fw = o.resolved("firmware")
    angle_code = _ANGLE_CODES.get(o.beam_angle_deg, 3)
    sysconf = (_FREQ_CODES[o.frequency_khz] | o.convex << 3 | 1 << 6 | o.up_facing << 7
               | (angle_code | 0x4 << 4) << 8)  # head attached; 4-beam Janus
    ex = FRAMES.index(o.coord_frame) << 3 | o.tilts_used << 2 | o.three_beam << 1 | int(o.bin_mapping)
    return FixedLeader(
        fw_version=fw[0], fw_revision=fw[1], system_config=sysconf, sim_flag=0, lag_length=13, beams=4,
        cells=o.cells, pings_per_ensemble=o.pings_per_ensemble, cell_size_m=o.cell_size_m, blank_m=o.blank_m,
        signal_mode=1, low_corr_threshold=64, code_reps=9, pg_min=0, error_velocity_max_m_s=2.0,
        tpp_minutes=0, tpp_seconds=0, tpp_hundredths=0, coord_transform=ex,
        heading_alignment_deg=o.heading_alignment_deg, heading_bias_deg=o.heading_bias_deg,
        sensor_source=sum(1 << layout[s] for s in set(o.sensor_source)),
        sensors_available=sum(1 << layout[s] for s in set(o.sensors_available)),
        bin1_distance_m=o.bin1_distance_m if o.bin1_distance_m is not None else o.blank_m + o.cell_size_m,
        xmit_pulse_length_m=o.xmit_pulse_length_m if o.xmit_pulse_length_m is not None else o.cell_size_m,
        ref_layer_start=1, ref_layer_end=5, false_target_threshold=50, spare1=0, xmit_lag_m=0.0,
        cpu_serial=bytes(8), bandwidth=0, power=255, spare2=0, serial_number=o.serial_number,
        beam_angle_deg=o.beam_angle_deg,
    )


def _plan(o: Options) -> _Plan:
    """The precomputed plan of ``o``, memoised on the (frozen, immutable) options object itself:
    hashing 40 option fields on every ping would cost more than the rest of the header."""
    plan: _Plan | None = o.__dict__.get("_pd0_plan")
    if plan is None:
        plan = _make_plan(o)
        object.__setattr__(o, "_pd0_plan", plan)
    return plan


_VL_HEAD = ("ensemble_lsb", "rtc_year", "rtc_month", "rtc_day", "rtc_hour", "rtc_minute", "rtc_second",
            "rtc_hundredths", "ensemble_msb", "sound_speed_m_s", "depth_m", "heading_deg", "pitch_deg",
            "roll_deg", "salinity_ppt", "temperature_c")
_VL_TAIL = ("pressure_dbar", "rtc_century", "y2k_year", "y2k_month", "y2k_day", "y2k_hour", "y2k_minute",
            "y2k_second", "y2k_hundredths")
"""The variable-leader fields that change per ping, in table order; every other field is written 0."""
_VL_ZERO = {f.name: bytes(_code_size(f)) if f.code.endswith("s") else (0,) * f.n if f.n > 1 else 0
            for f in VARIABLE_LEADER if f.name not in _VL_HEAD + _VL_TAIL}
_BT_ALL_VALID = ("<const>", "range_lsb_cm", "velocity_m_s", "<const>", "range_msb")
"""Pack arguments of a bottom track whose four beams all have a range (the common case)."""


def _make_plan(o: Options) -> _Plan:
    n = o.cells
    fixed = _layout("fixed", o.resolved("fixed_leader_bytes")).encode(BlockId.FIXED_LEADER, _fixed_values(o))
    vl_layout = _layout("variable", o.resolved("variable_leader_bytes"))
    vl = _compile(vl_layout, _VL_ZERO)
    vl_tail = len(vl.args) - len(_VL_HEAD)
    _expect(vl, _VL_HEAD + _VL_TAIL[:vl_tail])
    bt = _layout("bottom", o.resolved("bottom_track_bytes"))
    sizes = {"fixed": len(fixed), "variable": vl_layout.length, "velocity": 2 + 8 * n, "correlation": 2 + 4 * n,
             "echo": 2 + 4 * n, "percent_good": 2 + 4 * n, "status": 2 + 4 * n, "bottom_track": bt.length}
    reserved = bytes(o.resolved("reserved_bytes"))
    k = len(o.blocks)
    offsets, pos = [], 6 + 2 * k
    for name in o.blocks:
        offsets.append(pos)
        pos += sizes[name]
    header = struct.pack(f"<BBHBB{k}H", 0x7F, 0x7F, pos + len(reserved), 0, k, *offsets)
    c, a = o.bt_correlation_counts, o.bt_amplitude_counts
    bt_head = (o.bt_pings, 0, o.bt_correlation_counts, 30, 0, 5, 2000, bytes(4))  # BP, BM5, BE 2 m/s
    bt_ref = (10, 10, 50, BAD, BAD, BAD, BAD, *[0] * 12, 1000)  # reference layer (unused), BX 100 m
    bt_tail = (bytes(4),) if bt.length > 81 else ()
    bt_lost = [*bt_head, 0, 0, 0, 0, BAD, BAD, BAD, BAD, *[0] * 12, *bt_ref, 0, 0, 0, 0, 1, 0, 0, 0, 0, *bt_tail]
    # every value of an all-beams-valid bottom track but ranges and velocities, by table row
    valid = dict(zip((f.name for f in bt.fields), _group(bt.fields, bt_lost), strict=True))
    valid.update(correlation=(c,) * 4, eval_amp=(a,) * 4, percent_good=(100,) * 4, rssi=(a,) * 4)
    for name in ("range_lsb_cm", "velocity_m_s", "range_msb"):
        del valid[name]
    bt_fast = _expect(_compile(bt, valid), _BT_ALL_VALID)
    echo = b"\x00\x03" + bytes([o.echo_counts]) * (4 * n)
    status = b"\x00\x05" + bytes(4 * n)
    corr_table = bytes([o.correlation_counts, 0]) + bytes(254)  # bad-mask byte -> correlation
    good_mask = bytes(4 * n)
    pg_good = good_mask.translate(_PG_BEAM) if o.coord_frame == "beam" else _PG_GOOD * n
    template: list[bytes] = [header]
    slots = dict.fromkeys(("variable", "velocity", "correlation", "percent_good", "bottom_track"), -1)
    for name in o.blocks:
        if name == "fixed":
            template.append(fixed)
        elif name == "echo":
            template.append(echo)
        elif name == "status":
            template.append(status)
        else:
            template.append(struct.pack("<H", BLOCK_NAMES[name]))
            slots[name] = len(template)
            template.append(b"")
    template.append(reserved)
    const_sum = sum(map(sum, template)) if 8 * n <= 256 else -(2**40)
    n_slots = sum(i >= 0 for i in slots.values())
    return _Plan(
        template=template, const_sum=const_sum, n_slots=n_slots, i_vl=slots["variable"], i_vel=slots["velocity"],
        i_corr=slots["correlation"], i_pg=slots["percent_good"], i_bt=slots["bottom_track"], vl=vl.struct,
        vl_tail=vl_tail, bt=bt_fast.struct, bt_consts=(bt_fast.consts[0], bt_fast.consts[1]), bt_struct=bt.struct,
        frame=o.coord_frame, cells=n, cells_pack=_flat_packer(n), mask_struct=struct.Struct(f"<{n}I"),
        good_mask=good_mask, corr_table=corr_table, corr_good=good_mask.translate(corr_table), pg_good=pg_good,
        bt_get=attrgetter(f"bt_vel_{o.coord_frame}"), bt_head=bt_head, bt_ref=bt_ref, bt_tail=bt_tail,
        bt_counts=(c, a), bt_lost=bt_lost, pitch_100=100.0 * o.pitch_sign, roll_100=100.0 * o.roll_sign)


def _flat_packer(n: int) -> Callable[[Sequence[Sequence[float]]], bytes]:
    """``f(cells)``: the ``n`` cells x 4 velocities as ``4n`` little-endian doubles.

    Generated as ``pack(*c[0], *c[1], ...)`` (only the integers 0..n-1 are interpolated): the unpacking
    runs in C, twice as fast as ``pack(*chain.from_iterable(cells))`` for 20 cells.
    """
    args = ", ".join(f"*c[{i}]" for i in range(n))
    f: Callable[[Sequence[Sequence[float]]], bytes] = eval(  # a fixed template: no outside input
        f"lambda c: pack({args})", {"pack": struct.Struct(f"<{4 * n}d").pack})
    return f


def _group(table: tuple[Field, ...], flat: Sequence[Any]) -> list[Any]:
    """A flat value list (one entry per struct item) grouped per table row (a tuple for ``n > 1``)."""
    out, i = [], 0
    for f in table:
        out.append(flat[i] if f.n == 1 else tuple(flat[i : i + f.n]))
        i += f.n
    return out


def utc_fields(utc_ns: int) -> tuple[int, int, int, int, int, int, int]:
    """``(year, month, day, hour, minute, second, hundredths)`` of a UTC time in ns since the epoch.

    Integer civil-from-days (H. Hinnant, "chrono-Compatible Low-Level Date Algorithms"): no datetime
    object on the encoder's hot path, exact for any year.
    """
    secs, hund = divmod(utc_ns // 10_000_000, 100)
    return (*_civil_seconds(secs), hund)


@lru_cache(maxsize=8)  # a pure memo: successive pings fall in the same second
def _civil_seconds(secs: int) -> tuple[int, int, int, int, int, int]:
    """``(year, month, day, hour, minute, second)`` of whole seconds since the epoch (see utc_fields)."""
    days, sod = divmod(secs, 86400)
    hour, rem = divmod(sod, 3600)
    minute, second = divmod(rem, 60)
    z = days + 719468
    era = z // 146097
    doe = z - era * 146097
    yoe = (doe - doe // 1460 + doe // 36524 - doe // 146096) // 365
    doy = doe - (365 * yoe + yoe // 4 - yoe // 100)
    mp = (5 * doy + 2) // 153
    day = doy - (153 * mp + 2) // 5 + 1
    month = mp + 3 if mp < 10 else mp - 9
    year = yoe + era * 400 + (month <= 2)
    return year, month, day, hour, minute, second


_PG_GOOD = bytes((0, 0, 0, 100))  # % 3-beam, % rejected, % bad (too few beams), % 4-beam
_PG_BAD = bytes((0, 0, 100, 0))
_MASKS = [bytes(b) for b in product((0, 1), repeat=4)]
# a cell's 4 bad-mask bytes read as one little-endian u32 -> its percent-good bytes (16 patterns)
_PG_EARTH = {int.from_bytes(m, "little"): _PG_BAD if any(m[:3]) else _PG_GOOD for m in _MASKS}
_NAN4 = (math.nan,) * 4


def finite_sample(s: DvlSample) -> DvlSample:
    """``s`` with every infinite float (scalar or in a tuple) replaced by nan: a value no wire can carry
    becomes the wire's bad marker instead of an OverflowError."""

    def fix(v: Any) -> Any:
        if isinstance(v, float):
            return math.nan if math.isinf(v) else v
        if isinstance(v, tuple):
            return tuple(fix(x) for x in v)
        return v

    return DvlSample(**{name: fix(getattr(s, name)) for name in DvlSample.__slots__})


_HUGE = 1e15
"""Far past every PD0 field's range (the widest is 0xFFFFFF cm = 167772 m): saturating here changes no byte."""


def _saturated_sample(s: DvlSample) -> DvlSample:
    """:func:`finite_sample`, and finite values so large that a scale factor overflows them clipped."""

    def fix(v: Any) -> Any:
        if isinstance(v, float):
            return math.nan if math.isinf(v) else max(min(v, _HUGE), -_HUGE)
        if isinstance(v, tuple):
            return tuple(fix(x) for x in v)
        return v

    return DvlSample(**{name: fix(getattr(s, name)) for name in DvlSample.__slots__})


def encode_pd0(sample: DvlSample, options: Options) -> bytes:
    """One PD0 ensemble from a DVL sample (bottom-track velocity negated: PD0 reports the bottom's motion).

    The sample's ``cell_velocities`` (frame ``cell_frame``, which must be ``options.coord_frame`` when
    cells are present) fill ``options.cells`` cells: missing cells are bad, extra ones are dropped.
    Infinite values are written as bad / neutral values, as nan is; finite values past a field's range
    saturate.
    """
    try:
        return _encode_pd0(sample, options)
    except OverflowError:  # round(inf) somewhere: rare, so the fast path does not test for it
        pass
    try:
        return _encode_pd0(finite_sample(sample), options)
    except OverflowError:  # a finite value that a scale factor overflows (1e307 * 100)
        return _encode_pd0(_saturated_sample(sample), options)


def _readonly(x: float) -> np.ndarray[Any, np.dtype[np.float64]]:
    a = np.array(x)
    a.flags.writeable = False
    return a


# 0-d array operands: a ufunc takes them without the per-call Python-float conversion (~0.5 us each)
_K1000, _HI_MS, _LO_MS = _readonly(1000.0), _readonly(32.767), _readonly(-32.767)
_BAD_F = _readonly(float(BAD))


def _encode_pd0(s: DvlSample, o: Options) -> bytes:
    plan: _Plan | None = o.__dict__.get("_pd0_plan")
    if plan is None:
        plan = _plan(o)
    # water-profile cells: one vectorised conversion (faster than 80 Python rounds from 4 cells up)
    cells = s.cell_velocities
    if cells and s.cell_frame != plan.frame:
        raise ConfigError(f"DvlSample.cell_frame {s.cell_frame!r} does not match options.coord_frame "
                          f"{plan.frame!r}")
    if len(cells) != plan.cells:
        cells = (tuple(cells) + (_NAN4,) * plan.cells)[: plan.cells]
    # saturate in m/s BEFORE scaling, so that a huge finite value cannot overflow the multiply (no
    # RuntimeWarning); 32.767 * 1000 rounds to exactly 32767, so every byte is what clipping after gave
    m = np.minimum(np.frombuffer(plan.cells_pack(cells)), _HI_MS)  # nan passes minimum and maximum through
    np.maximum(m, _LO_MS, out=m)
    np.multiply(m, _K1000, out=m)
    np.rint(m, out=m)
    bad_mask = np.isnan(m).tobytes()  # one 0/1 byte per cell and beam
    if bad_mask == plan.good_mask:
        corr, pg = plan.corr_good, plan.pg_good
    else:
        np.fmax(m, _BAD_F, out=m)  # fmax takes the number over nan: the bad marker
        corr = bad_mask.translate(plan.corr_table)
        if plan.frame == "beam":
            pg = bad_mask.translate(_PG_BEAM)
        else:
            pg = b"".join(map(_PG_EARTH.__getitem__, plan.mask_struct.unpack(bad_mask)))
    # each per-ping part goes into its slot and its byte sum into the checksum (exact Adler-32 low
    # halves: every part is at most 256 bytes when plan.const_sum >= 0; the constant parts' sum is in
    # the plan)
    parts = plan.template.copy()
    adler32 = zlib.adler32
    ck = plan.const_sum
    i = plan.i_vel
    if i >= 0:
        parts[i] = b = m.astype("<i2").tobytes()
        ck += adler32(b) & 0xFFFF
    i = plan.i_corr
    if i >= 0:
        parts[i] = corr
        ck += adler32(corr) & 0xFFFF
    i = plan.i_pg
    if i >= 0:
        parts[i] = pg
        ck += adler32(pg) & 0xFFFF
    i = plan.i_vl
    if i >= 0:
        parts[i] = b = _variable_leader(s, plan)
        ck += adler32(b) & 0xFFFF
    i = plan.i_bt
    if i >= 0:
        parts[i] = b = _bottom_track(s, plan)
        ck += adler32(b) & 0xFFFF
    body = b"".join(parts)
    if ck < 0:  # a per-ping part longer than one exact Adler-32 chunk (over 32 cells)
        return body + _U16.pack(checksum(body))
    return body + _U16.pack((ck - plan.n_slots) & 0xFFFF)  # each Adler-32 low half starts at 1


def _variable_leader(s: DvlSample, plan: _Plan) -> bytes:
    """The variable leader after its ID, packed in one call (the constant fields are pad bytes).

    Written out inline rather than through the table's generic converter: this runs on every ping.
    A nan becomes the neutral value (0; 1500 m/s for sound speed); values saturate at the field's range.
    """
    secs, hund = divmod(s.utc_ns // 10_000_000, 100)
    year, month, day, hour, minute, second = _civil_seconds(secs)
    ens = s.ensemble & 0xFFFFFF
    # saturating conversions written as comparisons and each attribute read once: builtin calls
    # (min/max) and attribute lookups dominate this function
    h = s.heading_deg * 100.0
    x = s.pitch_deg
    p = round(x * plan.pitch_100) if x == x else 0  # noqa: PLR0124 - nan test without a call
    x = s.roll_deg
    r = round(x * plan.roll_100) if x == x else 0  # noqa: PLR0124
    x = s.depth_m
    d = round(x * 10.0) if x > 0 else 0
    x = s.sound_speed_m_s
    c = round(x) if x > 0 else 1500
    x = s.temperature_c
    t = round(x * 100.0) if x == x else 0  # noqa: PLR0124
    x = s.salinity_psu
    sal = round(x) if x > 0 else 0
    c = c if c < 65535 else 65535
    d = d if d < 65535 else 65535
    h = round(h) % 36000 if h == h else 0  # noqa: PLR0124
    p = p if -32767 <= p <= 32767 else (32767 if p > 0 else -32767)
    r = r if -32767 <= r <= 32767 else (32767 if r > 0 else -32767)
    sal = sal if sal < 65535 else 65535
    t = t if -32768 <= t <= 32767 else (32767 if t > 0 else -32768)
    n = plan.vl_tail
    if not n:
        return plan.vl.pack(ens & 0xFFFF, year % 100, month, day, hour, minute, second, hund, ens >> 16,
                            c, d, h, p, r, sal, t)
    x = s.pressure_dbar * 1000.0  # daPa
    if x == x:  # noqa: PLR0124
        x = round(x)
        press = x if -2147483648 <= x <= 2147483647 else (2147483647 if x > 0 else -2147483648)
    else:
        press = 0
    if n == 9:
        return plan.vl.pack(ens & 0xFFFF, year % 100, month, day, hour, minute, second, hund, ens >> 16,
                            c, d, h, p, r, sal, t, press, year // 100, year % 100, month, day, hour, minute,
                            second, hund)
    if n == 4:  # the 60-byte glider Explorer leader ends at the Y2K month
        return plan.vl.pack(ens & 0xFFFF, year % 100, month, day, hour, minute, second, hund, ens >> 16,
                            c, d, h, p, r, sal, t, press, year // 100, year % 100, month)
    tail = (press, year // 100, year % 100, month, day, hour, minute, second, hund)
    return plan.vl.pack(ens & 0xFFFF, year % 100, month, day, hour, minute, second, hund, ens >> 16,
                        c, d, h, p, r, sal, t, *tail[:n])


_PG_BEAM = bytes([100, 0]) + bytes(254)
_U16 = struct.Struct("<H")


def _bottom_track(s: DvlSample, plan: _Plan) -> bytes:
    """The bottom-track block after its ID (constant parts precomputed in the plan)."""
    if not s.bottom_valid:
        return plan.bt_struct.pack(*plan.bt_lost)
    # Four beams written out rather than looped: list comprehensions and min() calls are most of the
    # time of this block. nan > 0 and nan < x are False: a nan range becomes 0 (bad), a nan velocity
    # the -32768 marker; round(inf) raises OverflowError, which encode_pd0 handles.
    x0, x1, x2, x3 = s.beam_ranges_m
    r0 = round(x0 * 100.0) if x0 > 0 else 0
    r1 = round(x1 * 100.0) if x1 > 0 else 0
    r2 = round(x2 * 100.0) if x2 > 0 else 0
    r3 = round(x3 * 100.0) if x3 > 0 else 0
    if r0 > 0xFFFFFF or r1 > 0xFFFFFF or r2 > 0xFFFFFF or r3 > 0xFFFFFF:  # 24-bit cm range saturates
        r0, r1, r2, r3 = min(r0, 0xFFFFFF), min(r1, 0xFFFFFF), min(r2, 0xFFFFFF), min(r3, 0xFFFFFF)
    # bottom relative to the instrument: the vehicle velocity negated
    x0, x1, x2, x3 = plan.bt_get(s)
    v0 = -round(x0 * 1000.0) if -32.767 < x0 < 32.767 else (BAD if x0 != x0 else -32767 if x0 > 0 else 32767)  # noqa: PLR0124
    v1 = -round(x1 * 1000.0) if -32.767 < x1 < 32.767 else (BAD if x1 != x1 else -32767 if x1 > 0 else 32767)  # noqa: PLR0124
    v2 = -round(x2 * 1000.0) if -32.767 < x2 < 32.767 else (BAD if x2 != x2 else -32767 if x2 > 0 else 32767)  # noqa: PLR0124
    v3 = -round(x3 * 1000.0) if -32.767 < x3 < 32.767 else (BAD if x3 != x3 else -32767 if x3 > 0 else 32767)  # noqa: PLR0124
    if r0 and r1 and r2 and r3:
        c0, c1 = plan.bt_consts
        return plan.bt.pack(c0, r0 & 0xFFFF, r1 & 0xFFFF, r2 & 0xFFFF, r3 & 0xFFFF, v0, v1, v2, v3, c1,
                            r0 >> 16, r1 >> 16, r2 >> 16, r3 >> 16)
    rng = (r0, r1, r2, r3)
    ok = [x > 0 for x in rng]
    c, a = plan.bt_counts
    quality = (*[c if k else 0 for k in ok], *[a if k else 0 for k in ok], *[100 if k else 0 for k in ok])
    rssi = tuple(a if k else 0 for k in ok)
    return plan.bt_struct.pack(*plan.bt_head, r0 & 0xFFFF, r1 & 0xFFFF, r2 & 0xFFFF, r3 & 0xFFFF, v0, v1, v2, v3,
                               *quality, *plan.bt_ref, *rssi, 1, r0 >> 16, r1 >> 16, r2 >> 16, r3 >> 16,
                               *plan.bt_tail)


ENCODERS = {"PD0": encode_pd0}
SAMPLE_TYPES = {"PD0": DvlSample}
