"""Benchmark of the closed loop on the wire: ``rtf_loopback_wire``.

The default loopback mission (``device_profiles/rigs/loopback.toml``) at max speed: the 6-DOF glider
with its sensors, every stream encoded and written to its pty, read and parsed by the loopback
flight computer in its own process, its commands parsed back into the glider. Figures:

* ``rtf_loopback_wire``: simulated seconds per wall second over the mission (2 h; 20 min with --quick),
  start-up (process spawn, port opening, numba cache loads) excluded;
* ``rtf_loopback_lockstep``: the same in lockstep (one command round trip per simulated second);
* ``loopback_decode_errors``: decode errors the flight computer counted (must be 0);
* ``loopback_bytes_per_sim_s``: bytes on the wire per simulated second;
* ``loop_overhead_us_per_cycle``: the run loop and its peers per control cycle with no sensor work
  (a glider with no instruments, its line link on ``loop://`` answered in-process by a scripted flight
  computer peer): the loop's own cost, CPU time; ``loop_cycle_us_inprocess`` the same with the loopback
  rig's five instruments encoding onto ``loop://`` ports (the world's sensor work included).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["run"]


def _one(mode: str, duration_s: float) -> dict[str, Any]:
    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import run_rig
    from hil_bridge.run.options import RunOptions
    from hil_bridge.timing import Mode

    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        opts = RunOptions(mode=Mode(mode), duration_s=duration_s, run_dir=Path(tmp), progress=False,
                          log=lambda s: None)
        return run_rig(load_rig("loopback"), opts)


_RIG = """
name = "overhead"
environment = "conception_bay"
seed = 1
[vehicle]
profile = "slocum-hybrid"
model = "6dof"
start = {{ lat_deg = 47.5, lon_deg = -53.0, depth_m = 0.3, heading_deg = 45.0 }}
{instruments}
[flight_computer]
profile = "loopback-line"
port = "loop://fc?echo=0"
loopback = false
"""


def _inprocess_cycle_us(with_instruments: bool, cycles: int) -> float:
    """CPU microseconds per control cycle of the loop on loop:// ports, a scripted flight computer answering."""
    from hil_bridge.links.line_protocol import ActuatorCommand, Hello, LineProtocolParser, TimeTick, encode
    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import build_run
    from hil_bridge.run.loop import RunLoop
    from hil_bridge.run.options import RunOptions
    from hil_bridge.run.peer import Peer, RunContext
    from hil_bridge.timing import Mode

    class Answer(Peer):
        def __init__(self) -> None:
            super().__init__("scripted-fc")
            self.parser = LineProtocolParser()
            self.seen = 0
            self.seq = 0

        def open(self, ctx: RunContext) -> None:
            super().open(ctx)
            ctx.ports["flight_computer"].inject(encode(Hello(1, "bench", True)))  # type: ignore[attr-defined]

        def service(self, t_ns: int) -> None:
            link: Any = self.context.ports["flight_computer"]
            new, self.seen = link.sent[self.seen:], len(link.sent)
            for msg in self.parser.feed(b"".join(new)):
                if isinstance(msg, TimeTick):
                    self.seq += 1
                    link.inject(encode(ActuatorCommand(self.seq, msg.t_ms, -200.0, 10.0, 0.0, 0.0)))

    instruments = ""
    if with_instruments:
        for name, prof, rate in (("gps", "ublox-m8n", ""), ("dvl", "rdi-explorer-pd0", ""),
                                 ("altimeter", "valeport-va500", "rate_hz = 1.0"),
                                 ("pressure", "valeport-miniips", "rate_hz = 1.0"), ("usbl", "kongsberg-hipap", "")):
            instruments += f'[[instrument]]\nname = "{name}"\nprofile = "{prof}"\nport = "loop://{name}?echo=0"\n{rate}\n'
        instruments += '[vessel]\nstart = { lat_deg = 47.503, lon_deg = -52.997 }\nstation = true\n'
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        rig_path = Path(tmp) / "rig.toml"
        rig_path.write_text(_RIG.format(instruments=instruments))
        rig = load_rig(rig_path)
        period = rig.flight_computer.profile.control_period_s if rig.flight_computer else 1.0
        opts = RunOptions(mode=Mode.LOCKSTEP, duration_s=cycles * period, run_dir=Path(tmp), progress=False,
                          log=lambda s: None)
        built = build_run(rig, opts)
        loop = RunLoop(built.source, [*built.peers, Answer()], built.context, duration_s=cycles * period)
        c0 = time.process_time()
        s = loop.run()
        cpu = time.process_time() - c0
    if s["error"] or s["actuator_commands"]["accepted"] != cycles:
        raise RuntimeError(f"overhead run failed: {s['error']} {s['actuator_commands']}")
    return cpu / cycles * 1e6


def run(quick: bool) -> dict[str, Any]:
    duration = 1200.0 if quick else 7200.0
    out: dict[str, Any] = {}
    cycles = 300 if quick else 1500
    _inprocess_cycle_us(False, 20)  # warm-up: imports, kernels
    out["loop_overhead_us_per_cycle"] = round(min(_inprocess_cycle_us(False, cycles) for _ in range(3)), 1)
    out["loop_cycle_us_inprocess"] = round(min(_inprocess_cycle_us(True, cycles) for _ in range(2)), 1)
    s = _one("max", duration)
    out["rtf_loopback_wire"] = s["rtf"]
    out["loopback_sim_s"] = s["sim_seconds"]
    out["loopback_decode_errors"] = sum(int(v["decode_errors"] or 0) for v in s["streams"].values())
    out["loopback_bytes_per_sim_s"] = round(sum(v["bytes"] for v in s["streams"].values()) / s["sim_seconds"], 1)
    lock = _one("lockstep", min(duration, 1200.0))
    out["rtf_loopback_lockstep"] = lock["rtf"]
    return out
