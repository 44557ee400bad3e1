"""Benchmarks of the autopilot links: ``mavlink_hil_step_us`` and real-time factors against scripted peers.

* ``mavlink_hil_step_us``: per PX4 step, the bridge's own work without sockets: the interpolated
  state, HIL_SENSOR and HIL_GPS packed, one HIL_ACTUATOR_CONTROLS parsed and decoded (median of runs);
* ``rtf_px4_lockstep_<rate>hz``: simulated seconds per wall second of the PX4 link in lockstep
  against :class:`~hil_bridge.links.scripted_peers.ScriptedPx4` in ANOTHER PROCESS over TCP (each
  step a round trip), driven by :class:`~hil_bridge.links.peer_loop.PeerLoop` (the run loop's hook
  order over a heave model; the 6-DOF world is not in these figures);
* ``rtf_ardupilot_json_<rate>hz``: the same for the JSON link against
  :class:`~hil_bridge.links.scripted_peers.ScriptedArduSub` (one UDP round trip per frame).

The scripted peers are Python: the figures are a floor for the bridge with a real autopilot, whose
own side of each round trip is faster. ``*_bridge_cpu_us_per_step`` is the bridge process's CPU time
per autopilot step in those runs (syscalls included, the peer's time and the wait excluded) and
``rtf_*_bridge_bound_*`` the real-time factor that CPU time alone would allow: what the bridge
caps an autopilot at.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import socket
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["run"]


def _free_port(kind: socket.SocketKind) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def _step_us(n: int) -> float:
    import numpy as np
    from pymavlink.dialects.v20 import common as mavlink2

    from hil_bridge.links.frames import CycleInterpolator
    from hil_bridge.links.mavlink_hil import (
        ChannelMap,
        EarthField,
        MavlinkCodec,
        decode_actuators,
        hil_gps,
        pack_hil_sensor,
    )
    from hil_bridge.links.profile import load_flight_computer
    from hil_bridge.run.peer import CycleState
    from sim_core.samples import GpsSample
    from sim_core.vehicles.base import ActuatorSetpoints

    ip = CycleInterpolator()
    for t, d in ((0, 10.0), (200_000_000, 10.05)):
        ip.push(CycleState(t, "glider", np.array([0.0, 0.0, d, 0.01, -0.3, 1.0]),
                           np.array([0.4, 0.0, 0.25, 0.0, 0.001, 0.0]), np.zeros(5), ActuatorSetpoints()))
    codec, peer = MavlinkCodec(), mavlink2.MAVLink(None, 1, 1)
    earth = EarthField.dipole(47.5, -53.0)
    chan = ChannelMap(load_flight_computer("px4-hil"))
    gps = GpsSample(0, 0, 47.5, -53.0, sog_m_s=0.3, cog_deg=45.0)
    answer = mavlink2.MAVLink_hil_actuator_controls_message(4000, [0.1] * 16, 129, 1).pack(peer)
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(n):
            k = ip.at(4_000_000 * (i % 50))
            pack_hil_sensor(codec, i * 4000, k, earth.body(k), abs_pressure_hpa=2018.0, temperature_c=8.0,
                            depth_m=10.0)
            codec.pack(hil_gps(i * 4000, gps, k.velocity_ned_m_s))
            for m in codec.parse(answer):
                decode_actuators(m, chan)
        runs.append((time.perf_counter() - t0) / n * 1e6)
    return round(statistics.median(runs), 2)


def _px4_peer(port: int, steps: int) -> None:
    from hil_bridge.links.scripted_peers import ScriptedPx4

    ScriptedPx4(port, armed=True, max_steps=steps).run()


def _json_peer(port: int, frames: int, rate: int) -> None:
    from hil_bridge.links.scripted_peers import ArduSubScript, ScriptedArduSub

    ScriptedArduSub(port, ArduSubScript(frames=frames, rate_hz=rate)).run()


def _rtf_px4(rate_hz: int, sim_s: float) -> tuple[float, float]:
    from hil_bridge.links.peer_loop import PeerLoop, make_context
    from hil_bridge.links.profile import load_flight_computer
    from hil_bridge.links.px4 import Px4Link

    prof = load_flight_computer("px4-hil")
    prof = dataclasses.replace(prof, settings={**prof.settings, "sensor_interval_us": 1_000_000 // rate_hz,
                                               "tlog": False})
    port = _free_port(socket.SOCK_STREAM)
    cycles = round(sim_s / prof.control_period_s)
    steps = round(cycles * prof.control_period_s * rate_hz)
    proc = mp.get_context("spawn").Process(target=_px4_peer, args=(port, steps), daemon=True)
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
        loop = PeerLoop(link, make_context(Path(tmp), period_ns=prof.control_period_ns))
        proc.start()
        try:
            loop.start(timeout_s=30)
            loop.cycle()  # PX4's boot steps (paced) are not part of the figure
            t0, c0 = time.perf_counter(), time.process_time()
            loop.run(cycles - 1)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            loop.finish()
            proc.join(5)
            if proc.is_alive():
                proc.kill()
    sim = (cycles - 1) * prof.control_period_s
    return round(sim / wall, 1), round(cpu / (sim * rate_hz) * 1e6, 1)


def _rtf_json(rate_hz: int, sim_s: float) -> tuple[float, float]:
    from hil_bridge.links.ardupilot_json import ArduPilotJsonLink
    from hil_bridge.links.peer_loop import PeerLoop, make_context
    from hil_bridge.links.profile import load_flight_computer

    prof = load_flight_computer("ardusub-json")
    port = _free_port(socket.SOCK_DGRAM)
    frames = round(sim_s * rate_hz)
    proc = mp.get_context("spawn").Process(target=_json_peer, args=(port, frames, rate_hz), daemon=True)
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        link = ArduPilotJsonLink("ardupilot", prof, f"udp://127.0.0.1:{port}?listen")
        loop = PeerLoop(link, make_context(Path(tmp), period_ns=prof.control_period_ns))
        proc.start()
        try:
            loop.start(timeout_s=30)
            loop.cycle()
            t0, c0 = time.perf_counter(), time.process_time()
            n = 0
            while loop.cycle(until=lambda: not proc.is_alive()):
                n += 1
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            loop.finish()
            proc.join(5)
            if proc.is_alive():
                proc.kill()
    sim = n * prof.control_period_s
    return round(sim / wall, 1), round(cpu / (sim * rate_hz) * 1e6, 1)


def run(quick: bool) -> dict[str, Any]:
    sim_s = 4.0 if quick else 20.0
    out: dict[str, Any] = {"mavlink_hil_step_us": _step_us(500 if quick else 2000)}
    for rate in (250, 400):
        rtf, cpu_us = _rtf_px4(rate, sim_s)
        out[f"rtf_px4_lockstep_{rate}hz"] = rtf
        out[f"px4_bridge_cpu_us_per_step_{rate}hz"] = cpu_us
        out[f"rtf_px4_bridge_bound_{rate}hz"] = round(1e6 / (cpu_us * rate), 1) if cpu_us else None
        rtf, cpu_us = _rtf_json(rate, sim_s)
        out[f"rtf_ardupilot_json_{rate}hz"] = rtf
        out[f"ardupilot_bridge_cpu_us_per_frame_{rate}hz"] = cpu_us
        out[f"rtf_ardupilot_bridge_bound_{rate}hz"] = round(1e6 / (cpu_us * rate), 1) if cpu_us else None
    return out
