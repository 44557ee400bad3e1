"""Benchmarks of the autopilot links: ``mavlink_hil_step_us`` and real-time factors against scripted peers.

* ``mavlink_hil_step_us``: per PX4 step, the PX4 link's own work without sockets (the real
  :class:`~hil_bridge.links.px4.Px4Link`, its transport a list): the cycle's interpolated states and
  frames (HIL_SENSOR every step, HIL_STATE_QUATERNION every 5 ms, HIL_GPS at 10 Hz, the tlog), one
  HIL_ACTUATOR_CONTROLS read and decoded per step, per-cycle work included (median of 5 runs of 40
  cycles of 50 steps; wall time, and ``_cpu_us`` the same in process CPU time, which a loaded machine
  disturbs less);
* ``rtf_px4_lockstep_<rate>hz``: simulated seconds per wall second of ``hil-bridge run px4-sitl``
  (the real run loop, the 6-DOF world, the rig's instrument ptys, lockstep, the tlog written) with
  HIL_SENSOR at ``rate`` against :class:`~hil_bridge.links.scripted_peers.ScriptedPx4` in ANOTHER
  PROCESS over TCP: every step is a round trip between two processes;
* ``rtf_ardupilot_json_<rate>hz``: the same for ``ardusub-sitl`` against
  :class:`~hil_bridge.links.scripted_peers.ScriptedArduSub` sending servo packets at ``rate`` (one
  UDP round trip per frame);
* ``rtf_ardupilot_json_<rate>hz_compiled_peer`` (250, 400 and ArduSub's 1200 Hz): the same against
  :func:`~hil_bridge.links.scripted_peers.compiled_sitl`, constant servo packets from a compiled loop
  (a few us per frame: the Python peer costs more per frame than the bridge, so it set the speed),
  with ``ardupilot_bridge_cpu_us_per_frame_<rate>hz_compiled_peer``;
* ``rtf_px4_lockstep_<rate>hz_compiled_peer`` (250, 400): ``px4-sitl`` against
  :func:`~hil_bridge.links.scripted_peers.compiled_px4` (one prebuilt answer per HIL_SENSOR from a
  compiled loop), with ``px4_bridge_cpu_us_per_step_<rate>hz_compiled_peer``.

Each round trip is two process wake-ups; on a machine shared with other work the wall figure is
mostly the scheduler's. So the CPU side is reported too: ``*_bridge_cpu_us_per_<step|frame>`` is the
bridge process's CPU time per autopilot step (user + system: syscalls included, waiting excluded) and
``rtf_*_bridge_bound_*`` the real-time factor that CPU time alone allows (what the bridge caps an
autopilot at, with a CPU of its own); ``*_peer_cpu_us_*`` / ``rtf_*_peer_bound_*`` the same for the
scripted (Python) peer, over its whole run including its start-up.
"""

from __future__ import annotations

import dataclasses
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


class _MemoryPort:
    """Stands in for PX4's socket in ``mavlink_hil_step_us`` (the benchmark measures the link's own work,
    not the kernel's): sends are counted, reads come from ``inbox``."""

    def __init__(self) -> None:
        from hil_bridge.transports.base import Transport

        class Mem(Transport[bytes]):
            scheme = "mem"

            def __init__(self) -> None:
                super().__init__("mem://px4")
                self.inbox: list[bytes] = []

            @classmethod
            def from_url(cls, parsed: Any, run_dir: Path) -> Mem:
                raise NotImplementedError

            def _open(self) -> None:
                pass

            def _close(self) -> None:
                pass

            def _send(self, item: bytes) -> str | None:
                return None

            def _recv(self) -> bytes | None:
                return self.inbox.pop() if self.inbox else None

        self.port = Mem().open()


