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
  rig's five instruments encoding onto ``loop://`` ports (the world's sensor work included);
* ``rtf_loopback_wire_recording``: the same mission with ``--record`` (an MCAP bag of everything: truth,
  samples, raw bytes both ways, setpoints, events), run alternately with the plain one (best of two each;
  ``recording_cost_pct`` is how much slower, the goal is within 20 %);
* ``rtf_replay_raw_recorded``: that recording's raw bytes replayed at max speed onto ptys of the same
  names, read by a separate process (``replay_raw_recorded_bytes_read`` must equal the bytes sent).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["run"]


def _one(mode: str, duration_s: float, record: Path | None = None) -> dict[str, Any]:
    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import run_rig
    from hil_bridge.run.options import RunOptions
    from hil_bridge.timing import Mode

    extra: dict[str, Any] = {} if record is None else {"record": record, "record_format": "mcap",
                                                         "record_min_free_mb": 1.0}
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        opts = RunOptions(mode=Mode(mode), duration_s=duration_s, run_dir=Path(tmp), progress=False,
                          log=lambda s: None, extra=extra)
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
def _replay_recorded(bag: Path) -> dict[str, Any]:
    """The recording's raw bytes back onto ptys at max speed as ``hil-bridge replay`` does (the run loop),
    read by another process (load excluded; wall time: the loop's plus the end's wait for the reader)."""
    import subprocess
    import sys

    from hil_bridge.benchmarks.record import _READER
    from hil_bridge.replay.build import ReplayOptions, build_raw_ports, run_replay
    from hil_bridge.replay.raw import raw_from_bag
    from hil_bridge.rig import load_rig
    from hil_bridge.timing import Mode

    rec = raw_from_bag(bag)
    devices = {"gps": "ttyGPS", "dvl": "ttyDVL", "altimeter": "ttyALT", "pressure": "ttyPRS", "usbl": "ttyUSBL",
               "flight_computer": "ttyFC"}
    names = [n for n in devices if n in rec.ports]
    with tempfile.TemporaryDirectory(prefix="hil-bench-replay-") as d:
        sub = Path(d)
        urls = {n: f"pty://{devices[n]}?max_backlog=65536" for n in names}
        total = sum(len(i.data) for i in rec.sent if i.port in urls and isinstance(i.data, bytes | bytearray))
        built = build_raw_ports(rec, urls, ReplayOptions(mode=Mode.MAX, run_dir=sub, wait_for_readers_s=10.0,
                                                         log=lambda s: None), rig=load_rig("loopback"))
        readers: list[subprocess.Popen[str]] = []

        def start_reader(_ctx: Any) -> None:
            p = subprocess.Popen([sys.executable, "-c", _READER, str(total), *(str(sub / devices[n]) for n in names)],
                                 stdout=subprocess.PIPE, text=True)
            assert p.stdout is not None
            p.stdout.readline()
            readers.append(p)

        summary, _ = run_replay(built, on_open=start_reader)
        got = int(readers[0].communicate(timeout=120)[0].strip() or 0)
    r = summary["replay"]
    sim_s = r["sim_seconds"]
    return {"rtf_replay_raw_recorded": round(sim_s / (summary["wall_seconds"] + r["drain_s"])),
            "replay_raw_recorded_sim_s": round(sim_s), "replay_raw_recorded_bytes": total,
            "replay_raw_recorded_bytes_read": got, "replay_raw_recorded_dropped": r["dropped"]}


def run(quick: bool) -> dict[str, Any]:
    duration = 1200.0 if quick else 7200.0
    out: dict[str, Any] = {}
    cycles = 300 if quick else 1500
    _inprocess_cycle_us(False, 20)  # warm-up: imports, kernels
    out["loop_overhead_us_per_cycle"] = round(min(_inprocess_cycle_us(False, cycles) for _ in range(3)), 1)
    out["loop_cycle_us_inprocess"] = round(min(_inprocess_cycle_us(True, cycles) for _ in range(2)), 1)
    with tempfile.TemporaryDirectory(prefix="hil-bench-bag-") as bags:
        plain, recorded = [], []
        for k in range(2):  # alternately, so that the machine's slow moments fall on both
            s = _one("max", duration)
            plain.append(s["rtf"])
            r = _one("max", duration, record=Path(bags) / f"run{k}")
            recorded.append(r["rtf"])
        out["rtf_loopback_wire_recording"] = max(recorded)
        out["recording_cost_pct"] = round(100.0 * (1.0 - max(recorded) / max(plain)), 1)
        out["recording_messages"] = r["record"]["messages"]
        out["recording_mb"] = round(sum(f.stat().st_size for f in (Path(bags) / "run1").iterdir()) / 2**20, 1)
        out.update(_replay_recorded(Path(bags) / "run1"))
    out["rtf_loopback_wire"] = max(plain)
    out["loopback_sim_s"] = s["sim_seconds"]
    out["loopback_decode_errors"] = sum(int(v["decode_errors"] or 0) for v in s["streams"].values())
    out["loopback_bytes_per_sim_s"] = round(sum(v["bytes"] for v in s["streams"].values()) / s["sim_seconds"], 1)
    lock = _one("lockstep", min(duration, 1200.0))
    out["rtf_loopback_lockstep"] = lock["rtf"]
    return out
