"""Benchmarks of issue 13: the multibeam's cost in the sensor world, and currents from an ocean model.

Figures (``hil-bridge bench --only mapping``):

* ``rtf_6dof_sensors_multibeam``: the world of ``rtf_6dof_sensors`` (:mod:`.sensors`: one 6-DOF glider
  with the full suite, the vessel with a USBL, 60 s blocks, DEM, currents and tide) with a 256-beam
  multibeam added (the ``glider-mbes-kmall`` profile: up to 1 Hz, fewer pings where the two-way
  travel time says so); ``rtf_6dof_sensors_nomultibeam`` the same run without it, measured beside
  it so the two compare on the same machine load; ``multibeam_pings_per_sim_s``; ``_cpu`` variants
  per second of this process's CPU time (steadier on a shared machine). That world has no water
  column, so the sound speed is uniform and the rays straight; ``rtf_6dof_sensors_multibeam_refracting_cpu``
  adds the shipped temperature/salinity column, and the rays bend (Snell's law, 48 layers).
* ``ocean_current_lookup_us``: wall time of one vehicle's current lookup per block
  (``OceanCurrentSource.profile_near``: the column under the vehicle at the model's 12 levels, two
  fields in time), the vehicle moving 10 m between calls, tiles cached (the NorKyst-800m subset).
* ``rtf_6dof_sensors_ocean``: the suite's glider (GPS, DVL, altimeter, pressure, IMU, dead reckoning)
  and the vessel in the NorKyst-800m water off western Norway, over the model's own seabed ``h``,
  currents per vehicle position and block (null when the shared data folder is absent).
* The same through the run loop on the wire (``hil-bridge run RIG --max-speed``: every stream
  encoded onto its port, the loopback flight computer in its own process; 20 min of the mission with
  --quick, else 2 h; start-up excluded): ``rtf_wire_loopback_multibeam`` (rig ``loopback-multibeam``:
  the multibeam's KMALL datagrams on UDP, written to a ``.kmall`` as ``--capture`` does, the summary's
  map computed) beside ``rtf_wire_loopback`` (rig ``loopback``, run right after on the same load),
  ``multibeam_wire_bytes_per_sim_s``; and ``rtf_wire_norkyst`` (rig ``norkyst``: every vehicle's
  current looked up in the NorKyst-800m file each 4 s block; null without the shared data).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run"]

NORKYST = "data/real/ocean-models/norkyst800-z-2016-01-14/NorKyst-800m_ZDEPTHS_his_00_3Dsubset.nc"


def _timed(world: Any, yoyo: Any, sim_s: float) -> tuple[float, float]:
    """(wall-clock RTF, process-CPU RTF) of ``sim_s`` after a 120 s warm-up."""
    world.advance(120.0, on_block=yoyo)
    t0, c0 = time.perf_counter(), time.process_time()
    world.advance(sim_s, on_block=yoyo)
    return sim_s / (time.perf_counter() - t0), sim_s / (time.process_time() - c0)


def _multibeam(sim_s: float) -> dict[str, Any]:
    from hil_bridge.benchmarks.sensors import build_world
    from hil_bridge.instruments import load_instrument

    cfg = load_instrument("glider-mbes-kmall").sensor_config
    world, yoyo = build_world(60.0)
    world.add_sensor("glider", "multibeam", cfg)
    with_mb, with_cpu = _timed(world, yoyo, sim_s)
    pings = world.advance(600.0, on_block=yoyo)[("glider", "multibeam")]
    world0, yoyo0 = build_world(60.0)
    without, without_cpu = _timed(world0, yoyo0, sim_s)
    # the same with the shipped temperature/salinity column: the rays bend (the world above has none)
    from hil_bridge.paths import PROFILES_DIR
    from sim_core.environment.seawater import WaterColumn

    world1, yoyo1 = build_world(60.0)
    world1.water = WaterColumn.read_csv(PROFILES_DIR / "environments" / "ts_conception_bay.csv")
    world1.add_sensor("glider", "multibeam", cfg)
    _, bent_cpu = _timed(world1, yoyo1, sim_s / 2)
    return {"rtf_6dof_sensors_multibeam": round(with_mb, 1), "rtf_6dof_sensors_nomultibeam": round(without, 1),
            "rtf_6dof_sensors_multibeam_cpu": round(with_cpu, 1),
            "rtf_6dof_sensors_nomultibeam_cpu": round(without_cpu, 1),
            "rtf_6dof_sensors_multibeam_refracting_cpu": round(bent_cpu, 1),
            "multibeam_beams": cfg.n_beams, "multibeam_pings_per_sim_s": round(len(pings) / 600.0, 2)}


def _shared() -> Path:
    import os

    env = os.environ.get("HIL_BRIDGE_SHARED")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "shared"


def _ocean(sim_s: float) -> dict[str, Any]:
    from datetime import UTC, datetime

    from hil_bridge.benchmarks.sensors import SENSOR_RATES_HZ, _YoYo
    from hil_bridge.environment.ocean_model import ocean_model_seabed, open_ocean_model
    from sim_core.environment.geodesy import LocalFrame
    from sim_core.environment.ocean_field import OceanCurrentSource, OceanField
    from sim_core.sensors import DeadReckoningConfig, UsblConfig
    from sim_core.vehicles.glider import InitialState, build_vehicle
    from sim_core.vessel import SurfaceVessel
    from sim_core.world import World

    path = _shared() / NORKYST
    if not path.is_file():
        return {"ocean_current_lookup_us": None, "rtf_6dof_sensors_ocean": None}
    src = open_ocean_model(path)
    field = OceanField(src, time_policy="hold")
    frame = LocalFrame(62.5657, 5.6820)
    start = datetime(2016, 1, 14, tzinfo=UTC)
    t0_ns = int(start.timestamp()) * 10**9
    cs = OceanCurrentSource(field, frame, t0_ns)
    cs.profile_near(0, 0.0, 0.0)  # tiles loaded outside the timing
    n = 2000
    t = time.perf_counter()
    for k in range(n):
        cs.profile_near(k * 10**10 % (7200 * 10**9), 10.0 * (k % 100), 5.0 * (k % 100))
    lookup_us = (time.perf_counter() - t) / n * 1e6
    seabed = ocean_model_seabed(src, frame, spacing_m=200.0, half_size_m=10000.0)
    world = World(frame, start_utc_ns=t0_ns, seabed=seabed, block_s=60.0)
    glider = build_vehicle("slocum-hybrid", mode="6dof", initial=InitialState(depth_m=0.5))
    world.add_vehicle(glider, OceanCurrentSource(field, frame, t0_ns, name="glider"), DeadReckoningConfig(),
                      name="glider")
    for kind, rate in SENSOR_RATES_HZ.items():
        world.add_sensor("glider", kind, {"rate_hz": rate})
    ship = SurfaceVessel("ship", dt_s=1.0, north_m=200.0)
    world.add_vehicle(ship, OceanCurrentSource(field, frame, t0_ns, name="ship"))
    world.add_usbl("ship", {"glider": 1}, UsblConfig(rate_hz=0.1))
    depth = float(seabed.depth(0.0, 0.0))
    rtf, rtf_cpu = _timed(world, _YoYo("glider", min(depth - 20.0, 150.0)), sim_s)
    return {"ocean_current_lookup_us": round(lookup_us, 1), "rtf_6dof_sensors_ocean": round(rtf, 1),
            "rtf_6dof_sensors_ocean_cpu": round(rtf_cpu, 1),
            "ocean_tiles_bytes": field.bytes_in_memory}


def _wire_one(rig: str, duration_s: float, *, capture: bool = False) -> dict[str, Any]:
    import tempfile

    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import run_rig
    from hil_bridge.run.options import RunOptions
    from hil_bridge.timing import Mode

    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        opts = RunOptions(mode=Mode.MAX, duration_s=duration_s, run_dir=Path(tmp) / "run", progress=False,
                          capture_dir=Path(tmp) / "capture" if capture else None, log=lambda s: None)
        return run_rig(load_rig(rig), opts)


def _wire(duration_s: float) -> dict[str, Any]:
    mb = _wire_one("loopback-multibeam", duration_s, capture=True)
    base = _wire_one("loopback", duration_s)
    out: dict[str, Any] = {
        "rtf_wire_loopback_multibeam": mb["rtf"], "rtf_wire_loopback": base["rtf"],
        "multibeam_wire_bytes_per_sim_s": round(mb["streams"]["multibeam"]["bytes"] / mb["sim_seconds"], 1),
        "wire_map_soundings": mb.get("map", {}).get("soundings"),
    }
    if (_shared() / NORKYST).is_file():
        nk = _wire_one("norkyst", duration_s)
        out["rtf_wire_norkyst"] = nk["rtf"]
    else:
        out["rtf_wire_norkyst"] = None
    return out


def run(quick: bool) -> dict[str, Any]:
    sim_s = 1800.0 if quick else 4 * 3600.0
    out = _multibeam(sim_s)
    out.update(_ocean(sim_s))
    out.update(_wire(1200.0 if quick else 7200.0))
    np.random.default_rng(0)  # nothing random here; the worlds seed themselves
    return out
