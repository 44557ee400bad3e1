"""``hil-bridge run bench-pty`` as a newcomer meets it (a subprocess, real ptys, a pyserial client).

* the clock waits for the flight computer's first message, saying so, while a GPS client is already
  listening: the first sentence it gets is stamped with the start time, however long the wait was;
* the glider waits at the surface, pump full up, antenna out: the GPS client gets a fix within the
  receiver's acquisition time (20 s for the u-blox profile) plus 5 s, with no command sent at all;
* the port sheet is printed: model, protocol, baud, the poll command and an example reply;
* bad output paths are one line at start, before anything is simulated.
"""

from __future__ import annotations

import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import pynmea2
import pytest
import serial

from hil_bridge.links.line_protocol import Hello, encode

REPO = Path(__file__).resolve().parents[3]
ACQUISITION_S = 20.0  # device_profiles/instruments/ublox-m8n.toml [sensor] acquisition_s
START = datetime(2024, 6, 1, 12, 0, 0)  # conception_bay's start_utc
WAIT_WALL_S = 3.0  # the newcomer's flight software connects this long after the bridge started


def _gga(text: str) -> list[pynmea2.GGA]:
    out = []
    for line in text.splitlines():
        if "GGA" not in line:
            continue
        try:
            msg = pynmea2.parse(line.strip(), check=True)
        except pynmea2.ParseError:
            continue
        out.append(msg)
    return out


@pytest.fixture(scope="module")
def newcomer(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, list[pynmea2.GGA]]:
    tmp = tmp_path_factory.mktemp("newcomer")
    run = tmp / "run"
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", "bench-pty", "--speed", "10", "--duration", "60s",
           "--no-progress", "--run-dir", str(run)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO)
    text = b""
    try:
        deadline = time.monotonic() + 120.0
        while not all((run / n).exists() for n in ("ttyGPS", "ttyFC")):
            assert proc.poll() is None and time.monotonic() < deadline, "the bridge did not open its ports"
            time.sleep(0.02)
        gps = serial.Serial(str(run / "ttyGPS"), 9600, timeout=0)
        fc = serial.Serial(str(run / "ttyFC"), 115200, timeout=0)
        t_hello = time.monotonic() + WAIT_WALL_S
        said = False
        while proc.poll() is None and time.monotonic() < deadline + 300:
            if not said and time.monotonic() >= t_hello:
                fc.write(encode(Hello(1, "newcomer", False)))  # only a hello: no command is ever sent
                said = True
            try:
                text += bytes(gps.read(gps.in_waiting or 1))
                fc.read(fc.in_waiting or 1)
            except (OSError, serial.SerialException):
                # readable but empty: the bridge flushing stale bytes, or closing at the end
                time.sleep(0.01)
            time.sleep(0.005)
        gps.close()
        fc.close()
    finally:
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-3000:]
    return err, _gga(text.decode("ascii", "replace"))


def test_the_clock_waits_for_the_flight_computer(newcomer: tuple[str, list[pynmea2.GGA]]) -> None:
    err, gga = newcomer
    assert "waiting for the flight computer's first message" in err
    assert gga, "the GPS client got no GGA"
    # 3 s of wall time at 10x would have been 30 simulated seconds: the first sentence is from t = 0
    assert gga[0].timestamp.replace(microsecond=0, tzinfo=None) == START.time()


def test_the_glider_floats_and_gets_a_fix_within_acquisition(newcomer: tuple[str, list[pynmea2.GGA]]) -> None:
    _, gga = newcomer
    fixes = [g for g in gga if int(g.gps_qual or 0) > 0]
    assert fixes, "no GPS fix in 60 s at the surface"
    t = fixes[0].timestamp
    first_fix_s = (t.hour - START.hour) * 3600 + (t.minute - START.minute) * 60 + t.second
    assert first_fix_s <= ACQUISITION_S + 5.0, first_fix_s
    assert len(fixes) >= 30  # and it keeps its fix: the glider stays up with its antenna out


def test_the_port_sheet_is_printed(newcomer: tuple[str, list[pynmea2.GGA]]) -> None:
    err, _ = newcomer
    assert "u-blox NEO-M8N (ublox-m8n), protocol nmea0183, serial 9600 8N1" in err
    assert "polled: send '*0100P3\\r\\n'; it answers P3, e.g. '*0001" in err  # the Digiquartz poll and reply
    assert "watchdog: 30 s without a valid command -> failsafe surface" in err
    assert "pump_cc       [-300, 300]" in err


@pytest.mark.parametrize(("flag", "value"), [("--plots", "/dev/null/x"), ("--capture", "/proc/nope"),
                                             ("--run-dir", "/proc/x"), ("--summary", "/proc/nope/s.json")])
def test_bad_output_paths_are_one_line_at_start(tmp_path: Path, flag: str, value: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "--duration", "10m", "--no-progress",
                           flag, value], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0] and value in lines[0], proc.stderr
    assert proc.stdout == ""  # nothing was simulated: no summary