def _step_us(cycles: int, clock: Any = time.perf_counter) -> float:
    """The PX4 link's whole work per step in this process, per-cycle work included: the cycle's states
    and frames (HIL_SENSOR every step, HIL_STATE_QUATERNION every 5 ms, HIL_GPS at 10 Hz, the tlog), one
    HIL_ACTUATOR_CONTROLS read and decoded per step; sockets replaced by a list (median of 5 runs)."""
    import numpy as np
    from pymavlink.dialects.v20 import common as mavlink2

    from hil_bridge.links.peer_loop import make_context
    from hil_bridge.links.profile import load_flight_computer
    from hil_bridge.links.px4 import Px4Link
    from hil_bridge.run.peer import CycleState
    from sim_core.samples import GpsSample
    from sim_core.vehicles.base import ActuatorSetpoints

    prof = load_flight_computer("px4-hil")
    mem = _MemoryPort().port
    runs = []
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        ctx = make_context(Path(tmp), period_ns=prof.control_period_ns)
        ctx.open_port = lambda name, url: mem  # type: ignore[method-assign]
        link = Px4Link("px4", prof, "mem://px4")
        link.open(ctx)
        link._heartbeats, link._answered_first, link._lockstep_peer = 1, True, True  # PX4 connected, lockstep
        link.state_interval_us = 5000  # as PX4 asks
        link.gps = GpsSample(0, 0, 47.5, -53.0, sog_m_s=0.3, cog_deg=45.0)
        answer = bytes(mavlink2.MAVLink_hil_actuator_controls_message(4000, [0.1] * 16, 129, 1).pack(
            mavlink2.MAVLink(None, 1, 1)))
        t = ctx.t0_ns

        def state(t_ns: int, depth: float) -> CycleState:
            return CycleState(t_ns, "glider", np.array([0.0, 0.0, depth, 0.01, -0.3, 1.0]),
                              np.array([0.4, 0.0, 0.25, 0.0, 0.001, 0.0]), np.zeros(5), ActuatorSetpoints())

        link.on_cycle(t, state(t, 10.0))
        for rep in range(6):
            steps = 0
            t0 = clock()
            for cyc in range(cycles):
                t += prof.control_period_ns
                link.on_cycle(t, state(t, 10.0 + 0.01 * cyc))  # the cycle's first step goes out here
                while True:
                    mem.inbox.append(answer)
                    link._read(mem, t)
                    steps += 1
                    if not link._frame_due():
                        break
                    link._play_frame()
            if rep:  # the first run compiles and warms up
                runs.append((clock() - t0) / steps * 1e6)
        link.close()
    return round(statistics.median(runs), 2)


