"""Benchmark of one 6-DOF glider with the full sensor suite in currents and tides over the tiled DEM.

Figures (``hil-bridge bench --only sensors``):

* ``rtf_6dof_sensors``: simulated seconds per wall second of a :class:`~sim_core.world.World` holding
  one 6-DOF glider (GPS 1 Hz at the surface, DVL 2 Hz, altimeter 1 Hz, pressure 2 Hz, IMU 10 Hz, dead
  reckoning 1 Hz) and the surface vessel holding station with a USBL pinging every 10 s, in the
  shipped stratified current plus an M2/S2 harmonic tide, over the shipped DEM
  (``device_profiles/bathymetry``) as a :class:`~sim_core.environment.bathymetry.TiledBathymetry`.
  A yo-yo controller between blocks dives to 20 m above the seabed (at most 150 m) and surfaces for
  ten minutes each cycle. Blocks of ``sensors_block_s`` (60 s: a batch run; a flight computer in the
  loop uses shorter ones). Samples come back as batches (every value computed, the objects built
  when a consumer asks).
* ``rtf_6dof_sensors_cpu``: the same run's simulated seconds per second of this process's CPU time
  (less sensitive to other load on a shared machine than the wall-clock figure).
* ``rtf_6dof_sensors_materialised``: the same with every sample object built in the timed loop.
* ``rtf_6dof_sensors_block10s``: the same as the headline figure in 10 s blocks.
* ``rtf_6dof_sensors_block1s``: the same in 1 s blocks, the closed loop's control cycle (the
  per-block fixed cost of the world and its sensors dominates there), process-CPU time.
* ``sensors_samples_per_sim_s``: samples delivered per simulated second.
"""

from __future__ import annotations

import time
from datetime import UTC, datetime
from typing import Any

import numpy as np

__all__ = ["build_world", "run"]

SENSOR_RATES_HZ = {"gps": 1.0, "dvl": 2.0, "altimeter": 1.0, "pressure": 2.0, "imu": 10.0}
START_UTC = datetime(2026, 6, 1, tzinfo=UTC)


def _profile_name() -> str:
    from sim_core.vehicles.profile import vehicle_profile_names

    names = vehicle_profile_names()
    return "slocum-hybrid" if "slocum-hybrid" in names else names[0]


def _deep_spot(seabed: Any) -> tuple[float, float, float]:
    """A start point (north, east) over 120-180 m of water near the DEM's centre, and its depth."""
    g = np.arange(-8000.0, 8001.0, 500.0)
    n, e = np.meshgrid(g, g, indexing="ij")
    d = np.asarray(seabed.depth_many(n.ravel(), e.ravel()), dtype=float)
    score = np.where(np.isfinite(d), np.abs(d - 150.0) + np.hypot(n.ravel(), e.ravel()) / 1000.0, np.inf)
    k = int(np.argmin(score))
    return float(n.ravel()[k]), float(e.ravel()[k]), float(d[k])


class _YoYo:
    """Dive to ``bottom_m``, climb, ten minutes at the surface, repeat (a flight computer stand-in)."""

    def __init__(self, name: str, bottom_m: float) -> None:
        self.name = name
        self.bottom_m = bottom_m
        self.state = "dive"
        self.since = 0

    def __call__(self, world: Any) -> None:
        from sim_core.vehicles.base import ActuatorSetpoints

        v = world.vehicles[self.name]
        z = float(v.eta[2])
        if self.state == "dive" and z >= self.bottom_m:
            self.state = "climb"
        elif self.state == "climb" and z <= 1.0:
            self.state, self.since = "surface", world.t_ns
        elif self.state == "surface" and world.t_ns - self.since >= 600 * 10**9:
            self.state = "dive"
        dive = self.state == "dive"
        v.set_setpoints(ActuatorSetpoints(pump_cc=-200.0 if dive else 200.0, battery_m=0.01 if dive else -0.01))


