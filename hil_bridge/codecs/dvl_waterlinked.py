"""Water Linked DVL-A50: the serial protocol (``wrz``/``wru``/``wrp``/``wrx`` with CRC-8) and the TCP JSON one.

Serial (115200 8N1): ``w`` + ``r`` + letter + ``,fields`` + ``*xx`` + LF, the checksum CRC-8 (poly 0x07,
init 0, not reflected, no final XOR; two lowercase hex digits) over everything before ``*``. Numbers
are printed without trailing zeros, as the spec vectors show (``wru,0,-0.005,0.06,-37,-83`` -> ``c3``).

TCP JSON (port 16171): one object per line, ``"type": "velocity"`` or ``"position_local"``, field names
as Water Linked's DVL protocol documents them (``vx``, ``vy``, ``vz``, ``fom``, ``covariance`` 3x3,
``altitude``, ``transducers`` with ``id``/``velocity``/``distance``/``rssi``/``nsd``/``beam_valid``,
``velocity_valid``, ``status``, ``format``, ``time``, ``time_of_validity``, ``time_of_transmission``;
dead reckoning ``ts``, ``x``, ``y``, ``z``, ``std``, ``roll``, ``pitch``, ``yaw``, ``status``).

Frames: the A50 reports in its body frame x forward, y right (starboard), z down; the sample's ship
frame is starboard, forward, up, so ``vx = ship[1]``, ``vy = ship[0]``, ``vz = -ship[2]``. Dead reckoning
x, y, z is taken as north, east, down from the sample's east/north/up distance made good.
Values the A50 prints when a report is invalid are UNCONFIRMED: velocities 0 with ``valid = n`` and
altitude / beam distance -1 here (options where it matters).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hil_bridge.codecs.common import (
    LineParser,
    Protocol,
    bounded,
    choice,
    options_reader,
    parse_int,
    parse_number,
    strict,
    text_line,
)
from hil_bridge.errors import DecodeError
from sim_core.samples import DvlSample

__all__ = [
    "PROTOCOLS",
    "A50DeadReckoning",
    "A50JsonOptions",
    "A50Options",
    "A50Transducer",
    "A50Velocity",
    "crc8",
]

NAN = math.nan


def _crc8_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


_CRC8 = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8, polynomial 0x07, init 0, not reflected, no final XOR."""
    c = 0
    for b in data:
        c = _CRC8[c ^ b]
    return c


def num(x: float, decimals: int) -> str:
    """``x`` rounded to ``decimals`` and printed without trailing zeros (``0.060`` -> ``0.06``, -0 -> 0)."""
    s = f"{x:.{decimals}f}"
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


# ---------------------------------------------------------------------------------------------
# messages


@dataclass(frozen=True, slots=True)
class A50Velocity:
    """A velocity report (``wrz``, ``wrx`` or JSON ``velocity``): body frame x fwd, y stbd, z down, m/s."""

    kind: str
    vx: float
    vy: float
    vz: float
    valid: bool
    altitude_m: float
    fom_m_s: float
    raw: bytes
    covariance: tuple[float, ...] = ()
    time_of_validity_us: int = 0
    time_of_transmission_us: int = 0
    time_ms: float = NAN
    """Milliseconds since the previous velocity report."""
    status: int = 0
    transducers: tuple[A50Transducer, ...] = ()


@dataclass(frozen=True, slots=True)
class A50Transducer:
    """One beam (``wru`` or an element of JSON ``transducers``)."""

    id: int
    velocity_m_s: float
    distance_m: float
    rssi_dbm: float
    nsd_dbm: float
    raw: bytes = b""
    beam_valid: bool = True


@dataclass(frozen=True, slots=True)
class A50DeadReckoning:
    """Dead-reckoning report (``wrp`` or JSON ``position_local``): x north, y east, z down (m), degrees."""

    time_s: float
    x: float
    y: float
    z: float
    std_m: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    status: int
    raw: bytes


