"""Shared pieces of the record/replay tests: a run context on a settable clock, samples, a cycle state."""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from hil_bridge.run.peer import CycleState, RunContext
from hil_bridge.timing import Mode
from sim_core.environment.geodesy import LocalFrame
from sim_core.samples import AltimeterSample, DvlSample, GpsSample, ImuSample, PressureSample, UsblSample
from sim_core.vehicles.base import ActuatorSetpoints

NS = 1_000_000_000
START = datetime(2026, 7, 1, 12, 0, 0, tzinfo=UTC)


class Clock:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


def context(run_dir: Path, clock: Clock, lines: list[str] | None = None) -> RunContext:
    sink = lines if lines is not None else []
    return RunContext(mode=Mode.MAX, speed=1.0, period_ns=4 * NS, frame=LocalFrame(47.5, -53.0), start_utc=START,
                      t0_ns=0, run_dir=run_dir, seed=1, rig_name="test", sim_clock=clock, log=sink.append)


def samples(t_ns: int) -> list[tuple[str, object]]:
    """One of each sample the recorder maps, at ``t_ns``."""
    utc = int(START.timestamp() * NS) + t_ns
    k = t_ns / NS
    return [
        ("gps", GpsSample(t_ns, utc, 47.5 + 1e-6 * k, -53.0, sigma_lat_m=1.5, sigma_lon_m=1.2, sigma_alt_m=3.0)),
        ("pressure", PressureSample(t_ns, 10.0 + k * 0.01, 9.9 + k * 0.01, temperature_c=4.5)),
        ("altimeter", AltimeterSample(t_ns, 30.0 - 0.01 * k)),
        ("imu", ImuSample(t_ns, 1.0, -20.0, 45.0, 60.0, (0.01, 0.02, 0.03), (0.1, 0.2, -9.8))),
        ("dvl", DvlSample(t_ns, utc, int(k), True, beam_ranges_m=(35.0, 35.1, 34.9, 35.2),
                          bt_vel_ship=(0.01, 0.3, -0.1, 0.0), bt_vel_beam=(0.1, 0.2, 0.3, 0.4), altitude_m=30.0)),
        ("usbl", UsblSample(t_ns, utc, 1, True, 300.0, 45.0, 10.0, (200.0, 200.0, 50.0), (1.0, 2.0, 3.0), 47.5,
                            -53.0, 50.0, 2.0)),
    ]


def state(t_ns: int, pump: float = 100.0) -> CycleState:
    k = t_ns / NS
    eta = np.array([0.3 * k, 0.1 * k, min(40.0, 0.1 * k), 0.0, math.radians(-20.0), math.radians(45.0)])
    nu = np.array([0.3, 0.0, 0.05, 0.0, 0.0, 0.0])
    return CycleState(t_ns=t_ns, vehicle="glider", eta=eta, nu=nu, actuators=np.array([pump, 0.01, 0.0, 0.0, 0.0]),
                      setpoints=ActuatorSetpoints(pump, 0.01, 0.0, 0.0),
                      others={"ship": (np.array([300.0, 200.0, 0.0, 0.0, 0.0, 0.0]), np.zeros(6))})