def build_world(block_s: float = 60.0, seed: int = 0) -> tuple[Any, _YoYo]:
    """The benchmark's world and its yo-yo controller (also handy for profiling)."""
    from hil_bridge.environment.dem import open_seabed, read_dem
    from hil_bridge.paths import PROFILES_DIR
    from sim_core.environment.currents import CurrentModel, read_current_csv
    from sim_core.environment.geodesy import LocalFrame
    from sim_core.environment.magnetic import DipoleDeclination
    from sim_core.environment.tides import HarmonicTide, TidalConstituent
    from sim_core.sensors import DeadReckoningConfig, UsblConfig
    from sim_core.vehicles.glider import InitialState, build_vehicle
    from sim_core.vessel import SurfaceVessel
    from sim_core.world import World

    dem_path = next(iter(sorted((PROFILES_DIR / "bathymetry").glob("*.nc"))))
    frame = LocalFrame(*read_dem(dem_path).centre)
    seabed = open_seabed(dem_path, frame)
    n0, e0, depth = _deep_spot(seabed)
    tide = HarmonicTide(
        [TidalConstituent.from_components("M2", 0.15, 40.0, 0.08, 130.0),
         TidalConstituent.from_components("S2", 0.05, 70.0, 0.03, 160.0)],
        START_UTC, frame.lat0_deg,
    )
    profile = read_current_csv(PROFILES_DIR / "environments" / "currents_conception_bay.csv")
    world = World(frame, start_utc_ns=int(START_UTC.timestamp()) * 10**9, seabed=seabed,
                  declination=DipoleDeclination(), block_s=block_s, seed=seed)
    glider = build_vehicle(_profile_name(), mode="6dof", initial=InitialState(north_m=n0, east_m=e0, depth_m=0.5))
    world.add_vehicle(glider, CurrentModel(profile, tide=tide), DeadReckoningConfig(), name="glider")
    for kind, rate in SENSOR_RATES_HZ.items():
        world.add_sensor("glider", kind, {"rate_hz": rate})
    ship = SurfaceVessel("ship", dt_s=1.0, north_m=n0 + 200.0, east_m=e0)
    world.add_vehicle(ship, CurrentModel(profile, tide=tide))
    world.add_usbl("ship", {"glider": 1}, UsblConfig(rate_hz=0.1))
    return world, _YoYo("glider", min(depth - 20.0, 150.0))


def _rtf(sim_s: float, block_s: float, materialise: bool) -> tuple[float, float, float]:
    """(wall-clock RTF, process-CPU RTF, samples per simulated second) of one run."""
    world, yoyo = build_world(block_s)
    world.advance(120.0, on_block=yoyo)  # numba kernels loaded, caches warm, outside the timing
    t0, c0 = time.perf_counter(), time.process_time()
    step = world.advance(sim_s, on_block=yoyo)
    if materialise:
        for b in step.batches.values():
            b.materialise()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return sim_s / wall, sim_s / cpu, step.count() / sim_s


def run(quick: bool) -> dict[str, Any]:
    sim_s = 1800.0 if quick else 4 * 3600.0
    reps = 1 if quick else 3
    rtf, rtf_cpu, per_s = max(_rtf(sim_s, 60.0, False) for _ in range(reps))
    rtf_mat = max(_rtf(sim_s, 60.0, True)[0] for _ in range(reps))
    rtf_10 = max(_rtf(sim_s / 2, 10.0, False)[0] for _ in range(reps))
    rtf_1 = max(_rtf(sim_s / 8, 1.0, False)[1] for _ in range(reps))
    return {
        "rtf_6dof_sensors": round(rtf, 1),
        "rtf_6dof_sensors_cpu": round(rtf_cpu, 1),
        "rtf_6dof_sensors_materialised": round(rtf_mat, 1),
        "rtf_6dof_sensors_block10s": round(rtf_10, 1),
        "rtf_6dof_sensors_block1s": round(rtf_1, 1),
        "sensors_block_s": 60.0,
        "sensors_samples_per_sim_s": round(per_s, 2),
    }
