"""GPS surface gating and acquisition, IMU specific force, compass, pressure, configs, seeds, dropouts, latency."""

from __future__ import annotations

import itertools
import math
from typing import Any

import gsw
import numpy as np
import pytest

from sim_core.errors import ProfileError
from sim_core.samples import GpsSample
from sim_core.sensors import build_sensor
from sim_core.sensors.base import GRAVITY_M_S2
from sim_core.sensors.config import SensorConfig
from sim_core.sensors.gps import GpsConfig, GpsSensor
from sim_core.sensors.inertial import CompassConfig, CompassSensor, ImuConfig, ImuSensor
from sim_core.sensors.pressure import PressureConfig, PressureSensor

QUIET_IMU = ImuConfig(attitude_std_deg=0.0, heading_std_deg=0.0, gyro_std_rad_s=0.0, accel_std_m_s2=0.0)


def surfacing_profile(dt: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Rise from 30 m to the surface by t = 100 s, stay until 300 s, dive again; then a second surfacing."""
    t = np.arange(0.0, 800.0 + dt / 2, dt)
    depth = np.interp(t, [0, 100, 300, 400, 500, 600, 800], [30, 0.2, 0.2, 30, 30, 0.2, 0.2])
    eta = np.zeros((t.size, 6))
    eta[:, 2] = depth
    eta[:, 0] = 0.2 * t
    return t, eta


def gps_run(make_view: Any, cfg: GpsConfig, blocks: int = 1, seed: int = 0) -> list[GpsSample]:
    t, eta = surfacing_profile()
    gps = GpsSensor("gps", cfg, np.random.default_rng(seed))
    gps.start(0)
    out: list[GpsSample] = []
    edges = np.linspace(0, t.size - 1, blocks + 1).astype(int)
    for a, b in itertools.pairwise(edges):
        out += list(gps.sample_block(make_view(t[a:b + 1], eta[a:b + 1], nu=[0.2, 0, 0, 0, 0, 0])))
    return out


def test_gps_no_fix_below_depth_and_only_after_acquisition(make_view: Any) -> None:
    cfg = GpsConfig(max_depth_m=0.5, acquisition_s=30.0)
    got = gps_run(make_view, cfg)
    t, eta = surfacing_profile()
    depth_at = {round(tt * 1e9): d for tt, d in zip(t, eta[:, 2], strict=True)}
    fixes = [s for s in got if s.valid]
    assert fixes, "the surfaced periods must produce fixes"
    # silent below the configured depth: every epoch delivered is at or above it
    assert all(depth_at[s.t_ns] <= 0.5 for s in got)
    # surfaced at the first row at or above 0.5 m; fixes from 30 s after that, not before
    t_up1 = t[np.argmax(eta[:, 2] <= 0.5)]
    first = min(s.t_ns for s in fixes) / 1e9
    assert t_up1 + 30.0 <= first < t_up1 + 31.0
    acquiring = [s for s in got if not s.valid and s.t_ns / 1e9 < first]
    assert acquiring and all(s.fix_quality == 0 and math.isnan(s.lat_deg) for s in acquiring)
    # the second surfacing starts its own acquisition delay
    t_up2 = t[np.argmax((eta[:, 2] <= 0.5) & (t > 400))]
    second = min(s.t_ns for s in fixes if s.t_ns / 1e9 > 400) / 1e9
    assert t_up2 + 30.0 <= second < t_up2 + 31.0
    # UTC is the run's start plus the simulation time
    assert all(s.utc_ns == s.t_ns + 1_700_000_000 * 10**9 for s in got)


def test_gps_acquisition_carries_across_blocks(make_view: Any) -> None:
    cfg = GpsConfig(acquisition_s=45.0)
    one = [s.t_ns for s in gps_run(make_view, cfg, blocks=1) if s.valid]
    many = [s.t_ns for s in gps_run(make_view, cfg, blocks=37) if s.valid]
    assert one == many


def test_gps_fix_noise_and_velocity(make_view: Any) -> None:
    cfg = GpsConfig(horizontal_std_m=3.0, acquisition_s=0.0)
    t = np.arange(0.0, 2000.0)
    eta = np.zeros((t.size, 6))
    eta[:, 0] = 0.2 * t
    view = make_view(t, eta, nu=[0.2, 0, 0, 0, 0, 0])
    gps = GpsSensor("gps", cfg, np.random.default_rng(1))
    gps.start(0)
    got = list(gps.sample_block(view))
    n, e, _ = view.frame.to_ned(np.array([s.lat_deg for s in got]), np.array([s.lon_deg for s in got]))
    err_n = n - 0.2 * np.array([s.t_ns for s in got]) / 1e9
    # 2000 fixes: the std estimate is within ~1.6 % (1 sigma) of 3 m; 10 % is a loose bound
    assert np.std(err_n) == pytest.approx(3.0, rel=0.1) and np.std(e) == pytest.approx(3.0, rel=0.1)
    assert abs(np.mean(err_n)) < 4 * 3.0 / math.sqrt(len(got))
    assert np.median([s.sog_m_s for s in got]) == pytest.approx(0.2, abs=0.01)
    # moving north at 0.2 m/s with 0.05 m/s noise per axis: course scatters ~15 deg about 0/360;
    # the circular mean of ~1000 courses is within a degree or two of north
    cog = np.radians([s.cog_deg for s in got if not math.isnan(s.cog_deg)])
    assert abs(math.degrees(math.atan2(np.mean(np.sin(cog)), np.mean(np.cos(cog))))) < 3.0


def test_imu_specific_force_at_rest_is_minus_g_on_body_z(make_view: Any) -> None:
    # sign convention: f = a - g in the z-down body frame, so a level vehicle at rest reads (0, 0, -g)
    imu = ImuSensor("imu", QUIET_IMU, np.random.default_rng(0))
    imu.start(0)
    s = imu.sample_block(make_view([0.0], [0, 0, 10, 0, 0, 0]))[0]
    np.testing.assert_allclose(s.specific_force_body_m_s2, (0.0, 0.0, -GRAVITY_M_S2), atol=1e-12)
    # pitched nose-up 10 deg and rolled 20 deg at rest: gravity seen in the body, negated
    th, ph = math.radians(10.0), math.radians(20.0)
    imu.start(0)
    s = imu.sample_block(make_view([0.0], [0, 0, 10, ph, th, 2.0]))[0]
    g = GRAVITY_M_S2
    expected = (g * math.sin(th), -g * math.cos(th) * math.sin(ph), -g * math.cos(th) * math.cos(ph))
    np.testing.assert_allclose(s.specific_force_body_m_s2, expected, atol=1e-12)
    assert s.pitch_deg == pytest.approx(10.0) and s.roll_deg == pytest.approx(20.0)


def test_imu_turn_and_surge_acceleration(make_view: Any) -> None:
    # forward speed u with yaw rate r: centripetal r*u towards starboard; surge acceleration on x
    imu = ImuSensor("imu", QUIET_IMU, np.random.default_rng(0))
    imu.start(0)
    s = imu.sample_block(make_view([0.0], [0, 0, 10, 0, 0, 0], nu=[1.5, 0, 0, 0, 0, 0.1],
                                   nu_dot=[0.2, 0, 0, 0, 0, 0]))[0]
    np.testing.assert_allclose(s.specific_force_body_m_s2, (0.2, 0.15, -GRAVITY_M_S2), atol=1e-12)
    np.testing.assert_allclose(s.rates_body_rad_s, (0.0, 0.0, 0.1), atol=1e-12)


def test_magnetic_heading_uses_declination(make_view: Any) -> None:
    comp = CompassSensor("hdg", CompassConfig(heading_std_deg=0.0, resolution_deg=0.0), np.random.default_rng(0))
    comp.start(0)
    s = comp.sample_block(make_view([0.0], [0, 0, 0, 0, 0, math.radians(5.0)], declination_deg=-20.0))[0]
    assert s.heading_true_deg == pytest.approx(5.0)
    assert s.heading_mag_deg == pytest.approx(25.0)  # true = magnetic + variation
    assert s.variation_deg == -20.0
    imu = ImuSensor("imu", QUIET_IMU, np.random.default_rng(0))
    imu.start(0)
    s2 = imu.sample_block(make_view([0.0], [0, 0, 0, 0, 0, math.radians(350.0)], declination_deg=15.0))[0]
    assert s2.heading_mag_deg == pytest.approx(335.0)


def test_pressure_through_teos10(make_view: Any) -> None:
    cfg = PressureConfig(rate_hz=1.0, std_dbar=0.0, resolution_dbar=0.0)
    sensor = PressureSensor("p", cfg, np.random.default_rng(0))
    sensor.start(0)
    depths = np.array([0.0, 10.0, 100.0, 1000.0])
    eta = np.zeros((4, 6))
    eta[:, 2] = depths
    got = list(sensor.sample_block(make_view([0.0, 1.0, 2.0, 3.0], eta)))
    lat = 47.5  # the conftest frame's origin
    np.testing.assert_allclose([s.pressure_dbar for s in got], gsw.p_from_z(-depths, lat), atol=1e-9)
    np.testing.assert_allclose([s.depth_m for s in got], depths, atol=1e-6)
    # about 1.0 dbar per metre near the surface: the unit is dbar, not bar or Pa
    assert 10.0 < got[1].pressure_dbar < 10.2
    assert got[1].absolute_dbar == pytest.approx(got[1].pressure_dbar + 10.1325)


def test_same_seed_same_samples_different_seed_different(make_view: Any) -> None:
    t = np.arange(0.0, 100.0, 0.1)
    eta = np.zeros((t.size, 6))
    eta[:, 2] = 5.0 + 0.1 * t

    def run(seed: int) -> list[Any]:
        s = build_sensor("imu", "imu", {"rate_hz": 10.0}, np.random.default_rng(seed))
        s.start(0)
        return list(s.sample_block(make_view(t, eta)))

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_config_from_dict_is_strict() -> None:
    cfg = GpsConfig.from_dict({"rate_hz": 5, "acquisition_s": 12, "report_submerged": True}, "gps.toml")
    assert cfg.rate_hz == 5.0 and isinstance(cfg.rate_hz, float) and cfg.report_submerged
    with pytest.raises(ProfileError) as exc:
        GpsConfig.from_dict({"acquisiton_s": 3}, "rig/gps.toml")
    msg = str(exc.value)
    assert msg == ("rig/gps.toml: sensor.acquisiton_s: expected a known key (did you mean 'acquisition_s'?), "
                   "got 'acquisiton_s'")
    with pytest.raises(ProfileError, match=r"sensor.rate_hz: expected a finite number"):
        ImuConfig.from_dict({"rate_hz": "fast"}, "imu.toml")
    with pytest.raises(ProfileError, match=r"sensor.rate_hz: expected a number > 0"):
        ImuConfig.from_dict({"rate_hz": 0}, "imu.toml")
    with pytest.raises(ProfileError, match=r"sensor.dropout_prob"):
        SensorConfig.from_dict({"dropout_prob": 1.5})
    with pytest.raises(ProfileError, match=r"sensor.num_sats: expected an integer"):
        GpsConfig.from_dict({"num_sats": 7.5})
    with pytest.raises(ProfileError, match=r"kind: expected one of"):
        build_sensor("sonar", "sonar", {}, np.random.default_rng(0))


def test_dropouts_and_latency(make_view: Any) -> None:
    t = np.arange(0.0, 1000.0, 0.1)
    eta = np.zeros((t.size, 6))
    cfg = {"rate_hz": 10.0, "dropout_prob": 0.3, "latency_s": 0.25}
    s = build_sensor("pressure", "pressure", cfg, np.random.default_rng(0))
    s.start(0)
    batch = s.sample_block(make_view(t, eta))
    kept = len(batch) / t.size
    # binomial with n = 10000, p = 0.7: sigma = 0.0046; 4 sigma
    assert kept == pytest.approx(0.7, abs=0.02)
    assert np.all(batch.deliver_ns - batch.t_ns == 250_000_000)
