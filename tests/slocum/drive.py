"""Drives a peer's hooks the way the run loop will (peer contract), against the 6-DOF glider directly:
per control cycle, samples from the vehicle (pressure, IMU attitude, GPS at the surface, altimeter) ->
on_samples -> service -> on_cycle -> setpoints to the vehicle. A stand-in for hil_bridge/run/loop.py,
which is not in this worktree yet; the ports the peer opens are real (ptys)."""

from __future__ import annotations

import math
import select
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from hil_bridge.run.peer import CycleState, Delivered, FlightComputer, RunContext
from hil_bridge.timing import Mode
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import CurrentProfile, FlatSeabed
from sim_core.samples import AltimeterSample, GpsSample, ImuSample, PressureSample
from sim_core.vehicles import InitialState, Trajectory, build_vehicle

NS = 1_000_000_000


class Driver:
    def __init__(self, peer: FlightComputer, run_dir: Path, *, lat: float, lon: float, water_depth_m: float = 60.0,
                 period_s: float = 4.0, vehicle: str = "slocum-g2") -> None:
        self.peer = peer
        self.frame = LocalFrame(lat, lon)
        self.t_ns = 0
        self.period_ns = int(period_s * NS)
        self.water = water_depth_m
        self.ctx = RunContext(mode=Mode.LOCKSTEP, speed=1.0, period_ns=self.period_ns, frame=self.frame,
                              start_utc=datetime(2026, 6, 1, 12, 0, tzinfo=UTC), t0_ns=0, run_dir=run_dir, seed=1,
                              rig_name="test", sim_clock=lambda: self.t_ns)
        self.veh = build_vehicle(vehicle, mode="6dof", initial=InitialState(depth_m=0.3))
        seabed = FlatSeabed(water_depth_m)
        self.veh.set_environment(CurrentProfile.still(), seabed.local_grid(0.0, 0.0, 20_000.0))
        self.steps = round(period_s / self.veh.dt_s)
        self.out = Trajectory(self.steps)
        self.depth: list[float] = []
        self.heading: list[float] = []
        self.pos: list[tuple[float, float]] = []
        peer.open(self.ctx)

    def samples(self) -> list[Delivered]:
        eta = self.veh.eta
        n, e, d = (float(x) for x in eta[:3])
        t = self.t_ns
        items = [
            Delivered(t, "glider", "pressure", PressureSample(t, d * 1.0197 + 0.0, d)),
            Delivered(t, "glider", "imu", ImuSample(t, math.degrees(eta[3]), math.degrees(eta[4]),
                                                    math.degrees(eta[5]) % 360, math.degrees(eta[5]) % 360,
                                                    (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))),
            Delivered(t, "glider", "altimeter", AltimeterSample(t, self.water - d, valid=self.water - d < 50)),
        ]
        if d < 0.4:
            lat, lon, _ = self.frame.geodetic_of(n, e)
            items.append(Delivered(t, "glider", "gps", GpsSample(t, t, lat, lon)))
        return items

    def service(self, wait_s: float = 0.0) -> None:
        fds = self.peer.waitables()
        if wait_s > 0 and fds:
            select.select(fds, [], [], wait_s)
        self.peer.service(self.t_ns)

    def cycle(self, wait_s: float = 0.0) -> None:
        """One control cycle; ``wait_s`` lets the other side of the ports answer first (not a timing test)."""
        self.peer.on_samples(self.t_ns, self.samples())
        self.service(wait_s)
        eta, nu = self.veh.eta, self.veh.nu
        self.peer.on_cycle(self.t_ns, CycleState(self.t_ns, "glider", eta, nu, self.veh.actuators, self.peer.setpoints))
        self.service()
        while self.peer.holds(self.t_ns) is not None:  # flow: wait for the port's reader, as the loop does
            self.service(0.05)
        self.veh.set_setpoints(self.peer.setpoints)
        self.out.length = 0
        self.veh.advance(self.steps, self.out)
        self.t_ns += self.period_ns
        self.depth.append(float(eta[2]))
        self.heading.append(float(eta[5]))
        self.pos.append((float(eta[0]), float(eta[1])))

    def end(self, reason: str = "test over") -> None:
        self.peer.on_end(self.t_ns, reason)
        self.peer.close()


def mean_heading(h: list[float]) -> float:
    return math.atan2(float(np.mean(np.sin(h))), float(np.mean(np.cos(h))))
