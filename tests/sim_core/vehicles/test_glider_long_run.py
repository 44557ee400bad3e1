"""30 simulated days of 6-DOF flight: yo-yos, surfacings, heading changes, a sheared current, a seabed.

A flight-computer-like loop in 60 s blocks drives the rate-limited actuators (spec rates); every
block's rows are checked: no NaN, every state bounded. About 13 million RK4 steps: the longest
test of the folder (about 30 s of CPU; marked slow, CI runs it), kept because the published 6-DOF
was only stable in 3-DOF, and a slow instability shows only over days.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.fields import CurrentProfile, FlatSeabed
from sim_core.vehicles import ActuatorSetpoints, InitialState, Trajectory, build_vehicle

DAYS = 30
BLOCK_S = 60.0


@pytest.mark.slow
def test_thirty_days_of_dives_climbs_and_turns_stay_bounded() -> None:
    veh = build_vehicle("slocum-hybrid", initial=InitialState(depth_m=1.0))
    shear = CurrentProfile(
        np.array([0.0, 50.0, 150.0]), np.array([0.25, 0.1, -0.05]), np.array([0.0, 0.1, 0.05]), np.zeros(3)
    )
    veh.set_environment(shear, FlatSeabed(180.0).local_grid(0.0, 0.0, 1e6))
    n = round(BLOCK_S / veh.dt_s)
    out = Trajectory(n)
    diving = True
    lo = np.full(6, np.inf)
    hi = np.full(6, -np.inf)
    max_speed = 0.0
    max_rate = 0.0
    for k in range(round(DAYS * 86400 / BLOCK_S)):
        hour = (k * BLOCK_S / 3600.0) % 6.0
        depth = veh.eta[2]
        if hour > 5.8:  # surface for 12 min every 6 h (GPS fix)
            sp = ActuatorSetpoints(pump_cc=233.0, battery_m=-0.0254)
        else:
            if diving and depth > 150.0:
                diving = False
            elif not diving and depth < 10.0:
                diving = True
            rudder = 0.2 * math.sin(k / 97.0)  # slow heading changes both ways
            sp = ActuatorSetpoints(
                pump_cc=-200.0 if diving else 200.0,
                battery_m=0.012 if diving else -0.012,
                rudder_rad=rudder,
                thruster=0.6 if k % 50 < 5 else 0.0,  # short thruster bursts
            )
        veh.set_setpoints(sp)
        out.length = 0
        veh.advance(n, out)
        assert np.isfinite(out.eta).all() and np.isfinite(out.nu).all(), f"non-finite in block {k}"
        lo = np.minimum(lo, out.eta.min(axis=0))
        hi = np.maximum(hi, out.eta.max(axis=0))
        max_speed = max(max_speed, float(np.max(np.linalg.norm(out.nu[:, :3], axis=1))))
        max_rate = max(max_rate, float(np.max(np.abs(out.nu[:, 3:]))))
    # Bounds a glider must keep: never above the water by more than its radius, never through the
    # 180 m seabed; speed over ground under 1.5 m/s (0.35 m/s glide + 0.35 m/s current + thruster
    # bursts near 1 m/s); roll within 45 deg and pitch within 60 deg (yo-yo pitch is ~25-35 deg);
    # body rates under 0.5 rad/s (a glider turns at a few deg/s).
    assert lo[2] > -0.11 and hi[2] <= 180.0
    assert max_speed < 1.5
    assert np.max(np.abs([lo[3], hi[3]])) < math.radians(45.0)
    assert np.max(np.abs([lo[4], hi[4]])) < math.radians(60.0)
    assert np.max(np.abs([lo[5], hi[5]])) <= math.pi
    assert max_rate < 0.5
    # and it really flew: it reached the yo-yo bottom and the surface, and travelled
    assert hi[2] > 150.0 and lo[2] < 1.0
    assert veh.t_ns == DAYS * 86400 * 10**9