# ---------------------------------------------------------------------------------------------
# sample -> values shared by both forms


@dataclass(frozen=True)
class A50Options:
    """Serial-protocol settings."""

    eol: str = choice("\n", ("\n", "\r\n"))
    report_period_ms: float = bounded(200.0, 1.0, 10000.0)
    """The ``time`` field: ms since the previous report (the profile's rate)."""
    latency_us: int = bounded(150_000, 0, 10_000_000)
    """time_of_transmission - time_of_validity."""
    rssi_dbm: float = bounded(-40.0, -200.0, 0.0)
    nsd_dbm: float = bounded(-95.0, -200.0, 0.0)
    position_std_m: float = bounded(0.1, 0.0, 1e6)
    status: int = bounded(0, 0, 1 << 30)


def _body_velocity(s: DvlSample) -> tuple[float, float, float]:
    stbd, fwd, up = s.bt_vel_ship[:3]
    return fwd, stbd, -up


def _velocity_values(s: DvlSample) -> tuple[tuple[float, float, float], bool, float, float]:
    v = _body_velocity(s)
    ok = s.bottom_valid and all(math.isfinite(c) for c in v)
    if not ok:
        v = (0.0, 0.0, 0.0)
    alt = s.altitude_m if ok and math.isfinite(s.altitude_m) else -1.0
    fom = s.fom_m_s if ok and math.isfinite(s.fom_m_s) else 0.0
    return v, ok, alt, fom


def _covariance(s: DvlSample) -> tuple[float, ...]:
    cov = s.covariance if len(s.covariance) == 9 else (0.0,) * 9
    return tuple(float(c) if math.isfinite(c) else 0.0 for c in cov)


def _times(s: DvlSample, opt: A50Options | A50JsonOptions) -> tuple[int, int]:
    tov = s.utc_ns // 1000
    return tov, tov + opt.latency_us


# ---------------------------------------------------------------------------------------------
# serial


def _sentence(body: str, opt: A50Options) -> bytes:
    raw = body.encode("ascii")
    return raw + f"*{crc8(raw):02x}{opt.eol}".encode("ascii")


def encode_wrz(s: DvlSample, opt: A50Options) -> bytes:
    """``wrz,vx,vy,vz,valid,altitude,fom,cov(9 ;),time_of_validity,time_of_transmission,time,status``."""
    (vx, vy, vz), ok, alt, fom = _velocity_values(s)
    tov, tot = _times(s, opt)
    cov = ";".join(f"{c:.6g}" for c in _covariance(s))
    body = (
        f"wrz,{num(vx, 3)},{num(vy, 3)},{num(vz, 3)},{'y' if ok else 'n'},{num(alt, 2)},{num(fom, 3)},"
        f"{cov},{tov},{tot},{num(opt.report_period_ms, 2)},{opt.status}"
    )
    return _sentence(body, opt)


def encode_wrx(s: DvlSample, opt: A50Options) -> bytes:
    """Legacy ``wrx,time,vx,vy,vz,fom,altitude,valid`` (the layout of the spec's CRC vector)."""
    (vx, vy, vz), ok, alt, fom = _velocity_values(s)
    body = (
        f"wrx,{num(opt.report_period_ms, 2)},{num(vx, 3)},{num(vy, 3)},{num(vz, 3)},{num(fom, 3)},"
        f"{num(alt, 2)},{'y' if ok else 'n'}"
    )
    return _sentence(body, opt)


def encode_wru(s: DvlSample, opt: A50Options) -> bytes:
    """Four ``wru,id,velocity,distance,rssi,nsd`` lines, one per transducer (beam velocity as in the sample)."""
    out = b""
    for i in range(4):
        v, d = s.bt_vel_beam[i], s.beam_ranges_m[i]
        ok = math.isfinite(v) and math.isfinite(d)
        body = (
            f"wru,{i},{num(v if ok else 0.0, 3)},{num(d if ok else -1.0, 3)},"
            f"{num(opt.rssi_dbm, 1)},{num(opt.nsd_dbm, 1)}"
        )
        out += _sentence(body, opt)
    return out


