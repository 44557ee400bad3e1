"""USBL error statistics and acoustic-path gating; dead reckoning against the truth with and without current."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sim_core.fields import FlatSeabed, PlaneSeabed
from sim_core.sensors.dead_reckoning import DeadReckoner, DeadReckoningConfig
from sim_core.sensors.gps import GpsFixes
from sim_core.sensors.usbl import UsblConfig, UsblSensor

N_PINGS = 3000


def usbl_fixes(make_view: Any, glider_eta: Any, cfg: UsblConfig, seabed: Any = None, n: int = N_PINGS) -> list[Any]:
    t = np.arange(n) * 10.0
    vessel = make_view(t, [0.0, 0.0, 0.0, 0.0, 0.0, math.radians(30.0)], seabed=seabed)
    glider = make_view(t, glider_eta)
    vessel.vehicle = "vessel"
    vessel.others = {"glider": glider}
    usbl = UsblSensor("usbl", cfg, np.random.default_rng(11), targets={"glider": 3})
    usbl.start(0)
    return list(usbl.sample_block(vessel))


def test_usbl_error_statistics_as_configured(make_view: Any) -> None:
    cfg = UsblConfig(sigma_base_m=0.2, sigma_range_fraction=0.01, draft_m=2.0)
    target = np.array([300.0, 400.0, 102.0])
    got = usbl_fixes(make_view, [*target, 0, 0, 0], cfg)
    assert len(got) == N_PINGS and all(s.valid and s.target_id == 3 for s in got)
    rel_true = target - np.array([0.0, 0.0, 2.0])
    slant = float(np.linalg.norm(rel_true))
    sigma = 0.2 + 0.01 * slant
    assert got[0].accuracy_m == pytest.approx(sigma)
    err = np.array([s.relative_ned_m for s in got]) - rel_true
    # mean ~0: |mean| under 4 standard errors; std within 10 % (its own 1-sigma scatter is 1.3 % for 3000)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / math.sqrt(N_PINGS))
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.1)
    # slant, bearing, elevation and depth are the same noisy fix seen differently
    s = got[0]
    rn, re, rd = s.relative_ned_m
    assert s.slant_range_m == pytest.approx(math.sqrt(rn * rn + re * re + rd * rd))
    assert s.bearing_deg == pytest.approx(math.degrees(math.atan2(re, rn)) % 360.0)
    assert s.elevation_deg == pytest.approx(math.degrees(math.atan2(rd, math.hypot(rn, re))))
    assert s.depth_m == pytest.approx(2.0 + rd)
    # the vessel frame: heading 30 deg, so x = rn cos30 + re sin30
    assert s.relative_xyz_m[0] == pytest.approx(rn * math.cos(math.radians(30)) + re * math.sin(math.radians(30)))
    # two-way travel time before delivery
    assert s.propagation_time_s == pytest.approx(s.slant_range_m / 1500.0)


def test_usbl_lat_lon_matches_the_glider(make_view: Any) -> None:
    cfg = UsblConfig(sigma_base_m=0.0, sigma_range_fraction=0.0)
    got = usbl_fixes(make_view, [250.0, -120.0, 50.0, 0, 0, 0], cfg, n=3)
    frame = make_view([0.0], [0] * 6).frame
    lat, lon, _ = frame.to_geodetic(250.0, -120.0, 0.0)
    assert got[0].lat_deg == pytest.approx(float(lat), abs=1e-9)
    assert got[0].lon_deg == pytest.approx(float(lon), abs=1e-9)
    assert got[0].depth_m == pytest.approx(50.0)


@pytest.mark.parametrize(("glider_eta", "cfg", "seabed", "why"), [
    ([3000.0, 3000.0, 50.0, 0, 0, 0], UsblConfig(max_range_m=4000.0), None, "beyond max range"),
    ([100.0, 0.0, 0.2, 0, 0, 0], UsblConfig(), None, "target at the surface"),
    # the seabed rises from 100 m under the vessel to 20 m at 500 m north: a glider at 60 m beyond it is shadowed
    ([800.0, 0.0, 60.0, 0, 0, 0], UsblConfig(), PlaneSeabed(100.0, slope_north=-0.16), "path through the seabed"),
])
def test_usbl_no_fix_without_an_acoustic_path(make_view: Any, glider_eta: Any, cfg: UsblConfig, seabed: Any,
                                               why: str) -> None:
    assert usbl_fixes(make_view, glider_eta, cfg, seabed, n=5) == [], why
    lost = usbl_fixes(make_view, glider_eta, UsblConfig(**{**_fields(cfg), "report_lost": True}), seabed, n=5)
    assert len(lost) == 5 and not any(s.valid for s in lost), why


def test_usbl_fix_over_a_flat_seabed(make_view: Any) -> None:
    assert len(usbl_fixes(make_view, [800.0, 0.0, 60.0, 0, 0, 0], UsblConfig(), FlatSeabed(100.0), n=5)) == 5


def _fields(cfg: UsblConfig) -> dict[str, Any]:
    return {k: getattr(cfg, k) for k in cfg.__dataclass_fields__}


def yoyo(current_ne: tuple[float, float], hours: float = 2.0, dt: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A glider flying at 0.3 m/s through the water on a 60 deg heading, pitch +-26 deg, attack 3 deg, 0-100 m.

    The flight path is 29 deg from the horizontal (steeper than the pitch by the attack angle), so
    its vertical speed is 0.3 tan 29 deg; over ground it also drifts with the current.
    """
    t = np.arange(0.0, hours * 3600.0, dt)
    u_h = 0.3
    w = u_h * math.tan(math.radians(29.0))
    period = 2 * 100.0 / w
    phase = np.mod(t, period)
    depth = np.where(phase < period / 2, w * phase, 100.0 - w * (phase - period / 2))
    diving = phase < period / 2
    psi = math.radians(60.0)
    eta = np.zeros((t.size, 6))
    eta[:, 0] = (u_h * math.cos(psi) + current_ne[0]) * t
    eta[:, 1] = (u_h * math.sin(psi) + current_ne[1]) * t
    eta[:, 2] = depth
    eta[:, 4] = np.where(diving, -math.radians(26.0), math.radians(26.0))
    eta[:, 5] = psi
    return t, eta


