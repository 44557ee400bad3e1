"""A full suite's samples do not depend on the block size the world advances in (noise switched off).

The closed loop advances in 1-4 s control cycles, batch runs in 60 s blocks: with every noise term
zero the only thing a block boundary could change is scheduling, surfacing state, latency carry-over
or the fast paths for blocks with few or no due instants, so the samples must be identical, field
for field, whatever the block. One documented exception: the pressure sensor's gravity (TEOS-10)
uses the latitude of the block's first row, so its depth may move in the last bits.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import CurrentProfile, PlaneSeabed
from sim_core.samples import PressureSample
from sim_core.sensors import UsblConfig
from sim_core.vehicles.base import ActuatorSetpoints
from sim_core.vehicles.glider import InitialState, build_vehicle
from sim_core.vessel import SurfaceVessel
from sim_core.world import World

QUIET: dict[str, dict[str, Any]] = {
    "gps": {"acquisition_s": 5.0, "horizontal_std_m": 0.0, "vertical_std_m": 0.0, "speed_std_m_s": 0.0,
            "hdop_std": 0.0, "report_submerged": True},
    "dvl": {"rate_hz": 2.0, "range_std_m": 0.0, "velocity_std_m_s": 0.0, "water_velocity_std_m_s": 0.0,
            "latency_s": 0.3},
    "altimeter": {"rate_hz": 1.0, "range_std_m": 0.0},
    "pressure": {"rate_hz": 4.0, "std_dbar": 0.0, "temperature_std_c": 0.0},
}


def world(block_s: float) -> World:
    w = World(LocalFrame(47.5, -53.0), start_utc_ns=1_780_000_000 * 10**9, seabed=PlaneSeabed(45.0, 0.01, 0.0),
              declination=-19.0, block_s=block_s, seed=3)
    glider = build_vehicle("slocum-hybrid", initial=InitialState(depth_m=0.3))
    w.add_vehicle(glider, CurrentProfile.uniform(0.05, -0.1), name="glider")
    for kind, cfg in QUIET.items():
        w.add_sensor("glider", kind, cfg)
    ship = SurfaceVessel("ship", dt_s=1.0, north_m=150.0, east_m=50.0)
    ship.hold_station(150.0, 50.0)
    w.add_vehicle(ship, CurrentProfile.uniform(0.05, -0.1))
    w.add_usbl("ship", {"glider": 1}, UsblConfig(rate_hz=0.25, sigma_base_m=0.0, sigma_range_fraction=0.0))
    return w


def run(block_s: float) -> list[tuple[int, str, str, Any]]:
    w = world(block_s)
    out: list[tuple[int, str, str, Any]] = []
    for k in range(4):  # 30 s at the surface (GPS acquiring, then fixing), then diving
        dive = k >= 1
        w.vehicles["glider"].set_setpoints(
            ActuatorSetpoints(pump_cc=-200.0 if dive else 0.0, battery_m=0.01 if dive else 0.0))
        out += list(w.advance(30.0).samples())
    return out


def key(sample: Any) -> str:
    """repr of a sample (nan fields compare equal, every float to the last bit), minus the pressure depth."""
    if isinstance(sample, PressureSample):
        sample = dataclasses.replace(sample, depth_m=0.0)
    return repr(sample)


@pytest.fixture(scope="module")
def reference() -> list[tuple[int, str, str, Any]]:
    return run(30.0)


@pytest.mark.parametrize("block_s", [1.0, 3.0, 10.0])
def test_samples_do_not_depend_on_the_block_size(reference: list[tuple[int, str, str, Any]], block_s: float) -> None:
    kinds = {s for _, _, s, _ in reference}
    # the scenario exercises every sensor, GPS fixes and USBL fixes (else the test proves little)
    assert kinds == {"gps", "dvl", "altimeter", "pressure", "usbl"}
    assert any(s == "gps" and x.fix_quality == 1 for _, _, s, x in reference)
    assert any(s == "usbl" and x.valid for _, _, s, x in reference)
    got = run(block_s)
    assert len(got) == len(reference)
    for (t, v, s, x), (t0, v0, s0, x0) in zip(got, reference, strict=True):
        assert (t, v, s, key(x)) == (t0, v0, s0, key(x0))
        if s == "pressure":
            # gravity at the block start's latitude: the glider moves < 10 m (1e-4 deg) in a block,
            # g changes by ~1e-9 of itself over that, so depth (< 50 m) by well under a micrometre
            assert abs(x.depth_m - x0.depth_m) < 1e-6
