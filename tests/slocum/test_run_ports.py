"""`hil-bridge run slocum` as its own process, the backseat and the pilot as others, on the rig's real ptys.

* The backseat (tests/slocum/backseat_client.py, written from the protocol description, pyserial at
  9600 8N1) flies MIT's backse01 with the run: handshake, extctl.ini read with FR, junk and a wrong
  checksum (counted, ignored), SW of the waypoint and MD bit 4 (goto_wpt), a file written and read back.
  The glider, heading north (u_mission_param_j 0) before, turns to the backseat's waypoint.
* The pilot (this test) on ttyCONSOLE: the surface dialog, `put` of the yo depth, ^R, the next yos at the
  new depth, ^C to GliderDOS, `exit reset` ends the run.

The runs are at ``--speed`` (a multiple of real time) so that the other processes act within the flight;
the tests assert what the glider did (the capture's truth.csv, the summary), never how long anything took
(the wall-clock guards only stop a hung process)."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import termios
import time
import tty
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.links.extctl import deg_to_ddmm
from sim_core.environment.geodesy import LocalFrame

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
MIT = ROOT.parent / "shared" / "data" / "real" / "slocum" / "mit-mers-slocum_glider"
needs_data = pytest.mark.skipif(not MIT.is_dir(), reason="the real Slocum files are absent")
HOME = (41.507, -70.737)  # device_profiles/flight_computers/slocum.toml slocum.home_*: missions with no lat/lon


def _run(tmp_path: Path, mission: Path, *args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "hil_bridge.cli", "run", "slocum", "--mission", str(mission), "--no-progress",
         "--run-dir", str(tmp_path / "run"), "--capture", str(tmp_path / "cap"), "--summary",
         str(tmp_path / "summary.json"), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(path: Path, run: subprocess.Popen[str], guard_s: float = 120.0) -> None:
    guard = time.monotonic() + guard_s  # against a hung run, not a timing assertion
    while not path.exists():
        assert run.poll() is None, run.communicate()[1][-2000:]
        assert time.monotonic() < guard, f"{path} never appeared"
        time.sleep(0.05)


def _truth(tmp_path: Path) -> list[dict[str, float]]:
    with open(tmp_path / "cap" / "truth.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _mean_heading(rows: list[dict[str, float]]) -> float:
    h = [math.radians(r["heading_deg"]) for r in rows]
    return math.atan2(sum(map(math.sin, h)), sum(map(math.cos, h)))


@needs_data
@pytest.mark.timeout(300)
def test_backseat_takes_over_the_waypoint_through_hil_bridge_run(tmp_path: Path) -> None:
    pytest.importorskip("serial", reason="the backseat client opens the pty with pyserial")
    wlat, wlon, _ = LocalFrame(*HOME).geodetic_of(0.0, 1500.0)  # 1.5 km east of the start
    blob = tmp_path / "blob.bin"
    blob.write_bytes(os.urandom(1000) + bytes(range(256)) + b"=\r\n$FI*0F\r\n")  # awkward bytes included
    run = _run(tmp_path, MIT / "backse01" / "backse01.mi", "--speed", "30", "--duration", "20m",
               "--set", "u_mission_param_c=15", "--set", "u_mission_param_d=3", "--set", "u_mission_param_e=3",
               "--set", "u_mission_param_f=-0.45", "--set", "u_mission_param_h=0.45",
               "--set", "u_mission_param_j=0")  # set_heading to north until the backseat takes over
    try:
        _wait_for(tmp_path / "run" / "ttyEXTCTL", run)
        client = subprocess.run([sys.executable, str(HERE / "backseat_client.py"), str(tmp_path / "run" / "ttyEXTCTL"),
                                 f"{deg_to_ddmm(wlon):.6f}", f"{deg_to_ddmm(wlat):.6f}", str(blob)],
                                capture_output=True, text=True, timeout=200)
        _, err = run.communicate(timeout=200)
    finally:
        if run.poll() is None:
            run.kill()
    assert client.returncode == 0, client.stderr
    assert run.returncode == 0, err[-2000:]
    seen = [json.loads(x) for x in client.stdout.splitlines()]
    assert seen[0]["index"]["u_mission_param_a"] == 1 and seen[-1]["bye"] and seen[-1]["sd_lines"] > 10

    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["error"] is None and s["ended_by"] == "duration"
    ext = s["slocum"]["extctl"]
    assert ext["garbage"] >= 1 and ext["bad_checksum"] >= 1 and ext["errors"] == []  # counted, ignored
    assert ext["sw_values"] >= 2 and ext["md"] >= 1 and ext["files_read"] >= 2 and ext["files_written"] >= 1
    assert Path(str(blob) + ".back").read_bytes() == blob.read_bytes()  # round trip, byte for byte
    assert (tmp_path / "run" / "slocum" / "science" / "logs" / "bsd.log").read_bytes() == blob.read_bytes()

    rows = [r for r in _truth(tmp_path) if r["depth_m"] > 2.0]  # under way (fins bite under water)
    frame = LocalFrame(*HOME)
    wn, we, _ = frame.ned_of(wlat, wlon, 0.0)
    last = rows[-60:]  # the last 4 minutes under water: on the backseat's waypoint
    bearing = math.atan2(float(we) - last[0]["east_m"], float(wn) - last[0]["north_m"])
    assert abs(math.remainder(_mean_heading(last) - bearing, 2 * math.pi)) < math.radians(20)
    assert rows[-1]["east_m"] > 100.0  # it made way east (north before: the backseat turned it)
    assert any(abs(math.remainder(math.radians(r["heading_deg"]), 2 * math.pi)) < math.radians(20)
               for r in rows[:30])


PILOT_MISSION = """# a pilot's test mission: yo to u_mission_param_c, surface every 10 minutes
sensor: u_mission_param_c(m) 12
behavior: abend
    b_arg: overdepth(m) 40
