"""Decoded replay: bags written by other writers (Foxglove's mcap-ros2-support, rosbags' ROS 1 writer) and by
our recorder become samples that the rig's instrument profiles encode; the NMEA that comes out of a real
pty is parsed by pynmea2 and matches the bag."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pynmea2
import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.instruments.stream import InstrumentStream
from hil_bridge.replay.decoded import BagSampleSource, parse_map, rig_instruments
from hil_bridge.rig import load_rig
from sim_core.samples import AltimeterSample, GpsSample, PressureSample
from sim_core.vehicles.base import ActuatorSetpoints

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, Clock, context, write_field_bag, write_ros1_bag

RIG = load_rig("loopback")


def _cycles(src: BagSampleSource, period_ns: int = 4 * NS) -> list[tuple[int, str, str, object]]:
    out = []
    while not src.finished:
        out.extend(src.advance(period_ns).samples())
    return out


def test_foxglove_written_bag_feeds_the_rig_gps_pressure_and_altimeter(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap")
    src = BagSampleSource(bag, rig_instruments(RIG), parse_map(["/fix=gps", "/depth=pressure", "/alt=altimeter"]),
                          lat_deg=47.5)
    items = _cycles(src)
    gps = [s for _, _, n, s in items if n == "gps"]
    assert len(gps) == 60 and isinstance(gps[0], GpsSample)
    assert gps[10].lat_deg == pytest.approx(47.5001) and gps[10].t_ns == 10 * NS
    prs = [s for _, _, n, s in items if n == "pressure"]
    assert isinstance(prs[20], PressureSample) and prs[20].pressure_dbar == pytest.approx(10.0)
    assert prs[20].depth_m == pytest.approx(9.93, abs=0.05)  # TEOS-10 at 47.5 N
    alt = [s for _, _, n, s in items if n == "altimeter"]
    assert isinstance(alt[4], AltimeterSample) and alt[4].range_m == 39.0
    # /imu and /battery are not mapped: counted, not replayed
    assert src.summary()["replay"]["unknown_types"] == {"sensor_msgs/msg/Imu": 60, "sensor_msgs/msg/BatteryState": 60}


def test_navsatfix_becomes_ublox_nmea_on_a_real_pty(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap", n=20)
    src = BagSampleSource(bag, rig_instruments(RIG), {"/fix": "gps"})
    gps_spec = next(i for i in RIG.instruments if i.name == "gps")
    stream = InstrumentStream(gps_spec.profile)
    ctx = context(tmp_path, Clock())
    port = ctx.open_port("gps", "pty://ttyGPS?max_backlog=65536")
    fd = os.open(str(tmp_path / "ttyGPS"), os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        port.pump()
        for t, _, _, s in _cycles(src):
            for e in stream.on_sample(t, {GpsSample: s}):
                assert port.send(e.data)
        got = b""
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            port.pump()
            try:
                got += os.read(fd, 65536)
            except BlockingIOError:
                if got.endswith(b"\n") and got.count(b"GGA") >= 20:
                    break
                time.sleep(0.01)
    finally:
        os.close(fd)
        port.close()
    ggas = [pynmea2.parse(line) for line in got.decode().splitlines() if "GGA" in line]
    assert len(ggas) == 20
    assert ggas[7].latitude == pytest.approx(47.5 + 7e-5, abs=1e-6)
    assert ggas[7].longitude == pytest.approx(-53.0 - 7e-5, abs=1e-6)
    assert ggas[7].timestamp.second == 7  # the bag's header stamp is the fix time


def test_ros1_bag_by_rosbags_writer(tmp_path: Path) -> None:
    bag = write_ros1_bag(tmp_path / "field.bag")
    src = BagSampleSource(bag, rig_instruments(RIG), {"/gps/fix": "gps", "/pressure": "pressure"}, lat_deg=10.0)
    items = _cycles(src)
    gps = [s for _, _, n, s in items if n == "gps"]
    assert len(gps) == 30 and gps[3].lat_deg == pytest.approx(10.0003)
    prs = [s for _, _, n, s in items if n == "pressure"]
    assert prs[5].pressure_dbar == pytest.approx(5.0)


def test_our_own_recording_maps_itself(tmp_path: Path) -> None:
    from test_bag import _record

    _record(tmp_path / "run", "mcap")
    src = BagSampleSource(tmp_path / "run", rig_instruments(RIG))
    routes = {r.topic: r.instrument for r in src.routes}
    assert routes == {"/glider/gps/fix": "gps", "/glider/pressure/pressure": "pressure",
                      "/glider/altimeter/range": "altimeter", "/glider/dvl/dvl": "dvl", "/glider/usbl/usbl": "usbl"}
    items = _cycles(src)
    dvl = [s for _, _, n, s in items if n == "dvl"]
    assert dvl and dvl[0].bottom_valid and dvl[0].bt_vel_ship[1] == pytest.approx(0.3)
    usbl = [s for _, v, n, s in items if n == "usbl"]
    assert usbl and usbl[0].slant_range_m == 300.0 and usbl[0].relative_ned_m == (200.0, 200.0, 50.0)
    st = src.state(ActuatorSetpoints())
    assert st.eta[2] == pytest.approx(8.0)  # depth from the recorded truth (0.1 m/s for 80 s)
    assert st.eta[1] == pytest.approx(8.0)  # east


def test_bad_maps_are_one_line(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap", n=3)
    inst = rig_instruments(RIG)
    with pytest.raises(ConfigError, match="no instrument 'sonar'"):
        BagSampleSource(bag, inst, {"/fix": "sonar"})
    with pytest.raises(ConfigError, match="cannot feed"):
        BagSampleSource(bag, inst, {"/fix": "pressure"})
    with pytest.raises(ConfigError, match="no topic"):
        BagSampleSource(bag, inst, {"/nope": "gps"})
    with pytest.raises(ConfigError, match="TOPIC=INSTRUMENT"):
        parse_map(["/fix"])


def test_replay_command_decoded_mode_onto_a_pty_read_by_another_process(tmp_path: Path) -> None:
    import subprocess

    here = Path(__file__).parent
    bag = write_field_bag(tmp_path / "field.mcap", n=12)
    proc = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "replay", str(bag), "loopback", "--map",
                             "/fix=gps", "--map", "/nope=gps", "--run-dir", str(tmp_path / "run")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=here.parents[2])
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and err.strip().endswith("the bag has no topic '/nope'") and "\n" not in err.strip()
    proc = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "replay", str(bag), "loopback", "--map",
                             "/fix=gps", "--speed", "50", "--run-dir", str(tmp_path / "run")],
                            stdout=subprocess.PIPE, text=True, cwd=here.parents[2])
    assert proc.stdout is not None
    ports = json.loads(proc.stdout.readline())["ports"]
    assert set(ports) == {"gps"}
    reader = subprocess.run([sys.executable, str(here / "ptyreader.py"), str(tmp_path), "100000000", ports["gps"]],
                            capture_output=True, text=True, timeout=60)
    summary = json.loads(proc.communicate(timeout=60)[0])
    assert reader.returncode == 0 and summary["dropped"] == 0
    text = (tmp_path / Path(ports["gps"]).name).with_suffix(".bin").read_bytes().decode()
    ggas = [pynmea2.parse(line) for line in text.splitlines() if "GGA" in line]
    assert len(ggas) == 12 and ggas[11].latitude == pytest.approx(47.5 + 11e-5, abs=1e-6)
    assert summary["unknown_types"]["sensor_msgs/msg/BatteryState"] == 12


def test_truncated_ros1_bag_replays_what_is_readable(tmp_path: Path) -> None:
    bag = write_ros1_bag(tmp_path / "field.bag", n=400)
    data = bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(len(data) * 0.7)])  # the index (at the end) and part of the chunks gone
    src = BagSampleSource(cut, rig_instruments(RIG), {"/gps/fix": "gps"}, lat_deg=10.0)
    gps = [s for _, _, n, s in _cycles(src) if n == "gps"]
    assert 0 < len(gps) < 400 and gps[5].lat_deg == pytest.approx(10.0005)
    assert src.stopped is not None and "stopped at byte" in src.stopped
