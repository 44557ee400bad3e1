"""A real, independent client program on the bridge's GPS port: gpsd.

``hil-bridge run bench-pty --speed 5`` runs as a real process; ``gpsd -N -n -b -s 9600`` reads its
``ttyGPS`` pty (u-blox M8N profile: 9600 baud, GN talker, NMEA 4.10) and serves it on a free
loopback port; ``gpspipe -w`` prints gpsd's JSON reports. The test process keeps the glider at the
surface like flight software would before a dive (``$HBACT`` pump +200 cc on ``ttyFC``), so the
receiver gets its fix after the profile's 20 s acquisition.

Thresholds (reasons):
* TPV reports with mode >= 2 (a 2D or 3D fix): at least 20, from about 20 s of simulation (the
  acquisition delay) to the end at 60 s, 1 Hz;
* each fixed TPV within 8 m of the truth at its own UTC time: 1.5 m receiver noise per axis
  (3 sigma radial about 5 m), plus the 1e-5 deg (1.1 m) quantisation of ``latlon_decimals`` = 5,
  plus at most 1 s of truth-row spacing at the glider's surface drift (< 0.5 m/s).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import socket
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
import serial

from hil_bridge.links.line_protocol import ActuatorCommand, LineProtocolParser, TimeTick, encode

REPO = Path(__file__).resolve().parents[3]
START_UTC = datetime(2024, 6, 1, 12, 0, 0, tzinfo=UTC)  # the bench rig's environment start
DURATION_S = 60.0
ACQUISITION_S = 20.0  # device_profiles/instruments/ublox-m8n.toml [sensor]

pytestmark = pytest.mark.skipif(
    shutil.which("gpsd") is None or shutil.which("gpspipe") is None,
    reason="gpsd/gpspipe not installed (Debian packages gpsd, gpsd-clients): the real-client test needs them",
)


def _free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def gpsd_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], list[dict[str, Any]], Path]:
    tmp = tmp_path_factory.mktemp("gpsd")
    run, cap = tmp / "run", tmp / "cap"
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", "bench-pty", "--no-wait", "--speed", "5", "--duration",
           f"{DURATION_S:.0f}s", "--no-progress", "--run-dir", str(run), "--summary", str(tmp / "summary.json"),
           "--capture", str(cap)]
    bridge = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO)
    port = _free_tcp_port()
    procs: list[subprocess.Popen[Any]] = []
    fc: Any = None
    out_path = tmp / "gpspipe.jsonl"
    try:
        deadline = time.monotonic() + 60.0
        while not all((run / n).exists() for n in ("ttyGPS", "ttyFC")):
            assert bridge.poll() is None and time.monotonic() < deadline, "the bridge did not open its ports"
            time.sleep(0.02)
        # gpsd listens on loopback only unless -G; -s fixes the speed (no autobaud hunt on a pty)
        procs.append(subprocess.Popen(["gpsd", "-N", "-n", "-b", "-s", "9600", "-S", str(port), str(run / "ttyGPS")],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        time.sleep(0.5)
        with open(out_path, "w") as out:
            procs.append(subprocess.Popen(["gpspipe", "-w", f"localhost:{port}"], stdout=out,
                                          stderr=subprocess.DEVNULL))
            fc = serial.Serial(str(run / "ttyFC"), 115200, timeout=0)
            parser, seq = LineProtocolParser(), 0
            deadline = time.monotonic() + 600.0  # generous: a loaded 2-core machine stalls
            while bridge.poll() is None and time.monotonic() < deadline:
                try:
                    data = bytes(fc.read(fc.in_waiting or 1))
                except (OSError, serial.SerialException):
                    # select said readable, read gave nothing: the bridge flushing stale bytes, or closing
                    data = b""
                for msg in parser.feed(data):
                    if isinstance(msg, TimeTick):  # stay at the surface: pump full up
                        seq += 1
                        fc.write(encode(ActuatorCommand(seq, msg.t_ms, 200.0, 0.0, 0.0, 0.0)))
                time.sleep(0.005)
    finally:
        for p in reversed(procs):
            _stop(p)
        if fc is not None:
            fc.close()
        if bridge.poll() is None:
            bridge.kill()
        _, err = bridge.communicate(timeout=30)
    assert bridge.returncode == 0, err[-3000:]
    reports = []
    for line in out_path.read_text().splitlines():
        try:
            reports.append(json.loads(line))
        except ValueError:
            continue
    return json.loads((tmp / "summary.json").read_text()), reports, cap


def test_gpsd_sees_the_receiver(gpsd_run: tuple[dict[str, Any], list[dict[str, Any]], Path]) -> None:
    _, reports, _ = gpsd_run
    classes = {r.get("class") for r in reports}
    assert {"VERSION", "DEVICES", "TPV"} <= classes, classes
    # gpsd identified the stream on the symlink the bridge made as NMEA 0183, at the speed it fixed
    devices = [r for r in reports if r.get("class") == "DEVICE"]
    assert any(d.get("path", "").endswith("ttyGPS") and d.get("driver") == "NMEA0183" and d.get("bps") == 9600
               for d in devices), devices


def test_gpsd_fixes_match_the_truth(gpsd_run: tuple[dict[str, Any], list[dict[str, Any]], Path]) -> None:
    s, reports, cap = gpsd_run
    with open(cap / "truth.csv", newline="") as f:
        truth = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    fixes = [r for r in reports if r.get("class") == "TPV" and r.get("mode", 0) >= 2 and "lat" in r]
    assert len(fixes) >= 20, [r for r in reports if r.get("class") == "TPV"][:5]
    for r in fixes:
        t = (datetime.fromisoformat(r["time"].replace("Z", "+00:00")) - START_UTC).total_seconds()
        assert ACQUISITION_S - 1.0 <= t <= DURATION_S + 1.0, r  # no fix before the acquisition delay
        row = min(truth, key=lambda x: abs(x["t_s"] - t))
        assert row["depth_m"] < 0.5  # a fix only at the surface
        dn = (r["lat"] - row["lat_deg"]) * 111_132.0
        de = (r["lon"] - row["lon_deg"]) * 111_320.0 * math.cos(math.radians(row["lat_deg"]))
        assert math.hypot(dn, de) < 8.0, (r, row)
    assert s["streams"]["gps"]["messages"] > 0 and s["error"] is None
