"""Nortek DVL1000 / DVL500 NMEA telemetry: ``$PNORBT7``, ``$PNORBT9``, ``$PNORWT7``, ``$PNORWT9``.

``$PNORBT7,ping_time,dt1,dt2,vx,vy,vz,fom,d1,d2,d3,d4*hh`` (NMEA XOR checksum, CR LF); the ``9`` forms
add battery V, sound speed m/s, pressure dbar, temperature degC and a hex status ``0x........``.
Invalid markers (protocols.md section 3): velocity -32.768, distance 0.0, FOM 10.0.

* ping_time: seconds since 1970 of the first ping (4 decimals);
* dt1: s from the trigger to the centre of the bottom echo, dt2: s from the start of this output to it
  (6 decimals; the sample does not model them, they are options);
* vx, vy, vz: m/s in the instrument XYZ frame (3 decimals) = ``bt_vel_instrument`` / ``wt_vel_instrument``;
* d1-d4: vertical distance per beam, m (2 decimals) = slant range x cos(25 deg) for the DVL1000's 25 deg
  beams (the beam angle is an option); water track prints the distance to its measurement cell.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from hil_bridge.codecs.common import (
    LineParser,
    Protocol,
    bounded,
    options_reader,
    parse_number,
    sentence,
    strict,
)
from hil_bridge.codecs.nmea_framing import frame
from hil_bridge.errors import DecodeError
from sim_core.samples import DvlSample

__all__ = ["PROTOCOLS", "NortekOptions", "NortekTrack"]

NAN = math.nan
INVALID_VELOCITY = -32.768
INVALID_DISTANCE = 0.0
INVALID_FOM = 10.0


@dataclass(frozen=True)
class NortekOptions:
    """Nortek DVL telemetry settings."""

    beam_angle_deg: float = bounded(25.0, 0.0, 45.0)
    dt1_s: float = bounded(0.012, 0.0, 10.0)
    dt2_s: float = bounded(0.094, 0.0, 10.0)
    battery_v: float = bounded(24.0, 0.0, 99.0)
    status: int = bounded(0, 0, 0xFFFFFFFF)
    wt_cell_distance_m: float = bounded(1.0, 0.0, 99.0)
    """Water track: the distance printed in d1-d4 (to the measurement cell)."""


@dataclass(frozen=True, slots=True)
class NortekTrack:
    """One PNORBT/PNORWT line in sample units; invalid markers decoded to nan."""

    kind: str
    """``PNORBT7``, ``PNORBT9``, ``PNORWT7`` or ``PNORWT9``."""
    ping_time_s: float
    dt1_s: float
    dt2_s: float
    velocity_m_s: tuple[float, float, float]
    fom_m_s: float
    distances_m: tuple[float, float, float, float]
    raw: bytes
    battery_v: float = NAN
    sound_speed_m_s: float = NAN
    pressure_dbar: float = NAN
    temperature_c: float = NAN
    status: int | None = None

    @property
    def valid(self) -> bool:
        return all(math.isfinite(v) for v in self.velocity_m_s)


# (name, decimals) of every field after the address: one table for encoder and decoder
_COMMON: tuple[tuple[str, int], ...] = (
    ("ping_time", 4),
    ("dt1", 6),
    ("dt2", 6),
    ("vx", 3),
    ("vy", 3),
    ("vz", 3),
    ("fom", 3),
    ("d1", 2),
    ("d2", 2),
    ("d3", 2),
    ("d4", 2),
)
_EXTRA9: tuple[tuple[str, int], ...] = (("battery", 1), ("sound_speed", 1), ("pressure", 3), ("temperature", 2))


def _layout(kind: str) -> tuple[tuple[str, int], ...]:
    return _COMMON + (_EXTRA9 if kind.endswith("9") else ())


def _values(s: DvlSample, opt: NortekOptions, bottom: bool, nine: bool) -> dict[str, float]:
    vel = (s.bt_vel_instrument if bottom else s.wt_vel_instrument)[:3]
    ok = (s.bottom_valid if bottom else s.water_valid) and all(math.isfinite(v) for v in vel)
    v: dict[str, float] = {"ping_time": s.utc_ns / 1e9, "dt1": opt.dt1_s, "dt2": opt.dt2_s}
    for name, x in zip(("vx", "vy", "vz"), vel, strict=True):
        v[name] = x if ok else INVALID_VELOCITY
    v["fom"] = s.fom_m_s if ok and math.isfinite(s.fom_m_s) else INVALID_FOM
    cos_b = math.cos(math.radians(opt.beam_angle_deg))
    for i in range(4):
        if bottom:
            r = s.beam_ranges_m[i]
            v[f"d{i + 1}"] = r * cos_b if math.isfinite(r) else INVALID_DISTANCE
        else:
            v[f"d{i + 1}"] = opt.wt_cell_distance_m if ok else INVALID_DISTANCE
    if nine:
        v["battery"] = opt.battery_v
        v["sound_speed"] = s.sound_speed_m_s
        v["pressure"] = s.pressure_dbar if math.isfinite(s.pressure_dbar) else 0.0
        v["temperature"] = s.temperature_c if math.isfinite(s.temperature_c) else 0.0
    return v


def _fmt(x: float, dec: int) -> str:
    s = f"{x:.{dec}f}"
    return s[1:] if s.startswith("-") and float(s) == 0.0 else s


def _encoder(kind: str) -> Callable[[DvlSample, NortekOptions], bytes]:
    bottom = kind.startswith("PNORBT")
    nine = kind.endswith("9")
    layout = _layout(kind)

    def encode(sample: DvlSample, opt: NortekOptions) -> bytes:
        v = _values(sample, opt, bottom, nine)
        fields = [_fmt(v[name], dec) for name, dec in layout]
        if nine:
            fields.append(f"0x{opt.status:08X}")
        return frame(",".join([kind, *fields]))

    encode.__doc__ = f"``${kind},...*hh`` from a DvlSample ({'bottom' if bottom else 'water'} track)."
    return encode


ENCODERS: Mapping[str, Callable[[DvlSample, NortekOptions], bytes]] = {
    k: _encoder(k) for k in ("PNORBT7", "PNORBT9", "PNORWT7", "PNORWT9")
}


def _decode_line(line: bytes) -> NortekTrack:
    head = line[1:8].decode("ascii", "replace")
    if head not in ENCODERS:
        raise DecodeError(f"not a Nortek track sentence: {head!r}")
    layout = _layout(head)
    nine = head.endswith("9")
    s = sentence(line, head, len(layout) + (1 if nine else 0))
    v = {name: parse_number(f, name) for (name, _), f in zip(layout, s.fields, strict=False)}
    vel = tuple(NAN if v[k] == INVALID_VELOCITY else v[k] for k in ("vx", "vy", "vz"))
    dist = tuple(NAN if v[k] == INVALID_DISTANCE else v[k] for k in ("d1", "d2", "d3", "d4"))
    status = None
    if nine:
        st = s.fields[-1]
        if len(st) != 10 or not st.startswith("0x") or not all(c in "0123456789ABCDEFabcdef" for c in st[2:]):
            raise DecodeError("bad status field")
        status = int(st[2:], 16)
    return NortekTrack(
        head,
        v["ping_time"],
        v["dt1"],
        v["dt2"],
        (vel[0], vel[1], vel[2]),
        NAN if v["fom"] == INVALID_FOM else v["fom"],
        (dist[0], dist[1], dist[2], dist[3]),
        line,
        battery_v=v.get("battery", NAN),
        sound_speed_m_s=v.get("sound_speed", NAN),
        pressure_dbar=v.get("pressure", NAN),
        temperature_c=v.get("temperature", NAN),
        status=status,
    )


def make_parser(options: NortekOptions | None = None) -> LineParser[NortekTrack]:
    return LineParser(_decode_line, sync=b"$")


def decode(data: bytes, options: NortekOptions | None = None) -> NortekTrack:
    return strict(make_parser(options), data)


PROTOCOLS: Mapping[str, Protocol] = {
    "nortek_pnorbt": Protocol(
        "nortek_pnorbt",
        NortekOptions,
        options_reader(NortekOptions),
        ENCODERS,
        dict.fromkeys(ENCODERS, DvlSample),
        make_parser,
        decode,
    ),
}
