"""Hypothesis strategies for NMEA samples and options, over the whole valid range and its edges."""

from __future__ import annotations

import math

from hypothesis import strategies as st
from nmea_helpers import utc_ns

from hil_bridge.codecs import nmea0183 as nm
from sim_core.samples import AltimeterSample, GpsSample, HeadingSample

__all__ = ["altimeter_samples", "gps_samples", "heading_samples", "options"]

NAN = math.nan
T0 = utc_ns(1980, 1, 1)
# two-digit RMC years cover 1980..2079; the last instant that cannot round up into 2080 (which would read 1980)
T1 = utc_ns(2079, 12, 31, 23, 59, 59, 499_999_999)

# the instants where rounding carries: midnight, month, leap day and year ends, within a millisecond
_EDGES = [utc_ns(y, m, d) for (y, m, d) in ((2000, 1, 1), (2020, 3, 1), (2021, 3, 1), (2024, 1, 1), (2079, 12, 31))]
times = st.one_of(
    st.integers(T0, T1),
    st.builds(lambda e, off: e + off, st.sampled_from(_EDGES), st.integers(-1_000_000, 1_000_000)),
)


def _near_minute_rollover(limit: int) -> st.SearchStrategy[float]:
    # d deg 59.9999x min: the rounded minutes reach 60 and must carry into the degrees
    return st.builds(
        lambda d, frac, sign: sign * (d + (60.0 - frac) / 60.0),
        st.integers(0, limit - 1),
        st.sampled_from([5e-5, 4e-5, 5e-6, 4e-6, 5e-9, 1e-10]),
        st.sampled_from([1.0, -1.0]),
    )


lats = st.one_of(
    st.floats(-90.0, 90.0),
    st.sampled_from([0.0, -0.0, 90.0, -90.0, 1e-12, -1e-12]),
    _near_minute_rollover(90),
)
lons = st.one_of(
    st.floats(-180.0, 180.0),
    st.sampled_from([0.0, -0.0, 180.0, -180.0, -1e-12]),
    _near_minute_rollover(180),
)
angles = st.one_of(st.floats(0.0, 360.0, exclude_max=True), st.sampled_from([0.0, -0.0, 359.99, 359.999, 359.9999]))
signed_angles = st.one_of(st.floats(-180.0, 180.0), st.sampled_from([-0.0, 0.0, -1e-9, 180.0, -180.0]))


def _or_nan(s: st.SearchStrategy[float]) -> st.SearchStrategy[float]:
    return st.one_of(s, st.just(NAN))


gps_samples = st.builds(
    GpsSample,
    t_ns=st.just(0),
    utc_ns=times,
    lat_deg=lats,
    lon_deg=lons,
    alt_msl_m=st.one_of(st.floats(-500.0, 9000.0), st.sampled_from([-0.0, -0.001])),
    geoid_sep_m=st.floats(-120.0, 120.0),
    fix_quality=st.integers(0, 8),
    num_sats=st.integers(0, 99),
    hdop=_or_nan(st.floats(0.0, 99.99)),
    pdop=_or_nan(st.floats(0.0, 99.99)),
    vdop=_or_nan(st.floats(0.0, 99.99)),
    sog_m_s=st.one_of(st.floats(0.0, 100.0), st.just(-0.0)),
    cog_deg=_or_nan(angles),
    mag_var_deg=_or_nan(signed_angles),
    sigma_lat_m=_or_nan(st.floats(0.0, 999.0)),
    sigma_lon_m=_or_nan(st.floats(0.0, 999.0)),
    sigma_alt_m=_or_nan(st.floats(0.0, 999.0)),
    rms_m=_or_nan(st.floats(0.0, 999.0)),
    sat_ids=st.lists(st.integers(1, 99), max_size=14).map(tuple),
    sigma_major_m=_or_nan(st.floats(0.0, 999.0)),
    sigma_minor_m=_or_nan(st.floats(0.0, 999.0)),
    sigma_orientation_deg=_or_nan(angles),
)

heading_samples = st.builds(
    HeadingSample,
    t_ns=st.just(0),
    heading_true_deg=_or_nan(angles),
    heading_mag_deg=_or_nan(angles),
    deviation_deg=_or_nan(st.floats(-90.0, 90.0)),
    variation_deg=_or_nan(signed_angles),
)

altimeter_samples = st.builds(
    lambda r, valid: AltimeterSample(t_ns=0, range_m=r if valid else NAN, valid=valid),
    st.one_of(st.floats(0.0, 9999.0), st.just(0.0)),
    st.booleans(),
)

options: st.SearchStrategy[nm.Options] = st.builds(
    nm.Options,
    talker=st.sampled_from(["GP", "GN", "GL", "GA", "GB", "BD", "GQ", "II", "IN", "HE", "SD"]),
    version=st.sampled_from(nm.VERSIONS),
    time_decimals=st.integers(0, 3),
    latlon_decimals=st.integers(1, 6),
    sats_zero_pad=st.booleans(),
    gga_dgps_fields=st.booleans(),
    dop_decimals=st.integers(0, 2),
    alt_decimals=st.integers(0, 3),
    speed_decimals=st.integers(0, 3),
    course_decimals=st.integers(0, 3),
    speed_course_width=st.sampled_from([0, 5, 6]),
    magvar_decimals=st.integers(0, 2),
    heading_decimals=st.integers(0, 3),
    depth_decimals=st.integers(0, 2),
    gst_decimals=st.integers(0, 2),
    gsa_selection=st.sampled_from(["A", "M"]),
    system_id=st.integers(1, 6),
    nav_status=st.sampled_from(["V", "auto"]),
    zda_zone=st.booleans(),
    zda_zone_hours=st.integers(-13, 13),
    zda_zone_minutes=st.sampled_from([0, 30, 45]),
    dpt_offset_m=st.floats(-10.0, 10.0),
    dpt_max_range_m=st.sampled_from([0.0, 100.0, 250.5]),
    lowercase_checksum=st.booleans(),
)
