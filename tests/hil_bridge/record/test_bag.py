"""The ``--record`` peer: bags read back by other people's readers (rosbags AnyReader, Foxglove's mcap
and mcap-ros2-support), raw bytes from real ptys, a real SIGKILL of a writing process, a real full disk."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.record.bag import BagRecorder, recover, scan_mcap
from hil_bridge.run.peer import Delivered

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, START, Clock, context, samples, state

REPO = Path(__file__).resolve().parents[3]


def _record(path: Path, fmt: str, cycles: int = 20) -> BagRecorder:
    clk = Clock()
    ctx = context(path.parent, clk)
    r = BagRecorder(path, fmt, min_free_mb=1)
    r.open(ctx)
    for c in range(1, cycles + 1):
        clk.t = c * 4 * NS
        r.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
        r.on_cycle(clk.t, state(clk.t))
    ctx.log("watchdog: no command for 30 s: failsafe surface")
    r.on_end(clk.t, "duration")
    r.close()
    return r


def _read_any(path: Path) -> dict[str, list[tuple[int, Any]]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as rd:
        for con, t, raw in rd.messages():
            out.setdefault(con.topic, []).append((t, rd.deserialize(raw, con.msgtype)))
    return out


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3", "ros1"])
def test_every_format_reads_back_in_rosbags_anyreader(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / ("run.bag" if fmt == "ros1" else "run")
    r = _record(path, fmt)
    assert r.summary()["record"]["lost"] == 0
    got = _read_any(path)
    utc0 = int(START.timestamp() * NS)
    fixes = got["/glider/gps/fix"]
    assert len(fixes) == 20
    t, fix = fixes[0]
    assert t == utc0 + 4 * NS  # bag time: simulation time as UTC
    assert fix.header.stamp.sec == (utc0 + 4 * NS) // NS
    assert fix.latitude == pytest.approx(47.5 + 4e-6) and fix.position_covariance[0] == pytest.approx(1.44)
    p = got["/glider/pressure/pressure"][0][1]
    assert p.fluid_pressure == pytest.approx((10.04 + 10.1325) * 1e4)
    assert got["/glider/pressure/temperature"][0][1].temperature == 4.5
    assert got["/glider/altimeter/range"][0][1].range == pytest.approx(29.96)
    dvl = got["/glider/dvl/dvl"][0][1]
    assert dvl.velocity_mode == 1 and dvl.velocity.x == pytest.approx(0.3) and dvl.velocity.z == pytest.approx(0.1)
    assert list(dvl.range) == pytest.approx([35.0, 35.1, 34.9, 35.2]) and dvl.num_good_beams == 4
    assert got["/glider/usbl/usbl"][0][1].slant_range_m == 300.0
    imu = got["/glider/imu/imu"][0][1]
    assert imu.angular_velocity.y == pytest.approx(-0.02)  # FRD -> FLU
    odom = got["/glider/truth/odom"][-1][1]
    assert odom.pose.pose.position.x == pytest.approx(0.1 * 80)  # east
    assert odom.pose.pose.position.z == pytest.approx(-8.0)  # up = -down
    assert "/ship/truth/odom" in got
    sp = got["/glider/setpoints"][0][1]
    assert sp.pump_cc == 100.0 and sp.battery_m == 0.01
    texts = [m.text for _, m in got["/events"]]
    assert any("watchdog" in x for x in texts) and texts[-1] == "end: duration"
    assert '"rig": "test"' in got["/hil_bridge/run_info"][0][1].data


def test_mcap_reads_in_foxglove_libraries(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    _record(tmp_path / "run", "mcap")
    (f,) = (tmp_path / "run").glob("*.mcap")
    with f.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        topics: dict[str, int] = {}
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/glider/dvl/dvl":
                assert schema.name == "marine_acoustic_msgs/msg/Dvl"
                assert decoded.velocity.x == pytest.approx(0.3)
            if channel.topic == "/glider/usbl/usbl":
                assert decoded.relative_ned.x == 200.0
    assert topics["/glider/gps/fix"] == 20 and topics["/glider/truth/odom"] == 20


def test_raw_bytes_of_a_real_pty_in_both_directions(tmp_path: Path) -> None:
    clk = Clock()
    ctx = context(tmp_path, clk)
    r = BagRecorder(tmp_path / "bag", "mcap", min_free_mb=1)
    r.open(ctx)
    port = ctx.open_port("gps", "pty://ttyGPS")
    fd = os.open(str(tmp_path / "ttyGPS"), os.O_RDWR | os.O_NOCTTY)
    try:
        port.pump()
        clk.t = 2 * NS
        assert port.send(b"$GPGGA,1*00\r\n")
        port.pump()
        os.write(fd, b"$PUBX,00*33\r\n")
        got = b""
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not got:
            port.pump()
            got = port.recv() or b""
        assert got == b"$PUBX,00*33\r\n"
        assert os.read(fd, 100) == b"$GPGGA,1*00\r\n"
    finally:
        os.close(fd)
        port.close()
        r.close()
    raws = [m for _, m in _read_any(tmp_path / "bag")["/raw/gps"]]
    assert [(m.direction, bytes(m.data), m.sim_ns) for m in raws] == [
        (0, b"$GPGGA,1*00\r\n", 2 * NS), (1, b"$PUBX,00*33\r\n", 2 * NS)]
    assert all(abs(m.wall_ns - time.time_ns()) < 3600 * NS for m in raws)


WRITER = r"""
import sys
sys.path.insert(0, sys.argv[2])
from pathlib import Path
from helpers import NS, Clock, context, samples, state
from hil_bridge.record.bag import BagRecorder
from hil_bridge.run.peer import Delivered
clk = Clock()
ctx = context(Path(sys.argv[1]).parent, clk)
r = BagRecorder(Path(sys.argv[1]), "mcap", min_free_mb=1)
r.open(ctx)
c = 0
while True:
    c += 1
    clk.t = c * NS // 2
    r.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
    if c % 2 == 0:
        r.on_cycle(clk.t, state(clk.t))
    print(clk.t, flush=True)
