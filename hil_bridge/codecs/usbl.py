"""USBL telegrams: Kongsberg ``$PSIMSSB``, iXblue ``$PTSAG``/``$PTSAX``, Sonardyne ``$PSONLLD``,
EvoLogics ``USBLLONG``/``USBLANGLES``. Each family is one entry of :data:`PROTOCOLS`.

Sources: protocols.md section 5; EvoLogics S2C notifications as real drivers log them: in data mode
``+++AT:<n>:USBLLONG,...`` where ``<n>`` is the length of the notification after the second colon
(``+++AT:124:USBLLONG,10446.991981,...`` has 124 characters after it), in command mode the bare line.

UNCONFIRMED points, made options or documented here:

* PSIMSSB Cartesian axes: with orientation ``H`` (vessel head up) X is starboard and Y forward, with
  ``N`` X is east and Y north (Kongsberg's "x across, y along" reading); ``R`` gives latitude and
  longitude in radians.
* PTSAG validity digits: position status 0 invalid / 1 valid with computed depth / 2 valid with sensor
  depth; sensor depth status 0 none / 1 valid, sensor depth 9999.00 when none. The frame counter
  ``#nnnnn`` is the UTC second modulo 100000 (the encoder is pure). PTSAX's layout (X forward, Y
  starboard relative to the array in place of latitude/longitude) is a guess.
* PSONLLD trailing fields: option ``trailing`` = ``"ellipse"`` (error ellipse major, minor, orientation)
  or ``"none"``.
* EvoLogics frame: X forward, Y starboard, Z down as the sample's transceiver frame; E/N/U from the
  sample's NED; angles in radians; elevation positive up; propagation time in microseconds.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import TypeVar

from hil_bridge.codecs.common import (
    LineParser,
    Protocol,
    bounded,
    choice,
    options_reader,
    parse_int,
    parse_number,
    sentence,
    strict,
    text_line,
)
from hil_bridge.codecs.nmea_framing import frame
from hil_bridge.errors import DecodeError
from sim_core.samples import UsblSample

__all__ = [
    "PROTOCOLS",
    "EvologicsOptions",
    "IxblueOptions",
    "KongsbergOptions",
    "SonardyneOptions",
    "UsblFix",
]

NAN = math.nan
_NS_PER_DAY = 86_400 * 10**9


@dataclass(frozen=True, slots=True)
class UsblFix:
    """One decoded USBL telegram; the fields a format does not carry stay nan / None."""

    kind: str
    target: str
    """The target as the telegram names it (``B01``, ``3``)."""
    valid: bool
    raw: bytes
    time_of_day_s: float = NAN
    """UTC seconds since midnight (NMEA-style telegrams), or the device's clock (EvoLogics)."""
    date: tuple[int, int, int] | None = None
    lat_deg: float = NAN
    lon_deg: float = NAN
    depth_m: float = NAN
    x_m: float = NAN
    y_m: float = NAN
    z_m: float = NAN
    east_m: float = NAN
    north_m: float = NAN
    up_m: float = NAN
    accuracy_m: float = NAN
    bearing_deg: float = NAN
    elevation_deg: float = NAN
    propagation_time_s: float = NAN
    rssi_db: float = NAN
    integrity: int | None = None
    frame_counter: int | None = None
    sensor_depth_m: float = NAN


def _hms(utc_ns: int, decimals: int) -> str:
    """``hhmmss.ss``: rounded to ``decimals`` on the integer clock, so 23:59:59.999 never prints 24."""
    unit = 10 ** (9 - decimals)
    ticks = round((utc_ns % _NS_PER_DAY) / unit) % (86_400 * 10**decimals)
    sec, frac = divmod(ticks, 10**decimals)
    h, rem = divmod(sec, 3600)
    m, s = divmod(rem, 60)
    return f"{h:02d}{m:02d}{s:02d}.{frac:0{decimals}d}"


def _parse_hms(text: str) -> float:
    mt = re.fullmatch(r"(\d\d)(\d\d)(\d\d(\.\d+)?)", text)
    if mt is None:
        raise DecodeError(f"bad time {text[:12]!r}")
    h, m, s = int(mt.group(1)), int(mt.group(2)), float(mt.group(3))
    if h > 23 or m > 59 or s >= 61:
        raise DecodeError(f"bad time {text[:12]!r}")
    return h * 3600 + m * 60 + s


def _fmt(x: float, dec: int) -> str:
    s = f"{x:.{dec}f}"
    return s[1:] if s.startswith("-") and float(s) == 0.0 else s


def _opt_number(text: str, what: str) -> float:
    return NAN if text == "" else parse_number(text, what)


