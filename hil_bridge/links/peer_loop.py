"""A minimal driver of ONE flight-computer peer's hooks in the run loop's order, over a heave model.

``hil-bridge run px4-sitl`` / ``ardusub-sitl`` drive the autopilot links through the real run loop
(``hil_bridge/run/loop.py``; tested in ``tests/hil_bridge/links/test_run_autopilots.py``, measured by
``hil-bridge bench --only links``). This driver remains for the link-level tests and the
real-autopilot tests, which want a 1-DOF physics they can reason about: per control cycle
``on_samples`` -> ``service`` -> ``on_cycle`` -> while ``holds``: select on ``waitables`` and
``service`` -> watchdog -> setpoints into the model. The model is a 1-DOF
heave of a glider (buoyancy from the pump, linear and quadratic drag), integrated in integer-ns
steps: enough for an autopilot's depth hold to move it; not the 6-DOF glider.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.errors import HilBridgeError
from hil_bridge.run.peer import CycleState, Delivered, FlightComputer, RunContext
from hil_bridge.timing import Mode
from sim_core.environment.geodesy import LocalFrame
from sim_core.samples import AltimeterSample, GpsSample, PressureSample
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["HeaveModel", "PeerLoop", "make_context"]

G = 9.80665


@dataclass
class HeaveModel:
    """Vertical motion: (m + m_a) w' = -rho g dV - c |w| w, with dV = pump_cc (positive = buoyant).

    The pump moves toward its setpoint at ``pump_rate_cc_s``; a glider of about 60 kg.
    """

    depth_m: float = 10.0
    w_m_s: float = 0.0
    pump_cc: float = 0.0
    seabed_m: float = 100.0
    mass_kg: float = 120.0
    drag: float = 40.0
    pump_rate_cc_s: float = 20.0
    history: list[float] = field(default_factory=list)

    def step(self, dt_s: float, sp: ActuatorSetpoints) -> None:
        d = sp.pump_cc - self.pump_cc
        lim = self.pump_rate_cc_s * dt_s
        self.pump_cc += max(-lim, min(lim, d))
        force = -1025.0 * G * self.pump_cc * 1e-6 - self.drag * abs(self.w_m_s) * self.w_m_s
        self.w_m_s += force / self.mass_kg * dt_s
        self.depth_m = max(0.0, self.depth_m + self.w_m_s * dt_s)
        if self.depth_m == 0.0 and self.w_m_s < 0:
            self.w_m_s = 0.0


def make_context(run_dir: Path, *, period_ns: int, seed: int = 1, mode: Mode = Mode.LOCKSTEP,
                 clock: list[int] | None = None) -> RunContext:
    """A run context for driving a peer by hand (origin in Conception Bay, a fixed start time)."""
    now = clock if clock is not None else [0]
    return RunContext(mode=mode, speed=1.0, period_ns=period_ns, frame=LocalFrame(47.5, -53.0),
                      start_utc=datetime(2024, 6, 1, 12, 0, tzinfo=UTC), t0_ns=0, run_dir=run_dir, seed=seed,
                      rig_name="peer-loop", sim_clock=lambda: now[0], log=lambda s: None)


class PeerLoop:
    """Drives one flight-computer peer over :class:`HeaveModel` (see the module docstring)."""

    def __init__(self, peer: FlightComputer, ctx: RunContext, model: HeaveModel | None = None, *,
                 substeps: int = 10, hold_timeout_s: float = 5.0, sample_every: int = 1, gps_every: int = 5) -> None:
        self.peer = peer
        self.ctx = ctx
        self.model = model or HeaveModel()
        self.period_ns = ctx.period_ns
        self.t_ns = ctx.t0_ns
        self.substeps = substeps
        self.hold_timeout_s = hold_timeout_s
        self.sample_every = sample_every
        self.gps_every = gps_every
        self.cycles = 0
        self.hold_waits = 0
        self.watchdog: list[str] = []

    def start(self, timeout_s: float = 20.0) -> None:
        self.peer.open(self.ctx)
        end = time.monotonic() + timeout_s
        while not self.peer.ready():
            if time.monotonic() > end:
                raise HilBridgeError(f"{self.peer.name}: not ready after {timeout_s:g} s")
            self._wait(0.02)

    def _wait(self, timeout: float) -> None:
        fds = self.peer.waitables()
        if fds:
            select.select(fds, [], [], timeout)
        else:
            time.sleep(timeout)

    def state(self) -> CycleState:
        m = self.model
        eta = np.array([0.0, 0.0, m.depth_m, 0.0, 0.0, 0.0])
        nu = np.array([0.0, 0.0, m.w_m_s, 0.0, 0.0, 0.0])
        return CycleState(self.t_ns, "glider", eta, nu, np.array([m.pump_cc, 0.0, 0.0, 0.0, 0.0]),
                          self.peer.setpoints)

    def cycle(self, until: Callable[[], bool] | None = None) -> bool:
        """One control cycle; False if ``until()`` became true while the peer held the loop."""
        sp = self.peer.setpoints
        dt = self.period_ns / self.substeps * 1e-9
        for _ in range(self.substeps):
            self.model.step(dt, sp)
        self.t_ns += self.period_ns
        self.cycles += 1
        self.model.history.append(self.model.depth_m)
        m = self.model
        items: list[Any] = []
        if self.cycles % self.sample_every == 0:
            p = PressureSample(self.t_ns, m.depth_m * 1.0055, m.depth_m, 8.0)
            a = AltimeterSample(self.t_ns, m.seabed_m - m.depth_m, m.seabed_m - m.depth_m > 0)
            items = [Delivered(self.t_ns, "glider", "pressure", p), Delivered(self.t_ns, "glider", "altimeter", a)]
            if self.gps_every and self.cycles % self.gps_every == 0:
                # a receiver epoch: a fix while the antenna (0.2 m above the model's depth) is out
                fix = 1 if m.depth_m < 0.2 else 0
                utc = self.ctx.start_utc_ns + self.t_ns
                g = GpsSample(self.t_ns, utc, 47.5, -53.0, fix_quality=fix, num_sats=9 if fix else 0)
                items.append(Delivered(self.t_ns, "glider", "gps", g))
        self.peer.on_samples(self.t_ns, items)
        self.peer.service(self.t_ns)
        self.peer.on_cycle(self.t_ns, self.state())
        end = time.monotonic() + self.hold_timeout_s
        while (h := self.peer.holds(self.t_ns)) is not None:
            if until is not None and until():
                return False
            if time.monotonic() > end:
                raise HilBridgeError(f"{self.peer.name}: held ({h.kind}: {h.detail}) for {self.hold_timeout_s:g} s")
            self.hold_waits += 1
            self._wait(0.01)
            self.peer.service(self.t_ns)
        ev = self.peer.check_watchdog(self.t_ns)
        if ev:
            self.watchdog.append(ev)
        return True

    def run(self, cycles: int) -> None:
        for _ in range(cycles):
            self.cycle()

    def finish(self, reason: str = "done") -> dict[str, Any]:
        self.peer.on_end(self.t_ns, reason)
        s = self.peer.summary()
        self.peer.close()
        return s
