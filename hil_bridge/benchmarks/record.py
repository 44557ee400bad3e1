"""Recording, replay and telemetry costs.

* ``bag_write_us_per_cycle``: :class:`~hil_bridge.record.bag.BagRecorder` (MCAP) per 4 s control cycle of
  the loopback rig's traffic: 4 samples each of GPS, DVL, altimeter and pressure, one USBL fix, 8 raw
  port items of 450 bytes (the loopback mission's 3.6 kB a cycle), the truth of two vehicles, setpoints
  and actuators (the per-second chunk flush included); ``bag_write_us_per_message`` the same per message.
* ``zenoh_publish_us_per_sample``: :meth:`~hil_bridge.telemetry.zenoh_peer.ZenohPeer.on_samples` per
  sample (JSON and CDR, and JSON only), with a second zenoh session subscribed over TCP loopback.
* ``rtf_replay_raw``: a synthetic recording with the loopback rig's byte rates (``2 h``; quick: 10 min)
  replayed at max speed into ptys read by a separate process: simulated seconds per wall second
  (the load of the recording excluded; ``replay_load_s`` is reading it from a bag the recorder wrote).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

NS = 1_000_000_000

_READER = r"""
import os, select, sys, tty
fds = []
for p in sys.argv[2:]:
    fd = os.open(p, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK); tty.setraw(fd); fds.append(fd)
print("ready", flush=True)
total, want = 0, int(sys.argv[1])
while total < want:
    r, _, _ = select.select(fds, [], [], 5.0)
    if not r:
        break
    for fd in r:
        try:
            total += len(os.read(fd, 1 << 16))
        except BlockingIOError:
            pass