# ---------------------------------------------------------------------------------------------
# Kongsberg PSIMSSB


@dataclass(frozen=True)
class KongsbergOptions:
    coordinates: str = choice("C", ("C", "R"))
    """``C`` Cartesian metres, ``R`` latitude/longitude in radians."""
    orientation: str = choice("N", ("H", "N"))
    """Cartesian axes: ``H`` vessel head up (X stbd, Y fwd), ``N`` north up (X east, Y north)."""
    filter: str = choice("F", ("M", "F", "P"))
    """``M`` measured, ``F`` filtered, ``P`` predicted."""
    code_prefix: str = choice("B", ("B", "M", "C", "S"))
    """Transponder code letter before the two-digit number (``B01``)."""
    error_code: str = "E"
    """Printed in the error-code field when the fix is invalid."""
    time_decimals: int = choice(3, (2, 3))
    """Decimals of the UTC field (a HiPAP line seen in a public parser's tests: ``083733.036``)."""


def encode_psimssb(s: UsblSample, opt: KongsbergOptions) -> bytes:
    """``$PSIMSSB,time,code,A/V,err,coord,orient,filter,X,Y,depth,accuracy,N,,*hh``."""
    ok = s.valid
    if opt.coordinates == "R":
        x, y, dec = math.radians(s.lat_deg), math.radians(s.lon_deg), 9
    elif opt.orientation == "H":
        x, y, dec = s.relative_xyz_m[1], s.relative_xyz_m[0], 2
    else:
        x, y, dec = s.relative_ned_m[1], s.relative_ned_m[0], 2
    fields = [
        "PSIMSSB",
        _hms(s.utc_ns, opt.time_decimals),
        f"{opt.code_prefix}{s.target_id:02d}",
        "A" if ok else "V",
        "" if ok else opt.error_code,
        opt.coordinates,
        opt.orientation,
        opt.filter,
        _fmt(x, dec) if ok else "",
        _fmt(y, dec) if ok else "",
        _fmt(s.depth_m, 2) if ok else "",
        _fmt(s.accuracy_m, 2) if ok and math.isfinite(s.accuracy_m) else "",
        "N",
        "",
        "",
    ]
    return frame(",".join(fields))


def _psimssb_line(opt: KongsbergOptions) -> Callable[[bytes], UsblFix]:
    def decode_line(line: bytes) -> UsblFix:
        f = sentence(line, "PSIMSSB", 14).fields
        if f[2] not in ("A", "V") or f[4] not in ("C", "R", "P", "U") or f[5] not in ("H", "N", "E"):
            raise DecodeError("PSIMSSB: bad status, coordinate or orientation field")
        if f[6] not in ("M", "F", "P"):
            raise DecodeError("PSIMSSB: bad filter field")
        x, y = _opt_number(f[7], "X"), _opt_number(f[8], "Y")
        fix = UsblFix(
            "PSIMSSB", f[1], f[2] == "A", line, _parse_hms(f[0]),
            depth_m=_opt_number(f[9], "depth"), accuracy_m=_opt_number(f[10], "accuracy"),
        )
        if f[4] == "R":
            return replace(fix, lat_deg=math.degrees(x), lon_deg=math.degrees(y))
        if f[5] == "H":
            return replace(fix, x_m=y, y_m=x)  # back to the sample's forward / starboard
        return replace(fix, east_m=x, north_m=y)

    return decode_line


# ---------------------------------------------------------------------------------------------
# iXblue PTSAG / PTSAX


@dataclass(frozen=True)
class IxblueOptions:
    sensor_depth: bool = False
    """The target reports its own depth sensor (status 2, sensor depth field filled)."""


def _dm(value: float, deg_digits: int) -> tuple[str, bool]:
    """``ddmm.mmmmm`` (or ``dddmm.mmmmm``), rounded on the minute grid; returns (text, negative)."""
    units = round(abs(value) * 60 * 100_000)  # 1e-5 minute
    d, mm = divmod(units, 60 * 100_000)
    return f"{d:0{deg_digits}d}{mm // 100_000:02d}.{mm % 100_000:05d}", value < 0


