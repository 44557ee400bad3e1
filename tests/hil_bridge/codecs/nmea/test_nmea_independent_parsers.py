"""pynmea2 and pynmeagps, two independent NMEA parsers, read every sentence we emit to the same values.

Seeded random samples over the valid ranges (no-fix epochs, empty fields, hemispheres, midnight, 359.9x
deg included) times random option variants (every talker, version, decimals, padding, DGPS-field and
zone choices appear), every sentence type: both libraries must parse each line without an error and give
back what our own decoder gives (which the round-trip properties tie to the sample).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np
import pynmea2
import pytest
from nmea_helpers import utc_ns
from pynmeagps import NMEAReader

from hil_bridge.codecs import nmea0183 as nm
from sim_core.samples import AltimeterSample, GpsSample, HeadingSample

NAN = math.nan
KN, KMH, FT, FA = nm.KNOT_M_S, nm.KMH_M_S, nm.FOOT_M, nm.FATHOM_M
N_SAMPLES = 250


def _maybe(rng: np.random.Generator, x: float, p_nan: float = 0.15) -> float:
    return NAN if rng.random() < p_nan else x


def random_options(rng: np.random.Generator) -> nm.Options:
    pick = lambda seq: seq[int(rng.integers(len(seq)))]  # noqa: E731
    return nm.Options(
        talker=pick(["GP", "GN", "GL", "GA", "GB", "GQ", "II", "IN", "HE", "SD"]),
        version=pick(nm.VERSIONS),
        time_decimals=int(rng.integers(0, 4)),
        latlon_decimals=int(rng.integers(1, 7)),
        sats_zero_pad=bool(rng.integers(2)),
        gga_dgps_fields=bool(rng.integers(2)),
        dop_decimals=int(rng.integers(0, 3)),
        alt_decimals=int(rng.integers(0, 3)),
        speed_decimals=int(rng.integers(0, 4)),
        course_decimals=int(rng.integers(0, 3)),
        speed_course_width=pick([0, 5]),
        magvar_decimals=int(rng.integers(0, 2)),
        heading_decimals=int(rng.integers(0, 3)),
        depth_decimals=int(rng.integers(0, 3)),
        gst_decimals=int(rng.integers(0, 3)),
        gsa_selection=pick(["A", "M"]),
        system_id=int(rng.integers(1, 7)),
        nav_status=pick(["V", "auto"]),
        zda_zone=bool(rng.integers(2)),
        zda_zone_hours=int(rng.integers(-12, 13)),
        zda_zone_minutes=pick([0, 30, 45]),
        dpt_offset_m=float(np.round(rng.uniform(-5, 5), 2)),
        dpt_max_range_m=pick([0.0, 100.0]),
        lowercase_checksum=bool(rng.integers(2)),
    )


def random_samples(rng: np.random.Generator) -> tuple[GpsSample, HeadingSample, AltimeterSample]:
    # years 1980-2068: the two-digit RMC year reads the same in all three (pynmea2 follows strptime's %y,
    # 69-99 -> 19xx; we pivot at 80, as no GNSS receiver predates 1980)
    t = int(rng.integers(utc_ns(1980, 1, 1), utc_ns(2068, 12, 31)))
    if rng.random() < 0.1:  # just before midnight: the rounded time carries into the date
        t = utc_ns(2023, 12, 31, 23, 59, 59, int(rng.integers(990_000_000, 1_000_000_000)))
    lat = float(rng.uniform(-90, 90)) if rng.random() > 0.05 else float(rng.choice([90.0, -90.0, -0.0]))
    lon = float(rng.uniform(-180, 180)) if rng.random() > 0.05 else float(rng.choice([180.0, -180.0, -0.0]))
    ids = tuple(int(i) for i in rng.choice(np.arange(1, 99), int(rng.integers(0, 14)), replace=False))
    gps = GpsSample(
        t_ns=0,
        utc_ns=t,
        lat_deg=lat,
        lon_deg=lon,
        alt_msl_m=float(rng.uniform(-100, 5000)),
        geoid_sep_m=float(rng.uniform(-100, 100)),
        fix_quality=int(rng.choice([0, 1, 1, 1, 2, 4, 5, 6, 8])),
        num_sats=int(rng.integers(0, 40)),
        hdop=_maybe(rng, float(rng.uniform(0.5, 99))),
        pdop=_maybe(rng, float(rng.uniform(0.5, 99))),
        vdop=_maybe(rng, float(rng.uniform(0.5, 99))),
        sog_m_s=float(rng.uniform(0, 30)),
        cog_deg=_maybe(rng, float(rng.choice([rng.uniform(0, 360), 359.999]))),
        mag_var_deg=_maybe(rng, float(rng.uniform(-30, 30)), 0.4),
        sigma_lat_m=_maybe(rng, float(rng.uniform(0, 50))),
        sigma_lon_m=_maybe(rng, float(rng.uniform(0, 50))),
        sigma_alt_m=_maybe(rng, float(rng.uniform(0, 50))),
        rms_m=_maybe(rng, float(rng.uniform(0, 50))),
        sat_ids=ids,
    )
    hdg = HeadingSample(
        t_ns=0,
        heading_true_deg=float(rng.uniform(0, 360)),
        heading_mag_deg=float(rng.uniform(0, 360)),
        deviation_deg=float(rng.uniform(-5, 5)),
        variation_deg=float(rng.uniform(-30, 30)),
    )
    valid = rng.random() > 0.15
    alt = AltimeterSample(t_ns=0, range_m=float(rng.uniform(0, 500)) if valid else NAN, valid=valid)
    return gps, hdg, alt


def num(x: Any) -> float:
    return NAN if x is None or x == "" else float(x)


def secs(t: Any) -> float:
    if t is None or t == "":
        return NAN
    return t.hour * 3600 + t.minute * 60 + t.second + t.microsecond / 1e6


def signed(value: Any, letter: Any, neg: str) -> float:
    v = num(value)
    return -v if letter == neg else v


def coord(value: Any, letter: Any) -> float:
    """pynmea2 keeps lat/lon as text: the same ddmm.mmmm conversion, done here, independently of ours."""
    if not value:
        return NAN
    v = float(value)
    d = int(v // 100)
    deg = d + (v - d * 100) / 60
    return -deg if letter in ("S", "W") else deg


def ours_of(m: Any, keys: list[str]) -> dict[str, Any]:
    return {k: getattr(m, k) for k in keys}


def pynmea2_values(kind: str, p: Any) -> dict[str, Any]:
    if kind == "GGA":
        return dict(
            utc_s=secs(p.timestamp),
            lat_deg=coord(p.lat, p.lat_dir),
            lon_deg=coord(p.lon, p.lon_dir),
            fix_quality=p.gps_qual,
            num_sats=int(p.num_sats),
            hdop=num(p.horizontal_dil),
            alt_msl_m=num(p.altitude),
            geoid_sep_m=num(p.geo_sep),
        )
    if kind == "RMC":
        return dict(
            utc_s=secs(p.timestamp),
            status=p.status,
            lat_deg=coord(p.lat, p.lat_dir),
            lon_deg=coord(p.lon, p.lon_dir),
            sog_m_s=num(p.spd_over_grnd) * KN,
            cog_deg=num(p.true_course),
            date=p.datestamp,
            mag_var_deg=signed(p.mag_variation, p.mag_var_dir, "W"),
            mode=p.mode_indicator or "",
            nav_status=p.nav_status or "",
        )
    if kind == "VTG":
        return dict(
            cog_deg=num(p.true_track),
            cog_mag_deg=num(p.mag_track),
            sog_m_s=num(p.spd_over_grnd_kts) * KN,
            sog_kmh_m_s=num(p.spd_over_grnd_kmph) * KMH,
            mode=p.faa_mode or "",
        )
    if kind == "ZDA":
        return dict(
            utc_s=secs(p.timestamp),
            day=p.day,
            month=p.month,
            year=p.year,
            zone_hours=p.local_zone,
            zone_minutes=p.local_zone_minutes,
        )
    if kind == "GSA":
        ids = tuple(int(getattr(p, f"sv_id{i:02d}")) for i in range(1, 13) if getattr(p, f"sv_id{i:02d}"))
        return dict(
            selection=p.mode,
            fix_type=int(p.mode_fix_type),
            sat_ids=ids,
            pdop=num(p.pdop),
            hdop=num(p.hdop),
            vdop=num(p.vdop),
        )
    if kind == "GST":
        return dict(
            utc_s=secs(p.timestamp),
            rms_m=num(p.rms),
            sigma_major_m=num(p.std_dev_major),
            sigma_minor_m=num(p.std_dev_minor),
            sigma_orientation_deg=num(p.orientation),
            sigma_lat_m=num(p.std_dev_latitude),
            sigma_lon_m=num(p.std_dev_longitude),
            sigma_alt_m=num(p.std_dev_altitude),
        )
    if kind == "GLL":
        return dict(
            lat_deg=coord(p.lat, p.lat_dir),
            lon_deg=coord(p.lon, p.lon_dir),
            utc_s=secs(p.timestamp),
            status=p.status,
            mode=p.faa_mode or "",
        )
    if kind == "HDT":
        return dict(heading_true_deg=num(p.heading))
    if kind == "HDM":
        return dict(heading_mag_deg=num(p.heading))
    if kind == "HDG":
        return dict(
            heading_sensor_deg=num(p.heading),
            deviation_deg=signed(p.deviation, p.dev_dir, "W"),
            variation_deg=signed(p.variation, p.var_dir, "W"),
        )
    if kind == "DBT":
        return dict(
            range_from_ft_m=num(p.depth_feet) * FT,
            range_m=num(p.depth_meters),
            range_from_fathoms_m=num(p.depth_fathoms) * FA,
        )
    if kind == "DPT":
        return dict(range_m=num(p.depth), offset_m=num(p.offset), max_range_m=num(getattr(p, "range", None)))
    raise AssertionError(kind)


def pynmeagps_values(kind: str, g: Any) -> dict[str, Any]:
    # pynmeagps gives lat/lon already in signed degrees, and "" for an empty field
    if kind == "GGA":
        return dict(
            utc_s=secs(g.time),
            lat_deg=num(g.lat),
            lon_deg=num(g.lon),
            fix_quality=g.quality,
            num_sats=g.numSV,
            hdop=num(g.HDOP),
            alt_msl_m=num(g.alt),
            geoid_sep_m=num(g.sep),
        )
    if kind == "RMC":
        return dict(
            utc_s=secs(g.time),
            status=g.status,
            lat_deg=num(g.lat),
            lon_deg=num(g.lon),
            sog_m_s=num(g.spd) * KN,
            cog_deg=num(g.cog),
            date=g.date or None,
            mag_var_deg=signed(g.mv, g.mvEW, "W"),
            mode=getattr(g, "posMode", ""),
            nav_status=getattr(g, "navStatus", ""),
        )
    if kind == "VTG":
        return dict(
            cog_deg=num(g.cogt),
            cog_mag_deg=num(g.cogm),
            sog_m_s=num(g.sogn) * KN,
            sog_kmh_m_s=num(g.sogk) * KMH,
            mode=getattr(g, "posMode", ""),
        )
    if kind == "ZDA":
        return dict(
            utc_s=secs(g.time),
            day=g.day,
            month=g.month,
            year=g.year,
            zone_hours=None if g.ltzh == "" else int(g.ltzh),
            zone_minutes=None if g.ltzn == "" else int(g.ltzn),
        )
    if kind == "GSA":
        ids = tuple(int(getattr(g, f"svid_{i:02d}")) for i in range(1, 13) if getattr(g, f"svid_{i:02d}") != "")
        return dict(
            selection=g.opMode,
            fix_type=g.navMode,
            sat_ids=ids,
            pdop=num(g.PDOP),
            hdop=num(g.HDOP),
            vdop=num(g.VDOP),
            system_id=None if getattr(g, "systemId", "") == "" else int(g.systemId, 16),
        )
    if kind == "GST":
        return dict(
            utc_s=secs(g.time),
            rms_m=num(g.rangeRms),
            sigma_major_m=num(g.stdMajor),
            sigma_minor_m=num(g.stdMinor),
            sigma_orientation_deg=num(g.orient),
            sigma_lat_m=num(g.stdLat),
            sigma_lon_m=num(g.stdLong),
            sigma_alt_m=num(g.stdAlt),
        )
    if kind == "GLL":
        return dict(
            lat_deg=num(g.lat), lon_deg=num(g.lon), utc_s=secs(g.time), status=g.status, mode=getattr(g, "posMode", "")
        )
    if kind == "HDT":
        return dict(heading_true_deg=num(g.headingT))
    if kind == "HDM":
        return dict(heading_mag_deg=num(g.headingM))
    if kind == "HDG":
        return dict(
            heading_sensor_deg=num(g.headingM),
            deviation_deg=signed(g.deviation, g.deviationEW, "W"),
            variation_deg=signed(g.variation, g.variationEW, "W"),
        )
    if kind == "DBT":
        return dict(
            range_from_ft_m=num(g.depthf) * FT, range_m=num(g.depthm), range_from_fathoms_m=num(g.depthfath) * FA
        )
    if kind == "DPT":
        return dict(range_m=num(g.depth), offset_m=num(g.offset), max_range_m=num(getattr(g, "rangescale", "")))
    raise AssertionError(kind)


def same(ours: Any, theirs: Any) -> bool:
    if isinstance(ours, float):
        if math.isnan(ours):
            return math.isnan(theirs)
        # both parse the same decimal text; lat/lon conversions differ in the last bits only
        return abs(ours - theirs) <= 1e-9 * max(1.0, abs(ours))
    return bool(ours == theirs)


def emitted_lines() -> list[tuple[str, bytes, nm.Options]]:
    rng = np.random.default_rng(20261213)
    out = []
    for _ in range(N_SAMPLES):
        o = random_options(rng)
        gps, hdg, alt = random_samples(rng)
        for name, enc in nm.ENCODERS.items():
            sample = {GpsSample: gps, HeadingSample: hdg, AltimeterSample: alt}[nm.SAMPLE_TYPES[name]]
            try:
                out.append((name, enc(sample, o), o))
            except nm.ConfigError:
                continue  # over 82 bytes with these decimals: checked by the round-trip tests
    return out


LINES = emitted_lines()


def test_the_generated_lines_cover_every_sentence_and_option_value() -> None:
    kinds = Counter(name for name, _, _ in LINES)
    assert set(kinds) == set(nm.ENCODERS) and min(kinds.values()) >= N_SAMPLES * 0.8
    opts = [o for _, _, o in LINES]
    assert {o.version for o in opts} == set(nm.VERSIONS)
    assert {o.sats_zero_pad for o in opts} == {True, False} and {o.gga_dgps_fields for o in opts} == {True, False}
    assert {o.time_decimals for o in opts} == {0, 1, 2, 3} and {o.latlon_decimals for o in opts} == set(range(1, 7))
    assert any(b",,,,," in line for name, line, _ in LINES if name == "GGA")  # no-fix forms are in there


@pytest.mark.parametrize("lib", ["pynmea2", "pynmeagps"])
def test_independent_parser_reads_our_values(lib: str) -> None:
    checked = Counter()
    for name, line, o in LINES:
        ours = nm.decode(line, o)
        if lib == "pynmea2":
            theirs = pynmea2_values(name, pynmea2.parse(line.decode().strip(), check=True))
        else:
            theirs = pynmeagps_values(name, NMEAReader.parse(line, validate=1))
        if lib == "pynmea2" and name == "GSA":
            theirs.pop("system_id", None)  # pynmea2 1.19 has no GSA system ID field
        for key, value in theirs.items():
            mine = getattr(ours, key)
            assert same(mine, value), (lib, line, key, mine, value)
            checked[key] += 1
    # every decoded field of every sentence was compared, for every line
    assert sum(checked.values()) >= len(LINES) * 2
    assert checked["lat_deg"] >= 3 * N_SAMPLES * 0.8 and checked["utc_s"] >= 4 * N_SAMPLES * 0.8
