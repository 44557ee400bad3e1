"""The closed loop end to end: ``hil-bridge run`` as a real process, real ptys, the loopback flight
computer as a separate process, the bytes parsed on the far side by the project's parsers.

Thresholds:
* waypoints within 100 m of their true position (the issue's figure): the flight computer declares a
  waypoint reached when its dead reckoning comes within 50 m (the rig's ``waypoint_radius_m``); with
  DVL bottom lock the dead reckoning drifts by a few metres, so 100 m of truth leaves margin.
* decode errors: zero, exactly: every byte the bridge writes is a whole message, and in max mode the
  bridge never writes into a port whose reader is more than 2 kB behind.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.rig import load_rig

REPO = Path(__file__).resolve().parents[3]


def _run(tmp: Path, *args: str, timeout: float = 900.0) -> tuple[dict[str, Any], subprocess.CompletedProcess[str]]:
    summary = tmp / "summary.json"
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", *args, "--no-progress", "--run-dir", str(tmp / "run"),
           "--summary", str(summary)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=REPO)
    assert summary.exists(), proc.stderr[-3000:]
    return json.loads(summary.read_text()), proc


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    tmp = tmp_path_factory.mktemp("mission")
    # 2 h 30 min: the Slocum-like default glider (slocum-g2 at 0.22-0.25 m/s over ground) needs about
    # 2 h 10 min for the box; slocum-hybrid, which flew it in under two hours, glided unrealistically fast
    summary, proc = _run(tmp, "--max-speed", "--duration", "2h30m", "--capture", str(tmp / "cap"),
                         "--plots", str(tmp / "plots"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return summary, tmp


def test_loopback_mission_reaches_every_waypoint(mission: tuple[dict[str, Any], Path]) -> None:
    s, _ = mission
    m = s["mission"]
    assert s["mode"] == "max"
    assert m["waypoints_total"] == 4
    assert m["waypoints_reached"] == m["waypoints_total"], m
    for wp in m["waypoints"]:
        assert wp["true_distance_m"] < 100.0, wp
    assert m["surfacings"] >= 1 and m["gps_fixes"] >= 1
    assert s["sim_seconds"] <= 9000.0
    assert s["ended_by"].startswith("flight computer ended the mission"), s["ended_by"]


def test_every_stream_decoded_without_error(mission: tuple[dict[str, Any], Path]) -> None:
    s, _ = mission
    assert set(s["streams"]) == {"gps", "dvl", "altimeter", "pressure", "usbl"}
    for name, st in s["streams"].items():
        assert st["messages"] > 0, name
        assert st["decode_errors"] == 0, (name, st)
        # everything sent was read and parsed on the far side
        assert st["messages_decoded"] == st["messages"], (name, st)
        assert st["dropped_messages"] == 0, (name, st)


def test_actuator_commands_move_the_glider(mission: tuple[dict[str, Any], Path]) -> None:
    s, tmp = mission
    cmds = s["actuator_commands"]
    assert cmds["received"] > 1000 and cmds["rejected"] == 0
    rows = (tmp / "cap" / "truth.csv").read_text().splitlines()[1:]
    depth = [float(r.split(",")[5]) for r in rows]
    # the glider follows the dive/climb commands: it reaches the commanded 40 m and comes back up
    assert max(depth) > 35.0
    assert min(depth[len(depth) // 2:]) < 2.0
    east = [float(r.split(",")[4]) for r in rows]
    assert max(east) > 600.0  # the box's far side is 750 m east of the start
    acts = list(csv.DictReader((tmp / "cap" / "actuators.csv").open()))
    pumps = {round(float(r["cmd_pump_cc"])) for r in acts}
    m = load_rig("loopback").mission
    assert m is not None
    assert {round(m.dive_pump_cc), round(m.climb_pump_cc)} <= pumps  # dive and climb setpoints crossed the link


def test_capture_and_plots_written(mission: tuple[dict[str, Any], Path]) -> None:
    _, tmp = mission
    from hil_bridge.transports.tap import Direction, read_tap

    recs = list(read_tap(tmp / "cap" / "gps.tap"))
    sent = [r for r in recs if r.direction == Direction.SENT]
    assert sent and all(a.t_sim_ns <= b.t_sim_ns for a, b in itertools.pairwise(sent))
    assert b"".join(r.payload for r in sent[:20]).count(b"$GN") >= 5
    for name in ("depth.png", "track.png", "actuators.png"):
        assert (tmp / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the folder's index says what each file is and how to read a .tap; actuators.csv names its units
    index = (tmp / "cap" / "README.txt").read_text()
    assert "read_tap" in index and "HBTAP1" in index and "truth.csv" in index and "samples_<instrument>" in index
    header = (tmp / "cap" / "actuators.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["t_s", "cmd_pump_cc", "cmd_battery_mm", "cmd_rudder_deg", "cmd_thruster_pct"]
    assert all(h in index for h in header)


def test_gps_port_reopen_loses_nothing_else(tmp_path: Path) -> None:
    s, proc = _run(tmp_path, "--max-speed", "--duration", "15m", "--fc-reopen", "gps@300")
    assert proc.returncode == 0, proc.stderr[-3000:]
    fc = json.loads((tmp_path / "run" / "fc_status.json").read_text())
    gps = fc["streams"]["gps"]
    assert gps["reopens"] == 1 and gps["messages_after_reopen"] > 100  # the stream resumed
    assert gps["decode_errors"] == 0
    for name in ("dvl", "altimeter", "pressure", "usbl"):
        st = s["streams"][name]
        assert st["decode_errors"] == 0 and st["messages_decoded"] == st["messages"], (name, st)


def test_lockstep_runs_are_identical(tmp_path: Path) -> None:
    a, pa = _run(tmp_path / "a", "--lockstep", "--duration", "20m", "--seed", "7")
    b, pb = _run(tmp_path / "b", "--lockstep", "--duration", "20m", "--seed", "7")
    assert pa.returncode == 0 and pb.returncode == 0, pa.stderr[-2000:] + pb.stderr[-2000:]
    wall = {"wall_seconds", "rtf", "overruns", "ports", "flow_control_waits", "lag_waits"}

    def strip(s: dict[str, Any]) -> dict[str, Any]:
        out = {k: v for k, v in s.items() if k not in wall}
        out["streams"] = {k: {f: x for f, x in v.items() if f != "port"} for k, v in s["streams"].items()}
        return out

    assert a["mode"] == "lockstep"
    assert strip(a) == strip(b)
    c, _ = _run(tmp_path / "c", "--lockstep", "--duration", "20m", "--seed", "8")
    assert strip(c) != strip(a)  # the seed matters (so the comparison above can fail)


def _spawn(tmp: Path, *args: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", *args, "--no-progress", "--run-dir", str(tmp / "run"),
           "--summary", str(tmp / "summary.json")]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def _wait_for(path: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.05)


def test_killing_the_flight_computer_fires_the_failsafe(tmp_path: Path) -> None:
    proc = _spawn(tmp_path, "--max-speed", "--duration", "40m", "--capture", str(tmp_path / "cap"))
    status = tmp_path / "run" / "fc_status.json"
    _wait_for(status)  # written when the glider first changes phase, i.e. mid-run
    pid = json.loads(status.read_text())["pid"]
    os.kill(pid, signal.SIGKILL)
    _out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-3000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    ev = s["watchdog_events"]
    assert len(ev) == 1 and ev[0]["failsafe"] == "surface"
    rows = list(csv.DictReader((tmp_path / "cap" / "actuators.csv").open()))
    t_fire = ev[0]["t_s"]
    after = [r for r in rows if float(r["t_s"]) > t_fire + 1]
    # pump full up, no thrust
    assert after and all(float(r["cmd_pump_cc"]) == 300.0 and float(r["cmd_thruster_pct"]) == 0.0 for r in after)
    truth = (tmp_path / "cap" / "truth.csv").read_text().splitlines()[1:]
    assert float(truth[-1].split(",")[5]) < 1.5  # and the glider came up


def test_garbage_on_the_actuator_link_is_counted_and_ignored(tmp_path: Path) -> None:
    from hil_bridge.links.line_protocol import ActuatorCommand, encode

    proc = _spawn(tmp_path, "bench-pty", "--speed", "20", "--duration", "120s")
    link = tmp_path / "run" / "ttyFC"
    _wait_for(link)
    fd = os.open(link, os.O_RDWR | os.O_NOCTTY)
    good = [encode(ActuatorCommand(i, None, -150.0, 10.0, 5.0, 0.0)) for i in range(3)]
    bad = [
        b"$HBACT,9,,nan,1,2,3*00\r\n",  # bad checksum
        b"garbage without framing\r\n",
        b"$HBACT,10,,NaN,1.0,2.0,3.0*" + b"%02X" % _xor(b"HBACT,10,,NaN,1.0,2.0,3.0") + b"\r\n",  # NaN
        b"$HBACT,11,,1e5,1.0,2.0,3.0*" + b"%02X" % _xor(b"HBACT,11,,1e5,1.0,2.0,3.0") + b"\r\n",  # exponent
        b"$HBXYZ,1*" + b"%02X" % _xor(b"HBXYZ,1") + b"\r\n",  # unknown sentence
    ]
    clamp = encode(ActuatorCommand(3, None, 5000.0, 10.0, 5.0, 0.0))  # pump far beyond 300 cc
    for line in [good[0], *bad, good[1], clamp, good[2]]:
        os.write(fd, line)
    _out, err = proc.communicate(timeout=300)
    os.close(fd)
    assert proc.returncode == 0, err[-3000:]
    cmds = json.loads((tmp_path / "summary.json").read_text())["actuator_commands"]
    assert cmds["accepted"] == 4, cmds
    assert cmds["clamped"] == 1, cmds
    assert cmds["rejected"] == len(bad) - 1, cmds  # the unframed text is skipped as garbage, not a command


def _xor(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def test_realtime_runs_in_order_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    proc = _spawn(tmp_path, "--realtime", "--capture", str(tmp_path / "cap"))
    _wait_for(tmp_path / "run" / "fc_status.json", timeout=120)
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-3000:]  # Ctrl-C exits 130, as a shell expects, summary written
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["mode"] == "realtime" and s["ended_by"] == "SIGINT"
    assert s["sim_seconds"] > 1.0
    from hil_bridge.transports.tap import Direction, read_tap

    for name in ("gps", "dvl", "altimeter", "pressure"):
        recs = [r for r in read_tap(tmp_path / "cap" / f"{name}.tap") if r.direction == Direction.SENT]
        assert recs, name
        assert all(a.t_sim_ns <= b.t_sim_ns and a.t_wall_ns <= b.t_wall_ns for a, b in itertools.pairwise(recs))
        assert s["streams"][name]["decode_errors"] == 0


def test_bad_rig_is_one_line(tmp_path: Path) -> None:
    rig = tmp_path / "bad.toml"
    rig.write_text('name = "x"\nenvironment = "conception_bay"\n[vehicle]\nprofile = "slocum-hybrid"\n'
                   'model = "8dof"\nstart = { lat_deg = 47.5, lon_deg = -53.0 }\n')
    proc = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", str(rig)], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "vehicle.model" in lines[0] and "6dof or kinematic" in lines[0], proc.stderr