print(total, flush=True)
"""


def _ctx(run_dir: Path, clock: Any) -> Any:
    from hil_bridge.run.peer import RunContext
    from hil_bridge.timing import Mode
    from sim_core.environment.geodesy import LocalFrame

    return RunContext(mode=Mode.MAX, speed=1.0, period_ns=4 * NS, frame=LocalFrame(47.5, -53.0),
                      start_utc=datetime(2026, 1, 1, tzinfo=UTC), t0_ns=0, run_dir=run_dir, seed=1, rig_name="bench",
                      sim_clock=clock, log=lambda s: None)


class _Counter:
    n = 0

    def __call__(self, _sample: Any) -> None:
        self.n += 1


class _Clock:
    t = 0

    def __call__(self) -> int:
        return self.t


_EXAMPLES: list[Any] = []


def _cycle_items(t_ns: int) -> list[Any]:
    from hil_bridge.emit.canned_dive import example_samples
    from hil_bridge.run.peer import Delivered
    from sim_core.samples import AltimeterSample, DvlSample, GpsSample, PressureSample, UsblSample

    if not _EXAMPLES:
        _EXAMPLES.append(example_samples())
    ex = _EXAMPLES[0]
    out = []
    for k in range(4):
        t = t_ns + k * NS
        for name, cls in (("gps", GpsSample), ("dvl", DvlSample), ("altimeter", AltimeterSample),
                          ("pressure", PressureSample)):
            out.append(Delivered(t, "glider", name, ex[cls]))
    out.append(Delivered(t_ns, "ship", "usbl", ex[UsblSample]))
    return out


def _state(t_ns: int) -> Any:
    import numpy as np

    from hil_bridge.run.peer import CycleState
    from sim_core.vehicles.base import ActuatorSetpoints

    return CycleState(t_ns, "glider", np.array([10.0, 20.0, 30.0, 0.0, -0.3, 1.0]), np.array([0.3, 0, 0.05, 0, 0, 0]),
                      np.zeros(5), ActuatorSetpoints(-200.0, 0.01, 0.05, 0.0),
                      {"ship": (np.array([300.0, 200.0, 0, 0, 0, 0]), np.zeros(6))})


def _bag_write(quick: bool, tmp: Path) -> dict[str, float]:
    from hil_bridge.record.bag import BagRecorder

    clk = _Clock()
    ctx = _ctx(tmp, clk)
    rec = BagRecorder(tmp / "bench_bag", "mcap", min_free_mb=1)
    rec.open(ctx)
    port = ctx.open_port("dvl", "loop://dvl?echo=0")  # through the recorder's raw-byte hook
    payload = bytes(450)
    cycles = 200 if quick else 1000
    times = []
    n0 = rec.written
    for c in range(1, cycles + 1):
        clk.t = c * 4 * NS
        items = _cycle_items(clk.t)
        t0 = time.perf_counter_ns()
        rec.on_samples(clk.t, items)
        for _ in range(8):
            port.send(payload)
        rec.on_cycle(clk.t, _state(clk.t))
        rec.service(clk.t)
        times.append(time.perf_counter_ns() - t0)
    per_cycle_msgs = (rec.written - n0) / cycles
    port.close()
    rec.close()
    us = statistics.median(times) / 1e3
    return {"bag_write_us_per_cycle": round(us, 1), "bag_write_us_per_message": round(us / per_cycle_msgs, 2),
            "bag_messages_per_cycle": round(per_cycle_msgs, 1)}


def _zenoh(quick: bool, tmp: Path) -> dict[str, Any]:
    import socket

    import zenoh

    from hil_bridge.telemetry.zenoh_peer import ZenohPeer
    from sim_core.samples import GpsSample

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out: dict[str, Any] = {}
    for label, cdr in (("json_and_cdr", True), ("json", False)):
        clk = _Clock()
        ctx = _ctx(tmp, clk)
        peer = ZenohPeer(listen=f"tcp/127.0.0.1:{port}", cdr=cdr)
        peer.open(ctx)
        cfg = zenoh.Config.from_json5(f'{{mode:"peer", connect:{{endpoints:["tcp/127.0.0.1:{port}"]}}, '
                                      'scouting:{multicast:{enabled:false}}}')
        sub_s = zenoh.open(cfg)
        got = _Counter()
        sub = sub_s.declare_subscriber("hil/**", got)
        time.sleep(0.5)  # let the subscription reach the publisher
        items = [d for d in _cycle_items(0) if d.sensor == "gps"][:1]
        assert isinstance(items[0].sample, GpsSample)
        n = 2000 if quick else 20000
        for _ in range(50):
            peer.on_samples(0, items)
        t0 = time.perf_counter_ns()
        for _ in range(n):
            peer.on_samples(0, items)
        out[label] = round((time.perf_counter_ns() - t0) / n / 1e3, 2)
        time.sleep(0.3)
        out[f"{label}_delivered_fraction"] = round(got.n / ((n + 50) * (2 if cdr else 1)), 3)
        sub.undeclare()
        sub_s.close()
        peer.close()
    return {"zenoh_publish_us_per_sample": out}


def _synthetic_recording(hours: float) -> Any:
    from hil_bridge.links.line_protocol import TimeTick, encode
    from hil_bridge.replay.raw import RawItem, RawRecording

    rates = {"gps": (1.0, 195), "dvl": (1.0, 630), "altimeter": (1.0, 34), "pressure": (1.0, 20)}
    rec = RawRecording(source="synthetic")
    seq = 0
    for sec in range(int(hours * 3600)):
        t = sec * NS
        for name, (_hz, nbytes) in rates.items():
            seq += 1
            rec.sent.append(RawItem(t, seq, name, bytes(nbytes)))
        if sec % 4 == 3:
            seq += 1
            rec.sent.append(RawItem(t, seq, "flight_computer", encode(TimeTick(t // 1_000_000, "M"))))
    return rec


def _replay(quick: bool, tmp: Path, *, realtime_s: float | None = None) -> dict[str, Any]:
    """The synthetic recording replayed as ``hil-bridge replay`` does (the run loop, the loopback rig's 4 s
    cycles) onto ptys read by a separate process. Wall time: the loop's, plus the end's wait for the
    queued bytes to reach the reader."""
    from hil_bridge.replay.build import ReplayOptions, build_raw_ports, run_replay
    from hil_bridge.rig import load_rig
    from hil_bridge.timing import Mode

    hours = (realtime_s / 3600) if realtime_s else (1 / 6 if quick else 2.0)
    rec = _synthetic_recording(hours)
    sub = tmp / ("realtime" if realtime_s else "replay")
    names = {"gps": "ttyGPS", "dvl": "ttyDVL", "altimeter": "ttyALT", "pressure": "ttyPRS", "flight_computer": "ttyFC"}
    urls = {n: f"pty://{dev}?max_backlog=65536" for n, dev in names.items()}
    total = sum(len(i.data) for i in rec.sent if isinstance(i.data, bytes))
    opts = ReplayOptions(mode=Mode.REALTIME if realtime_s else Mode.MAX, run_dir=sub, wait_for_readers_s=10.0,
                         log=lambda s: None)
    built = build_raw_ports(rec, urls, opts, rig=load_rig("loopback"))
    readers: list[subprocess.Popen[str]] = []

    def start_reader(_ctx: Any) -> None:
        p = subprocess.Popen([sys.executable, "-c", _READER, str(total), *(str(sub / d) for d in names.values())],
                             stdout=subprocess.PIPE, text=True)
        assert p.stdout is not None
        p.stdout.readline()
        readers.append(p)

    summary, _ = run_replay(built, on_open=start_reader)
    got = int(readers[0].communicate(timeout=60)[0].strip() or 0)
    r = summary["replay"]
    if realtime_s:
        return {"replay_realtime_lateness_us": r["lateness_us"], "replay_realtime_items": r["items"]}
    sim_s = hours * 3600
    wall = summary["wall_seconds"] + r["drain_s"]
    return {"rtf_replay_raw": round(sim_s / wall), "replay_raw_hours": round(hours, 3),
            "replay_raw_bytes": total, "replay_raw_bytes_read": got, "replay_raw_dropped": r["dropped"]}


def _replay_load(quick: bool, tmp: Path) -> dict[str, Any]:
    """Write the synthetic recording as a bag through the recorder's RawBytes path, then time reading it back."""
    from hil_bridge.record.bag import BagRecorder
    from hil_bridge.replay.raw import raw_from_bag

    rec = _synthetic_recording(1 / 6 if quick else 2.0)
    clk = _Clock()
    r = BagRecorder(tmp / "load_bag", "mcap", min_free_mb=1)
    r.open(_ctx(tmp, clk))
    for item in rec.sent:
        clk.t = item.t_sim_ns
        r._raw(item.port, 0, item.data)
    r.close()
    t0 = time.perf_counter()
    back = raw_from_bag(tmp / "load_bag")
    return {"replay_load_s": round(time.perf_counter() - t0, 2), "replay_load_items": len(back.sent)}


def run(quick: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        out: dict[str, Any] = {}
        out.update(_bag_write(quick, tmp))
        out.update(_zenoh(quick, tmp))
        out.update(_replay(quick, tmp))
        out.update(_replay(quick, tmp, realtime_s=10.0 if quick else 30.0))
        out.update(_replay_load(quick, tmp))
        return out
