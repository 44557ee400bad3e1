"""NMEA 0183 GPS, heading and depth sentences: GGA RMC VTG ZDA GSA GST GLL HDT HDM HDG DBT DPT.

Layouts follow ``shared/specs/protocols.md`` section 1 ([GPSD] "NMEA Revealed"). Each sentence has ONE
table (:data:`LAYOUTS`) of wire fields shared by the encoder (which compiles it, per :class:`Options`,
into one ``%``-format string for the whole body) and the decoder (which walks it over the split fields).

Encoders take the ``sim_core.samples`` types and obey the standard: at most ``Options.max_length``
(82) bytes, CR LF, uppercase checksum. The parser is liberal (LF-only, 85-93 byte RTK sentences, any
NMEA version's trailing fields) and strict on checksums. A checksum-valid sentence of another type
(GSV, PGRME, TXT, ...) is passed through as a :class:`~hil_bridge.codecs.nmea_framing.RawSentence`.

Units on parsed messages are the samples' units: degrees, metres, m/s; ``utc_s`` is the UTC time of
day in seconds (nan when empty) and ``date`` a :class:`datetime.date` (None when empty).
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, NamedTuple

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.nmea_framing import HEX_UPPER, RawSentence, checksum, next_line, split_sentence
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import AltimeterSample, GpsSample, HeadingSample

__all__ = [
    "ENCODERS",
    "FATHOM_M",
    "FOOT_M",
    "KMH_M_S",
    "KNOT_M_S",
    "LAYOUTS",
    "PROTOCOL",
    "SAMPLE_TYPES",
    "VERSIONS",
    "Dbt",
    "Dpt",
    "Field",
    "Gga",
    "Gll",
    "Gsa",
    "Gst",
    "Hdg",
    "Hdm",
    "Hdt",
    "NmeaMessage",
    "NmeaParser",
    "Options",
    "Rmc",
    "Vtg",
    "Zda",
    "decode",
    "encode_dbt",
    "encode_dpt",
    "encode_gga",
    "encode_gll",
    "encode_gsa",
    "encode_gst",
    "encode_hdg",
    "encode_hdm",
    "encode_hdt",
    "encode_rmc",
    "encode_vtg",
    "encode_zda",
    "make_parser",
    "options_from_dict",
]

PROTOCOL = "nmea0183"

_isnan = math.isnan

KNOT_M_S = 1852.0 / 3600.0
"""One international knot in m/s."""
KMH_M_S = 1000.0 / 3600.0
FOOT_M = 0.3048
FATHOM_M = 1.8288

VERSIONS: tuple[str, ...] = ("2.1", "2.3", "3.0", "4.0", "4.1", "4.11")
"""NMEA versions an encoder can follow: 2.3 adds mode indicators (RMC, VTG, GLL), 3.0 the DPT maximum
range, 4.1 the RMC navigational status, 4.11 the GSA system ID."""
_VKEY = {v: tuple(int(p) for p in v.split(".")) for v in VERSIONS}

_MODE = {0: "N", 1: "A", 2: "D", 3: "P", 4: "R", 5: "F", 6: "E", 7: "M", 8: "S"}
"""FAA mode indicator (2.3+) for each GGA fix quality."""


# --------------------------------------------------------------------------------------------- options


@dataclass(frozen=True)
class Options:
    """Every wire variant a receiver profile may choose (defaults: a plain NMEA 2.3 GPS)."""

    talker: str = "GP"
    """Two-letter talker: GP, GN, GL, GA, GB, BD, GQ, II, IN, HE, HC, SD, ..."""
    version: str = "2.3"
    """NMEA version followed for the optional trailing fields (one of :data:`VERSIONS`)."""
    time_decimals: int = 2
    """Decimals of the UTC seconds: 0 (Garmin ``113258``), 2 (u-blox), 3 (SiRF)."""
    latlon_decimals: int = 4
    """Decimals of the latitude/longitude minutes, 1-9 (3 Garmin 48, 4 most, 5 u-blox, 8 RTK)."""
    sats_zero_pad: bool = True
    """GGA satellites used as ``08`` (True) or ``8`` (SiRF)."""
    gga_dgps_fields: bool = True
    """GGA ends with the two (empty) DGPS age and station fields; False: the 12-field form."""
    dop_decimals: int = 1
    alt_decimals: int = 1
    """Decimals of the GGA altitude and geoid separation."""
    speed_decimals: int = 2
    """Decimals of the RMC/VTG speeds (knots, km/h)."""
    course_decimals: int = 2
    """Decimals of the RMC/VTG courses."""
    speed_course_width: int = 0
    """Zero-padded total width of RMC speed, course and variation (Garmin ``005.3,247.1,009.3``: 5); 0 none."""
    magvar_decimals: int = 1
    heading_decimals: int = 1
    """Decimals of HDT/HDM/HDG headings, deviation and variation."""
    depth_decimals: int = 1
    """Decimals of DBT/DPT depths and offsets."""
    gst_decimals: int = 1
    gsa_selection: str = "A"
    """GSA selection mode: A automatic, M manual."""
    system_id: int = 1
    """GSA system ID (4.11): 1 GPS, 2 GLONASS, 3 Galileo, 4 BeiDou, 5 QZSS, 6 NavIC."""
    nav_status: str = "V"
    """RMC navigational status (4.1): ``V`` always (what u-blox sends) or ``auto`` (S with a fix, else V)."""
    zda_zone: bool = True
    """ZDA carries the local zone fields; False: they are empty (SiRF ``,,``)."""
    zda_zone_hours: int = 0
    zda_zone_minutes: int = 0
    dpt_offset_m: float = 0.0
    """DPT offset: positive transducer to waterline, negative transducer to keel."""
    dpt_max_range_m: float = 0.0
    """DPT maximum range scale in use (3.0+); 0: the field is empty."""
    lowercase_checksum: bool = False
    max_length: int = 82
    """Longest sentence, ``$`` to LF, an encoder may write (the standard's 82); longer raises ConfigError."""

    _plan: ClassVar[dict[str, _Compiled]]
    """Per-instance compiled layouts (set in ``__post_init__``; not a dataclass field)."""

    def __post_init__(self) -> None:
        _check_values({f.name: getattr(self, f.name) for f in fields(self)}, "nmea0183")
        object.__setattr__(self, "_plan", {name: _compile(name, layout, self) for name, layout in LAYOUTS.items()})


_CHOICES: dict[str, tuple[Any, ...]] = {
    "version": VERSIONS,
    "gsa_selection": ("A", "M"),
    "nav_status": ("V", "auto"),
}
_RANGES: dict[str, tuple[int, int]] = {
    "time_decimals": (0, 4),
    "latlon_decimals": (1, 9),  # whole minutes occur in no receiver, and pynmeagps cannot read "4807,N"
    "dop_decimals": (0, 3),
    "alt_decimals": (0, 4),
    "speed_decimals": (0, 4),
    "course_decimals": (0, 4),
    "speed_course_width": (0, 10),
    "magvar_decimals": (0, 4),
    "heading_decimals": (0, 4),
    "depth_decimals": (0, 4),
    "gst_decimals": (0, 4),
    "system_id": (0, 15),
    "zda_zone_hours": (-13, 13),
    "zda_zone_minutes": (0, 59),
    "max_length": (82, 256),
}


def _check_values(values: Mapping[str, Any], source: str) -> None:
    """One-line ConfigError for the first value of the wrong type, out of range or not a choice."""
    for name, v in values.items():
        want = type(Options.__dataclass_fields__[name].default)
        ok = isinstance(v, want) and not (want is not bool and isinstance(v, bool))
        if want is float and isinstance(v, int) and not isinstance(v, bool):
            ok = True
        if not ok:
            raise ConfigError(f"{source}: options.{name}: expected {want.__name__}, got {v!r}")
        if name in _CHOICES and v not in _CHOICES[name]:
            choices = ", ".join(map(str, _CHOICES[name]))
            raise ConfigError(f"{source}: options.{name}: expected one of {choices}, got {v!r}")
        if name in _RANGES:
            lo, hi = _RANGES[name]
            if not lo <= v <= hi:
                raise ConfigError(f"{source}: options.{name}: expected {lo}..{hi}, got {v!r}")
    t = values["talker"]
    if not (len(t) == 2 and t.isascii() and t.isalpha() and t.isupper()):
        raise ConfigError(f"{source}: options.talker: expected two uppercase letters, got {t!r}")
    if not (values["dpt_max_range_m"] >= 0.0 and math.isfinite(values["dpt_offset_m"])):
        raise ConfigError(f"{source}: options.dpt_*: expected finite, max range >= 0")


def options_from_dict(d: Mapping[str, Any], source: str) -> Options:
    """Build :class:`Options` from a profile's ``options`` table; one-line ConfigError naming the key."""
    names = [f.name for f in fields(Options)]
    for key in d:
        if key not in names:
            raise ConfigError(f"{source}: options.{key}: expected one of {', '.join(names)}")
    base = Options()
    values = {n: d.get(n, getattr(base, n)) for n in names}
    _check_values(values, source)
    for n, v in values.items():
        if isinstance(getattr(base, n), float) and isinstance(v, int):
            values[n] = float(v)
    return Options(**values)


# ---------------------------------------------------------------------------------------------- tables


class Field(NamedTuple):
    """One wire field (or a value/letter pair) of a sentence layout.

    ``kind`` picks both the encoder's format and the decoder's conversion:
    ``time`` hhmmss(.ss); ``lat``/``lon`` (d)ddmm.mmmm + hemisphere (two wire fields); ``date`` ddmmyy;
    ``f`` float with ``prec`` decimals (an :class:`Options` attribute name); ``fw`` the same zero-padded
    to ``speed_course_width``; ``ew`` an unsigned float + E/W letter, east positive (two wire fields);
    ``i`` integer; ``i2`` two-digit integer; ``i4`` four-digit integer; ``sats`` GGA satellites used
    (``sats_zero_pad``); ``prn12`` the twelve GSA satellite slots; ``c`` one character; ``lit`` a fixed
    letter (``prec`` holds it; the decoder also accepts it empty).
    ``scale`` converts the wire value to the message value (knots to m/s). ``since`` is the NMEA version
    that added a trailing field (or an Options bool name that switches it on); ``empty`` fields are
    always written empty by the encoder (no sample value behind them).
    """

    name: str
    kind: str
    prec: str = ""
    scale: float = 1.0
    since: str = ""
    empty: bool = False


_F = Field

LAYOUTS: dict[str, tuple[Field, ...]] = {
    "GGA": (
        _F("utc_s", "time"),
        _F("lat_deg", "lat", "latlon_decimals"),
        _F("lon_deg", "lon", "latlon_decimals"),
        _F("fix_quality", "i"),
        _F("num_sats", "sats"),
        _F("hdop", "f", "dop_decimals"),
        _F("alt_msl_m", "f", "alt_decimals"),
        _F("alt_unit", "lit", "M"),
        _F("geoid_sep_m", "f", "alt_decimals"),
        _F("geoid_unit", "lit", "M"),
        _F("dgps_age_s", "f", "dop_decimals", since="gga_dgps_fields", empty=True),
        _F("dgps_station", "i", since="gga_dgps_fields", empty=True),
    ),
    "RMC": (
        _F("utc_s", "time"),
        _F("status", "c"),
        _F("lat_deg", "lat", "latlon_decimals"),
        _F("lon_deg", "lon", "latlon_decimals"),
        _F("sog_m_s", "fw", "speed_decimals", KNOT_M_S),
        _F("cog_deg", "fw", "course_decimals"),
        _F("date", "date"),
        _F("mag_var_deg", "ew", "magvar_decimals"),
        _F("mode", "c", since="2.3"),
        _F("nav_status", "c", since="4.1"),
    ),
    "VTG": (
        _F("cog_deg", "f", "course_decimals"),
        _F("true_unit", "lit", "T"),
        _F("cog_mag_deg", "f", "course_decimals"),
        _F("mag_unit", "lit", "M"),
        _F("sog_m_s", "f", "speed_decimals", KNOT_M_S),
        _F("knots_unit", "lit", "N"),
        _F("sog_kmh_m_s", "f", "speed_decimals", KMH_M_S),
        _F("kmh_unit", "lit", "K"),
        _F("mode", "c", since="2.3"),
    ),
    "ZDA": (
        _F("utc_s", "time"),
        _F("day", "i2"),
        _F("month", "i2"),
        _F("year", "i4"),
        _F("zone_hours", "i2"),
        _F("zone_minutes", "i2"),
    ),
    "GSA": (
        _F("selection", "c"),
        _F("fix_type", "i"),
        _F("sat_ids", "prn12"),
        _F("pdop", "f", "dop_decimals"),
        _F("hdop", "f", "dop_decimals"),
        _F("vdop", "f", "dop_decimals"),
        _F("system_id", "i", since="4.11"),
    ),
    "GST": (
        _F("utc_s", "time"),
        _F("rms_m", "f", "gst_decimals"),
        _F("sigma_major_m", "f", "gst_decimals"),
        _F("sigma_minor_m", "f", "gst_decimals"),
        _F("sigma_orientation_deg", "f", "gst_decimals"),
        _F("sigma_lat_m", "f", "gst_decimals"),
        _F("sigma_lon_m", "f", "gst_decimals"),
        _F("sigma_alt_m", "f", "gst_decimals"),
    ),
    "GLL": (
        _F("lat_deg", "lat", "latlon_decimals"),
        _F("lon_deg", "lon", "latlon_decimals"),
        _F("utc_s", "time", since="2.1"),
        _F("status", "c", since="2.1"),
        _F("mode", "c", since="2.3"),
    ),
    "HDT": (_F("heading_true_deg", "f", "heading_decimals"), _F("unit", "lit", "T")),
    "HDM": (_F("heading_mag_deg", "f", "heading_decimals"), _F("unit", "lit", "M")),
    "HDG": (
        _F("heading_sensor_deg", "f", "heading_decimals"),
        _F("deviation_deg", "ew", "heading_decimals"),
        _F("variation_deg", "ew", "heading_decimals"),
    ),
    "DBT": (
        _F("range_from_ft_m", "f", "depth_decimals", FOOT_M),
        _F("ft_unit", "lit", "f"),
        _F("range_m", "f", "depth_decimals"),
        _F("m_unit", "lit", "M"),
        _F("range_from_fathoms_m", "f", "depth_decimals", FATHOM_M),
        _F("fathom_unit", "lit", "F"),
    ),
    "DPT": (
        _F("range_m", "f", "depth_decimals"),
        _F("offset_m", "f", "depth_decimals"),
        _F("max_range_m", "f", "depth_decimals", since="3.0"),
    ),
}
"""Every sentence's wire fields in order, after the address (shared by encoder and decoder)."""

# kind -> (values it takes from the encoder, wire fields it spans)
_ARITY = {"time": (2, 1), "lat": (3, 2), "lon": (3, 2), "date": (1, 1), "ew": (2, 2), "lit": (0, 1), "prn12": (1, 12)}


class _Compiled(NamedTuple):
    """A layout compiled for one Options: the whole-body format and what the sparse path needs."""

    fmt: str  # "%"-format of the whole body, address included, every field present
    address: str  # "GPGGA,": the sparse path's prefix
    hexes: tuple[bytes, ...]  # checksum digits, upper- or lowercase
    sparse: dict[tuple[bool, ...], str]  # memo: which values are None -> the format with those fields empty
    nvals: int  # values the format takes (the encoder's tuple is cut to this: trailing version fields)
    parts: tuple[tuple[str, int, int], ...]  # per field: (format, values taken, wire fields)
    time_unit_ns: int  # UTC quantum (10**(9 - time_decimals))
    time_per_s: int
    latlon_scale: int  # 10**latlon_decimals


def _enabled(f: Field, o: Options) -> bool:
    if not f.since:
        return True
    if f.since[0].isdigit():
        return _VKEY[o.version] >= _VKEY[f.since]
    return bool(getattr(o, f.since))


def _spec(f: Field, o: Options) -> str:
    """The %-format of one field for these options."""
    if f.empty:
        return ""
    k = f.kind
    p = getattr(o, f.prec) if f.prec and k != "lit" else 0
    if k == "time":
        d = o.time_decimals
        return "%06d" + (f".%0{d}d" if d else "%.0s")  # hhmmss as one integer: fewer conversions
    if k in ("lat", "lon"):
        w = 4 if k == "lat" else 5  # (d)ddmm as one integer
        return f"%0{w}d" + (f".%0{p}d" if p else "%.0s") + ",%s"
    if k == "f":
        return f"%.{p}f"
    if k == "fw":
        w = o.speed_course_width
        return f"%0{w}.{p}f" if w else f"%.{p}f"
    if k == "ew":
        w = o.speed_course_width if f.prec == "magvar_decimals" else 0
        return (f"%0{w}.{p}f" if w else f"%.{p}f") + ",%s"
    if k == "date":
        return "%06d"
    if k == "sats":
        return "%02d" if o.sats_zero_pad else "%d"
    if k in ("i2", "i4"):
        return "%02d" if k == "i2" else "%04d"
    if k == "i":
        return "%d"
    if k in ("c", "prn12"):
        return "%s"
    if k == "lit":
        return f.prec
    raise AssertionError(k)


def _compile(name: str, layout: tuple[Field, ...], o: Options) -> _Compiled:
    # "%" in a talker would break the format; talkers are checked to be letters before this runs
    address = f"{o.talker}{name},"
    parts = []
    nvals = 0
    for f in layout:
        if not _enabled(f, o):
            break  # version-dependent fields are trailing: everything after is off too
        nv, nw = _ARITY.get(f.kind, (1, 1))
        if f.empty:
            nv = 0
        parts.append((_spec(f, o), nv, nw))
        nvals += nv
    return _Compiled(
        fmt=address + ",".join(p[0] for p in parts),
        address=address,
        hexes=tuple(h.lower() for h in HEX_UPPER) if o.lowercase_checksum else HEX_UPPER,
        sparse={},
        nvals=nvals,
        parts=tuple(parts),
        time_unit_ns=10 ** (9 - o.time_decimals),
        time_per_s=10**o.time_decimals,
        latlon_scale=10**o.latlon_decimals,
    )


# -------------------------------------------------------------------------------------------- encoders

_EPOCH_ORDINAL = _dt.date(1970, 1, 1).toordinal()


def _utc(utc_ns: int, c: _Compiled) -> tuple[int, int, int]:
    """(days since 1970, hhmmss as an integer, fraction) rounded to the time quantum, carrying into the date."""
    unit = c.time_unit_ns
    q = (utc_ns + (unit >> 1)) // unit
    per_s = c.time_per_s
    days, sod = divmod(q, 86400 * per_s)
    h, r = divmod(sod, 3600 * per_s)
    m, r = divmod(r, 60 * per_s)
    s, frac = divmod(r, per_s)
    return days, h * 10000 + m * 100 + s, frac


_NO_POS = (None,) * 6


def _latlon(lat: float, lon: float, c: _Compiled) -> tuple[Any, ...]:
    """(lat ddmm, fraction, N/S, lon dddmm, fraction, E/W), minutes rounded exactly; no -0."""
    if _isnan(lat) or _isnan(lon):
        return _NO_POS
    scale = c.latlon_scale
    per_deg = 60 * scale
    # integer arithmetic after one rounding: 59.99995' carries into the degrees
    a = round(abs(lat) * per_deg)
    b = round(abs(lon) * per_deg)
    ad, ar = divmod(a, per_deg)
    bd, br = divmod(b, per_deg)
    am, af = divmod(ar, scale)
    bm, bf = divmod(br, scale)
    return (ad * 100 + am, af, "S" if lat < 0 and a else "N", bd * 100 + bm, bf, "W" if lon < 0 and b else "E")


def _f(x: float) -> float | None:
    return None if _isnan(x) else x


def _wrap(x: float, decimals: int) -> float | None:
    """An angle for the wire in [0, 360) after rounding (359.996 with 2 decimals is 0.00), no ``-0``."""
    if _isnan(x):
        return None
    r = round(x % 360.0, decimals) + 0.0
    return 0.0 if r >= 360.0 else r


def _ew(x: float, decimals: int, pos: str = "E", neg: str = "W") -> tuple[float | None, str | None]:
    if _isnan(x):
        return None, None
    r = round(abs(x), decimals) + 0.0
    return r, (neg if x < 0 and r else pos)


def _signed(x: float, decimals: int) -> float | None:
    """Rounded so that a tiny negative value prints ``0.0``, not ``-0.0``."""
    return None if _isnan(x) else round(x, decimals) + 0.0


def _sparse_format(c: _Compiled, empty: tuple[bool, ...]) -> str:
    """The body format with every field whose values are None left empty (a group is all None or none)."""
    out = []
    i = 0
    for spec, nv, nw in c.parts:
        out.append("," * (nw - 1) if nv and empty[i] else spec)
        i += nv
    return c.address + ",".join(out)


def _emit(name: str, vals: tuple[Any, ...], o: Options) -> bytes:
    c = o._plan[name]
    if len(vals) > c.nvals:
        vals = vals[: c.nvals]
    if None in vals:
        # empty fields: the format with those fields blank, built once per pattern of empties
        key = tuple([v is None for v in vals])
        fmt = c.sparse.get(key)
        if fmt is None:
            fmt = c.sparse[key] = _sparse_format(c, key)
        bb = (fmt % tuple([v for v in vals if v is not None])).encode()
    else:
        bb = (c.fmt % vals).encode()
    line = b"$%s*%s\r\n" % (bb, c.hexes[checksum(bb)])
    if len(line) > o.max_length:
        raise ConfigError(
            f"nmea0183: options.max_length: {name} sentence is {len(line)} bytes, over {o.max_length} "
            "(fewer decimals or a larger max_length)"
        )
    return line


def encode_gga(s: GpsSample, o: Options) -> bytes:
    """GGA fix data from a :class:`GpsSample` (no fix: empty position, quality 0)."""
    c = o._plan["GGA"]
    _, hms, fr = _utc(s.utc_ns, c)
    fix = s.fix_quality > 0
    ad = o.alt_decimals
    if fix:
        pos = _latlon(s.lat_deg, s.lon_deg, c)
        alt, sep = _signed(s.alt_msl_m, ad), _signed(s.geoid_sep_m, ad)
    else:
        pos = _NO_POS
        alt = sep = None
    return _emit("GGA", (hms, fr, *pos, s.fix_quality, s.num_sats, _f(s.hdop), alt, sep), o)


def _mode(s: GpsSample) -> str:
    return _MODE.get(s.fix_quality, "A") if s.fix_quality > 0 else "N"


def encode_rmc(s: GpsSample, o: Options) -> bytes:
    """RMC: time, status (A only with a fix), position, speed, course, date, variation, mode, nav status."""
    c = o._plan["RMC"]
    days, hms, fr = _utc(s.utc_ns, c)
    d = _dt.date.fromordinal(_EPOCH_ORDINAL + days)
    fix = s.fix_quality > 0
    if fix:
        pos = _latlon(s.lat_deg, s.lon_deg, c)
        sog = _signed(s.sog_m_s / KNOT_M_S, o.speed_decimals)
        cog = _wrap(s.cog_deg, o.course_decimals)
    else:
        pos = _NO_POS
        sog = cog = None
    mode = _mode(s)
    # RMC status is A only when the mode is A or D (autonomous or differential) [GPSD]
    status = "A" if fix and mode in ("A", "D") else "V"
    if o.nav_status == "V" or not fix:
        nav = "V"
    else:
        nav = "S"
    mv = _ew(s.mag_var_deg, o.magvar_decimals)
    vals = (hms, fr, status, *pos, sog, cog, d.day * 10000 + d.month * 100 + d.year % 100, *mv, mode, nav)
    return _emit("RMC", vals, o)


def encode_vtg(s: GpsSample, o: Options) -> bytes:
    """VTG: course true and magnetic (when the variation is known), speed in knots and km/h."""
    fix = s.fix_quality > 0
    cd, sd = o.course_decimals, o.speed_decimals
    if fix:
        cog = _wrap(s.cog_deg, cd)
        cog_m = _wrap(s.cog_deg - s.mag_var_deg, cd)
        kn = _signed(s.sog_m_s / KNOT_M_S, sd)
        kmh = _signed(s.sog_m_s / KMH_M_S, sd)
    else:
        cog = cog_m = kn = kmh = None
    return _emit("VTG", (cog, cog_m, kn, kmh, _mode(s)), o)


def encode_zda(s: GpsSample, o: Options) -> bytes:
    """ZDA: UTC time, day, month, four-digit year and the local zone (an option; empty if switched off)."""
    c = o._plan["ZDA"]
    days, hms, fr = _utc(s.utc_ns, c)
    d = _dt.date.fromordinal(_EPOCH_ORDINAL + days)
    zh, zm = (o.zda_zone_hours, o.zda_zone_minutes) if o.zda_zone else (None, None)
    return _emit("ZDA", (hms, fr, d.day, d.month, d.year, zh, zm), o)


def encode_gsa(s: GpsSample, o: Options) -> bytes:
    """GSA: selection mode, fix type (1 none, 3 3-D), twelve satellite slots, PDOP HDOP VDOP, system ID."""
    fix = s.fix_quality > 0
    ids = s.sat_ids[:12] if fix else ()
    prn = ",".join([f"{i:02d}" for i in ids] + [""] * (12 - len(ids)))
    vals = (o.gsa_selection, 3 if fix else 1, prn, _f(s.pdop), _f(s.hdop), _f(s.vdop), o.system_id)
    return _emit("GSA", vals, o)


def encode_gst(s: GpsSample, o: Options) -> bytes:
    """GST pseudorange error statistics; the error ellipse, when not given, from sigma lat/lon."""
    c = o._plan["GST"]
    _, hms, fr = _utc(s.utc_ns, c)
    major, minor, orient = s.sigma_major_m, s.sigma_minor_m, s.sigma_orientation_deg
    if _isnan(major) and not (_isnan(s.sigma_lat_m) or _isnan(s.sigma_lon_m)):
        # axis-aligned ellipse: the larger sigma is the semi-major axis, north (0) or east (90)
        north = s.sigma_lat_m >= s.sigma_lon_m
        major, minor = (s.sigma_lat_m, s.sigma_lon_m) if north else (s.sigma_lon_m, s.sigma_lat_m)
        orient = 0.0 if north else 90.0
    gd = o.gst_decimals
    vals = (hms, fr, _f(s.rms_m), _f(major), _f(minor), _wrap(orient, gd))
    vals2 = (*vals, _f(s.sigma_lat_m), _f(s.sigma_lon_m), _f(s.sigma_alt_m))
    return _emit("GST", vals2, o)


def encode_gll(s: GpsSample, o: Options) -> bytes:
    """GLL: position, UTC, status and mode (empty position and status V without a fix)."""
    c = o._plan["GLL"]
    _, hms, fr = _utc(s.utc_ns, c)
    fix = s.fix_quality > 0
    pos = _latlon(s.lat_deg, s.lon_deg, c) if fix else _NO_POS
    mode = _mode(s)
    status = "A" if fix and mode in ("A", "D") else "V"
    return _emit("GLL", (*pos, hms, fr, status, mode), o)


def encode_hdt(s: HeadingSample, o: Options) -> bytes:
    """HDT: true heading."""
    return _emit("HDT", (_wrap(s.heading_true_deg, o.heading_decimals),), o)


def encode_hdm(s: HeadingSample, o: Options) -> bytes:
    """HDM: magnetic heading."""
    return _emit("HDM", (_wrap(s.heading_mag_deg, o.heading_decimals),), o)


def encode_hdg(s: HeadingSample, o: Options) -> bytes:
    """HDG: magnetic sensor heading, deviation and variation (east positive).

    The sensor heading is the magnetic heading less the deviation (sensor + deviation = magnetic,
    magnetic + variation = true), so that a reader applying both corrections gets the sample's headings.
    """
    d = o.heading_decimals
    dev = s.deviation_deg
    sensor = s.heading_mag_deg - (0.0 if _isnan(dev) else dev)
    vals = (_wrap(sensor, d), *_ew(dev, d), *_ew(s.variation_deg, d))
    return _emit("HDG", vals, o)


def _depth(x: float, valid: bool, d: int) -> float | None:
    return round(x, d) + 0.0 if valid and not _isnan(x) else None


def encode_dbt(s: AltimeterSample, o: Options) -> bytes:
    """DBT: depth below transducer in feet, metres and fathoms (empty without a return)."""
    d = o.depth_decimals
    r = s.range_m
    return _emit("DBT", (_depth(r / FOOT_M, s.valid, d), _depth(r, s.valid, d), _depth(r / FATHOM_M, s.valid, d)), o)


def encode_dpt(s: AltimeterSample, o: Options) -> bytes:
    """DPT: depth below transducer, the installation offset, and (3.0+) the range scale."""
    d = o.depth_decimals
    vals = (
        _depth(s.range_m, s.valid, d),
        _signed(o.dpt_offset_m, d),
        _signed(o.dpt_max_range_m, d) if o.dpt_max_range_m > 0.0 else None,
    )
    return _emit("DPT", vals, o)


ENCODERS: Mapping[str, Callable[[Any, Options], bytes]] = {
    "GGA": encode_gga,
    "RMC": encode_rmc,
    "VTG": encode_vtg,
    "ZDA": encode_zda,
    "GSA": encode_gsa,
    "GST": encode_gst,
    "GLL": encode_gll,
    "HDT": encode_hdt,
    "HDM": encode_hdm,
    "HDG": encode_hdg,
    "DBT": encode_dbt,
    "DPT": encode_dpt,
}

SAMPLE_TYPES: Mapping[str, type] = {
    **{k: GpsSample for k in ("GGA", "RMC", "VTG", "ZDA", "GSA", "GST", "GLL")},
    **{k: HeadingSample for k in ("HDT", "HDM", "HDG")},
    "DBT": AltimeterSample,
    "DPT": AltimeterSample,
}


# -------------------------------------------------------------------------------------------- messages

_NAN = math.nan


def _utc_ns(d: _dt.date | None, utc_s: float) -> int | None:
    if d is None or _isnan(utc_s):
        return None
    return (d.toordinal() - _EPOCH_ORDINAL) * 86_400_000_000_000 + round(utc_s * 1e9)


@dataclass(frozen=True, slots=True)
class Gga:
    """GGA: fix data. ``utc_s`` seconds of the UTC day; nan/None for empty fields."""

    talker: str
    utc_s: float
    lat_deg: float
    lon_deg: float
    fix_quality: int | None
    num_sats: int | None
    hdop: float
    alt_msl_m: float
    geoid_sep_m: float
    dgps_age_s: float
    dgps_station: int | None
    raw: bytes


@dataclass(frozen=True, slots=True)
class Rmc:
    """RMC: recommended minimum data. ``mag_var_deg`` east positive; ``mode``/``nav_status`` '' if absent."""

    talker: str
    utc_s: float
    status: str
    lat_deg: float
    lon_deg: float
    sog_m_s: float
    cog_deg: float
    date: _dt.date | None
    mag_var_deg: float
    mode: str
    nav_status: str
    raw: bytes

    @property
    def utc_ns(self) -> int | None:
        """UTC nanoseconds since 1970 (None without both date and time)."""
        return _utc_ns(self.date, self.utc_s)


@dataclass(frozen=True, slots=True)
class Vtg:
    """VTG: course and speed over ground; ``sog_kmh_m_s`` is the km/h field in m/s."""

    talker: str
    cog_deg: float
    cog_mag_deg: float
    sog_m_s: float
    sog_kmh_m_s: float
    mode: str
    raw: bytes


@dataclass(frozen=True, slots=True)
class Zda:
    """ZDA: UTC time and date, local zone (None when empty)."""

    talker: str
    utc_s: float
    day: int | None
    month: int | None
    year: int | None
    zone_hours: int | None
    zone_minutes: int | None
    raw: bytes

    @property
    def date(self) -> _dt.date | None:
        if self.day is None or self.month is None or self.year is None:
            return None
        return _dt.date(self.year, self.month, self.day)

    @property
    def utc_ns(self) -> int | None:
        return _utc_ns(self.date, self.utc_s)


@dataclass(frozen=True, slots=True)
class Gsa:
    """GSA: DOP and active satellites; ``system_id`` None before NMEA 4.11."""

    talker: str
    selection: str
    fix_type: int | None
    sat_ids: tuple[int, ...]
    pdop: float
    hdop: float
    vdop: float
    system_id: int | None
    raw: bytes


@dataclass(frozen=True, slots=True)
class Gst:
    """GST: pseudorange error statistics, metres (orientation degrees from true north)."""

    talker: str
    utc_s: float
    rms_m: float
    sigma_major_m: float
    sigma_minor_m: float
    sigma_orientation_deg: float
    sigma_lat_m: float
    sigma_lon_m: float
    sigma_alt_m: float
    raw: bytes


@dataclass(frozen=True, slots=True)
class Gll:
    """GLL: geographic position; time, status and mode empty/'' in the oldest form."""

    talker: str
    lat_deg: float
    lon_deg: float
    utc_s: float
    status: str
    mode: str
    raw: bytes


@dataclass(frozen=True, slots=True)
class Hdt:
    """HDT: true heading, degrees."""

    talker: str
    heading_true_deg: float
    raw: bytes


@dataclass(frozen=True, slots=True)
class Hdm:
    """HDM: magnetic heading, degrees."""

    talker: str
    heading_mag_deg: float
    raw: bytes


@dataclass(frozen=True, slots=True)
class Hdg:
    """HDG: magnetic sensor heading, deviation and variation (east positive), degrees."""

    talker: str
    heading_sensor_deg: float
    deviation_deg: float
    variation_deg: float
    raw: bytes

    @property
    def heading_mag_deg(self) -> float:
        """Magnetic heading: sensor heading + deviation (an empty deviation counts as none)."""
        dev = 0.0 if _isnan(self.deviation_deg) else self.deviation_deg
        return (self.heading_sensor_deg + dev) % 360.0

    @property
    def heading_true_deg(self) -> float:
        """True heading: magnetic heading + variation (nan when the variation is empty)."""
        return (self.heading_mag_deg + self.variation_deg) % 360.0


@dataclass(frozen=True, slots=True)
class Dbt:
    """DBT: depth below transducer; each of the feet, metres and fathoms fields converted to metres."""

    talker: str
    range_from_ft_m: float
    range_m: float
    range_from_fathoms_m: float
    raw: bytes


@dataclass(frozen=True, slots=True)
class Dpt:
    """DPT: depth below transducer, offset (+ to waterline, - to keel), maximum range scale; metres."""

    talker: str
    range_m: float
    offset_m: float
    max_range_m: float
    raw: bytes


NmeaMessage = Gga | Rmc | Vtg | Zda | Gsa | Gst | Gll | Hdt | Hdm | Hdg | Dbt | Dpt

_CLASSES: dict[str, type] = {
    "GGA": Gga,
    "RMC": Rmc,
    "VTG": Vtg,
    "ZDA": Zda,
    "GSA": Gsa,
    "GST": Gst,
    "GLL": Gll,
    "HDT": Hdt,
    "HDM": Hdm,
    "HDG": Hdg,
    "DBT": Dbt,
    "DPT": Dpt,
}


# -------------------------------------------------------------------------------------------- decoding


def _float(s: str) -> float:
    if not s:
        return _NAN
    # float() also takes 'nan', 'inf', '1_0' and spaces, none of which is an NMEA number
    if not all(ch in "0123456789.-+" for ch in s):
        raise ValueError(s)
    v = float(s)
    return v


def _int(s: str) -> int | None:
    if not s:
        return None
    digits = s[1:] if s[0] == "-" else s
    if not (digits.isdigit() and digits.isascii()):
        raise ValueError(s)
    return int(s)


def _time(s: str) -> float:
    if not s:
        return _NAN
    whole, _, frac = s.partition(".")
    if len(whole) != 6 or not whole.isdigit() or not whole.isascii() or (frac and not frac.isdigit()):
        raise ValueError(s)
    h, m, sec = int(whole[:2]), int(whole[2:4]), int(whole[4:6])
    if h > 23 or m > 59 or sec > 60:
        raise ValueError(s)
    return h * 3600 + m * 60 + sec + (int(frac) / 10 ** len(frac) if frac else 0.0)


def _coord(value: str, hemi: str, width: int, limit: int, hemis: str) -> float:
    """Degrees from (d)ddmm.mmmm and its hemisphere letter (``hemis``: negative then positive letter)."""
    if not value and not hemi:
        return _NAN
    whole, _, frac = value.partition(".")
    if len(whole) != width + 2 or not whole.isdigit() or not whole.isascii() or (frac and not frac.isdigit()):
        raise ValueError(value)
    deg = int(whole[:width])
    minutes = int(whole[width:]) + (int(frac) / 10 ** len(frac) if frac else 0.0)
    if minutes >= 60.0 or deg + minutes / 60.0 > limit or len(hemi) != 1 or hemi not in hemis:
        raise ValueError(value)
    v = deg + minutes / 60.0
    return -v if hemi == hemis[0] else v


def _date(s: str) -> _dt.date | None:
    if not s:
        return None
    if len(s) != 6 or not s.isdigit() or not s.isascii():
        raise ValueError(s)
    yy = int(s[4:])
    # two-digit year: 80-99 are 19xx (no NMEA receiver predates 1980), 00-79 are 20xx
    return _dt.date(1900 + yy if yy >= 80 else 2000 + yy, int(s[2:4]), int(s[:2]))


def _decode_fields(kind: str, layout: tuple[Field, ...], args: tuple[str, ...]) -> dict[str, Any]:
    values: dict[str, Any] = {}
    i = 0
    n = len(args)
    for f in layout:
        nw = _ARITY.get(f.kind, (1, 1))[1]
        if i + nw > n:
            if f.since:
                # an older version's sentence: the remaining trailing fields are absent
                values[f.name] = _absent(f)
                continue
            raise DecodeError(f"{kind}: too few fields ({n})")
        a = args[i : i + nw]
        i += nw
        try:
            values[f.name] = _field(f, a)
        except (ValueError, OverflowError) as exc:
            raise DecodeError(f"{kind}: bad {f.name} field {','.join(a)!r}") from exc
    if i != n:
        raise DecodeError(f"{kind}: too many fields ({n})")
    return values


def _absent(f: Field) -> Any:
    return {"f": _NAN, "time": _NAN, "c": "", "i": None}.get(f.kind)


def _field(f: Field, a: tuple[str, ...]) -> Any:
    k = f.kind
    if k in ("f", "fw"):
        v = _float(a[0])
        return v * f.scale if f.scale != 1.0 else v
    if k == "time":
        return _time(a[0])
    if k == "lat":
        return _coord(a[0], a[1], 2, 90, "SN")
    if k == "lon":
        return _coord(a[0], a[1], 3, 180, "WE")
    if k in ("i", "i2", "i4", "sats"):
        return _int(a[0])
    if k == "c":
        if len(a[0]) > 1:
            raise ValueError(a[0])
        return a[0]
    if k == "lit":
        if a[0] not in (f.prec, ""):
            raise ValueError(a[0])
        return None
    if k == "date":
        return _date(a[0])
    if k == "ew":
        v = _float(a[0])
        if a[1] not in ("E", "W", ""):
            raise ValueError(a[1])
        return -v if a[1] == "W" else v
    if k == "prn12":
        return tuple(int(p) for p in a if _int(p) is not None)
    raise AssertionError(k)


def _interpret(s: RawSentence) -> NmeaMessage | RawSentence:
    a = s.address
    if a[0] == "P" and len(a) >= 4 and a.isupper():
        return s  # proprietary: P + vendor code (PGRME, PUBX, PSIMSSB)
    if len(a) != 5 or not (a.isupper() and a[:2].isalpha()):
        # a ',' flipped into '$' starts a candidate at a field value ('$M,,*4D' checks out by chance):
        # a real address is talker + type, five uppercase characters
        raise DecodeError("bad address field")
    kind = a[2:]
    layout = LAYOUTS.get(kind)
    if layout is None:
        return s
    values = _decode_fields(kind, layout, s.fields)
    for f in layout:
        if f.kind == "lit":
            del values[f.name]
    cls = _CLASSES[kind]
    msg: NmeaMessage = cls(talker=s.address[:2], raw=s.raw, **values)
    if isinstance(msg, Zda) and msg.day is not None:
        try:
            msg.date  # noqa: B018 (validates day/month/year together)
        except (ValueError, TypeError) as exc:
            raise DecodeError(f"ZDA: bad date ({msg.day},{msg.month},{msg.year})") from exc
    return msg


class NmeaParser(PushParser[NmeaMessage | RawSentence]):
    """Push parser for NMEA 0183: typed messages for the sentences this codec knows, RawSentence otherwise.

    Liberal in line endings and length (up to 256 bytes), strict on checksums and field syntax; every
    rejection is counted in ``stats.errors`` by reason.
    """

    def __init__(self, options: Options | None = None) -> None:
        super().__init__()
        self.options = options or _DEFAULT
        self._hex_case = "lower" if self.options.lowercase_checksum else "upper"

    def _next(self, buf: bytearray, pos: int) -> Step[NmeaMessage | RawSentence]:
        consumed, line, error = next_line(buf, pos, b"$")
        if line is None:
            return Step(consumed, error=error)
        try:
            return Step(consumed, _interpret(split_sentence(line, starts=b"$", hex_case=self._hex_case)))
        except DecodeError as exc:
            # count by reason class, without the field text or count (a bounded Counter under fuzzing)
            reason = str(exc).split(" field ", maxsplit=1)[0].split(" (", maxsplit=1)[0]
            return Step(consumed, error=reason)


_DEFAULT = Options()


def make_parser(options: Options | None = None) -> NmeaParser:
    """A fresh push parser. Of the options only ``lowercase_checksum`` matters: the checksum digits must be
    in the case the device writes (uppercase by default), so that a bit flip of the case is caught."""
    return NmeaParser(options)


def decode(data: bytes, options: Options | None = None) -> NmeaMessage | RawSentence:
    """Strictly decode exactly one sentence (its CR LF or LF optional). Raises :class:`DecodeError`.

    Checksum digits must be uppercase, or lowercase with ``options.lowercase_checksum``."""
    body = data[:-2] if data.endswith(b"\r\n") else data[:-1] if data.endswith(b"\n") else data
    if b"\n" in body or b"\r" in body:
        raise DecodeError("more than one line")
    hex_case = "lower" if options is not None and options.lowercase_checksum else "upper"
    return _interpret(split_sentence(body, starts=b"$", hex_case=hex_case))