def _dead_reckoning(s: DvlSample) -> tuple[float, float, float]:
    e, n, u = s.distance_made_good_earth_m
    return (n, e, -u) if all(math.isfinite(c) for c in (e, n, u)) else (0.0, 0.0, 0.0)


def encode_wrp(s: DvlSample, opt: A50Options) -> bytes:
    """``wrp,time_stamp,x,y,z,pos_std,roll,pitch,yaw,status`` (s, m, m, m, m, deg, deg, deg)."""
    x, y, z = _dead_reckoning(s)
    body = (
        f"wrp,{num(s.t_ns / 1e9, 3)},{num(x, 3)},{num(y, 3)},{num(z, 3)},{num(opt.position_std_m, 3)},"
        f"{num(s.roll_deg, 1)},{num(s.pitch_deg, 1)},{num(s.heading_deg % 360.0, 1)},{opt.status}"
    )
    return _sentence(body, opt)


_FIELDS = {"wrz": 11, "wrx": 7, "wru": 5, "wrp": 9}


def _yn(text: str) -> bool:
    if text not in ("y", "n"):
        raise DecodeError(f"bad validity flag {text[:3]!r}")
    return text == "y"


def _serial_line(line: bytes) -> A50Velocity | A50Transducer | A50DeadReckoning:
    text = text_line(line)
    star = text.rfind("*")
    if star < 0 or len(text) - star != 3:
        raise DecodeError("missing checksum")
    ck = text[star + 1 :]
    # Water Linked prints lower-case hex: an upper-case digit (a flipped 0x20 bit) is a corruption
    if not all(c in "0123456789abcdef" for c in ck):
        raise DecodeError("malformed checksum")
    if int(ck, 16) != crc8(line[:star]):
        raise DecodeError("checksum mismatch")
    f = text[:star].split(",")
    kind = f[0]
    if kind not in _FIELDS:
        raise DecodeError(f"unknown report {kind[:5]!r}")
    if len(f) - 1 != _FIELDS[kind]:
        raise DecodeError(f"{kind}: expected {_FIELDS[kind]} fields, got {len(f) - 1}")
    if kind == "wru":
        return A50Transducer(
            parse_int(f[1], "transducer id"),
            parse_number(f[2], "velocity"),
            parse_number(f[3], "distance"),
            parse_number(f[4], "rssi"),
            parse_number(f[5], "nsd"),
            line,
        )
    if kind == "wrp":
        ts, x, y, z, std, roll, pitch, yaw = (parse_number(x, "dead reckoning value") for x in f[1:9])
        return A50DeadReckoning(ts, x, y, z, std, roll, pitch, yaw, parse_int(f[9], "status"), line)
    if kind == "wrx":
        t, vx, vy, vz, fom, alt = (parse_number(x, "wrx value") for x in f[1:7])
        ok = _yn(f[7])
        if not ok:
            vx = vy = vz = alt = NAN
        return A50Velocity("wrx", vx, vy, vz, ok, alt, fom, line, time_ms=t)
    vx, vy, vz = (parse_number(x, "velocity") for x in f[1:4])
    ok = _yn(f[4])
    alt, fom = parse_number(f[5], "altitude"), parse_number(f[6], "fom")
    cov = tuple(parse_number(c, "covariance") for c in f[7].split(";"))
    if len(cov) != 9:
        raise DecodeError("wrz: covariance needs 9 values")
    if not ok:
        vx = vy = vz = alt = NAN
    return A50Velocity(
        "wrz",
        vx,
        vy,
        vz,
        ok,
        alt,
        fom,
        line,
        covariance=cov,
        time_of_validity_us=parse_int(f[8], "time_of_validity"),
        time_of_transmission_us=parse_int(f[9], "time_of_transmission"),
        time_ms=parse_number(f[10], "time"),
        status=parse_int(f[11], "status"),
    )


