"""Serialised ROS messages of the recorder's hot types, packed with :mod:`struct` (the recorder's fast path).

``--record`` writes about 35 messages per 4 s control cycle. Building a rosbags message object and
serialising it through rosbags costs about 15 us a message; one precompiled :class:`struct.Struct` per
(type, per-topic strings) does the same in about 2 us. The layouts are not written out by hand: they
are derived from the typestore's own definitions (:func:`flatten` walks ``Typestore.get_msgdef``),
so the definition stored in the bag is the table the bytes follow.

Encodings (what rosbags' ``serialize_cdr`` and ``serialize_ros1`` write; the tests compare the bytes):

* ROS 2 CDR, little endian: the 4-byte encapsulation header ``00 01 00 00``, then every primitive
  aligned to its own size counted from the end of that header (structs add no alignment of their own),
  strings as uint32 length with the NUL counted, the bytes and a NUL, fixed arrays as their elements,
  sequences as a uint32 count (aligned to 4) and the elements; no padding at the end.
* ROS 1: the same order with no alignment and no header, strings without the NUL (and ``Header`` has
  its ``uint32 seq`` first).

A :class:`Packer` fixes the strings of one topic (``header.frame_id`` and, e.g., Odometry's
``child_frame_id``): they are packed once, into a constant block. Layouts it cannot do (a string
after a number that varies, a sequence that is not the last field or not of bytes) raise
:class:`ValueError` when it is built; those types (``Event``, ``String``) stay on rosbags.

:class:`FastMessages` mirrors :class:`~hil_bridge.record.msgs.MsgFactory`'s conversions (the same
values, field for field) and returns bytes; ``tests/hil_bridge/record/test_cdr.py`` checks every
conversion byte for byte against ``MsgFactory`` + rosbags' serialisers, both encodings.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

from hil_bridge.record.msgs import quat_enu_flu
from sim_core.samples import (
    AltimeterSample,
    CtdSample,
    DvlSample,
    GpsSample,
    HeadingSample,
    ImuSample,
    PressureSample,
    UsblSample,
)

__all__ = ["CDR_LE_HEADER", "HOT_TYPES", "FastMessages", "Field", "Packer", "flatten"]

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""The RTPS encapsulation of plain CDR, little endian (rosbags' ``serialize_cdr`` default)."""

# ROS IDL primitive -> struct code (little-endian, standard sizes)
_CODES = {"bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
          "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d"}


@dataclass(frozen=True)
class Field:
    """One flattened field: ``kind`` ``"p"`` (``count`` primitives of struct ``code``), ``"s"`` (a string)
    or ``"seq"`` (a sequence of ``code``)."""

    kind: str
    code: str = ""
    count: int = 1


def flatten(ts: Any, msgtype: str) -> tuple[Field, ...]:
    """The fields of ``msgtype`` in serialisation order, nested messages expanded (from the typestore)."""
    out: list[Field] = []

    def base(name: str) -> Field:
        if name == "string":
            return Field("s")
        if name not in _CODES:
            raise ValueError(f"{msgtype}: {name} fields are not packed here")
        return Field("p", _CODES[name])

    def walk(name: str) -> None:
        # the parsed field lists (``get_msgdef`` would also generate rosbags' serialiser code for each)
        for _, (node, detail) in ts.fielddefs[name][1]:
            if node == Nodetype.BASE:
                out.append(base(detail[0]))
            elif node == Nodetype.NAME:
                walk(detail)
            elif node == Nodetype.ARRAY:
                (inner, idetail), count = detail
                if inner == Nodetype.BASE and idetail[0] != "string":
                    out.append(Field("p", base(idetail[0]).code, count))
                elif inner == Nodetype.NAME:
                    for _ in range(count):
                        walk(idetail)
                else:
                    raise ValueError(f"{msgtype}: arrays of {idetail} are not packed here")
            elif node == Nodetype.SEQUENCE:
                (inner, idetail), _bound = detail
                if inner != Nodetype.BASE or idetail[0] == "string":
                    raise ValueError(f"{msgtype}: sequences of {idetail} are not packed here")
                out.append(Field("seq", _CODES[idetail[0]]))
            else:
                raise ValueError(f"{msgtype}: field kind {node!r} is not packed here")

    walk(msgtype)
    # consecutive single primitives of one code merge ("d", "d", "d" -> "3d"): fewer struct items
    merged: list[Field] = []
    for f in out:
        last = merged[-1] if merged else None
        if last is not None and f.kind == "p" and last.kind == "p" and f.code == last.code:
            merged[-1] = Field("p", f.code, last.count + f.count)
        else:
            merged.append(f)
    return tuple(merged)


