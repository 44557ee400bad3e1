"""The serial bench rig from outside, as flight software would use it.

``hil-bridge run bench-pty --speed 10`` runs as a real process; this test process opens its virtual
serial ports by their symlinks with pyserial at the profiles' baud rates (9600 for the Tritech
PA500 and the Digiquartz), polls the altimeter (``Z``) and the pressure sensor (``*0100P3``) once
per simulated second, decodes the replies with the project's parsers, and on the actuator port
answers every ``$HBTIM`` with a ``$HBACT``: pump +200 cc for its first 10 s, then a dive (pump
-200 cc, battery 10 mm forward). Every command must come back acknowledged (``$HBACK``).

Thresholds (reasons):
* a reply is dated by the last ``$HBTIM`` read (at most 1 s old) and reflects the instrument's latest
  1 Hz sample (at most 1 s older still), so it is compared with the truth anywhere in the 3 s
  before its dating to 1 s after;
* altimeter: the range is along the body's down axis, so the truth's water below the glider over
  cos(pitch) cos(roll), within 1.5 m (1 cm noise; the seabed slope under the beam's footprint);
* pressure: sea pressure (absolute less a standard atmosphere) within 0.5 dbar of the truth's depth
  times 1.005 dbar/m (rho g = 1025 kg/m^3 x 9.81 m/s^2; 2 mdbar noise; the sensor sits within
  0.5 m of the centre of the hull);
* acks: one per command with the same seq, status A (every value is inside the profile's limits);
  at least 90 % of the commands sent are acked (the ones in flight when the run ends are not).
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import serial

from hil_bridge.codecs.altimeters import TritechOptions, make_tritech_parser
from hil_bridge.codecs.pressure import STANDARD_ATMOSPHERE_DBAR, DigiquartzOptions, make_digiquartz_parser
from hil_bridge.links.line_protocol import (
    AckStatus,
    ActuatorCommand,
    CommandAck,
    LineProtocolParser,
    TimeTick,
    encode,
)

REPO = Path(__file__).resolve().parents[3]
DURATION_S = 60.0
SURFACE_FOR_S = 10.0
LATENCY_S = 4.0  # cycles of 1 s from a tick to the setpoints in actuators.csv, with one of margin
SURFACE_PUMP_CC, DIVE_PUMP_CC, DIVE_BATTERY_MM = 200.0, -200.0, 10.0
DBAR_PER_M = 1.005
PA500_RANGE_M = 50.0


def _rows(path: Path) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _window(rows: list[dict[str, float]], t_s: float) -> list[dict[str, float]]:
    return [r for r in rows if t_s - 3.0 <= r["t_s"] <= t_s + 1.0]


class FlightSoftware:
    """The test's flight software on the rig's ports (pyserial, non-blocking reads)."""

    def __init__(self, run: Path) -> None:
        self.alt = serial.Serial(str(run / "ttyALT"), 9600, timeout=0)
        self.prs = serial.Serial(str(run / "ttyPRS"), 9600, timeout=0)
        self.fc = serial.Serial(str(run / "ttyFC"), 115200, timeout=0)
        self.alt_parser = make_tritech_parser(TritechOptions(digits="3P3", max_range_m=PA500_RANGE_M))
        self.prs_parser = make_digiquartz_parser(DigiquartzOptions(address=1, units="psia", decimals=4))
        self.fc_parser = LineProtocolParser()
        self.t_s = 0.0
        self.ticks = 0
        self.first_tick_s: float | None = None
        self.polled_at = -1.0
        self.seq = 0
        self.sent: dict[int, float] = {}  # seq -> commanded pump
        self.acks: list[CommandAck] = []
        self.altitudes: list[tuple[float, float]] = []
        self.pressures: list[tuple[float, float]] = []

    def step(self) -> None:
        for msg in self.fc_parser.feed(self._read(self.fc)):
            if isinstance(msg, TimeTick):
                self._tick(msg)
            elif isinstance(msg, CommandAck):
                self.acks.append(msg)
        for reading in self.alt_parser.feed(self._read(self.alt)):
            self.altitudes.append((self.t_s, reading.range_m))
        for dq in self.prs_parser.feed(self._read(self.prs)):
            self.pressures.append((self.t_s, dq.absolute_dbar - STANDARD_ATMOSPHERE_DBAR))

    def _tick(self, tick: TimeTick) -> None:
        self.t_s = tick.t_ms / 1000.0
        self.ticks += 1
        if self.first_tick_s is None:  # the ports open while the bridge already runs: start from here
            self.first_tick_s = self.t_s
        diving = self.t_s >= self.first_tick_s + SURFACE_FOR_S
        self.seq += 1
        pump = DIVE_PUMP_CC if diving else SURFACE_PUMP_CC
        self.fc.write(encode(ActuatorCommand(self.seq, tick.t_ms, pump, DIVE_BATTERY_MM if diving else 0.0, 0.0, 0.0)))
        self.sent[self.seq] = pump
        if self.t_s > self.polled_at:  # poll both instruments once per simulated second
            self.polled_at = self.t_s
            self.alt.write(b"Z")
            self.prs.write(b"*0100P3\r\n")

    @staticmethod
    def _read(port: Any) -> bytes:
        try:
            return bytes(port.read(port.in_waiting or 1))
        except (OSError, serial.SerialException):  # the bridge closed its end: the run is over
            return b""

    def close(self) -> None:
        for p in (self.alt, self.prs, self.fc):
            p.close()


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], FlightSoftware, Path]:
    tmp = tmp_path_factory.mktemp("bench_pty")
    run, cap = tmp / "run", tmp / "cap"
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", "bench-pty", "--no-wait", "--speed", "10", "--duration",
           f"{DURATION_S:.0f}s", "--no-progress", "--run-dir", str(run), "--summary", str(tmp / "summary.json"),
           "--capture", str(cap)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO)
    fs: FlightSoftware | None = None
    try:
        deadline = time.monotonic() + 60.0
        while not all((run / n).exists() for n in ("ttyALT", "ttyPRS", "ttyFC")):
            assert proc.poll() is None and time.monotonic() < deadline, "the bridge did not open its ports"
            time.sleep(0.02)
        fs = FlightSoftware(run)
        deadline = time.monotonic() + 120.0
        while proc.poll() is None and time.monotonic() < deadline:
            fs.step()
            time.sleep(0.002)
        fs.step()
    finally:
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate(timeout=30)
        if fs is not None:
            fs.close()
    assert proc.returncode == 0, err[-3000:]
    assert fs is not None
    return json.loads((tmp / "summary.json").read_text()), fs, cap


def test_every_command_is_acked(bench: tuple[dict[str, Any], FlightSoftware, Path]) -> None:
    s, fs, _ = bench
    assert s["rig"] == "bench-pty" and s["mode"] == "speed" and s["error"] is None
    assert fs.ticks >= 0.9 * DURATION_S, fs.ticks  # one $HBTIM per 1 s control cycle
    assert len(fs.acks) >= 0.9 * len(fs.sent), (len(fs.acks), len(fs.sent))
    assert [a.seq for a in fs.acks] == sorted({a.seq for a in fs.acks})  # each once, in order
    assert all(a.seq in fs.sent and a.status is AckStatus.ACCEPTED for a in fs.acks), fs.acks[:5]
    cmds = s["actuator_commands"]
    assert cmds["received"] >= len(fs.acks) and cmds["rejected"] == 0 and cmds["clamped"] == 0, cmds
    assert s["watchdog_events"] == []
    # no loopback flight computer here: no mission score and no decode counts in the summary (not zeros, not nulls)
    assert "mission" not in s and "dead_reckoning_error_m" not in s
    assert all("decode_errors" not in st for st in s["streams"].values())


def test_polled_instruments_answer_with_the_truth(bench: tuple[dict[str, Any], FlightSoftware, Path]) -> None:
    s, fs, cap = bench
    truth = _rows(cap / "truth.csv")
    # one poll per simulated second; the very first ones may come before the first sample exists
    for name, got in (("altimeter", fs.altitudes), ("pressure", fs.pressures)):
        assert len(got) >= 0.8 * DURATION_S, (name, len(got))
        assert s["streams"][name]["messages"] >= len(got), (name, s["streams"][name])
        assert s["streams"][name]["dropped_messages"] == 0, (name, s["streams"][name])
    echoes = 0
    for t, rng in fs.altitudes:
        slant = [(r["seabed_depth_m"] - r["depth_m"]) / (math.cos(math.radians(r["pitch_deg"]))
                 * math.cos(math.radians(r["roll_deg"]))) for r in _window(truth, t)]
        if math.isnan(rng):  # no echo: the seabed is beyond the PA500's 50 m range along the tilted beam
            assert max(slant) > PA500_RANGE_M - 1.5, (t, slant)
            continue
        echoes += 1
        assert min(abs(rng - x) for x in slant) < 1.5, (t, rng, slant)
    assert echoes >= 10  # the first 10 s at the surface, level, over 47 m of water: in range
    for t, p in fs.pressures:
        depths = [r["depth_m"] * DBAR_PER_M for r in _window(truth, t)]
        assert min(abs(p - x) for x in depths) < 0.5, (t, p, depths)
    # and the replies moved with the glider: the pressure rose by metres in the dive
    assert max(p for _, p in fs.pressures) > min(p for _, p in fs.pressures) + 2.0


def test_the_glider_obeys(bench: tuple[dict[str, Any], FlightSoftware, Path]) -> None:
    _, fs, cap = bench
    assert fs.first_tick_s is not None and fs.first_tick_s < 20.0  # opened within 2 s wall of the ports
    start, dive = fs.first_tick_s, fs.first_tick_s + SURFACE_FOR_S
    truth, act = _rows(cap / "truth.csv"), _rows(cap / "actuators.csv")
    # the bridge services the link at the end of each cycle and a row records the setpoints before that
    # cycle's service: the answer to the tick at t shows from the row at t + 2 or t + 3 (seen: 3)
    for r in act:
        if r["t_s"] >= dive + LATENCY_S:
            assert r["cmd_pump_cc"] == DIVE_PUMP_CC and r["cmd_battery_mm"] == pytest.approx(DIVE_BATTERY_MM)
        elif start + LATENCY_S <= r["t_s"] < dive:
            assert r["cmd_pump_cc"] == SURFACE_PUMP_CC
    assert act[-1]["achieved_pump_cc"] == pytest.approx(DIVE_PUMP_CC, abs=1.0)  # 32 cc/s: there in ~13 s
    assert max(r["depth_m"] for r in truth if r["t_s"] < dive) < 0.5  # held at the surface
    assert truth[-1]["depth_m"] > 3.0 and truth[-1]["pitch_deg"] < -10.0  # then dived, nose down
