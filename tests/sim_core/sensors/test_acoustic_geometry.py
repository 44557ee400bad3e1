"""Altimeter and DVL against analytic geometry; DVL velocities in every frame against the truth."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sim_core.fields import FlatSeabed, PlaneSeabed, SeabedGrid
from sim_core.sensors.altimeter import AltimeterConfig, AltimeterSensor
from sim_core.sensors.base import rotation_body_to_ned
from sim_core.sensors.dvl import DvlConfig, DvlSensor
from sim_core.sensors.raycast import raycast_many

EXACT: dict[str, Any] = dict(range_std_m=0.0, resolution_m=0.0)
DVL_EXACT: dict[str, Any] = dict(range_std_m=0.0, range_resolution_m=0.0, velocity_std_m_s=0.0,
                                 velocity_resolution_m_s=0.0, water_velocity_std_m_s=0.0)


class GridOnlySeabed:
    """A seabed that only offers depth and local_grid, to force the grid-marching ray-cast."""

    def __init__(self, plane: PlaneSeabed) -> None:
        self.plane = plane

    def depth(self, north_m: float, east_m: float) -> float:
        return self.plane.depth(north_m, east_m)

    def raycast(self, origin_ned_m: Any, direction_ned: Any, max_range_m: float) -> float:
        raise AssertionError("the batched path must not fall back to scalar ray-casts")

    def local_grid(self, north_m: float, east_m: float, half_size_m: float) -> SeabedGrid:
        # a fine grid (5 m) rather than the plane's own 2x2, so the march really crosses cells
        n = np.arange(north_m - half_size_m, north_m + half_size_m + 5.0, 5.0)
        e = np.arange(east_m - half_size_m, east_m + half_size_m + 5.0, 5.0)
        z = self.plane.depth0_m + self.plane.slope_north * n[:, None] + self.plane.slope_east * e[None, :]
        return SeabedGrid(float(n[0]), float(e[0]), 5.0, 5.0, z)


def plane_range(plane: PlaneSeabed, o: np.ndarray, u: np.ndarray) -> float:
    """Solve o_z + r u_z = d0 + sn (o_n + r u_n) + se (o_e + r u_e) for r (the plane written out by hand)."""
    num = plane.depth0_m + plane.slope_north * o[0] + plane.slope_east * o[1] - o[2]
    return num / (u[2] - plane.slope_north * u[0] - plane.slope_east * u[1])


def one_sample(sensor: Any, view: Any) -> Any:
    sensor.start(0)
    batch = sensor.sample_block(view)
    assert len(batch) >= 1
    return batch[0]


@pytest.mark.parametrize("pitch_deg", [0.0, -26.0, 15.0])
@pytest.mark.parametrize("tilt_deg", [0.0, 26.0])
def test_altimeter_slant_range_flat_seabed(make_view: Any, pitch_deg: float, tilt_deg: float) -> None:
    # the beam's angle from the vertical is pitch + tilt in the x-z plane: range = altitude / cos
    alt = AltimeterSensor("alt", AltimeterConfig(tilt_deg=tilt_deg, max_range_m=100.0, **EXACT),
                          np.random.default_rng(0))
    view = make_view([0.0], [5.0, -3.0, 12.0, 0.0, math.radians(pitch_deg), 0.7], seabed=FlatSeabed(42.0))
    s = one_sample(alt, view)
    expected = 30.0 / math.cos(math.radians(pitch_deg + tilt_deg))
    assert s.valid
    assert s.range_m == pytest.approx(expected, abs=1e-9)
    assert s.transducer_depth_m == 12.0


def test_altimeter_inclined_plane_and_grid_path_agree(make_view: Any) -> None:
    plane = PlaneSeabed(60.0, slope_north=0.12, slope_east=-0.07)
    att = np.array([math.radians(4.0), math.radians(-22.0), math.radians(130.0)])
    o = np.array([40.0, -25.0, 18.0])
    cfg = AltimeterConfig(tilt_deg=10.0, max_range_m=200.0, **EXACT)
    u = rotation_body_to_ned(att[None, :])[0] @ cfg.beam_body
    expected = plane_range(plane, o, u)
    for seabed, tol in ((plane, 1e-9), (GridOnlySeabed(plane), 1e-6)):
        alt = AltimeterSensor("alt", cfg, np.random.default_rng(0))
        s = one_sample(alt, make_view([0.0], [*o, *att], seabed=seabed))
        # the grid of a plane is bilinear-exact, so only the bisection's float error remains
        assert s.range_m == pytest.approx(expected, abs=tol)


def test_altimeter_min_and_max_range(make_view: Any) -> None:
    cfg = AltimeterConfig(min_range_m=1.0, max_range_m=20.0, **EXACT)
    # altitudes 0.5 (under min), 10 (valid), 25 (beyond max)
    view = make_view([0.0, 1.0, 2.0], [[0, 0, 29.5, 0, 0, 0], [0, 0, 20.0, 0, 0, 0], [0, 0, 5.0, 0, 0, 0]],
                     seabed=FlatSeabed(30.0))
    alt = AltimeterSensor("alt", cfg, np.random.default_rng(0))
    alt.start(0)
    got = list(alt.sample_block(view))
    assert [s.valid for s in got] == [False, True, False]
    assert math.isnan(got[0].range_m) and math.isnan(got[2].range_m)
    assert got[1].range_m == pytest.approx(10.0)


def test_raycast_many_misses_are_nan() -> None:
    plane = FlatSeabed(10.0)
    o = np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 5.0], [0.0, 0.0, 12.0]])
    d = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])  # hit, looking up, under the seabed
    r = raycast_many(plane, o, d, 50.0)
    assert r[0] == pytest.approx(5.0) and np.isnan(r[1]) and np.isnan(r[2])
    r = raycast_many(GridOnlySeabed(plane), o, d, 50.0)
    assert r[0] == pytest.approx(5.0) and np.isnan(r[1]) and np.isnan(r[2])


@pytest.mark.parametrize("pitch_deg", [0.0, -20.0, 11.0])
def test_dvl_beam_ranges_pitched_over_flat_seabed(make_view: Any, pitch_deg: float) -> None:
    # default mounting: beam 3 forward, 4 aft, 1 port, 2 starboard; beam angle a = 30 deg
    a, th, h = math.radians(30.0), math.radians(pitch_deg), 40.0
    dvl = DvlSensor("dvl", DvlConfig(**DVL_EXACT), np.random.default_rng(0))
    s = one_sample(dvl, make_view([0.0], [0, 0, 10.0, 0, th, 1.0], seabed=FlatSeabed(50.0)))
    expected = (h / (math.cos(a) * math.cos(th)), h / (math.cos(a) * math.cos(th)), h / math.cos(a + th),
                h / math.cos(a - th))
    assert s.bottom_valid
    np.testing.assert_allclose(s.beam_ranges_m, expected, atol=1e-9)
    assert s.altitude_m == pytest.approx(h, abs=1e-9)


def test_dvl_beam_ranges_inclined_plane_rolled_vehicle(make_view: Any) -> None:
    plane = PlaneSeabed(70.0, slope_north=-0.08, slope_east=0.15)
    att = np.array([math.radians(8.0), math.radians(-24.0), math.radians(-60.0)])
    o = np.array([-30.0, 12.0, 25.0])
    cfg = DvlConfig(mount_pitch_deg=10.0, forward_beam=1, max_range_m=150.0, **DVL_EXACT)
    dvl = DvlSensor("dvl", cfg, np.random.default_rng(0))
    dirs = dvl.beam_directions_ned(att[None, :])[0]
    expected = [plane_range(plane, o, u) for u in dirs]
    for seabed, tol in ((plane, 1e-9), (GridOnlySeabed(plane), 1e-6)):
        dvl = DvlSensor("dvl", cfg, np.random.default_rng(0))
        s = one_sample(dvl, make_view([0.0], [*o, *att], seabed=seabed))
        np.testing.assert_allclose(s.beam_ranges_m, expected, atol=tol)
    # every beam leaves the face at the beam angle from the head's axis: check the geometry itself
    axis = rotation_body_to_ned(att[None, :])[0] @ cfg.body_from_instrument() @ np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(dirs @ axis, math.cos(math.radians(30.0)), atol=1e-12)


def test_dvl_out_of_range_is_not_bottom_locked(make_view: Any) -> None:
    dvl = DvlSensor("dvl", DvlConfig(max_range_m=30.0, **DVL_EXACT), np.random.default_rng(0))
    s = one_sample(dvl, make_view([0.0], [0, 0, 10.0, 0, 0, 0], nu=[0.3, 0, 0.1, 0, 0, 0], seabed=FlatSeabed(200.0)))
    assert not s.bottom_valid
    assert all(math.isnan(x) for x in s.bt_vel_earth)
    assert s.water_valid  # water track takes over ("fallback")


ATT = np.array([math.radians(5.0), math.radians(-25.0), math.radians(210.0)])
NU = np.array([0.35, 0.02, 0.06, 0.0, 0.0, 0.0])
CURRENT = np.array([0.2, -0.15, 0.01])


def _truth_frames(v_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ship (stbd, fwd, up) and earth (E, N, U) of a body velocity, written out by hand."""
    ship = np.array([v_body[1], v_body[0], -v_body[2]])
    ned = rotation_body_to_ned(ATT[None, :])[0] @ v_body
    return ship, np.array([ned[1], ned[0], -ned[2]])


