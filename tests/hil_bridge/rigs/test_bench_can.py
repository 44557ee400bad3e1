"""The CAN bench rig from outside, as flight software would use it.

``hil-bridge run bench-can --speed 20`` runs as a real process; this test process joins the same
python-can ``udp_multicast`` bus (kept on this machine by ``hop_limit`` 0) and is the flight
computer: it decodes the NMEA 2000 instrument frames with the independent ``nmea2000`` package
(canboat's database) and answers every ``BridgeTime`` frame with an ``FcActuatorCommand`` encoded by
cantools from the shipped DBC. The flight computer holds the glider at the surface (pump +200 cc)
until it has five GNSS positions, then commands a dive (pump -200 cc, battery 10 mm forward).

The rig is copied with a UDP port of its own so that another run on this machine (another test, a
bench session) cannot cross-talk on the default port.

Thresholds (reasons):
* positions within 10 m of the truth: the receiver's noise is 1.5 m (1 sigma, profile) and a
  129025 frame is dated by the last ``BridgeTime`` frame, at most 1 s old: 0.3 m of glider motion;
* heading within 5 deg of the truth: 0.5 deg compass noise, plus the yaw change in 1 s of dating;
* depth below transducer: a slant range along the body's down axis, compared with the range along
  that axis to the rig's own DEM from the truth's position and attitude, within 1.5 m (0.05 m sounder
  noise, the DEM between its nodes), at one of the truth rows from 3 s before to 1 s after (the
  attitude changes fast while the glider settles at the surface; 1 s of dating). (It was the vertical
  component against the water straight below, which held for slocum-hybrid floating level; slocum-g2
  is far from level while it settles at the surface with the battery at zero, its zero being
  13.7 mm forward of trim (19 deg of tilt at the first sample that failed), and its beam then
  meets the shelf away from the point below it.)
* commands: every tick answered, so at least 90 % of the 120 ticks are received (UDP on loopback
  loses nothing in practice; the margin covers frames in flight when the run ends); none rejected.
"""

from __future__ import annotations

import csv
import json
import math
import socket
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest

can = pytest.importorskip("can")
cantools = pytest.importorskip("cantools")
nmea2000_decoder = pytest.importorskip("nmea2000.decoder")

REPO = Path(__file__).resolve().parents[3]
RIG = REPO / "device_profiles" / "rigs" / "bench-can.toml"
DBC = REPO / "device_profiles" / "flight_computers" / "glider_actuators.dbc"
GROUP = "239.74.163.2"
START_UTC = datetime(2024, 6, 1, 12, 0, 0, tzinfo=UTC)  # the environment's start (summary checks it)
SURFACE_PUMP_CC, DIVE_PUMP_CC, DIVE_BATTERY_MM = 200.0, -200.0, 10.0
DURATION_S = 120.0
LATENCY_S = 4.0  # cycles of 1 s from a tick to the setpoints in actuators.csv, with one of margin


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return int(s.getsockname()[1])


def _rows(path: Path) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _at(rows: list[dict[str, float]], t_s: float) -> dict[str, float]:
    return min(rows, key=lambda r: abs(r["t_s"] - t_s))


class FlightComputer:
    """The test's flight computer on the bus: N2K in, DBC commands out."""

    def __init__(self, port: int) -> None:
        db = cantools.database.load_file(str(DBC))
        self.time_msg = db.get_message_by_name("BridgeTime")
        self.cmd_msg = db.get_message_by_name("FcActuatorCommand")
        self.bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port, hop_limit=0, fd=False)
        self.decoder = nmea2000_decoder.NMEA2000Decoder()
        self.t_s = 0.0  # the simulation time of the last BridgeTime frame
        self.ticks = 0
        self.sent = 0
        self.dive_at_s: float | None = None
        self.decoded: dict[int, list[tuple[float, dict[str, Any]]]] = {}
        self.fixes = 0

    def handle(self, m: Any) -> None:
        if not m.is_extended_id:
            if m.arbitration_id == self.time_msg.frame_id:
                self._tick(m)
            return
        out = self.decoder.decode(m)
        if out is None:
            return
        fields = {f.id: f.value for f in out.fields}
        self.decoded.setdefault(int(out.PGN), []).append((self.t_s, fields))
        if out.PGN == 129025 and fields.get("latitude") is not None:
            self.fixes += 1

    def _tick(self, m: Any) -> None:
        v = self.time_msg.decode(m.data, decode_choices=False)
        self.t_s = v["t_ms"] / 1000.0
        self.ticks += 1
        if self.dive_at_s is None and self.fixes >= 5:
            self.dive_at_s = self.t_s
        diving = self.dive_at_s is not None
        data = self.cmd_msg.encode({
            "cycle": v["cycle"], "pump_cc": DIVE_PUMP_CC if diving else SURFACE_PUMP_CC,
            "battery_mm": DIVE_BATTERY_MM if diving else 0.0, "rudder_deg": 0.0, "thruster_pct": 0.0,
        })
        self.bus.send(can.Message(arbitration_id=self.cmd_msg.frame_id, data=data,
                                  is_extended_id=self.cmd_msg.is_extended_frame))
        self.sent += 1


