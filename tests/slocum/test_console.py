"""A scripted pilot session on the GliderDOS console over a real pty: the glider surfaces, the pilot
puts a new yo depth, resumes, and the next yo goes to the new depth; then ^C, GliderDOS, exit reset.
The run loop is driven by tests/slocum/drive.py (the loop itself is not in this worktree)."""

from __future__ import annotations

import os
import termios
import tty
from pathlib import Path

import pytest

from hil_bridge.slocum.interpreter import SlocumConfig
from hil_bridge.slocum.peer import SlocumFlightComputer, SlocumSettings

from .drive import Driver

MISSION = """# a pilot's test mission: yo to u_mission_param_c, surface every 15 minutes
sensor: u_mission_param_c(m) 12
behavior: abend
    b_arg: overdepth(m) 40
behavior: surface
    b_arg: start_when(enum)          9     # every when_secs
    b_arg: when_secs(sec)          900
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
    """Keys in, screen out, on the console pty's other end."""

    def __init__(self, path: Path, drv: Driver) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd, termios.TCSANOW)
        self.drv = drv
        self.screen = ""

    def read(self) -> None:
        while True:
            try:
                b = os.read(self.fd, 4096)
            except BlockingIOError:
                return
            if not b:
                return
            self.screen += b.decode("latin-1")

    def type(self, keys: str) -> None:
        os.write(self.fd, keys.encode("latin-1"))

    def until(self, text: str, *, max_cycles: int = 2000, since: int = 0) -> int:
        """Fly cycles until ``text`` is on the screen (after position ``since``); where it is."""
        for _ in range(max_cycles):
            self.read()
            k = self.screen.find(text, since)
            if k >= 0:
                return k
            self.drv.cycle(wait_s=0.01)
        raise AssertionError(f"{text!r} never appeared; screen ends {self.screen[-400:]!r}")


@pytest.mark.timeout(300)
def test_pilot_puts_a_new_yo_depth_at_the_surface(tmp_path: Path) -> None:
    root = tmp_path / "flight"
    (root / "missions").mkdir(parents=True)
    (root / "mafiles").mkdir()
    (root / "missions" / "pilot.mi").write_text(MISSION)
    settings = SlocumSettings(SlocumConfig(vehicle_name="unit_345"), root / "missions" / "pilot.mi",
                              console_port="pty://ttyCONSOLE")
    peer = SlocumFlightComputer("slocum", settings)
    drv = Driver(peer, tmp_path, lat=47.5, lon=-53.0)
    pilot = Pilot(tmp_path / "ttyCONSOLE", drv)
    fc = peer.interpreter
    try:
        at = pilot.until("Hit Control-R to RESUME")
        dialog = pilot.screen[:at]
        assert "Vehicle Name: unit_345" in dialog and "MissionName:PILOT.MI" in dialog
        assert "Because:every when_secs" in dialog and "GPS Location:" in dialog
        before = [d for _, d, diving in fc.inflections if diving]
        assert before and all(11.0 <= d <= 13.5 for d in before)  # u_mission_param_c 12 from the sensor line

        mark = len(pilot.screen)
        pilot.type("put u_mission_param_c 20\r")
        pilot.until("sensor:u_mission_param_c=20", since=mark)
        pilot.type("get u_mission_param_c\rwhere\rlastgps\rls missions\rtype pilot.mi\rreport ++ m_depth\r")
        pilot.until("report: m_depth", since=mark)
        pilot.until("sensor:m_depth=", since=pilot.screen.find("report: m_depth", mark))
        tail = pilot.screen[mark:]
        assert "pilot.mi" in tail and "yo to u_mission_param_c" in tail and "measured" in tail
        pilot.type("\x12")  # ^R
        pilot.until("mission resumed", since=mark)
        n = len(fc.inflections)
        for _ in range(400):
            drv.cycle(wait_s=0.002)
            if len([1 for _, _, diving in fc.inflections[n:] if diving]) >= 2:
                break
        after = [d for _, d, diving in fc.inflections[n:] if diving]
        assert after and all(19.0 <= d <= 21.5 for d in after), after  # the new depth, from the next dive
        pilot.type("x")  # under water: the key is lost
        drv.cycle()
        assert peer.console is not None and peer.console.lost_keys >= 1

        # the next surfacing: ^C ends the mission, GliderDOS runs it again, ^C at its dialog, exit reset
        at = pilot.until("Hit Control-R to RESUME", since=len(pilot.screen))
        pilot.type("\x03")
        pilot.until("GliderDOS I -3 >", since=at)
        assert fc.mode.value == "gliderdos" and peer.ended is None  # a pilot is on: stay in GliderDOS
        mark = len(pilot.screen)
        pilot.type("run nothere.mi\r")
        pilot.until("no such mission", since=mark)
        pilot.type("exit reset\r")
        pilot.until("Exiting GliderDOS", since=mark)
        drv.cycle()
        assert peer.ended == "exit reset"
        assert peer.summary()["slocum"]["console"]["commands"][:2] == ["put u_mission_param_c 20",
                                                                       "get u_mission_param_c"]
    finally:
        drv.end()
        os.close(pilot.fd)


def test_console_over_tcp(tmp_path: Path) -> None:
    """The same console on a TCP server port (what a pilot's telnet through a Freewave bridge reaches)."""
    import contextlib
    import socket

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    root = tmp_path / "flight"
    (root / "missions").mkdir(parents=True)
    (root / "missions" / "pilot.mi").write_text(MISSION)
    settings = SlocumSettings(SlocumConfig(), root / "missions" / "pilot.mi",
                              console_port=f"tcp://127.0.0.1:{port}?listen")
    peer = SlocumFlightComputer("slocum", settings)
    drv = Driver(peer, tmp_path, lat=47.5, lon=-53.0)
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.setblocking(False)
    screen = b""
    try:
        for _ in range(200):  # at the surface before the first dive (prepare_to_dive): the link is up
            drv.cycle(wait_s=0.01)
            if drv.depth[-1] > 1.0:
                break
            if not screen:
                s.sendall(b"get u_mission_param_c\r")
            with contextlib.suppress(BlockingIOError):
                screen += s.recv(65536)
            if b"sensor:u_mission_param_c=12" in screen:
                break
        assert b"sensor:u_mission_param_c=12" in screen
    finally:
        s.close()
        drv.end()