@pytest.mark.parametrize(("forward_beam", "inst_of_ship"), [
    (3, lambda s: s),                                # X stbd, Y fwd
    (1, lambda s: np.array([-s[1], s[0], s[2]])),    # X aft, Y stbd
    (2, lambda s: np.array([s[1], -s[0], s[2]])),    # X fwd, Y port
    (4, lambda s: np.array([-s[0], -s[1], s[2]])),   # X port, Y aft
])
def test_dvl_bottom_track_every_frame(make_view: Any, forward_beam: int, inst_of_ship: Any) -> None:
    dvl = DvlSensor("dvl", DvlConfig(forward_beam=forward_beam, **DVL_EXACT), np.random.default_rng(0))
    s = one_sample(dvl, make_view([0.0], [0, 0, 20.0, *ATT], nu=NU, current=CURRENT, seabed=FlatSeabed(60.0)))
    ship, earth = _truth_frames(NU[:3])
    assert s.bottom_valid and not s.water_valid
    np.testing.assert_allclose(s.bt_vel_ship[:3], ship, atol=1e-12)
    np.testing.assert_allclose(s.bt_vel_earth[:3], earth, atol=1e-12)
    np.testing.assert_allclose(s.bt_vel_instrument[:3], inst_of_ship(ship), atol=1e-12)
    assert abs(s.bt_vel_instrument[3]) < 1e-12  # error velocity of perfect beams
    # the beam velocities invert back through RDI's transform
    a = math.radians(30.0)
    b = s.bt_vel_beam
    assert (b[0] - b[1]) / (2 * math.sin(a)) == pytest.approx(s.bt_vel_instrument[0], abs=1e-12)
    assert (b[3] - b[2]) / (2 * math.sin(a)) == pytest.approx(s.bt_vel_instrument[1], abs=1e-12)