def _run_bench(tmp: Path, *mode: str, duration_s: float) -> tuple[dict[str, Any], FlightComputer, Path]:
    """``hil-bridge run`` on a copy of the rig with a UDP port of its own, this process its flight computer."""
    port = _free_udp_port()
    rig = tmp / "bench-can.toml"
    rig.write_text(RIG.read_text().replace("?port=43113", f"?port={port}"))
    fc = FlightComputer(port)  # on the bus before the bridge sends anything
    cap = tmp / "cap"
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", str(rig), *mode, "--no-wait", "--duration",
           f"{duration_s:.0f}s",
           "--no-progress", "--run-dir", str(tmp / "run"), "--summary", str(tmp / "summary.json"),
           "--capture", str(cap)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO)
    deadline = time.monotonic() + 120.0
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            m = fc.bus.recv(0.1)
            if m is not None:
                fc.handle(m)
        while (m := fc.bus.recv(0.05)) is not None:  # what was still in flight
            fc.handle(m)
    finally:
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate(timeout=30)
        fc.bus.shutdown()
    assert proc.returncode == 0, err[-3000:]
    return json.loads((tmp / "summary.json").read_text()), fc, cap


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], FlightComputer, Path]:
    return _run_bench(tmp_path_factory.mktemp("bench_can"), "--speed", "20", duration_s=DURATION_S)


def test_commands_cross_the_bus(bench: tuple[dict[str, Any], FlightComputer, Path]) -> None:
    s, fc, _ = bench
    assert s["rig"] == "bench-can" and s["mode"] == "speed" and s["error"] is None
    assert s["sim_seconds"] == pytest.approx(DURATION_S)
    assert fc.ticks >= 0.9 * DURATION_S, fc.ticks  # one BridgeTime frame per 1 s control cycle
    cmds = s["actuator_commands"]
    assert cmds["received"] >= 0.9 * fc.sent, (cmds, fc.sent)
    assert cmds["accepted"] == cmds["received"] and cmds["rejected"] == 0 and cmds["clamped"] == 0, cmds
    assert s["watchdog_events"] == []


def test_n2k_streams_decode_with_the_independent_decoder(bench: tuple[dict[str, Any], FlightComputer, Path]) -> None:
    s, fc, cap = bench
    truth = _rows(cap / "truth.csv")
    # rates (profiles): 129025 at 10 Hz, 129026 at 4 Hz, 129029 and 128267 at 1 Hz, 127250 at 10 Hz
    for pgn, hz in ((129025, 10), (129026, 4), (129029, 1), (127250, 10), (128267, 1)):
        assert len(fc.decoded.get(pgn, [])) >= 0.9 * hz * DURATION_S, (pgn, len(fc.decoded.get(pgn, [])))
    for name in ("gps", "heading", "depth"):
        assert s["streams"][name]["messages"] > 0 and s["streams"][name]["dropped_messages"] == 0
    rapid = [(t, f) for t, f in fc.decoded[129025] if f["latitude"] is not None]
    assert len(rapid) >= 50  # fixes from 20 s acquisition until the dive
    for t, f in rapid:
        r = _at(truth, t)
        dn = (f["latitude"] - r["lat_deg"]) * 111_132.0
        de = (f["longitude"] - r["lon_deg"]) * 111_320.0 * math.cos(math.radians(r["lat_deg"]))
        assert math.hypot(dn, de) < 10.0, (t, f, r)
        assert abs(f["latitude"] - 47.5) < 0.01 and abs(f["longitude"] + 53.0) < 0.01  # near the rig's start
    # 129029 carries its own UTC: date it exactly
    full = [f for _, f in fc.decoded[129029] if f["latitude"] is not None]
    assert full
    for f in full:
        utc = datetime.combine(f["date"], f["time"], tzinfo=UTC)
        r = _at(truth, (utc - START_UTC).total_seconds())
        assert abs(f["latitude"] - r["lat_deg"]) * 111_132.0 < 10.0, (f, r)
    for t, f in fc.decoded[127250]:
        r = _at(truth, t)
        err = (math.degrees(f["heading"]) - r["heading_deg"] + 180.0) % 360.0 - 180.0
        assert abs(err) < 5.0, (t, f, r)
    beam = _beam_range()
    for t, f in fc.decoded[128267]:
        # the truth rows from 3 s before to 1 s after (as the pty bench): the glider pitches at up to
        # 10 deg/s while it settles at the surface, and the frame's dating is up to 1 s old
        want = [beam(r) for r in truth if t - 3.0 <= r["t_s"] <= t + 1.0]
        assert min(abs(f["depth"] - w) for w in want) < 1.5, (t, f, want)