def make_serial_parser(options: A50Options | None = None) -> LineParser[Any]:
    return LineParser(_serial_line, sync=b"w")


def decode_serial(data: bytes, options: A50Options | None = None) -> Any:
    return strict(make_serial_parser(options), data)


# ---------------------------------------------------------------------------------------------
# TCP JSON


@dataclass(frozen=True)
class A50JsonOptions:
    """JSON-protocol settings."""

    format: str = "json_v3.1"
    """The ``format`` field (protocol version) the A50 software prints."""
    report_period_ms: float = bounded(200.0, 1.0, 10000.0)
    latency_us: int = bounded(150_000, 0, 10_000_000)
    rssi_dbm: float = bounded(-40.0, -200.0, 0.0)
    nsd_dbm: float = bounded(-95.0, -200.0, 0.0)
    position_std_m: float = bounded(0.1, 0.0, 1e6)
    status: int = bounded(0, 0, 1 << 30)


def _json_line(obj: Mapping[str, Any]) -> bytes:
    # json.dumps prints floats with repr: shortest round-trip form, like the A50's own output
    return json.dumps(obj, separators=(", ", ": "), allow_nan=False).encode("ascii") + b"\n"


def encode_json_velocity(s: DvlSample, opt: A50JsonOptions) -> bytes:
    (vx, vy, vz), ok, alt, fom = _velocity_values(s)
    tov, tot = _times(s, opt)
    cov = _covariance(s)
    beams = []
    for i in range(4):
        v, d = s.bt_vel_beam[i], s.beam_ranges_m[i]
        bok = math.isfinite(v) and math.isfinite(d)
        beams.append(
            {
                "id": i,
                "velocity": v if bok else 0.0,
                "distance": d if bok else -1.0,
                "rssi": opt.rssi_dbm,
                "nsd": opt.nsd_dbm,
                "beam_valid": bok,
            }
        )
    obj = {
        "time": opt.report_period_ms,
        "vx": vx,
        "vy": vy,
        "vz": vz,
        "fom": fom,
        "covariance": [list(cov[0:3]), list(cov[3:6]), list(cov[6:9])],
        "altitude": alt,
        "transducers": beams,
        "velocity_valid": ok,
        "status": opt.status,
        "format": opt.format,
        "type": "velocity",
        "time_of_validity": tov,
        "time_of_transmission": tot,
    }
    return _json_line(obj)


def encode_json_position(s: DvlSample, opt: A50JsonOptions) -> bytes:
    x, y, z = _dead_reckoning(s)
    obj = {
        "ts": s.t_ns / 1e9,
        "x": x,
        "y": y,
        "z": z,
        "std": opt.position_std_m,
        "roll": s.roll_deg,
        "pitch": s.pitch_deg,
        "yaw": s.heading_deg % 360.0,
        "type": "position_local",
        "status": opt.status,
        "format": opt.format,
    }
    return _json_line(obj)


def _get(obj: Mapping[str, Any], key: str, kind: type | tuple[type, ...]) -> Any:
    if key not in obj:
        raise DecodeError(f"JSON report lacks {key!r}")
    v = obj[key]
    if isinstance(v, bool) and kind is not bool:
        raise DecodeError(f"JSON {key!r}: expected a number")
    if not isinstance(v, kind):
        raise DecodeError(f"JSON {key!r}: wrong type {type(v).__name__}")
    if isinstance(v, float) and not math.isfinite(v):
        raise DecodeError(f"JSON {key!r}: not finite")
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 1 << 63:
        raise DecodeError(f"JSON {key!r}: out of range")
    return v


_NUM = (int, float)


def _reject_constant(name: str) -> Any:
    raise DecodeError(f"JSON {name} is not a number")


