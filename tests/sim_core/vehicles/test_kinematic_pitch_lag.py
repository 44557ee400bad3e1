"""The kinematic model's pitch lag (``kinematic.pitch_time_constant_s``, issue 12): the pitch approaches
the map theta = k_b battery + k_p pump + theta_0 as a first-order lag; 0 keeps the instantaneous map."""

from __future__ import annotations

import math

import numpy as np

from sim_core.vehicles import InitialState, Trajectory, build_vehicle, load_vehicle_profile


def _pitch(tau_s: float, n: int = 300) -> tuple[np.ndarray, float]:
    p = load_vehicle_profile("slocum-hybrid").with_params({"kinematic.pitch_time_constant_s": tau_s})
    v = build_vehicle(p, mode="kinematic", initial=InitialState(depth_m=50.0))
    v.impose(pump_cc=-150.0, battery_m=0.01, rudder_rad=0.0)
    out = Trajectory(n)
    v.advance(n, out)
    k = p.kinematic
    target = k.pitch_per_battery_rad_m * 0.01 + k.pitch_per_pump_rad_cc * -150.0 + k.pitch_offset_rad
    return out.eta[:n, 4], target


def test_no_lag_is_the_instantaneous_map() -> None:
    th, target = _pitch(0.0)
    assert np.allclose(th, target)


def test_the_pitch_trails_the_map_by_its_time_constant() -> None:
    th, target = _pitch(10.0)  # 0.2 s steps: sample k is at (k + 1) * 0.2 s
    assert target < -0.2
    t = 0.2 * (np.arange(th.size) + 1)
    assert np.allclose(th, target * (1.0 - np.exp(-t / 10.0)), atol=1e-9)
    k10 = round(10.0 / 0.2) - 1
    assert math.isclose(th[k10] / target, 1.0 - math.exp(-1.0), rel_tol=1e-9)
    assert abs(th[-1] - target) < 0.01 * abs(target)  # settled after 6 time constants