def test_dvl_water_track_is_velocity_through_the_water(make_view: Any) -> None:
    dvl = DvlSensor("dvl", DvlConfig(water_track="always", **DVL_EXACT), np.random.default_rng(0))
    s = one_sample(dvl, make_view([0.0], [0, 0, 20.0, *ATT], nu=NU, current=CURRENT, seabed=FlatSeabed(60.0)))
    r = rotation_body_to_ned(ATT[None, :])[0]
    ship, earth = _truth_frames(NU[:3] - r.T @ CURRENT)
    assert s.water_valid and s.bottom_valid
    np.testing.assert_allclose(s.wt_vel_ship[:3], ship, atol=1e-12)
    np.testing.assert_allclose(s.wt_vel_earth[:3], earth, atol=1e-12)


def test_dvl_noise_shows_in_error_velocity_and_distance_made_good(make_view: Any) -> None:
    t = np.arange(0.0, 600.0, 0.5)
    v_ned = np.array([0.3, 0.1, 0.0])
    eta = np.zeros((t.size, 6))
    eta[:, 0], eta[:, 1], eta[:, 2] = v_ned[0] * t, v_ned[1] * t, 20.0
    cfg = DvlConfig(velocity_std_m_s=0.005, velocity_resolution_m_s=0.0)
    dvl = DvlSensor("dvl", cfg, np.random.default_rng(3))
    dvl.start(0)
    got = list(dvl.sample_block(make_view(t, eta, nu=[*v_ned, 0, 0, 0], seabed=FlatSeabed(50.0))))
    err = np.array([s.bt_vel_instrument[3] for s in got])
    # error velocity of independent beam noise sigma: std = sigma * 4 / (2 sqrt2 sin a) / 2 = sigma / (sqrt2 sin a)
    # per RDI's d = 1 / (2 sqrt2 sin a) over 4 beams: std = d * 2 sigma = sigma / (sqrt2 sin a) = 1.414 sigma
    assert np.std(err) == pytest.approx(0.005 / (math.sqrt(2) * 0.5), rel=0.1)
    # distance made good after 600 s: (E, N) = (0.1, 0.3) * 599.5 within the random walk of the noise
    de, dn, _ = got[-1].distance_made_good_earth_m
    assert de == pytest.approx(0.1 * 599.5, abs=1.0) and dn == pytest.approx(0.3 * 599.5, abs=1.0)
    assert [s.ensemble for s in got[:3]] == [1, 2, 3]
    assert got[-1].time_since_bottom_s == 0.0