behavior: surface
    b_arg: start_when(enum)          9     # every when_secs
    b_arg: when_secs(sec)          600
    b_arg: end_action(enum)          1     # wait for ^C quit/resume
    b_arg: gps_wait_time(s)         60
    b_arg: keystroke_wait_time(s) 1800
    b_arg: c_use_pitch(enum)         3
    b_arg: c_pitch_value(X)     0.4363
behavior: yo
    b_arg: start_when(enum)          2     # pitch idle
    b_arg: num_half_cycles_to_do(nodim) -1
    b_arg: d_target_depth(m)   1000002     # u_mission_param_c
    b_arg: d_target_altitude(m)     -1
    b_arg: d_use_pitch(enum)         3
    b_arg: d_pitch_value(X)      -0.45
    b_arg: c_target_depth(m)         3
    b_arg: c_use_pitch(enum)         3
    b_arg: c_pitch_value(X)       0.45
    b_arg: end_action(enum)          2
behavior: prepare_to_dive
    b_arg: wait_time(s)             60
"""


class Pilot:
    """Keys in, screen out, on the console pty's other end (this process; the run is another)."""

    def __init__(self, path: Path, run: subprocess.Popen[str]) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd, termios.TCSANOW)
        self.run = run
        self.screen = ""

    def type(self, keys: str) -> None:
        os.write(self.fd, keys.encode("latin-1"))

    def until(self, text: str, since: int = 0, guard_s: float = 150.0) -> int:
        """Read the screen until ``text`` is on it after ``since``; where it is."""
        guard = time.monotonic() + guard_s  # against a hung run, not a timing assertion
        while (k := self.screen.find(text, since)) < 0:
            ended = self.run.poll() is not None
            try:
                got = os.read(self.fd, 4096)
                self.screen += got.decode("latin-1")
                if got:
                    continue
                ended = True
            except BlockingIOError:
                time.sleep(0.02)
            except OSError:  # the run closed the port
                ended = True
            assert not ended, f"run ended; screen ends {self.screen[-400:]!r}"
            assert time.monotonic() < guard, f"{text!r} never appeared; screen ends {self.screen[-400:]!r}"
        return k


def _dive_depths(rows: list[dict[str, Any]]) -> list[float]:
    """The deepest point of each excursion below 5 m."""
    out: list[float] = []
    deepest = 0.0
    for r in rows:
        if r["depth_m"] > 5.0:
            deepest = max(deepest, r["depth_m"])
        elif deepest:
            out.append(deepest)
            deepest = 0.0
    return out


@pytest.mark.timeout(300)
def test_pilot_puts_a_new_yo_depth_through_hil_bridge_run(tmp_path: Path) -> None:
    mission = tmp_path / "flight" / "missions" / "pilot.mi"
    mission.parent.mkdir(parents=True)
    (tmp_path / "flight" / "mafiles").mkdir()
    mission.write_text(PILOT_MISSION)
    run = _run(tmp_path, mission, "--speed", "40", "--duration", "2h")
    try:
        _wait_for(tmp_path / "run" / "ttyCONSOLE", run)
        pilot = Pilot(tmp_path / "run" / "ttyCONSOLE", run)
        at = pilot.until("Hit Control-R to RESUME")
        dialog = pilot.screen[:at]
        assert "Vehicle Name: sim_slocum" in dialog and "MissionName:PILOT.MI" in dialog
        assert "Because:every when_secs" in dialog and "GPS Location:" in dialog
        mark = len(pilot.screen)
        pilot.type("put u_mission_param_c 20\r")
        pilot.until("sensor:u_mission_param_c=20", since=mark)
        pilot.type("\x12")  # ^R
        pilot.until("mission resumed", since=mark)
        at = pilot.until("Hit Control-R to RESUME", since=pilot.screen.find("mission resumed", mark))
        pilot.type("\x03")  # ^C: end the mission, GliderDOS
        pilot.until("GliderDOS I -3 >", since=at)
        pilot.type("exit reset\r")
        pilot.until("Exiting GliderDOS", since=at)
        _, err = run.communicate(timeout=120)
        os.close(pilot.fd)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, err[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["error"] is None and s["ended_by"] == "exit reset"
    assert s["slocum"]["console"]["commands"][:1] == ["put u_mission_param_c 20"]
    assert len(s["slocum"]["surfacings"]) == 2
    rows = _truth(tmp_path)
    first_up = s["slocum"]["surfacings"][0]["t_s"]
    before = _dive_depths([r for r in rows if r["t_s"] < first_up])
    after = _dive_depths([r for r in rows if r["t_s"] > first_up])
    # the inflection overshoots its target by up to ~2 m (the pump's travel time after the turn): the bands
    # are 12 and 20 m, 1 m short to 2 m deep, and do not overlap
    assert before and all(11.0 <= d <= 14.0 for d in before), before  # 12 m from the sensor line
    assert after and all(19.0 <= d <= 22.0 for d in after), after  # the pilot's 20 m, from the next dive