def dr_error(make_view: Any, current_ne: tuple[float, float]) -> np.ndarray:
    t, eta = yoyo(current_ne)
    dr = DeadReckoner("dr", DeadReckoningConfig(attack_angle_deg=3.0))
    dr.start(0, 0.0, 0.0, 0.0)
    empty = GpsFixes(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
    got = list(dr.update(make_view(t, eta), empty))
    return np.array([s.error_m for s in got])


def test_dead_reckoning_small_without_current_growing_with_it(make_view: Any) -> None:
    still = dr_error(make_view, (0.0, 0.0))
    # without current only the bottom and top turns (one 1 s update each) mislead it: ~0.3 m per turn,
    # 16 turns in 2 h
    assert still.max() < 5.0
    drift = dr_error(make_view, (0.1, -0.05))
    # the current it cannot see: error = |current| * t (0.112 m/s over 2 h = 805 m)
    c = math.hypot(0.1, -0.05)
    assert drift[-1] == pytest.approx(c * 7199.0, rel=0.02)
    assert drift[len(drift) // 2] < drift[-1]


def test_dead_reckoning_resets_at_gps_fixes(make_view: Any) -> None:
    t, eta = yoyo((0.1, 0.0), hours=1.0)
    dr = DeadReckoner("dr", DeadReckoningConfig())
    dr.start(0, 0.0, 0.0, 0.0)
    # one fix at 1800 s with the true position: the error restarts from zero there
    k = int(np.searchsorted(t, 1800.0))
    fixes = GpsFixes(np.array([1_800_000_000_000]), np.array([eta[k, 0]]), np.array([eta[k, 1]]))
    got = list(dr.update(make_view(t, eta), fixes))
    err = {round(s.t_ns / 1e9): s.error_m for s in got}
    assert err[1799] == pytest.approx(0.1 * 1799, rel=0.05)
    assert err[1800] < 1.0
    assert err[3599] == pytest.approx(0.1 * 1799, rel=0.05)