def _beam_range() -> Any:
    """range(truth row): metres along the body's down axis from the glider to the rig's DEM."""
    from hil_bridge.environment.dem import open_profile_seabed
    from hil_bridge.rig import load_rig
    from sim_core.environment.profile import load_environment

    env = load_environment(load_rig(RIG).environment)
    frame = env.frame()
    seabed = open_profile_seabed(env, frame)
    assert seabed is not None

    def rng(r: dict[str, float]) -> float:
        n0, e0, _ = (float(x) for x in frame.ned_of(r["lat_deg"], r["lon_deg"], 0.0))
        th, ph, ps = (math.radians(r[k]) for k in ("pitch_deg", "roll_deg", "heading_deg"))
        # the body z axis in NED (ZYX Euler angles, Fossen 2011 eq. 2.18, third column)
        dn = math.cos(ps) * math.sin(th) * math.cos(ph) + math.sin(ps) * math.sin(ph)
        de = math.sin(ps) * math.sin(th) * math.cos(ph) - math.cos(ps) * math.sin(ph)
        dz = math.cos(th) * math.cos(ph)
        s = (r["seabed_depth_m"] - r["depth_m"]) / dz
        for _ in range(20):  # the range where the beam's depth meets the seabed's
            s = (seabed.depth(n0 + s * dn, e0 + s * de) - r["depth_m"]) / dz
        return s

    return rng


def test_the_glider_obeys_the_dive_command(bench: tuple[dict[str, Any], FlightComputer, Path]) -> None:
    _, fc, cap = bench
    assert fc.dive_at_s is not None and 20.0 <= fc.dive_at_s < 40.0  # after the GNSS acquisition (20 s)
    truth, act = _rows(cap / "truth.csv"), _rows(cap / "actuators.csv")
    before = [r for r in truth if r["t_s"] < fc.dive_at_s]
    assert max(r["depth_m"] for r in before) < 0.5  # held at the surface by +200 cc: that is why GNSS fixed
    # the bridge services the link at the end of each cycle and a row records the setpoints before that
    # cycle's service: the answer to the tick at t shows from the row at t + 2 or t + 3
    for r in act:
        if r["t_s"] >= fc.dive_at_s + LATENCY_S:
            assert r["cmd_pump_cc"] == DIVE_PUMP_CC and r["cmd_battery_mm"] == pytest.approx(DIVE_BATTERY_MM)
        elif 1.0 + LATENCY_S <= r["t_s"] < fc.dive_at_s:  # the first tick is at 1 s
            assert r["cmd_pump_cc"] == SURFACE_PUMP_CC
    assert act[-1]["achieved_pump_cc"] == pytest.approx(DIVE_PUMP_CC, abs=1.0)  # 32 cc/s: 400 cc in ~13 s
    # it dived: several metres in the 80 s after the command (a Slocum sinks at 0.1-0.3 m/s)
    assert truth[-1]["depth_m"] > 4.0, truth[-1]
    assert truth[-1]["pitch_deg"] < -10.0  # nose down, as pump and battery ask


def test_lockstep_over_can(tmp_path: Path) -> None:
    """The profile's flight computer answers every BridgeTime: lockstep holds each cycle for its command."""
    s, fc, cap = _run_bench(tmp_path, "--lockstep", duration_s=60.0)
    assert s["mode"] == "lockstep" and s["error"] is None and s["sim_seconds"] == 60.0
    cmds = s["actuator_commands"]
    # nothing lost and nothing late: every one of the 60 ticks answered and applied
    assert fc.ticks == 60 and cmds["received"] == fc.sent == 60 and cmds["rejected"] == 0, (fc.ticks, cmds)
    assert fc.dive_at_s is not None
    act = _rows(cap / "actuators.csv")
    # in lockstep the answer to the tick at t is applied before the next block: it shows in the row at t + 1
    for r in act:
        want = DIVE_PUMP_CC if r["t_s"] >= fc.dive_at_s + 1.0 else SURFACE_PUMP_CC if r["t_s"] >= 2.0 else None
        if want is not None:
            assert r["cmd_pump_cc"] == want, (r, fc.dive_at_s)
