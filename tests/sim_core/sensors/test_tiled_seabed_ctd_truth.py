"""Acoustic sensors over the tiled DEM (its batched ray-casts), the CTD through TEOS-10, and the truth record."""

from __future__ import annotations

import math
from typing import Any

import gsw
import numpy as np
import pytest

from sim_core.environment.bathymetry import ArrayTileSource, TiledBathymetry
from sim_core.fields import PlaneSeabed
from sim_core.sensors.altimeter import AltimeterConfig, AltimeterSensor
from sim_core.sensors.ctd import CtdConfig, CtdSensor
from sim_core.sensors.dvl import DvlConfig, DvlSensor
from sim_core.sensors.truth import TruthConfig, TruthSensor

PLANE = PlaneSeabed(80.0, slope_north=0.05, slope_east=-0.03)


def tiled_plane() -> TiledBathymetry:
    """The plane sampled on a 25 m DEM cut into 500 m tiles: bilinear between nodes reproduces it exactly."""
    n = np.arange(-2000.0, 2000.1, 25.0)
    e = np.arange(-2000.0, 2000.1, 25.0)
    z = PLANE.depth0_m + PLANE.slope_north * n[:, None] + PLANE.slope_east * e[None, :]
    return TiledBathymetry(ArrayTileSource(z, -2000.0, -2000.0, 25.0, tile_size_m=500.0, overlap_m=50.0), max_tiles=9)


def test_dvl_and_altimeter_over_the_tiled_dem_match_the_plane(make_view: Any) -> None:
    t = np.arange(0.0, 60.0, 0.5)
    eta = np.zeros((t.size, 6))
    eta[:, 0] = -400.0 + 8.0 * t  # 480 m across tile boundaries
    eta[:, 1] = 300.0 - 3.0 * t
    eta[:, 2] = 30.0
    eta[:, 3] = math.radians(3.0)
    eta[:, 4] = math.radians(-25.0)
    eta[:, 5] = math.radians(75.0)
    exact: dict[str, Any] = dict(range_std_m=0.0, range_resolution_m=0.0, velocity_std_m_s=0.0,
                                 velocity_resolution_m_s=0.0)
    got = {}
    for name, seabed in (("plane", PLANE), ("tiled", tiled_plane())):
        dvl = DvlSensor("dvl", DvlConfig(max_range_m=150.0, **exact), np.random.default_rng(0))
        alt = AltimeterSensor("alt", AltimeterConfig(max_range_m=150.0, range_std_m=0.0, resolution_m=0.0),
                              np.random.default_rng(0))
        view = make_view(t, eta, seabed=seabed)
        dvl.start(0)
        alt.start(0)
        got[name] = (np.array([s.beam_ranges_m for s in dvl.sample_block(view)]),
                     np.array([s.range_m for s in alt.sample_block(view)]))
    assert np.all(np.isfinite(got["plane"][0])) and np.all(np.isfinite(got["plane"][1]))
    np.testing.assert_allclose(got["tiled"][0], got["plane"][0], atol=1e-6)
    np.testing.assert_allclose(got["tiled"][1], got["plane"][1], atol=1e-6)


def test_ctd_through_teos10(make_view: Any) -> None:
    cfg = CtdConfig(rate_hz=1.0, temperature_c=6.0, salinity_psu=33.0, temperature_std_c=0.0,
                    conductivity_std_s_m=0.0, pressure_std_dbar=0.0)
    ctd = CtdSensor("ctd", cfg, np.random.default_rng(0))
    ctd.start(0)
    s = ctd.sample_block(make_view([0.0], [0, 0, 100.0, 0, 0, 0]))[0]
    p = float(gsw.p_from_z(-100.0, 47.5))
    assert s.pressure_dbar == pytest.approx(p)
    # conductivity is what practical salinity 33 at 6 C and that pressure means (gsw's mS/cm, in S/m)
    assert s.conductivity_s_m == pytest.approx(float(gsw.C_from_SP(33.0, 6.0, p)) / 10.0)
    assert float(gsw.SP_from_C(s.conductivity_s_m * 10.0, s.temperature_c, s.pressure_dbar)) == pytest.approx(33.0)
    assert 1470.0 < s.sound_speed_m_s < 1490.0  # cold shelf water


def test_truth_record(make_view: Any) -> None:
    att = [0.02, -0.4, 1.2]
    nu = [0.4, 0.01, 0.05, 0.0, 0.01, 0.02]
    cur = [0.1, -0.2, 0.0]
    view = make_view([0.0, 1.0], [10.0, 20.0, 35.0, *att], nu=nu, current=cur, seabed=PLANE)
    truth = TruthSensor("truth", TruthConfig(), np.random.default_rng(0))
    truth.start(0)
    s = truth.sample_block(view)[1]
    assert s.position_ned_m == (10.0, 20.0, 35.0)
    assert s.seabed_depth_m == pytest.approx(PLANE.depth(10.0, 20.0))
    lat, lon, _ = view.frame.to_geodetic(10.0, 20.0, 0.0)
    assert s.lat_deg == pytest.approx(float(lat)) and s.lon_deg == pytest.approx(float(lon))
    # velocity over ground minus the water's, in the body frame: the two agree through the rotation
    r = view.rotation(np.array([1]))[0]
    np.testing.assert_allclose(r @ np.array(s.velocity_rel_body_m_s) + cur, s.velocity_ned_m_s, atol=1e-12)
    assert s.current_ned_m_s == tuple(cur)