class Packer:
    """Packs one message type whose strings are fixed: ``pack(*values)`` with the values of the other
    fields in order (arrays flattened); ``pack_seq(data, *values)`` when the last field is a byte sequence.

    The layout must be: numbers, then the fixed strings (one block, e.g. ``header.frame_id``), then numbers,
    then optionally one trailing byte sequence.
    """

    def __init__(self, fields: Sequence[Field], strings: Sequence[str], ros1: bool, name: str = "") -> None:
        self.ros1 = ros1
        fmt = ["<"] if ros1 else ["<4s"]
        self._pre: tuple[bytes, ...] = () if ros1 else (CDR_LE_HEADER,)
        off = 0
        phase = 0  # 0 numbers before the strings, 1 in the strings, 2 numbers after, 3 the sequence
        self.head = 0  # how many values come before the string block
        self.n_values = 0
        blob = bytearray()
        left = list(strings)
        self.seq_code = ""

        def pad(size: int) -> int:
            return 0 if ros1 else (-off) % size

        def close_strings() -> None:
            nonlocal phase
            if phase == 1:
                fmt.append(f"{len(blob)}s")
                phase = 2

        for f in fields:
            if phase == 3:
                raise ValueError(f"{name}: a field after the sequence")
            if f.kind == "s":
                if phase == 2 or not left:
                    raise ValueError(f"{name}: strings not in one leading block of fixed strings")
                phase = 1
                p = pad(4)
                data = left.pop(0).encode()
                blob += bytes(p) + struct.pack("<I", len(data) + (0 if ros1 else 1)) + data + (b"" if ros1 else b"\0")
                off += p + 4 + len(data) + (0 if ros1 else 1)
            elif f.kind == "p":
                close_strings()
                size = struct.calcsize(f.code)
                p = pad(size)
                fmt.append(f"{p}x{f.count}{f.code}" if p else f"{f.count}{f.code}")
                off += p + size * f.count
                if phase == 0:
                    self.head += f.count
                self.n_values += f.count
            else:  # the trailing sequence: its count here, its elements appended by pack_seq
                close_strings()
                if f.code not in "Bb":
                    raise ValueError(f"{name}: only byte sequences are packed here")
                p = pad(4)
                fmt.append(f"{p}xI" if p else "I")
                off += p + 4
                self.seq_code = f.code
                phase = 3
        if left:
            raise ValueError(f"{name}: {len(left)} string(s) more than the type has")
        close_strings()
        self._blob: tuple[bytes, ...] = (bytes(blob),) if blob else ()
        self._s = struct.Struct("".join(fmt))
        self.size = self._s.size  # without a trailing sequence's elements

    def pack(self, *values: Any) -> bytes:
        if self.seq_code:
            raise ValueError("pack_seq is for a type ending with a sequence")
        h = self.head
        return self._s.pack(*self._pre, *values[:h], *self._blob, *values[h:])

    def pack_seq(self, data: bytes, *values: Any) -> bytes:
        h = self.head
        return self._s.pack(*self._pre, *values[:h], *self._blob, *values[h:], len(data)) + data


