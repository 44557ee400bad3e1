"""Raw replay onto real ptys read by a separate process: a capture of the replay equals the recording,
from a bag and from ``.tap`` captures; a damaged bag replays what is readable and says where it stopped."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil_bridge.record.bag import BagRecorder
from hil_bridge.replay.build import ReplayOptions, build_raw_ports, run_replay
from hil_bridge.replay.raw import raw_from_bag, raw_from_taps
from hil_bridge.run.peer import RunContext
from hil_bridge.timing import Mode
from hil_bridge.transports.tap import Direction, Tap, read_tap

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, Clock, context, write_field_bag

HERE = Path(__file__).parent
PORTS = {"gps": "pty://ttyGPS?max_backlog=8192", "dvl": "pty://ttyDVL?max_backlog=8192"}


def _reader(run_dir: Path, out: Path, total: int) -> subprocess.Popen[str]:
    out.mkdir(parents=True, exist_ok=True)
    p = subprocess.Popen([sys.executable, str(HERE / "ptyreader.py"), str(out), str(total),
                          str(run_dir / "ttyGPS"), str(run_dir / "ttyDVL")], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    return p


def _open(ctx: RunContext) -> dict[str, Any]:
    return {name: ctx.open_port(name, url) for name, url in PORTS.items()}


def _wait_peer(ports: dict[str, Any]) -> None:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not all(p.room() is not None for p in ports.values()):
        for p in ports.values():
            p.pump()
        time.sleep(0.01)


def _traffic() -> list[tuple[int, str, bytes]]:
    rng = np.random.default_rng(7)
    out = []
    for k in range(300):
        t = k * NS // 4
        out.append((t, "gps", f"$GPGGA,{k:06d},4730.0,N,05300.0,W,1,08,1.0,0.0,M,0.0,M,,*00\r\n".encode()))
        if k % 2 == 0:
            out.append((t, "dvl", rng.integers(0, 256, int(rng.integers(50, 400)), dtype=np.uint8).tobytes()))
    return out


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes, bytes]:
    """A run that sent the traffic on two ptys, recorded as a bag and as .tap captures."""
    tmp = tmp_path_factory.mktemp("rec")
    clk = Clock()
    ctx = context(tmp / "run", clk)
    (tmp / "run").mkdir()
    rec = BagRecorder(tmp / "bag", "mcap", min_free_mb=1)
    rec.open(ctx)
    ctx.transport_hooks.append(lambda name, t: Tap(t, tmp / "cap" / f"{name}.tap", clk))
    ports = _open(ctx)
    traffic = _traffic()
    reader = _reader(tmp / "run", tmp / "readA", sum(len(d) for _, _, d in traffic))
    _wait_peer(ports)
    for t, name, data in traffic:
        clk.t = t
        while (room := ports[name].room()) is not None and room < len(data):
            ports[name].pump()
            time.sleep(0.001)
        assert ports[name].send(data)
    reader.wait(30)
    for p in ports.values():
        p.close()
    rec.close()
    return tmp, (tmp / "readA" / "ttyGPS.bin").read_bytes(), (tmp / "readA" / "ttyDVL.bin").read_bytes()


def _replay(tmp: Path, source: Any, mode: str = "max", speed: float = 1.0) -> tuple[Path, dict[str, Any]]:
    """The replay as the command runs it: the run loop, the recording as its source, the ports as peers."""
    clk = Clock()
    built = build_raw_ports(source, PORTS, ReplayOptions(mode=Mode(mode), speed=speed, run_dir=tmp / "run",
                                                         wait_for_readers_s=10.0, log=lambda s: None))
    built.context.transport_hooks.append(lambda name, t: Tap(t, tmp / "cap" / f"{name}.tap", clk))
    total = sum(len(i.data) for i in source.sent)
    readers: list[subprocess.Popen[str]] = []
    summary, report = run_replay(built, on_open=lambda ctx: readers.append(_reader(tmp / "run", tmp / "read", total)))
    assert report is None and summary["error"] is None and summary["ended_by"] == "replay finished"
    readers[0].wait(30)
    return tmp, summary["replay"]


def _sent(tap: Path) -> list[bytes]:
    return [r.payload for r in read_tap(tap) if r.direction == Direction.SENT]  # type: ignore[misc]


def test_replay_of_a_bag_equals_the_recording(recording: tuple[Path, bytes, bytes], tmp_path: Path) -> None:
    src, gps, dvl = recording
    rec = raw_from_bag(src / "bag")
    assert rec.stopped is None and len(rec.sent) == 450
    out, result = _replay(tmp_path, rec)
    assert result["dropped"] == 0 and result["items"] == 450
    # the capture of the replay equals the capture of the recording, item by item, on each port
    for name in ("gps", "dvl"):
        assert _sent(out / "cap" / f"{name}.tap") == _sent(src / "cap" / f"{name}.tap")
    # and the far side read the same bytes
    assert (out / "read" / "ttyGPS.bin").read_bytes() == gps
    assert (out / "read" / "ttyDVL.bin").read_bytes() == dvl


def test_replay_of_tap_captures_equals_the_recording(recording: tuple[Path, bytes, bytes], tmp_path: Path) -> None:
    src, gps, dvl = recording
    rec = raw_from_taps(sorted((src / "cap").glob("*.tap")))
    out, result = _replay(tmp_path, rec, mode="speed", speed=200.0)
    assert result["dropped"] == 0 and result["items"] == 450 and result["lateness_us"]["p50"] >= 0
    assert (out / "read" / "ttyGPS.bin").read_bytes() == gps
    assert (out / "read" / "ttyDVL.bin").read_bytes() == dvl
    assert [i.t_sim_ns for i in rec.sent] == sorted(i.t_sim_ns for i in rec.sent)


def test_truncated_bag_replays_what_is_readable(recording: tuple[Path, bytes, bytes], tmp_path: Path) -> None:
    src, gps, _ = recording
    (f,) = (src / "bag").glob("*.mcap")
    data = f.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    rec = raw_from_bag(cut)
    assert rec.stopped is not None and "stopped at byte" in rec.stopped
    got = b"".join(i.data for i in rec.sent if i.port == "gps")  # type: ignore[misc]
    assert 0 < len(got) < len(gps) and gps.startswith(got)


def test_a_bag_without_raw_bytes_is_one_line(tmp_path: Path) -> None:
    from hil_bridge.errors import ConfigError

    path = write_field_bag(tmp_path / "field.mcap")
    with pytest.raises(ConfigError, match="no raw port bytes"):
        raw_from_bag(path)


def test_raw_replay_in_the_run_loop_sends_each_item_in_the_cycle_that_reaches_it(
        recording: tuple[Path, bytes, bytes], tmp_path: Path) -> None:
    """Max speed: the loop delivers a control cycle's items at once; none goes out before its cycle."""
    from hil_bridge.rig import load_rig

    src, gps, dvl = recording
    rec = raw_from_bag(src / "bag")
    rig = load_rig("loopback")  # 4 s control cycles
    built = build_raw_ports(rec, PORTS, ReplayOptions(mode=Mode.MAX, run_dir=tmp_path / "run", wait_for_readers_s=10.0,
                                                      log=lambda s: None), rig=rig)
    period = built.context.period_ns
    assert period == 4 * NS
    source = built.source
    built.context.transport_hooks.append(lambda name, t: Tap(t, tmp_path / "cap" / f"{name}.tap", lambda: source.t_ns))
    readers: list[subprocess.Popen[str]] = []
    summary, _ = run_replay(built, on_open=lambda ctx: readers.append(
        _reader(tmp_path / "run", tmp_path / "read", len(gps) + len(dvl))))
    readers[0].wait(30)
    assert summary["ended_by"] == "replay finished" and summary["replay"]["dropped"] == 0
    # each item went out while the loop was at the end of the cycle holding its recorded time, never before
    for name in ("gps", "dvl"):
        sent = [r for r in read_tap(tmp_path / "cap" / f"{name}.tap") if r.direction == Direction.SENT]
        want = [(i.t_sim_ns // period + 1) * period for i in rec.sent if i.port == name]
        assert [r.t_sim_ns for r in sent] == want
    assert (tmp_path / "read" / "ttyGPS.bin").read_bytes() == gps
    assert (tmp_path / "read" / "ttyDVL.bin").read_bytes() == dvl
