"""Geodesy round trips and true metres; TEOS-10 seawater against published values; declination models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import Geod

from sim_core.environment.geodesy import LocalFrame
from sim_core.environment.magnetic import DipoleDeclination, FixedDeclination, magnetic_heading_deg
from sim_core.environment.seawater import WaterColumn, depth_from_pressure, pressure_dbar
from sim_core.errors import ProfileError

FRAME = LocalFrame(47.5, -53.0, 0.0)
GEOD = Geod(ellps="WGS84")


def test_round_trip_within_a_micrometre_over_100_km() -> None:
    rng = np.random.default_rng(0)
    n = rng.uniform(-100e3, 100e3, 2000)
    e = rng.uniform(-100e3, 100e3, 2000)
    d = rng.uniform(-10.0, 1000.0, 2000)
    lat, lon, h = FRAME.to_geodetic(n, e, d)
    n2, e2, d2 = FRAME.to_ned(lat, lon, h)
    assert max(np.max(np.abs(n2 - n)), np.max(np.abs(e2 - e)), np.max(np.abs(d2 - d))) < 1e-6
    # the scalar forms agree with the array forms
    assert FRAME.geodetic_of(float(n[0]), float(e[0]), float(d[0])) == pytest.approx((lat[0], lon[0], h[0]), abs=1e-12)
    assert FRAME.ned_of(float(lat[1]), float(lon[1]), float(h[1])) == pytest.approx((n[1], e[1], d[1]), abs=1e-6)


def test_origin_and_true_metres_against_the_geodesic() -> None:
    assert FRAME.ned_of(47.5, -53.0, 0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    for az in (0.0, 37.0, 90.0, 200.0, 315.0):
        lon, lat, _ = GEOD.fwd(-53.0, 47.5, az, 1000.0)
        n, e, _ = FRAME.ned_of(lat, lon, 0.0)
        # within 1 km the tangent-plane distance is the geodesic's to ~d^3/(8 R^2) = 3e-9 m: 1 mm is generous
        assert math.hypot(n, e) == pytest.approx(1000.0, abs=1e-3)
        err = (math.degrees(math.atan2(e, n)) - az + 180.0) % 360.0 - 180.0
        assert abs(err) < 1e-4
    # never Web-Mercator: 0.01 deg of longitude here is ~752 m of true distance, not ~1113 m
    _, e, _ = FRAME.ned_of(47.5, -52.99, 0.0)
    assert e == pytest.approx(GEOD.inv(-53.0, 47.5, -52.99, 47.5)[2], abs=0.01)
    assert e < 760.0


def test_earth_curves_away_from_the_tangent_plane() -> None:
    lat, lon, _ = FRAME.to_geodetic(10_000.0, 0.0, 0.0)
    _, _, d = FRAME.to_ned(lat, lon, 0.0)  # a sea-surface point 10 km north
    assert float(d) == pytest.approx(10_000.0**2 / (2 * 6.37e6), rel=0.02)  # ~7.8 m below the plane


def test_metres_per_degree_matches_pyproj_near_the_origin() -> None:
    mn, me = FRAME.metres_per_degree()
    n, e, _ = FRAME.ned_of(47.501, -52.999, 0.0)
    assert n == pytest.approx(0.001 * mn, rel=1e-4) and e == pytest.approx(0.001 * me, rel=1e-4)


def test_bad_origin_is_refused() -> None:
    with pytest.raises(ValueError, match="origin"):
        LocalFrame(95.0, 0.0)


# --- seawater ------------------------------------------------------------------------------------------
def test_pressure_depth_round_trip_and_scale() -> None:
    d = np.array([0.0, 1.0, 10.0, 100.0, 1000.0])
    p = pressure_dbar(d, 47.5)
    assert np.max(np.abs(depth_from_pressure(p, 47.5) - d)) < 1e-6
    # ~1.007 dbar per metre near the surface at this latitude (TEOS-10: g and density)
    assert p[2] / 10.0 == pytest.approx(1.007, abs=0.005)
    assert pressure_dbar(1000.0, 45.0) == pytest.approx(1010.64, abs=0.01)  # gsw.p_from_z(-1000, 45)


def test_known_seawater_values() -> None:
    # PSS-78 definition: C(35, 15 degC IPTS-68, 0 dbar) = 42.914 mS/cm; gsw takes ITS-90, t90 = t68 / 1.00024
    assert WaterColumn.constant(15.0 / 1.00024, 35.0).conductivity(0.0) == pytest.approx(42.914, abs=0.001)
    # standard-seawater density (EOS-80 tables, TEOS-10 agrees within ~0.01 kg/m^3 at SP 35)
    assert WaterColumn.constant(0.0, 35.0).density(0.0) == pytest.approx(1028.106, abs=0.05)
    assert WaterColumn.constant(25.0, 35.0).density(0.0) == pytest.approx(1023.343, abs=0.05)
    # sound speed at SP 35, 0 degC, 0 dbar: 1449.1 m/s (Chen-Millero); TEOS-10 within 0.5 m/s
    assert WaterColumn.constant(0.0, 35.0).sound_speed(0.0) == pytest.approx(1449.1, abs=0.5)


def test_water_column_profile_interpolates_and_validates() -> None:
    text = "# CTD cast\ndepth_m,temperature_c,salinity_psu\n0,8.0,31.0\n50,2.0,32.0\n200,1.0,33.0\n"
    wc = WaterColumn.read_csv("ts.csv", text=text)
    t, s = wc.at(25.0)
    assert float(t) == pytest.approx(5.0) and float(s) == pytest.approx(31.5)
    # colder, saltier and deeper water is denser
    rho = wc.density(np.array([0.0, 50.0, 200.0]))
    assert np.all(np.diff(rho) > 0)
    with pytest.raises(ProfileError, match=r"ts\.csv: depth_m"):
        WaterColumn.read_csv("ts.csv", text=text.replace("200,1.0", "40,1.0"))
    with pytest.raises(ProfileError, match=r"ts\.csv: header"):
        WaterColumn.read_csv("ts.csv", text="depth,t,s\n0,1,2\n")
    with pytest.raises(ProfileError, match=r"ts\.csv: rows"):
        WaterColumn.read_csv("ts.csv", text="depth_m,temperature_c,salinity_psu\n0,abc,2\n")


# --- declination ---------------------------------------------------------------------------------------
def test_declination_models() -> None:
    assert FixedDeclination(-17.5).declination_deg(10.0, 20.0) == -17.5
    dip = DipoleDeclination()
    # on the meridian of the geomagnetic pole, south of it, the dipole points due north
    assert dip.declination_deg(40.0, dip.pole_lon_deg) == pytest.approx(0.0, abs=1e-9)
    # west of that meridian (Newfoundland) the pole lies to the north-west: declination is west (negative)
    assert -10.0 < dip.declination_deg(47.5, -53.0) < 0.0
    assert magnetic_heading_deg(10.0, 20.0) == pytest.approx(350.0)
    assert magnetic_heading_deg(350.0, -17.0) == pytest.approx(7.0)
