"""A Slocum mission flown against the sim_core glider directly: no ports, no run loop.

For tests and the flight-record comparison (``tools/slocum_compare.py``): the vehicle
(:func:`~sim_core.vehicles.build_vehicle`) is stepped one control cycle at a time; a minimal sensor
model reads it (depth, pitch, heading exactly; altitude from the seabed within the altimeter's range;
one GPS fix per cycle while the antenna is out of the water), the interpreter answers with setpoints.
What the real sensors add (noise, rates, latency) is the instrument models' business in a full run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hil_bridge.slocum.interpreter import Inputs, Interpreter, SlocumConfig
from hil_bridge.slocum.mission import Mission
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import CurrentProfile, FlatSeabed, Seabed
from sim_core.vehicles import InitialState, Trajectory, build_vehicle

__all__ = ["Flight", "fly"]


@dataclass
class Flight:
    """What a harness flight recorded, one row per control cycle (t s, depth m, pitch rad, heading rad,
    lat/lon deg, pump cc and battery m achieved, fin rad achieved, roll rad)."""

    interpreter: Interpreter
    t_s: npt.NDArray[np.float64]
    depth_m: npt.NDArray[np.float64]
    pitch_rad: npt.NDArray[np.float64]
    heading_rad: npt.NDArray[np.float64]
    lat_deg: npt.NDArray[np.float64]
    lon_deg: npt.NDArray[np.float64]
    actuators: npt.NDArray[np.float64]
    ended: str | None
    roll_rad: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    wpt_latlon: list[tuple[float, float]] = field(default_factory=list)


def fly(
    mission: Mission,
    *,
    lat_deg: float,
    lon_deg: float,
    duration_s: float,
    heading_deg: float = 0.0,
    water_depth_m: float = 1000.0,
    seabed: Seabed | None = None,
    current_ne: tuple[float, float] = (0.0, 0.0),
    config: SlocumConfig | None = None,
    overrides: dict[str, float] | None = None,
    vehicle: str | Path = "slocum-g2",
    model: str = "6dof",
    dt_s: float = 0.2,
    altimeter_range_m: float = 60.0,
    start_utc_s: float = 0.0,
    presets: dict[str, float] | None = None,
    timer_origin_s: float | None = None,
) -> Flight:
    """Fly ``mission`` from the surface at (lat, lon) for up to ``duration_s`` or until it ends, over
    ``seabed`` (local NED about the start) or a flat one at ``water_depth_m``."""
    cfg = config or SlocumConfig()
    frame = LocalFrame(lat_deg, lon_deg)
    veh = build_vehicle(str(vehicle), mode=model, dt_s=dt_s,  # type: ignore[arg-type]
                        initial=InitialState(depth_m=0.3, heading_rad=math.radians(heading_deg)))
    if seabed is None:
        seabed = FlatSeabed(water_depth_m)
    veh.set_environment(CurrentProfile.uniform(*current_ne), seabed.local_grid(0.0, 0.0, 50_000.0))
    fc = Interpreter(None, lat0_deg=lat_deg, lon0_deg=lon_deg, config=cfg, overrides=overrides or {},
                     start_utc_s=start_utc_s)
    for name, value in (presets or {}).items():
        fc.vars.set(name, value)
    fc.timer_origin_s = timer_origin_s
    fc.start_mission(mission)
    steps = round(cfg.cycle_s / dt_s)
    n = int(duration_s / cfg.cycle_s) + 1
    rows = np.full((n, 10), np.nan)
    out = Trajectory(steps)
    k = 0
    for k in range(n):
        eta = veh.eta
        depth = float(eta[2])
        lat, lon, _ = frame.geodetic_of(float(eta[0]), float(eta[1]))
        alt = seabed.depth(float(eta[0]), float(eta[1])) - depth
        inp = Inputs(
            t_s=k * cfg.cycle_s, depth_m=depth, pitch_rad=float(eta[4]), heading_rad=float(eta[5]),
            roll_rad=float(eta[3]), altitude_m=alt if alt <= altimeter_range_m else math.nan,
            gps=(lat, lon) if depth < 0.5 else None,
        )
        sp = fc.cycle(inp)
        act = veh.actuators
        rows[k] = (inp.t_s, depth, eta[4], eta[5], lat, lon, act[0], act[1], act[2], eta[3])
        if fc.ended is not None:
            break
        veh.set_setpoints(sp)
        out.length = 0
        veh.advance(steps, out)
    rows = rows[: k + 1]
    return Flight(fc, rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6:9],
                  fc.ended, rows[:, 9])