def _rig_run(which: str, rate_hz: int, sim_s: float, *, compiled_peer: bool = False) -> dict[str, float]:
    """``hil-bridge run px4-sitl`` / ``ardusub-sitl`` in this process (the run loop, the 6-DOF world, the
    rig's instrument ptys) against the scripted autopilot in its own process; figures over the run
    after its first control cycle (PX4's boot step, the kernels' first call)."""
    import resource
    import subprocess
    import sys

    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import build_run
    from hil_bridge.run.loop import RunLoop
    from hil_bridge.run.options import RunOptions
    from hil_bridge.timing import Mode

    px4 = which == "px4"
    rig = load_rig("px4-sitl" if px4 else "ardusub-sitl")
    fc = rig.flight_computer
    assert fc is not None
    port = _free_port(socket.SOCK_STREAM if px4 else socket.SOCK_DGRAM)
    prof = fc.profile
    if px4:
        prof = dataclasses.replace(prof, settings={**prof.settings, "sensor_interval_us": 1_000_000 // rate_hz})
        url, peer = f"tcp://127.0.0.1:{port}?listen", ["px4", "--port", str(port), *(["--compiled"] if compiled_peer
                                                                                    else [])]
    else:
        url = f"udp://127.0.0.1:{port}?listen"
        peer = ["ardusub", "--port", str(port), "--rate", str(rate_hz), "--frames", str(round((sim_s + 1) * rate_hz)),
                *(["--compiled", "--reply-timeout", "0.1"] if compiled_peer else [])]
    rig = dataclasses.replace(rig, flight_computer=dataclasses.replace(fc, profile=prof, port=url))
    marks: list[tuple[int, float, float]] = []

    def progress(sim_ns: int, wall_s: float) -> None:
        marks.append((sim_ns, time.perf_counter(), time.process_time()))

    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        opts = RunOptions(mode=Mode.LOCKSTEP, run_dir=Path(tmp), progress=False, duration_s=sim_s, log=lambda s: None)
        built = build_run(rig, opts)
        loop = RunLoop(built.source, built.peers, built.context, duration_s=sim_s, announce_wait=False,
                       progress=progress)
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.Popen([sys.executable, "-m", "hil_bridge.links.scripted_peers", *peer],
                                stdout=subprocess.DEVNULL)
        try:
            summary = loop.run()
        finally:
            proc.terminate()
            proc.wait()
            # the children's CPU (whoever reaped the peer: subprocess may have before us)
            ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            peer_cpu = ru1.ru_utime - ru0.ru_utime + ru1.ru_stime - ru0.ru_stime
    if summary.get("error") or len(marks) < 3:
        raise RuntimeError(f"links benchmark: {which} run failed: {summary.get('error')}")
    (s0, w0, c0), (s1, w1, c1) = marks[0], marks[-1]
    sim = (s1 - s0) / 1e9
    steps = sim * rate_hz
    cpu_us = (c1 - c0) / steps * 1e6
    total = summary["sim_seconds"] * rate_hz  # the peer's CPU covers the whole run (and its start-up)
    return {"rtf": round(sim / (w1 - w0), 1), "bridge_cpu_us": round(cpu_us, 1),
            "bridge_bound_rtf": round(1e6 / (cpu_us * rate_hz), 1), "peer_cpu_us": round(peer_cpu / total * 1e6, 1),
            "peer_bound_rtf": round(total / rate_hz / peer_cpu, 1) if peer_cpu > 0 else float("nan")}


def run(quick: bool) -> dict[str, Any]:
    sim_s = 4.0 if quick else 20.0
    out: dict[str, Any] = {"mavlink_hil_step_us": _step_us(10 if quick else 40),
                           "mavlink_hil_step_cpu_us": _step_us(10 if quick else 40, clock=time.process_time)}
    for rate in (250, 400):
        for which, name, unit in (("px4", "px4_lockstep", "step"), ("ardusub", "ardupilot_json", "frame")):
            f = _rig_run(which, rate, sim_s)
            short = "px4" if which == "px4" else "ardupilot"
            out[f"rtf_{name}_{rate}hz"] = f["rtf"]
            out[f"{short}_bridge_cpu_us_per_{unit}_{rate}hz"] = f["bridge_cpu_us"]
            out[f"rtf_{short}_bridge_bound_{rate}hz"] = f["bridge_bound_rtf"]
            out[f"{short}_peer_cpu_us_per_{unit}_{rate}hz"] = f["peer_cpu_us"]
            out[f"rtf_{short}_peer_bound_{rate}hz"] = f["peer_bound_rtf"]
    # ArduPilot against a compiled SITL stand-in (a Python peer costs more per frame than the bridge):
    # what the bridge itself allows, at the benchmark's rates and at ArduSub's own 1200 Hz
    for rate in (250, 400, 1200):
        f = _rig_run("ardusub", rate, sim_s * (3 if rate == 1200 else 1), compiled_peer=True)
        out[f"rtf_ardupilot_json_{rate}hz_compiled_peer"] = f["rtf"]
        out[f"ardupilot_bridge_cpu_us_per_frame_{rate}hz_compiled_peer"] = f["bridge_cpu_us"]
    # and PX4 likewise (the scripted Python PX4 costs 5-10x the bridge's CPU per step)
    for rate in (250, 400):
        f = _rig_run("px4", rate, sim_s * 3, compiled_peer=True)
        out[f"rtf_px4_lockstep_{rate}hz_compiled_peer"] = f["rtf"]
        out[f"px4_bridge_cpu_us_per_step_{rate}hz_compiled_peer"] = f["bridge_cpu_us"]
    return out
