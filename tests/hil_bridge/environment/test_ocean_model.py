"""Currents from the real NorKyst-800m subset: exact at nodes, hand-computed between, rotated by the grid, drifting."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.environment.ocean_model import (
    env_current_source,
    grid_x_axis_angle_rad,
    open_ocean_model,
    profile_ocean_field,
)
from hil_bridge.errors import ConfigError
from hil_bridge.paths import PROFILES_DIR
from sim_core.environment.geodesy import LocalFrame
from sim_core.environment.ocean_field import OceanCurrentSource, OceanField, OceanLandWarning, OceanTimeError
from sim_core.environment.profile import load_environment

NC = "ocean-models/norkyst800-z-2016-01-14/NorKyst-800m_ZDEPTHS_his_00_3Dsubset.nc"
HOUR = 3600 * 10**9


@pytest.fixture(scope="module")
def src(real_data: Path):
    s = open_ocean_model(real_data / NC, tile_nodes=32)
    yield s
    s.close()


def _raw(src, name: str, k: int, j: int, i: int) -> np.ndarray:
    return np.asarray(src.ds[name].isel(time=k, Y=j, X=i).values, dtype=float)


def _file_angle(src, j: int, i: int) -> float:
    """The grid's x-axis direction from the file's own 2-D lat/lon (centred difference), rad from east."""
    lat, lon = src.ds.lat.values, src.ds.lon.values
    dn = math.radians(lat[j, i + 1] - lat[j, i - 1])
    de = math.radians(lon[j, i + 1] - lon[j, i - 1]) * math.cos(math.radians(lat[j, i]))
    return math.atan2(dn, de)


def test_rotation_matches_the_grid_geometry(src) -> None:
    for j, i in ((10, 10), (125, 200), (240, 390)):
        x, y = float(src.ds.X.values[i]), float(src.ds.Y.values[j])
        a = float(grid_x_axis_angle_rad(src._to_geo, np.array([x]), np.array([y]))[0])
        assert math.degrees(a) == pytest.approx(math.degrees(_file_angle(src, j, i)), abs=0.02)
    # polar stereographic about lon0 = 70 E (x = rho sin(lon - lon0), y = -rho cos(lon - lon0)): east
    # is (lon - lon0) counter-clockwise of the grid's x axis, so x is (lon0 - lon) from east, 65 deg here
    lon = float(src.ds.lon.values[240, 390])
    assert math.degrees(a) == pytest.approx(70.0 - lon, abs=0.1)


def test_exact_at_nodes_and_rotated_to_east_north(src) -> None:
    field = OceanField(src)
    j, i = 125, 200
    lat, lon = float(src.ds.lat.values[j, i]), float(src.ds.lon.values[j, i])
    t0 = int(src.times_utc_ns[0])
    v, land = field.column(t0, lat, lon, src.levels_m)
    u, w = _raw(src, "u", 0, j, i), _raw(src, "v", 0, j, i)
    a = _file_angle(src, j, i)
    wet = np.isfinite(u)
    east = u * math.cos(a) - w * math.sin(a)
    north = u * math.sin(a) + w * math.cos(a)
    assert not land
    np.testing.assert_allclose(v[0][wet], east[wet], atol=2e-5)
    np.testing.assert_allclose(v[1][wet], north[wet], atol=2e-5)
    np.testing.assert_allclose(np.hypot(v[0], v[1])[wet], np.hypot(u, w)[wet], rtol=1e-5)  # a rotation
    np.testing.assert_allclose(v[2][wet], _raw(src, "temperature", 0, j, i)[wet], atol=1e-5)
    np.testing.assert_allclose(v[3][wet], _raw(src, "salinity", 0, j, i)[wet], atol=1e-5)
    # under the seabed (levels masked below 180 m) the deepest wet value holds
    assert (~wet).any() and np.all(v[0][~wet] == v[0][wet][-1])


def test_between_nodes_levels_and_fields_by_hand(src) -> None:
    field = OceanField(src)
    j, i = 125, 200
    # the middle of cell (j..j+1, i..i+1), at 20 m (between the 15 and 25 m levels), at 00:30
    x = 0.5 * float(src.ds.X.values[i] + src.ds.X.values[i + 1])
    y = 0.5 * float(src.ds.Y.values[j] + src.ds.Y.values[j + 1])
    lon, lat = src._to_geo.transform(x, y)
    fj, fi = src.index(np.array([lat]), np.array([lon]))
    assert (fj[0], fi[0]) == pytest.approx((125.5, 200.5), abs=1e-6)
    got = field.sample(int(src.times_utc_ns[0]) + HOUR // 2, lat, lon, 20.0)
    z = list(src.levels_m)
    k15, k25 = z.index(15.0), z.index(25.0)
    expect_e = expect_n = 0.0
    for jj, ii in ((j, i), (j, i + 1), (j + 1, i), (j + 1, i + 1)):
        xg, yg = float(src.ds.X.values[ii]), float(src.ds.Y.values[jj])
        a = float(grid_x_axis_angle_rad(src._to_geo, np.array([xg]), np.array([yg]))[0])
        for k in (0, 1):
            u = 0.5 * (_raw(src, "u", k, jj, ii)[k15] + _raw(src, "u", k, jj, ii)[k25])
            w = 0.5 * (_raw(src, "v", k, jj, ii)[k15] + _raw(src, "v", k, jj, ii)[k25])
            expect_e += 0.125 * (u * math.cos(a) - w * math.sin(a))  # 1/4 per corner, 1/2 per field
            expect_n += 0.125 * (u * math.sin(a) + w * math.cos(a))
    assert got.east_m_s[0] == pytest.approx(expect_e, abs=1e-6)
    assert got.north_m_s[0] == pytest.approx(expect_n, abs=1e-6)
    assert not got.land[0]


def test_land_is_zero_current_with_a_warning_and_time_is_checked(src) -> None:
    u0 = np.asarray(src.ds.u.isel(time=0, depth=0).values)
    # a node whose whole neighbourhood is land
    jj, ii = np.nonzero(np.isnan(u0))
    for j, i in zip(jj, ii, strict=True):
        if 2 <= j < u0.shape[0] - 2 and 2 <= i < u0.shape[1] - 2 and np.isnan(u0[j - 1 : j + 2, i - 1 : i + 2]).all():
            break
    lat, lon = float(src.ds.lat.values[j, i]), float(src.ds.lon.values[j, i])
    field = OceanField(src)
    t0 = int(src.times_utc_ns[0])
    s = field.sample(t0, lat, lon, 5.0)
    assert s.land[0] and s.east_m_s[0] == 0.0 and s.north_m_s[0] == 0.0 and math.isnan(s.temperature_c[0])
    frame = LocalFrame(lat, lon)
    cs = OceanCurrentSource(field, frame, t0, name="glider")
    with pytest.warns(OceanLandWarning, match="glider .* is on land"):
        p = cs.profile_near(0, 0.0, 0.0)
    assert np.all(p.north_m_s == 0.0) and np.all(np.isfinite(p.east_m_s)) and cs.land_blocks == 1
    assert cs.water_near(0, 0.0, 0.0) is None
    with pytest.raises(OceanTimeError, match=r"outside the model's fields \(2016-01-14T00:00:00Z to 2016-01-14T02:00"):
        field.column(t0 - 1, lat, lon, src.levels_m)
    hold = OceanField(src, time_policy="hold")
    a, _ = hold.column(int(src.times_utc_ns[-1]) + 5 * HOUR, 62.4744, 5.2908, src.levels_m)
    b, _ = hold.column(int(src.times_utc_ns[-1]), 62.4744, 5.2908, src.levels_m)
    np.testing.assert_array_equal(a, b)


def test_memory_is_bounded_by_the_tile_cache(src) -> None:
    field = OceanField(src, max_tiles=4)
    t0 = int(src.times_utc_ns[0])
    for lat in np.linspace(61.0, 64.0, 40):
        field.column(t0 + HOUR // 3, float(lat), 5.0, src.levels_m)
    assert field.tiles_loaded > 8 and len(field._cache) == 4
    assert field.bytes_in_memory <= 4 * 12 * 4 * 33 * 33 * 8 + 4 * 12 * 8


def test_env_profile_finds_the_shared_file_and_a_glider_drifts_for_hours(monkeypatch: pytest.MonkeyPatch,
                                                                        real_data: Path) -> None:
    from hil_bridge.environment.dem import open_profile_seabed
    from sim_core.vehicles.glider import InitialState, build_vehicle
    from sim_core.world import World

    monkeypatch.setenv("HIL_BRIDGE_SHARED", str(real_data.parent.parent))
    env = load_environment(PROFILES_DIR / "environments" / "norkyst_western_norway.toml")
    field = profile_ocean_field(env)
    assert field is not None and field.time_policy == "hold"
    frame = env.frame()
    seabed = open_profile_seabed(env, frame)  # the model's own h: about 67 m at the origin (node 108, 222)
    assert seabed is not None and seabed.depth(0.0, 0.0) == pytest.approx(float(field.source.ds.h.values[108, 222]),
                                                                          abs=0.5)
    start = env.start_utc
    assert start is not None
    src = env_current_source(env, np.random.default_rng(0), start, frame=frame, name="glider", field=field)
    assert isinstance(src, OceanCurrentSource)
    world = World(frame, start_utc_ns=int(start.timestamp()) * 10**9, seabed=seabed, block_s=60.0)
    glider = build_vehicle("slocum-hybrid", mode="6dof", initial=InitialState(depth_m=0.3))
    world.add_vehicle(glider, src, name="glider")
    world.add_sensor("glider", "ctd", {"rate_hz": 0.1})
    # a passive drifter integrated by hand (RK2 on the same field's surface current), hours of it
    n = e = 0.0
    dt = 60.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", OceanLandWarning)  # it stays in water
        step = world.advance(2.5 * 3600.0)
        for k in range(int(2.5 * 3600 / dt)):
            p = src.profile_near(round(k * dt * 1e9), n, e)
            vn, ve = p.north_m_s[0], p.east_m_s[0]
            p2 = src.profile_near(round((k + 1) * dt * 1e9), n + vn * dt, e + ve * dt)
            n += 0.5 * dt * (vn + p2.north_m_s[0])
            e += 0.5 * dt * (ve + p2.east_m_s[0])
    tr = world.truth("glider")
    drift = math.hypot(n, e)
    assert drift > 300.0  # it does drift: a few cm/s for hours
    # the glider at the surface (its own drag and wave-free surface dynamics) goes where the water goes
    miss = math.hypot(tr.position_ned_m[0] - n, tr.position_ned_m[1] - e)
    print(f"drift {drift:.0f} m, glider {miss:.0f} m from the hand-integrated drifter")
    assert miss < 0.03 * drift
    # and its CTD reads the model's temperature, not the profile's uniform 7.5 degC
    ctd = list(step[("glider", "ctd")])
    assert abs(ctd[-1].temperature_c - 7.5) > 0.05
    assert field.bytes_in_memory < 5_000_000


def test_bad_input_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        open_ocean_model(tmp_path / "none.nc")
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"not netcdf")
    with pytest.raises(ConfigError, match="cannot open as NetCDF"):
        open_ocean_model(bad)