HOT_TYPES = ("sensor_msgs/msg/NavSatFix", "sensor_msgs/msg/Imu", "sensor_msgs/msg/FluidPressure",
             "sensor_msgs/msg/Temperature", "sensor_msgs/msg/Range", "marine_acoustic_msgs/msg/Dvl",
             "hil_bridge_msgs/msg/Heading", "hil_bridge_msgs/msg/UsblFix", "hil_bridge_msgs/msg/RawBytes",
             "hil_bridge_msgs/msg/CanFrame", "hil_bridge_msgs/msg/Actuators", "nav_msgs/msg/Odometry")
"""The types :class:`FastMessages` packs (everything the recorder writes but ``Event`` and ``String``)."""

_Z4 = (0.0,) * 4
_Z9 = (0.0,) * 9
_Z12 = (0.0,) * 12
_Z36 = (0.0,) * 36
_M4 = (-1.0,) * 4
_M9 = (-1.0,) * 9


PACK_ERRORS = (struct.error, OverflowError, TypeError, ValueError, IndexError)
"""What :meth:`FastMessages.sample` raises on a value the packing refuses (then take rosbags' path)."""


class FastMessages:
    """Serialised messages (bytes for the bag) of the recorder's types, the same bytes as building them
    with :class:`~hil_bridge.record.msgs.MsgFactory` and serialising them with rosbags.

    ``next_seq`` gives ROS 1 headers their ``seq`` (share the ``MsgFactory``'s counter, so that the types
    still serialised through rosbags number in the same sequence).
    """

    def __init__(self, ts: Any, ros1: bool, next_seq: Callable[[], int]) -> None:
        self.ts = ts
        self.ros1 = ros1
        self._next_seq = next_seq
        self._fields: dict[str, tuple[Field, ...]] = {}
        self._packers: dict[tuple[str, tuple[str, ...]], Packer] = {}
        for msgtype in HOT_TYPES:  # now, not at the first message of the run
            self._fields[msgtype] = flatten(ts, msgtype)
        self.converters: dict[type, Callable[[str, int, Any], list[tuple[str, str, bytes]]]] = {
            GpsSample: self._gps,
            ImuSample: self._imu,
            PressureSample: self._pressure,
            CtdSample: self._ctd,
            AltimeterSample: self._range,
            DvlSample: self._dvl,
            HeadingSample: self._heading,
            UsblSample: self._usbl,
        }

    def packer(self, msgtype: str, strings: tuple[str, ...]) -> Packer:
        key = (msgtype, strings)
        p = self._packers.get(key)
        if p is None:
            fields = self._fields.get(msgtype)
            if fields is None:
                fields = self._fields[msgtype] = flatten(self.ts, msgtype)
            p = self._packers[key] = Packer(fields, strings, self.ros1, msgtype)
        return p

    def _stamp(self, utc_ns: int) -> tuple[int, ...]:
        sec, nsec = divmod(utc_ns, 1_000_000_000)
        if self.ros1:
            return (self._next_seq(), sec, nsec)
        return (sec, nsec)

    # ------------------------------------------------------------------ samples
    def sample(self, frame: str, utc_ns: int, s: Any) -> list[tuple[str, str, bytes]]:
        """[(topic suffix, msgtype, serialised message)]; [] for a sample class without a mapping.
        Raises ``struct.error``/``OverflowError``/``TypeError``/``ValueError`` on a value the packing
        refuses (the caller then takes the rosbags path)."""
        conv = self.converters.get(type(s))
        return conv(frame, utc_ns, s) if conv is not None else []

    def navsatfix(self, frame: str, utc_ns: int, lat: float, lon: float, *, alt: float, status: int,
                  cov: tuple[float, float, float] | None) -> bytes:
        if cov is not None and all(math.isfinite(v) for v in cov):
            c: tuple[float, ...] = (cov[0], 0.0, 0.0, 0.0, cov[1], 0.0, 0.0, 0.0, cov[2])
            kind = 2
        else:
            c, kind = _Z9, 0
        return self.packer("sensor_msgs/msg/NavSatFix", (frame,)).pack(
            *self._stamp(utc_ns), status, 1, float(lat), float(lon), float(alt), *c, kind)

    def _gps(self, frame: str, utc_ns: int, s: GpsSample) -> list[tuple[str, str, bytes]]:
        status = -1 if not s.valid else (2 if s.fix_quality in (2, 4, 5) else 0)
        cov = (s.sigma_lon_m**2, s.sigma_lat_m**2, s.sigma_alt_m**2)
        return [("fix", "sensor_msgs/msg/NavSatFix",
                 self.navsatfix(frame, utc_ns, s.lat_deg, s.lon_deg, alt=s.alt_msl_m + s.geoid_sep_m, status=status,
                                cov=cov))]

    def _imu(self, frame: str, utc_ns: int, s: ImuSample) -> list[tuple[str, str, bytes]]:
        q = quat_enu_flu(math.radians(s.roll_deg), math.radians(s.pitch_deg), math.radians(s.heading_true_deg))
        p, qr, r = s.rates_body_rad_s
        fx, fy, fz = s.specific_force_body_m_s2
        data = self.packer("sensor_msgs/msg/Imu", (frame,)).pack(
            *self._stamp(utc_ns), *q, *_Z9, float(p), -float(qr), -float(r), *_Z9,
            float(fx), -float(fy), -float(fz), *_Z9)
        return [("imu", "sensor_msgs/msg/Imu", data)]

    def _fluid(self, frame: str, utc_ns: int, absolute_dbar: float) -> bytes:
        return self.packer("sensor_msgs/msg/FluidPressure", (frame,)).pack(
            *self._stamp(utc_ns), float(absolute_dbar * 1e4), 0.0)

    def _temp(self, frame: str, utc_ns: int, t_c: float) -> bytes:
        return self.packer("sensor_msgs/msg/Temperature", (frame,)).pack(*self._stamp(utc_ns), float(t_c), 0.0)

    def _pressure(self, frame: str, utc_ns: int, s: PressureSample) -> list[tuple[str, str, bytes]]:
        out = [("pressure", "sensor_msgs/msg/FluidPressure", self._fluid(frame, utc_ns, s.absolute_dbar))]
        if math.isfinite(s.temperature_c):
            out.append(("temperature", "sensor_msgs/msg/Temperature", self._temp(frame, utc_ns, s.temperature_c)))
        return out

    def _ctd(self, frame: str, utc_ns: int, s: CtdSample) -> list[tuple[str, str, bytes]]:
        return [("pressure", "sensor_msgs/msg/FluidPressure", self._fluid(frame, utc_ns, s.pressure_dbar + 10.1325)),
                ("temperature", "sensor_msgs/msg/Temperature", self._temp(frame, utc_ns, s.temperature_c))]

    def _range(self, frame: str, utc_ns: int, s: AltimeterSample) -> list[tuple[str, str, bytes]]:
        rng = s.range_m if s.valid and math.isfinite(s.range_m) else math.inf
        data = self.packer("sensor_msgs/msg/Range", (frame,)).pack(
            *self._stamp(utc_ns), 0, 0.0, 0.0, math.inf, float(rng))
        return [("range", "sensor_msgs/msg/Range", data)]

    def _dvl(self, frame: str, utc_ns: int, s: DvlSample) -> list[tuple[str, str, bytes]]:
        mode, v = (1, s.bt_vel_ship) if s.bottom_valid else (2, s.wt_vel_ship)
        # ship frame starboard, forward, up -> x forward, y starboard, z down
        vx, vy, vz = float(v[1]), float(v[0]), -float(v[2])
        cov = tuple(float(c) for c in s.covariance) if len(s.covariance) == 9 else _M9
        good = sum(1 for r in s.beam_ranges_m if math.isfinite(r))
        ranges = tuple(float(r) for r in s.beam_ranges_m)
        beam_v = tuple(float(b) for b in s.bt_vel_beam)
        if len(ranges) != 4 or len(beam_v) != 4:
            raise ValueError("a DVL sample without 4 beams")
        data = self.packer("marine_acoustic_msgs/msg/Dvl", (frame,)).pack(
            *self._stamp(utc_ns), mode, 0, vx, vy, vz, *cov, float(s.altitude_m), math.atan2(vy, vx),
            math.hypot(vx, vy), good, float(s.sound_speed_m_s), good > 0, bool(s.bottom_valid), *_Z12, *ranges, *_M4,
            *_Z4, *beam_v, *_M4)
        return [("dvl", "marine_acoustic_msgs/msg/Dvl", data)]

    def _heading(self, frame: str, utc_ns: int, s: HeadingSample) -> list[tuple[str, str, bytes]]:
        data = self.packer("hil_bridge_msgs/msg/Heading", (frame,)).pack(
            *self._stamp(utc_ns), float(s.heading_true_deg), float(s.heading_mag_deg), float(s.deviation_deg),
            float(s.variation_deg))
        return [("heading", "hil_bridge_msgs/msg/Heading", data)]

    def _usbl(self, frame: str, utc_ns: int, s: UsblSample) -> list[tuple[str, str, bytes]]:
        ned = tuple(float(x) for x in s.relative_ned_m)
        xyz = tuple(float(x) for x in s.relative_xyz_m)
        if len(ned) != 3 or len(xyz) != 3:
            raise ValueError("a USBL sample without 3-vectors")
        data = self.packer("hil_bridge_msgs/msg/UsblFix", (frame,)).pack(
            *self._stamp(utc_ns), int(s.target_id), bool(s.valid), float(s.slant_range_m), float(s.bearing_deg),
            float(s.elevation_deg), *ned, *xyz, float(s.lat_deg), float(s.lon_deg), float(s.depth_m),
            float(s.accuracy_m), float(s.vessel_lat_deg), float(s.vessel_lon_deg), float(s.vessel_heading_deg),
            float(s.propagation_time_s), float(s.rssi_db))
        return [("usbl", "hil_bridge_msgs/msg/UsblFix", data)]

    # ------------------------------------------------------------------ the bridge's own
    def raw(self, utc_ns: int, port: str, direction: int, *, seq: int, sim_ns: int, wall_ns: int,
            data: bytes) -> bytes:
        return self.packer("hil_bridge_msgs/msg/RawBytes", (port, port)).pack_seq(
            data, *self._stamp(utc_ns), direction, seq, sim_ns, wall_ns)

    def can(self, utc_ns: int, port: str, direction: int, *, seq: int, sim_ns: int, wall_ns: int, can_id: int,
            ext: bool, data: bytes) -> bytes:
        return self.packer("hil_bridge_msgs/msg/CanFrame", (port, port)).pack_seq(
            data, *self._stamp(utc_ns), direction, seq, sim_ns, wall_ns, can_id, bool(ext))

    def actuators(self, utc_ns: int, vehicle: str, values: Sequence[float]) -> bytes:
        pump, battery, rudder, thr = values
        return self.packer("hil_bridge_msgs/msg/Actuators", (vehicle, vehicle)).pack(
            *self._stamp(utc_ns), float(pump), float(battery), float(rudder), float(thr))

    def odometry(self, utc_ns: int, vehicle: str, eta: Any, nu: Any) -> bytes:
        n, e, d, roll, pitch, yaw = np.asarray(eta, dtype=float)[:6].tolist()
        u, v, w, p, q, r = np.asarray(nu, dtype=float)[:6].tolist()
        return self.packer("nav_msgs/msg/Odometry", ("map", f"{vehicle}/base_link")).pack(
            *self._stamp(utc_ns), e, n, -d, *quat_enu_flu(roll, pitch, yaw), *_Z36, u, -v, -w, p, -q, -r, *_Z36)