def _date(utc_ns: int) -> tuple[int, int, int]:
    import datetime as dt

    d = dt.date(1970, 1, 1) + dt.timedelta(days=utc_ns // _NS_PER_DAY)
    return d.day, d.month, d.year


def _ixblue_head(s: UsblSample, kind: str) -> list[str]:
    # round the time first: the date must be that of the printed time (23:59:59.9996 -> next day)
    utc = round(s.utc_ns / 1_000_000) * 1_000_000
    day, month, year = _date(utc)
    return [kind, f"#{(utc // 10**9) % 100_000:05d}", _hms(utc, 3), f"{day:02d}", f"{month:02d}", f"{year:04d}",
            str(s.target_id)]


def _ixblue_depth(s: UsblSample, opt: IxblueOptions) -> list[str]:
    if not s.valid:
        return ["0", _fmt(0.0, 2), "0", "9999.00"]
    if opt.sensor_depth:
        return ["2", _fmt(s.depth_m, 2), "1", _fmt(s.depth_m, 2)]
    return ["1", _fmt(s.depth_m, 2), "0", "9999.00"]


def encode_ptsag(s: UsblSample, opt: IxblueOptions) -> bytes:
    """``$PTSAG,#nnnnn,hhmmss.sss,dd,mm,yyyy,id,ddmm.mmmmm,N,dddmm.mmmmm,E,v,dddd.dd,d,ssss.ss*ck``."""
    lat, south = _dm(s.lat_deg if s.valid else 0.0, 2)
    lon, west = _dm(s.lon_deg if s.valid else 0.0, 3)
    fields = [*_ixblue_head(s, "PTSAG"), lat, "S" if south else "N", lon, "W" if west else "E",
              *_ixblue_depth(s, opt)]
    return frame(",".join(fields))


def encode_ptsax(s: UsblSample, opt: IxblueOptions) -> bytes:
    """``$PTSAX,#nnnnn,hhmmss.sss,dd,mm,yyyy,id,x,y,v,dddd.dd,d,ssss.ss*ck`` (x fwd, y stbd of the array)."""
    x, y = s.relative_xyz_m[0], s.relative_xyz_m[1]
    fields = [*_ixblue_head(s, "PTSAX"), _fmt(x if s.valid else 0.0, 2), _fmt(y if s.valid else 0.0, 2),
              *_ixblue_depth(s, opt)]
    return frame(",".join(fields))


def _ixblue_line(line: bytes) -> UsblFix:
    kind = line[1:6].decode("ascii", "replace")
    if kind not in ("PTSAG", "PTSAX"):
        raise DecodeError(f"not an iXblue telegram: {kind!r}")
    f = sentence(line, kind, 14 if kind == "PTSAG" else 12).fields
    if not re.fullmatch(r"#\d{5}", f[0]):
        raise DecodeError("bad frame counter")
    tod = _parse_hms(f[1])
    date = (parse_int(f[2], "day"), parse_int(f[3], "month"), parse_int(f[4], "year"))
    target = f[5]
    parse_int(target, "target id")
    rest = f[10:] if kind == "PTSAG" else f[8:]
    status, depth, sstat, sdepth = rest
    if status not in ("0", "1", "2") or sstat not in ("0", "1"):
        raise DecodeError("bad validity digit")
    counter = int(f[0][1:])
    dep = parse_number(depth, "depth")
    sensor = parse_number(sdepth, "sensor depth")
    if sstat == "0":
        sensor = NAN
    if kind == "PTSAX":
        return UsblFix(
            kind, target, status != "0", line, tod, date, x_m=parse_number(f[6], "x"), y_m=parse_number(f[7], "y"),
            depth_m=dep, frame_counter=counter, sensor_depth_m=sensor,
        )
    mlat = re.fullmatch(r"(\d\d)(\d\d\.\d+)", f[6])
    mlon = re.fullmatch(r"(\d{3})(\d\d\.\d+)", f[8])
    if mlat is None or mlon is None or f[7] not in ("N", "S") or f[9] not in ("E", "W"):
        raise DecodeError("bad latitude/longitude")
    lat = int(mlat.group(1)) + float(mlat.group(2)) / 60
    lon = int(mlon.group(1)) + float(mlon.group(2)) / 60
    return UsblFix(
        kind, target, status != "0", line, tod, date,
        lat_deg=-lat if f[7] == "S" else lat, lon_deg=-lon if f[9] == "W" else lon,
        depth_m=dep, frame_counter=counter, sensor_depth_m=sensor,
    )


# ---------------------------------------------------------------------------------------------
# Sonardyne PSONLLD


@dataclass(frozen=True)
class SonardyneOptions:
    trailing: str = choice("ellipse", ("ellipse", "none"))
    """What follows the depth (UNCONFIRMED): the error ellipse (major, minor, orientation) or nothing."""


def encode_psonlld(s: UsblSample, opt: SonardyneOptions) -> bytes:
    """``$PSONLLD,hhmmss.sss,id,A/V,lat,lon,depth[,major,minor,orientation]*hh`` (degrees, metres)."""
    ok = s.valid
    fields = [
        "PSONLLD",
        _hms(s.utc_ns, 3),
        str(s.target_id),
        "A" if ok else "V",
        _fmt(s.lat_deg, 7) if ok else "",
        _fmt(s.lon_deg, 7) if ok else "",
        _fmt(s.depth_m, 2) if ok else "",
    ]
    if opt.trailing == "ellipse":
        acc = _fmt(s.accuracy_m, 2) if ok and math.isfinite(s.accuracy_m) else ""
        fields += [acc, acc, "0.0" if acc else ""]
    return frame(",".join(fields))


def _psonlld_line(opt: SonardyneOptions) -> Callable[[bytes], UsblFix]:
    n = 9 if opt.trailing == "ellipse" else 6

    def decode_line(line: bytes) -> UsblFix:
        f = sentence(line, "PSONLLD", n).fields
        if f[2] not in ("A", "V"):
            raise DecodeError("PSONLLD: bad status")
        parse_int(f[1], "target id")
        acc = _opt_number(f[6], "error major axis") if n == 9 else NAN
        if n == 9:
            _opt_number(f[7], "error minor axis")
            _opt_number(f[8], "error orientation")
        return UsblFix(
            "PSONLLD", f[1], f[2] == "A", line, _parse_hms(f[0]),
            lat_deg=_opt_number(f[3], "latitude"), lon_deg=_opt_number(f[4], "longitude"),
            depth_m=_opt_number(f[5], "depth"), accuracy_m=acc,
        )

    return decode_line


# ---------------------------------------------------------------------------------------------
# EvoLogics


@dataclass(frozen=True)
class EvologicsOptions:
    framing: str = choice("data", ("data", "command"))
    """``data``: ``+++AT:<len>:`` prefix (data mode); ``command``: the bare notification."""
    eol: str = choice("\r\n", ("\r\n", "\n", "\r"))
    integrity: int = bounded(300, 0, 10_000)
    measurement_delay_s: float = bounded(0.5, 0.0, 100.0)
    """meas_time = cur_time - this (the fix is reported after the reply has been processed)."""


_EVO_FIELDS = {"USBLLONG": 16, "USBLANGLES": 13}


def _evo_frame(body: str, opt: EvologicsOptions) -> bytes:
    head = f"+++AT:{len(body)}:" if opt.framing == "data" else ""
    return f"{head}{body}{opt.eol}".encode("ascii")


def _evo_times(s: UsblSample, opt: EvologicsOptions) -> list[str]:
    cur = s.t_ns / 1e9
    return [f"{cur:.6f}", f"{max(cur - opt.measurement_delay_s, 0.0):.6f}", str(s.target_id)]


def _evo_tail(s: UsblSample, opt: EvologicsOptions) -> list[str]:
    rssi = round(s.rssi_db) if math.isfinite(s.rssi_db) else -50
    acc = s.accuracy_m if math.isfinite(s.accuracy_m) else 0.0
    return [str(rssi), str(opt.integrity), _fmt(acc, 4)]


def encode_usbllong(s: UsblSample, opt: EvologicsOptions) -> bytes:
    """``USBLLONG,cur,meas,addr,X,Y,Z,E,N,U,roll,pitch,yaw,prop_time_us,rssi,integrity,accuracy``."""
    x, y, z = s.relative_xyz_m
    n, e, d = s.relative_ned_m
    prop = round(s.propagation_time_s * 1e6) if math.isfinite(s.propagation_time_s) else 0
    vals = [x, y, z, e, n, -d, 0.0, 0.0, math.radians(s.vessel_heading_deg)]
    body = ",".join(["USBLLONG", *_evo_times(s, opt), *(_fmt(v, 4) for v in vals), str(prop), *_evo_tail(s, opt)])
    return _evo_frame(body, opt)


def encode_usblangles(s: UsblSample, opt: EvologicsOptions) -> bytes:
    """``USBLANGLES,cur,meas,addr,lbearing,lelevation,bearing,elevation,roll,pitch,yaw,rssi,integrity,accuracy``."""
    lbearing = math.radians(s.bearing_deg - s.vessel_heading_deg)
    lbearing = math.atan2(math.sin(lbearing), math.cos(lbearing))
    elev = -math.radians(s.elevation_deg)  # EvoLogics elevation is positive up
    vals = [lbearing, elev, math.radians(s.bearing_deg), elev, 0.0, 0.0, math.radians(s.vessel_heading_deg)]
    body = ",".join(["USBLANGLES", *_evo_times(s, opt), *(_fmt(v, 4) for v in vals), *_evo_tail(s, opt)])
    return _evo_frame(body, opt)


_EVO_PREFIX = re.compile(rb"\+\+\+AT:(\d{1,4}):")


def _evo_line(line: bytes) -> UsblFix:
    body = line.rstrip(b"\n").rstrip(b"\r")
    mt = _EVO_PREFIX.match(body)
    if mt is not None:
        body = body[mt.end() :]
        if int(mt.group(1)) != len(body):
            raise DecodeError("+++AT length does not match the notification")
    elif body.startswith(b"+"):
        raise DecodeError("bad +++AT prefix")
    f = text_line(body).split(",")
    kind = f[0]
    if kind not in _EVO_FIELDS:
        raise DecodeError(f"not a USBL notification: {kind[:12]!r}")
    if len(f) - 1 != _EVO_FIELDS[kind]:
        raise DecodeError(f"{kind}: expected {_EVO_FIELDS[kind]} fields, got {len(f) - 1}")
    cur = parse_number(f[1], "cur_time")
    parse_number(f[2], "meas_time")
    target = f[3]
    parse_int(target, "remote address")
    if kind == "USBLLONG":
        x, y, z, e, n, u, _roll, _pitch, _yaw = (parse_number(v, "USBLLONG value") for v in f[4:13])
        return UsblFix(
            kind, target, True, line, cur, x_m=x, y_m=y, z_m=z, east_m=e, north_m=n, up_m=u,
            propagation_time_s=parse_int(f[13], "propagation time") / 1e6,
            rssi_db=parse_int(f[14], "rssi"), integrity=parse_int(f[15], "integrity"),
            accuracy_m=parse_number(f[16], "accuracy"),
        )
    _lb, _le, bearing, elev, _roll, _pitch, _yaw = (parse_number(v, "USBLANGLES value") for v in f[4:11])
    return UsblFix(
        kind, target, True, line, cur, bearing_deg=math.degrees(bearing) % 360.0, elevation_deg=-math.degrees(elev),
        rssi_db=parse_int(f[11], "rssi"), integrity=parse_int(f[12], "integrity"),
        accuracy_m=parse_number(f[13], "accuracy"),
    )


Opt = TypeVar("Opt")


def _make_opt(factory: Callable[[Opt], Callable[[bytes], UsblFix]], default: Opt) -> Callable[..., LineParser[UsblFix]]:
    def make_parser(options: Opt | None = None) -> LineParser[UsblFix]:
        return LineParser(factory(options if options is not None else default), sync=b"$")

    return make_parser


def _ix_parser(options: IxblueOptions | None = None) -> LineParser[UsblFix]:
    return LineParser(_ixblue_line, sync=b"$")


def _evo_parser(options: EvologicsOptions | None = None) -> LineParser[UsblFix]:
    # data-mode lines start with '+', command-mode ones with 'U': no sync character; the line ends at
    # the configured terminator (a lone CR on some serial set-ups)
    term = b"\r" if options is not None and options.eol == "\r" else b"\n"
    return LineParser(_evo_line, terminator=term)


def _decoder(make_parser: Callable[..., LineParser[UsblFix]]) -> Callable[..., UsblFix]:
    def decode(data: bytes, options: object = None) -> UsblFix:
        return strict(make_parser(options), data)

    return decode


_kong_parser = _make_opt(_psimssb_line, KongsbergOptions())
_son_parser = _make_opt(_psonlld_line, SonardyneOptions())

PROTOCOLS: Mapping[str, Protocol] = {
    "kongsberg_psimssb": Protocol(
        "kongsberg_psimssb", KongsbergOptions, options_reader(KongsbergOptions),
        {"PSIMSSB": encode_psimssb}, {"PSIMSSB": UsblSample}, _kong_parser, _decoder(_kong_parser),
    ),
    "ixblue_ptsag": Protocol(
        "ixblue_ptsag", IxblueOptions, options_reader(IxblueOptions),
        {"PTSAG": encode_ptsag, "PTSAX": encode_ptsax}, {"PTSAG": UsblSample, "PTSAX": UsblSample},
        _ix_parser, _decoder(_ix_parser),
    ),
    "sonardyne_psonlld": Protocol(
        "sonardyne_psonlld", SonardyneOptions, options_reader(SonardyneOptions),
        {"PSONLLD": encode_psonlld}, {"PSONLLD": UsblSample}, _son_parser, _decoder(_son_parser),
    ),
    "evologics_usbllong": Protocol(
        "evologics_usbllong", EvologicsOptions, options_reader(EvologicsOptions),
        {"USBLLONG": encode_usbllong, "USBLANGLES": encode_usblangles},
        {"USBLLONG": UsblSample, "USBLANGLES": UsblSample}, _evo_parser, _decoder(_evo_parser),
    ),
}