def _json_report(line: bytes) -> A50Velocity | A50DeadReckoning:
    text_line(line)  # printable ASCII only, as the A50 sends
    try:
        obj = json.loads(line, parse_constant=_reject_constant)
    except DecodeError:
        raise
    except (ValueError, RecursionError) as exc:  # malformed, too deep, or an integer too long to read
        raise DecodeError(f"bad JSON: {str(exc)[:40]}") from exc
    if not isinstance(obj, dict):
        raise DecodeError("JSON report is not an object")
    kind = _get(obj, "type", str)
    if kind == "position_local":
        return A50DeadReckoning(
            float(_get(obj, "ts", _NUM)),
            float(_get(obj, "x", _NUM)),
            float(_get(obj, "y", _NUM)),
            float(_get(obj, "z", _NUM)),
            float(_get(obj, "std", _NUM)),
            float(_get(obj, "roll", _NUM)),
            float(_get(obj, "pitch", _NUM)),
            float(_get(obj, "yaw", _NUM)),
            int(_get(obj, "status", int)),
            line,
        )
    if kind != "velocity":
        raise DecodeError(f"unknown JSON report type {kind[:20]!r}")
    ok = _get(obj, "velocity_valid", bool)
    cov_rows = _get(obj, "covariance", list)
    if len(cov_rows) != 3 or not all(isinstance(r, list) and len(r) == 3 for r in cov_rows):
        raise DecodeError("JSON covariance must be 3x3")
    cov = tuple(float(_get({"c": c}, "c", _NUM)) for r in cov_rows for c in r)
    beams = []
    for b in _get(obj, "transducers", list):
        if not isinstance(b, dict):
            raise DecodeError("JSON transducer is not an object")
        beams.append(
            A50Transducer(
                int(_get(b, "id", int)),
                float(_get(b, "velocity", _NUM)),
                float(_get(b, "distance", _NUM)),
                float(_get(b, "rssi", _NUM)),
                float(_get(b, "nsd", _NUM)),
                beam_valid=_get(b, "beam_valid", bool),
            )
        )
    vx, vy, vz = (float(_get(obj, k, _NUM)) if ok else NAN for k in ("vx", "vy", "vz"))
    return A50Velocity(
        "velocity",
        vx,
        vy,
        vz,
        ok,
        float(_get(obj, "altitude", _NUM)) if ok else NAN,
        float(_get(obj, "fom", _NUM)),
        line,
        covariance=cov,
        time_of_validity_us=int(_get(obj, "time_of_validity", int)),
        time_of_transmission_us=int(_get(obj, "time_of_transmission", int)),
        time_ms=float(_get(obj, "time", _NUM)),
        status=int(_get(obj, "status", int)),
        transducers=tuple(beams),
    )


def make_json_parser(options: A50JsonOptions | None = None) -> LineParser[Any]:
    return LineParser(_json_report, sync=b"{", max_line=4096, restart=False)


def decode_json(data: bytes, options: A50JsonOptions | None = None) -> Any:
    return strict(make_json_parser(options), data)


_SERIAL_ENCODERS: Mapping[str, Callable[[DvlSample, A50Options], bytes]] = {
    "wrz": encode_wrz,
    "wru": encode_wru,
    "wrp": encode_wrp,
    "wrx": encode_wrx,
}
_JSON_ENCODERS: Mapping[str, Callable[[DvlSample, A50JsonOptions], bytes]] = {
    "velocity": encode_json_velocity,
    "position_local": encode_json_position,
}

PROTOCOLS: Mapping[str, Protocol] = {
    "waterlinked_a50": Protocol(
        "waterlinked_a50",
        A50Options,
        options_reader(A50Options),
        _SERIAL_ENCODERS,
        dict.fromkeys(_SERIAL_ENCODERS, DvlSample),
        make_serial_parser,
        decode_serial,
    ),
    "waterlinked_a50_json": Protocol(
        "waterlinked_a50_json",
        A50JsonOptions,
        options_reader(A50JsonOptions),
        _JSON_ENCODERS,
        dict.fromkeys(_JSON_ENCODERS, DvlSample),
        make_json_parser,
        decode_json,
    ),
}