"""


def test_sigkill_mid_run_loses_at_most_the_last_simulated_second(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(bag), str(Path(__file__).parent)],
                            stdout=subprocess.PIPE, text=True, cwd=REPO,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.stdout is not None
    reached = 0
    while reached < 30 * NS:
        line = proc.stdout.readline()
        assert line, "writer died"
        reached = int(line)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (bag / "metadata.yaml").exists()  # really killed: rosbags never closed it
    # Foxglove's stream reader reads the killed file up to where it stops
    (f,) = bag.glob("*.mcap")
    fixes = [t for topic, _, _, _, t, _ in scan_mcap(f) if topic == "/glider/gps/fix"]
    utc0 = int(START.timestamp() * NS)
    older = {utc0 + k * NS // 2 for k in range(1, 2 * reached // NS - 2)}  # every sample older than reached - 1 s
    assert older <= set(fixes)
    rec = recover(bag)
    assert rec.out == tmp_path / "run-recovered"
    got = _read_any(rec.out)
    assert older <= {t for t, _ in got["/glider/gps/fix"]}
    assert got["/glider/dvl/dvl"][0][1].velocity.x == pytest.approx(0.3)
    # the recovered bag is complete: Foxglove's indexed reader sees a summary
    from mcap.reader import make_reader

    (g,) = rec.out.glob("*.mcap")
    with g.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == rec.messages


def test_killed_sqlite3_bag_recovers(tmp_path: Path) -> None:
    bag = tmp_path / "db"
    clk = Clock()
    r = BagRecorder(bag, "sqlite3", min_free_mb=1)
    r.open(context(tmp_path, clk))
    for c in range(1, 6):
        clk.t = c * 4 * NS
        r.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
    # no close: as after a kill (committed each simulated second)
    rec = recover(bag)
    assert rec.topics["/glider/gps/fix"] == 5


def test_truncated_and_garbage_mcap_recover_what_is_whole(tmp_path: Path) -> None:
    _record(tmp_path / "run", "mcap", cycles=40)
    (f,) = (tmp_path / "run").glob("*.mcap")
    data = f.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    rec = recover(cut)
    assert rec.stopped is not None and "stopped at byte" in rec.stopped
    assert 0 < rec.topics["/glider/gps/fix"] < 40
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(Exception, match="no readable message"):
        recover(junk)


def test_bad_paths_are_one_line_errors_before_the_clock_starts(tmp_path: Path) -> None:
    ctx = context(tmp_path, Clock())
    (tmp_path / "file").write_text("x")
    for path, what in [(tmp_path / "file" / "bag", "not a directory"), (tmp_path / "file", "exists already")]:
        with pytest.raises(ConfigError, match=what) as e:
            BagRecorder(path, "mcap").open(ctx)
        assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="MB free"):
        BagRecorder(tmp_path / "b", "mcap", min_free_mb=1e12).open(ctx)


@pytest.fixture
def small_fs(tmp_path: Path) -> Any:
    mnt = tmp_path / "small"
    mnt.mkdir()
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=192k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {p.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


def test_disk_full_mid_run_stops_the_recording_not_the_run(tmp_path: Path, small_fs: Path) -> None:
    clk = Clock()
    lines: list[str] = []
    ctx = context(tmp_path, clk, lines)
    r = BagRecorder(small_fs / "bag", "mcap", min_free_mb=0.01)
    r.open(ctx)
    for c in range(1, 400):  # far more than 192 kB
        clk.t = c * 4 * NS
        r.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
        r.on_cycle(clk.t, state(clk.t))
    r.on_end(clk.t, "duration")
    r.close()
    s = r.summary()["record"]
    assert s["error"] and s["lost"] > 0 and s["messages"] > 0
    assert sum("recording stopped" in x for x in lines) == 1
    # what was flushed before the disk filled is there
    rec = recover(small_fs / "bag", tmp_path / "rec")
    assert rec.topics["/glider/gps/fix"] > 10
    assert not math.isnan(rec.last_ns or math.nan)


def test_can_frames_in_both_directions(tmp_path: Path) -> None:
    from hil_bridge.transports import open_transport
    from hil_bridge.transports.can_bus import CanFrame

    clk = Clock()
    ctx = context(tmp_path, clk)
    r = BagRecorder(tmp_path / "bag", "mcap", min_free_mb=1)
    r.open(ctx)
    port = ctx.open_port("actuators", "can://virtual/hb-record")
    other = open_transport("can://virtual/hb-record", run_dir=tmp_path).open()
    try:
        clk.t = 3 * NS
        assert port.send(CanFrame(0x18FF0102, b"\x01\x02\x03", True))
        assert other.send(CanFrame(0x123, b"\xaa", False))
        got = None
        deadline = time.monotonic() + 5
        while got is None and time.monotonic() < deadline:
            got = port.recv()
        assert got == CanFrame(0x123, b"\xaa", False)
    finally:
        other.close()
        port.close()
        r.close()
    frames = [m for _, m in _read_any(tmp_path / "bag")["/can/actuators"]]
    assert [(m.direction, m.can_id, m.extended, bytes(m.data)) for m in frames] == [
        (0, 0x18FF0102, True, b"\x01\x02\x03"), (1, 0x123, False, b"\xaa")]


def test_bag_cli_recover_and_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hil_bridge.cli import main

    clk = Clock()
    r = BagRecorder(tmp_path / "killed", "mcap", min_free_mb=1)
    r.open(context(tmp_path, clk))
    for c in range(1, 11):
        clk.t = c * 4 * NS
        r.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
    # never closed: what a killed run leaves
    assert main(["bag", "recover", str(tmp_path / "killed"), "--out", str(tmp_path / "fixed")]) == 0
    out = capsys.readouterr().out
    assert f"{tmp_path / 'fixed'}:" in out and "messages on" in out
    assert main(["bag", "info", str(tmp_path / "fixed")]) == 0
    info = capsys.readouterr().out
    assert "/glider/gps/fix\tsensor_msgs/msg/NavSatFix\t10" in info
    assert main(["bag", "recover", str(tmp_path / "nothing")]) == 2
    assert "no such bag" in capsys.readouterr().err


def test_sigkill_of_a_ros1_writer_recovers(tmp_path: Path) -> None:
    bag = tmp_path / "run.bag"
    script = WRITER.replace('"mcap"', '"ros1"')
    proc = subprocess.Popen([sys.executable, "-c", script, str(bag), str(Path(__file__).parent)],
                            stdout=subprocess.PIPE, text=True, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.stdout is not None
    reached = 0
    while reached < 20 * NS:
        line = proc.stdout.readline()
        assert line, "writer died"
        reached = int(line)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    from rosbags.highlevel import AnyReader

    with pytest.raises(Exception), AnyReader([bag]) as rd:  # noqa: B017 (rosbags needs the index it never wrote)
        list(rd.messages())
    rec = recover(bag)
    assert rec.out == tmp_path / "run-recovered.bag"
    got = _read_any(rec.out)
    utc0 = int(START.timestamp() * NS)
    older = {utc0 + k * NS // 2 for k in range(1, 2 * reached // NS - 2)}
    assert older <= {t for t, _ in got["/glider/gps/fix"]}
    assert got["/glider/gps/fix"][0][1].header.seq >= 1  # ROS 1 Header
