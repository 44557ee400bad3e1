"""Round trips over the whole valid range of every field: encode(sample) -> decode == sample, to the wire's
quantisation (half a unit of the last printed decimal), for every sentence and every option variant.

Edges included by the strategies: negative zero, 359.99x deg, lat/lon at +-90/+-180, minutes that round
to 60 and must carry into the degrees, no-fix and no-return forms, midnight, month, leap-day and year-end
roll-overs of the UTC time (the date must carry with the rounded time).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from nmea_helpers import xor_checksum
from nmea_strategies import altimeter_samples, gps_samples, heading_samples, options

from hil_bridge.codecs import nmea0183 as nm
from hil_bridge.errors import ConfigError
from sim_core.samples import GpsSample

NS_PER_DAY = 86_400_000_000_000
EXAMPLES = settings(max_examples=150, deadline=None)


def half(decimals: int, scale: float = 1.0) -> float:
    """Half a unit of the last printed decimal, in message units, plus float slack far below it."""
    return 0.5 * 10.0**-decimals * scale * (1 + 1e-9) + 1e-9


def near(got: float, want: float, decimals: int, scale: float = 1.0) -> None:
    if math.isnan(want):
        assert math.isnan(got), (got, want)
        return
    assert abs(got - want) <= half(decimals, scale) + 1e-12 * abs(want), (got, want, decimals)


def near_angle(got: float, want: float, decimals: int) -> None:
    if math.isnan(want):
        assert math.isnan(got), (got, want)
        return
    assert 0.0 <= got < 360.0, got  # 359.996 printed as 360.00 would be a wire error
    d = (got - want) % 360.0
    assert min(d, 360.0 - d) <= half(decimals), (got, want, decimals)


def encoded(name: str, sample: Any, o: nm.Options) -> Any:
    """Encode and decode one sentence; None when the options make it longer than 82 bytes (checked)."""
    try:
        line = nm.ENCODERS[name](sample, o)
    except ConfigError:
        import dataclasses

        longer = nm.ENCODERS[name](sample, dataclasses.replace(o, max_length=256))
        assert len(longer) > 82  # the length check fired for a real overrun, not spuriously
        return None
    assert line.endswith(b"\r\n") and len(line) <= 82
    assert line.startswith(b"$" + o.talker.encode() + name.encode() + b",")
    assert int(line[-4:-2], 16) == xor_checksum(line)
    assert (line[-4:-2] == line[-4:-2].lower()) if o.lowercase_checksum else (line[-4:-2] == line[-4:-2].upper())
    msg = nm.decode(line, o)
    assert type(msg).__name__.upper() == name and msg.talker == o.talker
    return msg


def v(o: nm.Options, version: str) -> bool:
    return tuple(map(int, o.version.split("."))) >= tuple(map(int, version.split(".")))


def check_time_of_day(utc_s: float, s: GpsSample, o: nm.Options) -> None:
    want = (s.utc_ns % NS_PER_DAY) / 1e9
    d = (utc_s - want) % 86400.0
    assert min(d, 86400.0 - d) <= half(o.time_decimals) + 1e-6, (utc_s, want)
    assert 0.0 <= utc_s < 86400.0


def check_utc_ns(got: int | None, s: GpsSample, o: nm.Options) -> None:
    # the full instant, date included: a time rounded up past midnight must have carried the date
    assert got is not None
    assert abs(got - s.utc_ns) <= 10 ** (9 - o.time_decimals) // 2 + 1_000, (got, s.utc_ns)


def fixed(s: GpsSample) -> bool:
    return s.fix_quality > 0


def check_position(m: Any, s: GpsSample, o: nm.Options) -> None:
    if fixed(s):
        near(m.lat_deg, s.lat_deg, o.latlon_decimals, 1 / 60)
        near(m.lon_deg, s.lon_deg, o.latlon_decimals, 1 / 60)
        assert -90.0 <= m.lat_deg <= 90.0 and -180.0 <= m.lon_deg <= 180.0
    else:
        assert math.isnan(m.lat_deg) and math.isnan(m.lon_deg)


@EXAMPLES
@given(gps_samples, options)
def test_gga(s: GpsSample, o: nm.Options) -> None:
    m = encoded("GGA", s, o)
    if m is None:
        return
    check_time_of_day(m.utc_s, s, o)
    check_position(m, s, o)
    assert m.fix_quality == s.fix_quality and m.num_sats == s.num_sats
    near(m.hdop, s.hdop, o.dop_decimals)
    if fixed(s):
        near(m.alt_msl_m, s.alt_msl_m, o.alt_decimals)
        near(m.geoid_sep_m, s.geoid_sep_m, o.alt_decimals)
    assert (m.raw.count(b",") == 14) is o.gga_dgps_fields


@EXAMPLES
@given(gps_samples, options)
def test_rmc(s: GpsSample, o: nm.Options) -> None:
    m = encoded("RMC", s, o)
    if m is None:
        return
    check_utc_ns(m.utc_ns, s, o)
    check_position(m, s, o)
    assert m.status == ("A" if s.fix_quality in (1, 2) else "V")
    if fixed(s):
        near(m.sog_m_s, s.sog_m_s, o.speed_decimals, nm.KNOT_M_S)
        near_angle(m.cog_deg, s.cog_deg, o.course_decimals)
    else:
        assert math.isnan(m.sog_m_s) and math.isnan(m.cog_deg)
    near(m.mag_var_deg, s.mag_var_deg, o.magvar_decimals)
    assert m.mode == (
        ("N" if not fixed(s) else "ADPRFEMS"[[1, 2, 3, 4, 5, 6, 7, 8].index(s.fix_quality)]) if v(o, "2.3") else ""
    )
    assert m.nav_status == (("S" if fixed(s) and o.nav_status == "auto" else "V") if v(o, "4.1") else "")


@EXAMPLES
@given(gps_samples, options)
def test_vtg(s: GpsSample, o: nm.Options) -> None:
    m = encoded("VTG", s, o)
    if m is None:
        return
    if fixed(s):
        near_angle(m.cog_deg, s.cog_deg, o.course_decimals)
        near_angle(m.cog_mag_deg, s.cog_deg - s.mag_var_deg, o.course_decimals)
        near(m.sog_m_s, s.sog_m_s, o.speed_decimals, nm.KNOT_M_S)
        near(m.sog_kmh_m_s, s.sog_m_s, o.speed_decimals, nm.KMH_M_S)
    else:
        assert all(math.isnan(x) for x in (m.cog_deg, m.cog_mag_deg, m.sog_m_s, m.sog_kmh_m_s))
    assert (m.mode != "") is v(o, "2.3")


@EXAMPLES
@given(gps_samples, options)
def test_zda(s: GpsSample, o: nm.Options) -> None:
    m = encoded("ZDA", s, o)
    if m is None:
        return
    check_utc_ns(m.utc_ns, s, o)
    if o.zda_zone:
        assert (m.zone_hours, m.zone_minutes) == (o.zda_zone_hours, o.zda_zone_minutes)
    else:
        assert m.zone_hours is None and m.zone_minutes is None


@EXAMPLES
@given(gps_samples, options)
def test_gsa(s: GpsSample, o: nm.Options) -> None:
    m = encoded("GSA", s, o)
    if m is None:
        return
    assert m.selection == o.gsa_selection
    assert m.fix_type == (3 if fixed(s) else 1)
    assert m.sat_ids == (s.sat_ids[:12] if fixed(s) else ())
    for got, want in ((m.pdop, s.pdop), (m.hdop, s.hdop), (m.vdop, s.vdop)):
        near(got, want, o.dop_decimals)
    assert m.system_id == (o.system_id if v(o, "4.11") else None)


@EXAMPLES
@given(gps_samples, options)
def test_gst(s: GpsSample, o: nm.Options) -> None:
    m = encoded("GST", s, o)
    if m is None:
        return
    check_time_of_day(m.utc_s, s, o)
    d = o.gst_decimals
    for got, want in (
        (m.rms_m, s.rms_m),
        (m.sigma_lat_m, s.sigma_lat_m),
        (m.sigma_lon_m, s.sigma_lon_m),
        (m.sigma_alt_m, s.sigma_alt_m),
    ):
        near(got, want, d)
    if math.isnan(s.sigma_major_m) and not (math.isnan(s.sigma_lat_m) or math.isnan(s.sigma_lon_m)):
        # derived axis-aligned ellipse
        near(m.sigma_major_m, max(s.sigma_lat_m, s.sigma_lon_m), d)
        near(m.sigma_minor_m, min(s.sigma_lat_m, s.sigma_lon_m), d)
        assert m.sigma_orientation_deg in (0.0, 90.0)
    else:
        near(m.sigma_major_m, s.sigma_major_m, d)
        near(m.sigma_minor_m, s.sigma_minor_m, d)
        near_angle(m.sigma_orientation_deg, s.sigma_orientation_deg, d)


@EXAMPLES
@given(gps_samples, options)
def test_gll(s: GpsSample, o: nm.Options) -> None:
    m = encoded("GLL", s, o)
    if m is None:
        return
    check_position(m, s, o)
    check_time_of_day(m.utc_s, s, o)
    assert m.status == ("A" if s.fix_quality in (1, 2) else "V")
    assert (m.mode != "") is v(o, "2.3")


@EXAMPLES
@given(heading_samples, options, st.sampled_from(["HDT", "HDM", "HDG"]))
def test_headings(s: Any, o: nm.Options, name: str) -> None:
    m = encoded(name, s, o)
    if m is None:
        return
    d = o.heading_decimals
    if name == "HDT":
        near_angle(m.heading_true_deg, s.heading_true_deg, d)
    elif name == "HDM":
        near_angle(m.heading_mag_deg, s.heading_mag_deg, d)
    else:
        near(m.deviation_deg, s.deviation_deg, d)
        near(m.variation_deg, s.variation_deg, d)
        if math.isnan(s.heading_mag_deg):
            assert math.isnan(m.heading_sensor_deg)
            return
        dev = 0.0 if math.isnan(s.deviation_deg) else s.deviation_deg
        near_angle(m.heading_sensor_deg, s.heading_mag_deg - dev, d)
        # magnetic = sensor + deviation: two printed fields, so up to two half-units off
        err = (m.heading_mag_deg - s.heading_mag_deg + 180.0) % 360.0 - 180.0
        assert abs(err) <= 2 * half(d), (m, s)
        if not math.isnan(s.variation_deg):
            true = (s.heading_mag_deg + s.variation_deg) % 360.0
            err = (m.heading_true_deg - true + 180.0) % 360.0 - 180.0
            assert abs(err) <= 3 * half(d), (m, s)  # three printed fields


@EXAMPLES
@given(altimeter_samples, options, st.sampled_from(["DBT", "DPT"]))
def test_depths(s: Any, o: nm.Options, name: str) -> None:
    m = encoded(name, s, o)
    if m is None:
        return
    d = o.depth_decimals
    near(m.range_m, s.range_m if s.valid else math.nan, d)
    if name == "DBT":
        near(m.range_from_ft_m, s.range_m, d, nm.FOOT_M)
        near(m.range_from_fathoms_m, s.range_m, d, nm.FATHOM_M)
    else:
        near(m.offset_m, o.dpt_offset_m, d)
        want = o.dpt_max_range_m if v(o, "3.0") and o.dpt_max_range_m > 0 else math.nan
        near(m.max_range_m, want, d)


def test_every_encoder_is_covered_here() -> None:
    covered = {"GGA", "RMC", "VTG", "ZDA", "GSA", "GST", "GLL", "HDT", "HDM", "HDG", "DBT", "DPT"}
    assert covered == set(nm.ENCODERS)
    fns: list[Callable[..., None]] = [test_gga, test_rmc, test_vtg, test_zda, test_gsa, test_gst, test_gll]
    assert len(fns) == 7
