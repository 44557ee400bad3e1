"""``hil-bridge run --record`` end to end: the real run loop, the loopback flight computer, a bridge process.

The bags are read back by other people's readers (rosbags' AnyReader, Foxglove's mcap + mcap-ros2-support),
including after SIGKILL of the bridge's whole process group and ``hil-bridge bag recover``.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
NS = 1_000_000_000
START = datetime(2024, 6, 1, 12, 0, 0, tzinfo=UTC)  # the loopback rig's start time
UTC0 = int(START.timestamp()) * NS
SENSOR_TYPES = {
    "/glider/gps/fix": "sensor_msgs/msg/NavSatFix",
    "/glider/pressure/pressure": "sensor_msgs/msg/FluidPressure",
    "/glider/pressure/temperature": "sensor_msgs/msg/Temperature",
    "/glider/altimeter/range": "sensor_msgs/msg/Range",
    "/glider/dvl/dvl": "marine_acoustic_msgs/msg/Dvl",
    "/ship/usbl/usbl": "hil_bridge_msgs/msg/UsblFix",
    "/glider/truth/odom": "nav_msgs/msg/Odometry",
    "/glider/truth/fix": "sensor_msgs/msg/NavSatFix",
    "/glider/setpoints": "hil_bridge_msgs/msg/Actuators",
    "/raw/flight_computer": "hil_bridge_msgs/msg/RawBytes",
    "/raw/gps": "hil_bridge_msgs/msg/RawBytes",
}


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def _bridge(*args: str) -> list[str]:
    return [sys.executable, "-m", "hil_bridge.cli", "run", "--no-progress", *args]


def _any_reader(path: Path) -> tuple[Counter[tuple[str, str]], dict[str, list[tuple[int, object]]]]:
    from rosbags.highlevel import AnyReader

    counts: Counter[tuple[str, str]] = Counter()
    msgs: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as rd:
        for con, t, raw in rd.messages():
            counts[(con.topic, con.msgtype)] += 1
            if con.topic in ("/glider/truth/odom", "/raw/flight_computer", "/glider/gps/fix", "/events"):
                msgs.setdefault(con.topic, []).append((t, rd.deserialize(raw, con.msgtype)))
    return counts, msgs


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3", "ros1"])
def test_run_record_reads_back_in_anyreader(tmp_path: Path, fmt: str) -> None:
    bag = tmp_path / ("run.bag" if fmt == "ros1" else "run")
    done = subprocess.run(_bridge("--max-speed", "--duration", "2m", "--record", str(bag), "--record-format", fmt),
                          cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    counts, msgs = _any_reader(bag)
    types = {topic: mt for topic, mt in counts}
    for topic, mt in SENSOR_TYPES.items():
        assert types.get(topic) == mt, (topic, sorted(types))
    # truth every control cycle (4 s), stamped start UTC + simulation time
    odom = [t for t, _ in msgs["/glider/truth/odom"]]
    assert odom[0] >= UTC0 and odom[-1] <= UTC0 + 120 * NS
    assert all(b - a == 4 * NS for a, b in itertools.pairwise(odom))
    assert len(odom) >= 29
    # the flight computer's bytes in both directions: the bridge's ticks out, its commands in
    dirs = {m.direction for _, m in msgs["/raw/flight_computer"]}
    assert {0, 1} <= dirs
    sent = b"".join(bytes(m.data) for _, m in msgs["/raw/flight_computer"] if m.direction == 0)
    got = b"".join(bytes(m.data) for _, m in msgs["/raw/flight_computer"] if m.direction == 1)
    assert b"$HBTIM" in sent and b"$HBACT" in got
    assert any("duration" in m.text for _, m in msgs["/events"])


def test_run_record_reads_in_foxglove_libraries(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "run"
    done = subprocess.run(_bridge("--max-speed", "--duration", "1m", "--record", str(bag)),
                          cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (f,) = bag.glob("*.mcap")
    seen: Counter[str] = Counter()
    fixed = 0
    with f.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, ros in reader.iter_decoded_messages():
            seen[channel.topic] += 1
            assert message.log_time >= UTC0
            if channel.topic == "/glider/gps/fix" and ros.status.status >= 0:  # no fix (NaN) while acquiring
                assert 40.0 < ros.latitude < 60.0 and ros.header.frame_id == "gps"
                fixed += 1
            if channel.topic == "/glider/dvl/dvl":
                assert len(ros.range) == 4
    assert fixed > 0
    assert seen["/glider/gps/fix"] > 10 and seen["/glider/dvl/dvl"] > 10 and seen["/raw/flight_computer"] > 10


def _odom_stamps_in_killed(f: Path) -> list[int]:
    from hil_bridge.record.bag import scan_mcap

    return [t for topic, *_rest, t, _ in scan_mcap(f) if topic == "/glider/truth/odom"]


def test_sigkill_of_the_bridge_then_bag_recover(tmp_path: Path) -> None:
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    bag = tmp_path / "killed"
    proc = subprocess.Popen(_bridge("--speed", "20", "--duration", "30m", "--record", str(bag)), cwd=tmp_path,
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        reached: list[int] = []
        while time.monotonic() < deadline:
            files = list(bag.glob("*.mcap")) if bag.exists() else []
            reached = _odom_stamps_in_killed(files[0]) if files else []
            if reached and reached[-1] >= UTC0 + 40 * NS:
                break
            assert proc.poll() is None, "the bridge ended before it was killed"
            time.sleep(0.2)
        assert reached, "nothing recorded in time"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the bridge and its loopback flight computer, no clean-up at all
        proc.wait()
    assert not (bag / "metadata.yaml").exists()  # really killed: rosbags never closed it
    (f,) = bag.glob("*.mcap")
    # Foxglove's stream reader reads the killed file up to where it stops
    n_stream = 0
    with f.open("rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                n_stream += isinstance(rec, Message)
        except Exception:
            pass
    done = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "bag", "recover", str(bag)], cwd=tmp_path,
                          env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "killed-recovered"
    counts, msgs = _any_reader(out)
    assert sum(counts.values()) >= n_stream > 0
    odom = [t for t, _ in msgs["/glider/truth/odom"]]
    # every cycle from the start to the last one written before the kill (at least what we saw before killing)
    assert odom[0] == UTC0 + 4 * NS and odom[-1] >= reached[-1]
    assert all(b - a == 4 * NS for a, b in itertools.pairwise(odom))
    # the other streams reach within a second of the truth's last stamp (at most the last second is lost)
    fixes = [t for t, _ in msgs["/glider/gps/fix"]]
    assert fixes[-1] >= odom[-1] - NS


def test_unwritable_record_path_is_one_line_before_the_clock_starts(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    summary = tmp_path / "summary.json"
    for bad, why in ((tmp_path / "file" / "bag", "is not a directory"), (tmp_path / "file", "exists already"),
                     (tmp_path / "nodir" / "bag", "is not a directory")):
        done = subprocess.run(_bridge("--max-speed", "--duration", "1m", "--summary", str(summary),
                                      "--record", str(bad)), cwd=tmp_path, env=_env(), capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 2
        lines = [ln for ln in done.stderr.strip().splitlines() if not ln.startswith("compiling")]  # first run only
        assert len(lines) == 1 and why in lines[0] and lines[0].startswith("hil-bridge run: --record")
        assert done.stdout == "" and not summary.exists()  # nothing ran
    done = subprocess.run(_bridge("--max-speed", "--duration", "1m", "--record", str(tmp_path / "big"),
                                  "--record-min-free-mb", "1e12"), cwd=tmp_path, env=_env(), capture_output=True,
                          text=True, timeout=120)
    lines = [ln for ln in done.stderr.splitlines() if not ln.startswith("compiling")]
    assert done.returncode == 2 and "MB free" in lines[0] and len(lines) == 1


def test_regression_against_a_lockstep_bag_recording(tmp_path: Path) -> None:
    """``hil-bridge run --lockstep --record`` then ``hil-bridge replay BAG --lockstep``: the same loopback flight
    software passes, a changed controller gain fails with the first divergence printed."""
    bag = tmp_path / "dive"
    done = subprocess.run(_bridge("--lockstep", "--duration", "3m", "--record", str(bag)), cwd=tmp_path, env=_env(),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr

    def replay(run_dir: str, *extra: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "hil_bridge.cli", "replay", str(bag), "loopback", "--lockstep",
                               "--run-dir", str(tmp_path / run_dir), *extra], cwd=tmp_path, env=_env(),
                              capture_output=True, text=True, timeout=300)

    same = replay("a")
    assert same.returncode == 0, same.stdout[-2000:] + same.stderr
    assert "PASS" in same.stdout or '"passed": true' in same.stdout
    changed = replay("b", "--fc-set", "heading_gain=0.8")
    assert changed.returncode == 1, changed.stdout[-2000:] + changed.stderr
    assert "first divergence at t=" in changed.stdout and "rudder_deg" in changed.stdout
