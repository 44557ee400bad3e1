"""The multibeam model against geometry worked out by hand: flat and sloping seabeds, attitude, timing."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from sim_core.environment.seawater import WaterColumn
from sim_core.errors import ProfileError
from sim_core.fields import PlaneSeabed
from sim_core.sensors import build_sensor
from sim_core.sensors.base import BlockView
from sim_core.sensors.multibeam import MultibeamConfig, MultibeamSensor, beam_angles_deg

QUIET = {"range_std_m": 0.0, "range_std_frac": 0.0, "angle_std_deg": 0.0, "edge_dropout_prob": 0.0,
         "min_grazing_deg": 0.0, "processing_s": 0.0}


def _pings(make_view: Callable[..., BlockView], cfg: dict[str, Any], *, depth: float = 10.0, seabed: Any = None,
           att: tuple[float, float, float] = (0.0, 0.0, 0.0), seconds: float = 1.0, water: Any = None,
           seed: int = 0) -> list[Any]:
    n = round(seconds * 10) + 1
    t = np.arange(n) * 0.1
    eta = np.zeros((n, 6))
    eta[:, 2] = depth
    eta[:, 3:6] = att
    view = make_view(t, eta, seabed=seabed if seabed is not None else PlaneSeabed(50.0, 0.0, 0.0), water=water)
    s = MultibeamSensor("mb", MultibeamConfig.from_dict(cfg), np.random.default_rng(seed))
    s.start(0)
    return list(s.sample_block(view))


def test_flat_seabed_level_vehicle_is_exact(make_view: Callable[..., BlockView]) -> None:
    (p, *_) = _pings(make_view, {**QUIET, "n_beams": 11, "swath_deg": 120.0, "max_range_m": 500.0})
    assert p.n_beams == 11 and all(p.valid)
    h = 40.0
    theta = np.radians(np.linspace(-60.0, 60.0, 11))
    np.testing.assert_allclose(np.array(p.z_m) + p.transducer_depth_m, 50.0, atol=1e-9)
    np.testing.assert_allclose(p.y_m, h * np.tan(theta), atol=1e-9)
    np.testing.assert_allclose(p.x_m, 0.0, atol=1e-9)
    np.testing.assert_allclose(p.range_m, h / np.cos(theta), atol=1e-9)
    np.testing.assert_allclose(p.two_way_travel_time_s, 2 * h / np.cos(theta) / 1500.0, rtol=1e-12)
    assert p.altitude_m == pytest.approx(40.0)
    # heading 90 deg: starboard is south, so the soundings' north offsets are -y
    (q, *_) = _pings(make_view, {**QUIET, "n_beams": 11, "swath_deg": 120.0}, att=(0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(q.y_m, p.y_m, atol=1e-9)
    assert q.delta_lat_deg[-1] < 0 < q.delta_lat_deg[0]
    assert q.delta_lat_deg[-1] * 111_200 == pytest.approx(-q.y_m[-1], rel=3e-3)


def test_equidistant_spacing_spaces_the_footprints_evenly(make_view: Callable[..., BlockView]) -> None:
    (p, *_) = _pings(make_view, {**QUIET, "n_beams": 9, "swath_deg": 120.0, "spacing": "equidistant"})
    np.testing.assert_allclose(np.diff(p.y_m), np.diff(p.y_m)[0], rtol=1e-9)
    np.testing.assert_allclose(beam_angles_deg(3, 90.0, "equidistant"), [-45.0, 0.0, 45.0])


def test_roll_stabilisation_keeps_the_fan_about_the_vertical(make_view: Callable[..., BlockView]) -> None:
    roll = math.radians(10.0)
    cfg = {**QUIET, "n_beams": 5, "swath_deg": 60.0}
    (level, *_) = _pings(make_view, cfg)
    (stab, *_) = _pings(make_view, {**cfg, "stabilisation": "roll"}, att=(roll, 0.0, 0.0))
    (free, *_) = _pings(make_view, {**cfg, "stabilisation": "none"}, att=(roll, 0.0, 0.0))
    np.testing.assert_allclose(stab.y_m, level.y_m, atol=1e-9)
    # unstabilised, a starboard-down roll swings the fan to port: y = h tan(theta - roll)
    theta = np.radians(np.linspace(-30.0, 30.0, 5))
    np.testing.assert_allclose(free.y_m, 40.0 * np.tan(theta - roll), atol=1e-9)
    np.testing.assert_allclose(np.array(stab.beam_angle_re_rx_deg) - stab.beam_angle_deg, -10.0, atol=1e-9)


def test_pitch_moves_the_fan_along_track_unless_pitch_stabilised(make_view: Callable[..., BlockView]) -> None:
    pitch = math.radians(-20.0)  # nose down
    cfg = {**QUIET, "n_beams": 3, "swath_deg": 60.0}
    (p, *_) = _pings(make_view, {**cfg, "stabilisation": "roll"}, att=(0.0, pitch, 0.0))
    (q, *_) = _pings(make_view, {**cfg, "stabilisation": "roll_pitch"}, att=(0.0, pitch, 0.0))
    # nose down: the body's down axis leans aft, so the nadir beam lands h tan(20 deg) behind
    assert p.x_m[1] == pytest.approx(-40.0 * math.tan(math.radians(20.0)), rel=1e-9)
    assert q.x_m[1] == pytest.approx(0.0, abs=1e-9)


def test_ping_rate_is_limited_by_the_two_way_travel_time(make_view: Callable[..., BlockView]) -> None:
    cfg = {**QUIET, "n_beams": 64, "swath_deg": 120.0, "rate_hz": 20.0, "max_range_m": 2000.0,
           "processing_s": 0.01}
    pings = _pings(make_view, cfg, depth=0.0, seabed=PlaneSeabed(400.0, 0.0, 0.0), seconds=10.0)
    wait = 2 * 400.0 / math.cos(math.radians(60.0)) / 1500.0 + 0.01  # the outer beams' echo, 1.077 s
    gaps = np.diff([p.t_ns for p in pings]) * 1e-9
    assert gaps.min() >= wait and gaps.max() < wait + 0.05 + 1e-9  # the next 20 Hz candidate after it
    assert pings[0].ping_rate_hz == pytest.approx(1 / wait)
    shallow = _pings(make_view, cfg, depth=0.0, seabed=PlaneSeabed(5.0, 0.0, 0.0), seconds=2.0)
    assert len(shallow) == 41  # every 20 Hz candidate of [0, 2] s
    # the wait carries over between blocks: a second block does not ping early
    n = 51
    eta = np.zeros((n, 6))
    s = MultibeamSensor("mb", MultibeamConfig.from_dict(cfg), np.random.default_rng(0))
    s.start(0)
    times: list[int] = []
    for k in range(2):
        t = (np.arange(n) * 0.1 + 5.0 * k)
        times += [p.t_ns for p in s.sample_block(make_view(t, eta, seabed=PlaneSeabed(400.0, 0.0, 0.0)))]
    assert np.diff(times).min() * 1e-9 >= wait


def test_grazing_and_edge_dropouts(make_view: Callable[..., BlockView]) -> None:
    # seabed rising to starboard at 40 deg: starboard beams hit it steeply, the port ones graze it
    slope = PlaneSeabed(50.0, 0.0, -math.tan(math.radians(40.0)))
    cfg = {**QUIET, "n_beams": 61, "swath_deg": 120.0, "min_grazing_deg": 15.0, "max_range_m": 1000.0}
    (p, *_) = _pings(make_view, cfg, seabed=slope)
    ang = np.array(p.beam_angle_deg)
    valid = np.array(p.valid)
    inc = np.array(p.incidence_deg)
    # incidence on the plane: the angle between the ray and the plane's normal, by hand
    normal = np.array([0.0, math.sin(math.radians(40.0)), math.cos(math.radians(40.0))])
    dirs = np.stack([np.zeros_like(ang), np.sin(np.radians(ang)), np.cos(np.radians(ang))], axis=1)
    np.testing.assert_allclose(inc[np.isfinite(inc)], np.degrees(np.arccos(np.abs(dirs @ normal)))[np.isfinite(inc)],
                               atol=1e-6)
    assert not valid[(90 - inc) < 15].any() and valid[(90 - inc) > 15.01].all()
    assert not valid[ang < -40].any() and valid[ang > 0].all()
    # edge dropouts: the outermost beams lose edge_dropout_prob of their pings, the inner ones none
    pings = _pings(make_view, {**QUIET, "n_beams": 21, "swath_deg": 120.0, "edge_dropout_prob": 0.4,
                               "edge_dropout_start": 0.8}, seconds=200.0)
    lost = 1.0 - np.mean([p.valid for p in pings], axis=0)
    assert 0.3 < lost[0] < 0.5 and 0.3 < lost[-1] < 0.5
    assert np.all(lost[5:16] == 0.0)


def test_noise_matches_its_configuration_and_the_reported_uncertainty(make_view: Callable[..., BlockView]) -> None:
    cfg = {"n_beams": 128, "swath_deg": 120.0, "range_std_m": 0.05, "range_std_frac": 0.0, "angle_std_deg": 0.2,
           "edge_dropout_prob": 0.0, "min_grazing_deg": 0.0}
    pings = _pings(make_view, cfg, seconds=50.0, seed=3)
    err = np.array([np.array(p.z_m) + p.transducer_depth_m - 50.0 for p in pings])
    unc = np.array([p.uncertainty_ver_m for p in pings])
    z = err / unc
    assert abs(np.nanmean(z)) < 0.05 and 0.9 < np.nanstd(z) < 1.1
    nadir = err[:, 62:66].ravel()
    assert 0.045 < nadir.std() < 0.055


def test_travel_time_integrates_the_water_columns_sound_speed(make_view: Callable[..., BlockView]) -> None:
    water = WaterColumn(np.array([0.0, 100.0]), np.array([15.0, 2.0]), np.array([35.0, 35.0]), 60.0, 5.0)
    (p, *_) = _pings(make_view, {**QUIET, "n_beams": 3, "swath_deg": 90.0, "refraction": "straight"}, depth=0.0,
                     seabed=PlaneSeabed(100.0, 0.0, 0.0), water=water)
    z = np.linspace(0.0, 100.0, 20001)
    slowness = np.trapezoid(1.0 / water.sound_speed(z), z) / 100.0  # the profile's mean slowness
    assert p.two_way_travel_time_s[1] == pytest.approx(2 * 100.0 * slowness, rel=1e-5)
    assert p.two_way_travel_time_s[0] == pytest.approx(2 * 100.0 * math.sqrt(2) * slowness, rel=1e-5)
    assert p.sound_speed_tx_m_s == pytest.approx(float(water.sound_speed(0.0)))
    assert p.svp_depth_m[0] == 0.0 and len(p.svp_sound_speed_m_s) == len(p.svp_depth_m)


def test_config_is_checked_and_the_kind_is_registered() -> None:
    with pytest.raises(ProfileError, match=r"sensor\.spacing"):
        MultibeamConfig.from_dict({"spacing": "random"})
    with pytest.raises(ProfileError, match="n_beams"):
        MultibeamConfig.from_dict({"n_beams": 2000})
    s = build_sensor("multibeam", "mb", {"n_beams": 16}, np.random.default_rng(0))
    assert isinstance(s, MultibeamSensor) and s.config.n_beams == 16


def test_pings_of_several_blocks_in_a_world_concatenate() -> None:
    from sim_core.environment.geodesy import LocalFrame
    from sim_core.vessel import SurfaceVessel
    from sim_core.world import World

    world = World(LocalFrame(47.5, -53.0), seabed=PlaneSeabed(30.0, 0.002, 0.0), block_s=10.0)
    world.add_vehicle(SurfaceVessel("ship", dt_s=1.0))
    world.add_sensor("ship", "multibeam", {"n_beams": 32, "rate_hz": 1.0, "latency_s": 0.5})
    step = world.advance(60.0)
    pings = list(step[("ship", "multibeam")])
    assert len(pings) == 60 and all(p.n_beams == 32 for p in pings)
    assert len({len(p.svp_depth_m) for p in pings}) == 1


class _LinearSound:
    """A water column whose sound speed is exactly c0 + g z (a known answer for ray bending)."""

    def __init__(self, c0: float, g: float) -> None:
        self.c0, self.g = c0, g

    def at(self, depth_m: Any) -> tuple[Any, Any]:
        d = np.asarray(depth_m, dtype=float)
        return np.full(d.shape, 8.0), np.full(d.shape, 35.0)

    def sound_speed(self, depth_m: Any) -> Any:
        return self.c0 + self.g * np.asarray(depth_m, dtype=float)


@pytest.mark.parametrize("seabed_slope", [0.0, 0.1])
def test_rays_bend_as_snells_law_says_in_a_linear_profile(make_view: Callable[..., BlockView],
                                                          seabed_slope: float) -> None:
    # c = 1450 + 0.5 z: rays are circular arcs. From the surface at theta0 to depth z:
    # x = (cos theta0 - cos theta) / (p g), t = ln(c (1 + cos theta0) / (c0 (1 + cos theta))) / g, sin theta = p c
    c0, g = 1450.0, 0.5
    water = _LinearSound(c0, g)
    seabed = PlaneSeabed(100.0, 0.0, seabed_slope)  # deepening to starboard on the second run
    cfg = {**QUIET, "n_beams": 3, "swath_deg": 120.0, "refraction": "snell", "refraction_layers": 400,
           "max_range_m": 1000.0}
    (p, *_) = _pings(make_view, cfg, depth=0.0, seabed=seabed, water=water)
    (q, *_) = _pings(make_view, {**cfg, "refraction": "straight"}, depth=0.0, seabed=seabed, water=water)
    th0 = math.radians(60.0)
    pp = math.sin(th0) / c0
    depth = float(p.z_m[2])  # the starboard beam's sounding depth (transducer at the surface)
    c = c0 + g * depth
    th = math.asin(pp * c)
    x = (math.cos(th0) - math.cos(th)) / (pp * g)
    t = math.log(c * (1 + math.cos(th0)) / (c0 * (1 + math.cos(th)))) / g
    assert p.y_m[2] == pytest.approx(x, abs=0.02)  # 400 layers of 0.3 m: centimetres
    assert p.two_way_travel_time_s[2] == pytest.approx(2 * t, rel=2e-5)
    assert depth == pytest.approx(100.0 + seabed_slope * p.y_m[2], abs=1e-3)  # on the seabed (3 iterations)
    # speed rising with depth bends the rays away from the vertical: further out than the straight ray
    assert p.y_m[2] > q.y_m[2] + 1.0 and p.y_m[0] < q.y_m[0] - 1.0
    assert p.y_m[1] == pytest.approx(0.0, abs=1e-9) and p.z_m[1] == pytest.approx(100.0)
