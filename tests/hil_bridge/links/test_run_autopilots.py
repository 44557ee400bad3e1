"""``hil-bridge run px4-sitl`` and ``hil-bridge run ardusub-sitl`` end to end: the bridge as a real
process (the run loop, the 6-DOF world, the rig's instrument ptys), the scripted PX4 / ArduSub as a
SEPARATE process on real TCP / UDP sockets (``python -m hil_bridge.links.scripted_peers``), its own
parser (pymavlink; ArduPilot's key-lookup rule) on the far side.

The rigs are the shipped ones with the flight-computer port moved to a free port (tests run in
parallel). The real autopilots run in ``test_real_autopilots.py`` when ``HIL_PX4`` / ``HIL_ARDUSUB``
name them.

Byte-identical runs: PX4's steps before its first answer go out on wall time (``boot_step_wall_s``,
the link's only wall-clock dependence, as in every PX4 simulator); the determinism test's profile
widens it to 1 s so a stalled test machine cannot send a second boot step before the scripted PX4's
first answer. Everything after that first answer is lockstep.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.links.mavlink_hil import read_tlog
from hil_bridge.paths import PROFILES_DIR
from hil_bridge.transports.tap import read_tap

REPO = Path(__file__).resolve().parents[3]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
STEPS_PER_S = 250  # px4-hil: sensor_interval_us 4000
FRAMES_PER_S = 1200  # ArduSub


def _free_port(kind: socket.SocketKind) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def _rig(tmp: Path, name: str, port_url: str, profile_edits: dict[str, str] | None = None) -> Path:
    """The shipped rig ``name`` with its flight-computer port at ``port_url`` (and its profile edited)."""
    text = (PROFILES_DIR / "rigs" / f"{name}.toml").read_text()
    old = "tcp://127.0.0.1:4560?listen" if name == "px4-sitl" else "udp://127.0.0.1:9002?listen"
    assert old in text
    text = text.replace(old, port_url)
    if profile_edits:
        prof_name = "px4-hil" if name == "px4-sitl" else "ardusub-json"
        prof = (PROFILES_DIR / "flight_computers" / f"{prof_name}.toml").read_text()
        for a, b in profile_edits.items():
            assert a in prof, a
            prof = prof.replace(a, b)
        path = tmp / f"{prof_name}.toml"
        path.write_text(prof)
        text = text.replace(f'profile = "{prof_name}"', f'profile = "{path}"')
    out = tmp / f"{name}.toml"
    out.write_text(text)
    return out


def _fly(tmp: Path, rig: Path, peer: list[str], *args: str, timeout: float = 300.0
         ) -> tuple[dict[str, Any], dict[str, Any], subprocess.CompletedProcess[str]]:
    """Run the bridge and the scripted peer (started first: it retries until the bridge is up)."""
    tmp.mkdir(parents=True, exist_ok=True)
    report = tmp / "peer.json"
    peer_proc = subprocess.Popen([sys.executable, "-m", "hil_bridge.links.scripted_peers", *peer,
                                  "--report", str(report)], cwd=REPO, env=ENV, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE, text=True)
    summary = tmp / "summary.json"
    try:
        proc = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", str(rig), "--no-progress",
                               "--run-dir", str(tmp / "run"), "--keep", "--summary", str(summary), *args],
                              capture_output=True, text=True, timeout=timeout, cwd=REPO, env=ENV)
        _, err = peer_proc.communicate(timeout=60)
    finally:
        if peer_proc.poll() is None:
            peer_proc.kill()
            peer_proc.wait()
    assert summary.exists(), proc.stderr[-3000:]
    assert report.exists(), err[-3000:]
    return json.loads(summary.read_text()), json.loads(report.read_text()), proc


# ------------------------------------------------------------------------------------------------ PX4
@pytest.fixture(scope="module")
def px4_runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[dict[str, Any], dict[str, Any], Path]]:
    """Two 12 s runs of px4-sitl, one seed, the scripted PX4 diving to 5 m; a capture of each."""
    out = []
    for i in range(2):
        tmp = tmp_path_factory.mktemp(f"px4-{i}")
        port = _free_port(socket.SOCK_STREAM)
        rig = _rig(tmp, "px4-sitl", f"tcp://127.0.0.1:{port}?listen",
                   {"boot_step_wall_s = 0.004": "boot_step_wall_s = 1.0"})
        s, r, proc = _fly(tmp, rig, ["px4", "--port", str(port), "--target-depth", "5"], "--duration", "12s",
                          "--seed", "7", "--capture", str(tmp / "cap"))
        assert proc.returncode == 0, proc.stderr[-3000:]
        out.append((s, r, tmp))
    return out


def test_px4_sitl_runs_lockstep_through_the_run_loop(px4_runs: list[tuple[dict[str, Any], dict[str, Any], Path]]
                                                       ) -> None:
    s, r, _ = px4_runs[0]
    link = s["links"]["px4"]
    steps = 12 * STEPS_PER_S
    assert s["mode"] == "lockstep" and s["sim_seconds"] == 12.0 and s["error"] is None
    # every step was answered before the next went out: PX4 saw exactly the run's steps, in order
    assert link["counts"]["steps"] == steps == r["steps"] == r["answers"]
    assert link["counts"]["commands"] == steps and link["mavlink"].get("crc_errors", 0) == 0
    assert r["first_time_usec"] == 4000 and r["last_time_usec"] == 12_000_000
    assert any("lockstep on" in e for e in link["events"])
    assert s["actuator_commands"] == {"received": steps, "accepted": steps, "rejected": 0, "clamped": 0}
    # PX4 got IMU + mag + baro groups (0x1BFF) and IMU + mag alone (0x1FF), ground truth, the altimeter
    assert 0x1BFF in r["fields_updated"] and r["types"]["HIL_STATE_QUATERNION"] > 0.7 * 200 * 12
    assert r["types"]["DISTANCE_SENSOR"] > 0 and r["types"]["HIL_GPS"] > 0
    # the service binds loopback only
    assert link["port"].startswith("127.0.0.1:") and s["ports"]["px4"].startswith("127.0.0.1:")


def test_px4_controls_move_the_glider(px4_runs: list[tuple[dict[str, Any], dict[str, Any], Path]]) -> None:
    s, r, tmp = px4_runs[0]
    rows = (tmp / "cap" / "truth.csv").read_text().splitlines()
    col = rows[0].split(",").index("depth_m")
    depth = [float(x.split(",")[col]) for x in rows[1:]]
    act = (tmp / "cap" / "actuators.csv").read_text().splitlines()
    pcol = act[0].split(",").index("achieved_pump_cc")
    pump = [float(x.split(",")[pcol]) for x in act[1:]]
    # PX4's depth controller (too shallow -> pump in) asks for full negative buoyancy; the pump runs
    # from its full-buoyant start toward it, and the glider leaves its 0.3 m start downward
    assert s["links"]["px4"]["setpoints"]["pump_cc"] == -300.0
    assert pump[-1] < pump[0] - 50.0, (pump[0], pump[-1])
    assert depth[-1] > depth[0] + 0.2, (depth[0], depth[-1])
    # under water the GPS reports no fix (fix_type 0), as a real receiver
    assert r["gps_fix_types"].get("0", 0) > 0


def test_px4_tlog_replays_in_mavutil_and_two_runs_are_byte_identical(
        px4_runs: list[tuple[dict[str, Any], dict[str, Any], Path]]) -> None:
    (s1, _, t1), (s2, _, t2) = px4_runs
    a, b = Path(s1["links"]["px4"]["tlog"]), Path(s2["links"]["px4"]["tlog"])
    assert a.read_bytes() == b.read_bytes()
    msgs = read_tlog(a)
    types = [m.get_type() for m in msgs]
    assert types.count("HIL_SENSOR") == 12 * STEPS_PER_S == types.count("HIL_ACTUATOR_CONTROLS")
    assert len(msgs) == s1["links"]["px4"]["tlog_records"]
    for name in ("truth.csv", "actuators.csv"):
        assert (t1 / "cap" / name).read_bytes() == (t2 / "cap" / name).read_bytes(), name
    # the link's capture: the same bytes in the same order both ways (the tap's wall stamps differ)
    taps = [[(r.direction, r.payload) for r in read_tap(t / "cap" / "px4.tap")] for t in (t1, t2)]
    sent = [[p for d, p in tap if d == 0] for tap in taps]
    got = [b"".join(p for d, p in tap if d == 1) for tap in taps]
    assert sent[0] == sent[1] and got[0] == got[1] and len(sent[0]) >= 12 * STEPS_PER_S


def test_px4_bad_input_is_counted_per_link(tmp_path: Path) -> None:
    port = _free_port(socket.SOCK_STREAM)
    rig = _rig(tmp_path, "px4-sitl", f"tcp://127.0.0.1:{port}?listen")
    s, r, proc = _fly(tmp_path, rig, ["px4", "--port", str(port), "--garbage-every", "50"], "--duration", "4s")
    assert proc.returncode == 0, proc.stderr[-3000:]
    mav = s["links"]["px4"]["mavlink"]
    bursts = 4 * STEPS_PER_S // 50
    assert mav["crc_errors"] >= bursts and mav["unknown_ids"] >= bursts and mav["bad_frames"] >= bursts, mav
    # the good answers behind the bad bytes all arrived: lockstep never lost a step
    assert s["links"]["px4"]["counts"]["commands"] == 4 * STEPS_PER_S == r["answers"]


def test_px4_watchdog_surfaces_when_controls_go_bad(tmp_path: Path) -> None:
    port = _free_port(socket.SOCK_STREAM)
    rig = _rig(tmp_path, "px4-sitl", f"tcp://127.0.0.1:{port}?listen")
    # NaN controls from 1 s on: each is rejected; 5 s of simulation time later the failsafe surfaces
    s, _, proc = _fly(tmp_path, rig, ["px4", "--port", str(port), "--nan-after", "250"], "--duration", "8s")
    assert proc.returncode == 0, proc.stderr[-3000:]
    link = s["links"]["px4"]
    assert link["counts"]["commands_rejected"] == 7 * STEPS_PER_S
    (ev,) = s["watchdog_events"]
    assert ev["failsafe"] == "surface" and ev["link"] == "px4"
    assert 5.9 <= ev["t_s"] <= 6.3  # the last good command at 1.0 s, the cycle after 5 s of silence
    assert ev["setpoints"]["pump_cc"] == 300.0 and ev["setpoints"]["thruster"] == 0.0
    assert link["setpoints"]["pump_cc"] == 300.0


def test_px4_that_stops_answering_ends_the_run_with_an_error_and_keeps_the_summary(tmp_path: Path) -> None:
    port = _free_port(socket.SOCK_STREAM)
    rig = _rig(tmp_path, "px4-sitl", f"tcp://127.0.0.1:{port}?listen")
    s, _, proc = _fly(tmp_path, rig, ["px4", "--port", str(port), "--silent-after", "500"], "--duration", "10s",
                      "--lockstep-timeout", "1")
    assert proc.returncode == 1
    assert "lockstep" in s["error"] and s["ended_by"] == "error"
    assert s["links"]["px4"]["counts"]["commands"] == 500 and s["sim_seconds"] < 10.0
    assert proc.stderr.strip().splitlines()[-1].startswith("hil-bridge run: lockstep")


# ------------------------------------------------------------------------------------------- ArduSub
@pytest.fixture(scope="module")
def sub_runs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[dict[str, Any], dict[str, Any], Path]]:
    """Two runs of ardusub-sitl, one seed: 6 s of ArduSub frames (1200 Hz), its depth hold to 3 m."""
    out = []
    for i in range(2):
        tmp = tmp_path_factory.mktemp(f"sub-{i}")
        port = _free_port(socket.SOCK_DGRAM)
        rig = _rig(tmp, "ardusub-sitl", f"udp://127.0.0.1:{port}?listen")
        # the run ends at 5 s of simulation; the scripted SITL would fly on: it is told 6 s of frames
        s, r, proc = _fly(tmp, rig, ["ardusub", "--port", str(port), "--frames", str(6 * FRAMES_PER_S),
                                     "--target-depth", "3", "--bad-at", "100", "2000"],
                          "--duration", "5s", "--seed", "7", "--capture", str(tmp / "cap"))
        assert proc.returncode == 0, proc.stderr[-3000:]
        out.append((s, r, tmp))
    return out


def test_ardusub_sitl_one_reply_per_frame_through_the_run_loop(
        sub_runs: list[tuple[dict[str, Any], dict[str, Any], Path]]) -> None:
    s, r, _ = sub_runs[0]
    link = s["links"]["ardupilot"]
    assert s["error"] is None and s["sim_seconds"] == 5.0
    assert link["frame_rate_hz"] == 1200 and link["port"].startswith("127.0.0.1:")
    # every frame up to the run's end answered; the frame beyond it was waiting when the run ended
    assert link["frames"] == 5 * FRAMES_PER_S
    assert r["parse_failures"] == 0 and r["stale_replies"] == 0
    assert r["first_timestamp"] == pytest.approx(1 / 1200) and r["last_timestamp"] == pytest.approx(5.0)
    # every servo packet is a command (and the one beyond the end, if it was read before the end)
    assert s["actuator_commands"]["accepted"] in (5 * FRAMES_PER_S, 5 * FRAMES_PER_S + 1)
    # bad servo packets (a short one, a wrong magic) counted, never answered
    assert link["counts"]["bad_size"] == 2 and link["counts"]["bad_magic"] == 2
    # rng_1 from the rig's echo sounder: a real range (the seabed is tens of metres down)
    assert any(x is not None and x > 1.0 for x in r["rng_m"])


def test_ardusub_depth_hold_moves_the_buoyancy(sub_runs: list[tuple[dict[str, Any], dict[str, Any], Path]]) -> None:
    _, r, tmp = sub_runs[0]
    rows = (tmp / "cap" / "actuators.csv").read_text().splitlines()
    col = rows[0].split(",").index("cmd_pump_cc")
    pump = [float(x.split(",")[col]) for x in rows[1:]]
    ach = rows[0].split(",").index("achieved_pump_cc")
    achieved = [float(x.split(",")[ach]) for x in rows[1:]]
    # the glider starts at the surface; ArduSub wants 3 m: its vertical thrusters push down, which the
    # profile's demixer turns into a pump command toward negative buoyancy, and the pump follows
    # from its full-buoyant start (+233 cc) at 32 cc/s: in 5 s the glider itself has only settled to its
    # 0.1 m floating depth
    assert min(pump) < -100.0
    assert min(achieved) < achieved[0] - 100.0
    assert r["last_depth_m"] > 0.05


def test_ardusub_two_runs_are_byte_identical(sub_runs: list[tuple[dict[str, Any], dict[str, Any], Path]]) -> None:
    (_, r1, t1), (_, r2, t2) = sub_runs
    assert r1["replies_sha256"] == r2["replies_sha256"]
    for name in ("truth.csv", "actuators.csv"):
        assert (t1 / "cap" / name).read_bytes() == (t2 / "cap" / name).read_bytes(), name
    taps = []
    for t in (t1, t2):
        tap = [(r.direction, r.payload) for r in read_tap(t / "cap" / "ardupilot.tap")]
        last_reply = max(i for i, (d, _) in enumerate(tap) if d == 0)
        # the servo packet of the frame beyond the run's end may or may not be read before it ends
        taps.append(tap[:last_reply + 1])
    assert taps[0] == taps[1] and sum(1 for d, _ in taps[0] if d == 0) == 5 * FRAMES_PER_S
    digest = [hashlib.sha256(b"".join(p for _, p in t)).hexdigest() for t in taps]
    assert digest[0] == digest[1]


def test_ardusub_that_restarts_and_vanishes_is_counted(tmp_path: Path) -> None:
    port = _free_port(socket.SOCK_DGRAM)
    rig = _rig(tmp_path, "ardusub-sitl", f"udp://127.0.0.1:{port}?listen")
    # SITL restarts at frame 1200 (frame_count back to 0), goes silent 4 s at frame 2400 (vanish_s is 3)
    s, r, proc = _fly(tmp_path, rig, ["ardusub", "--port", str(port), "--frames", str(4 * FRAMES_PER_S),
                                      "--restart-at", "1200", "--vanish-at", "2400", "--vanish-s", "4"],
                      "--duration", "3.5s")
    assert proc.returncode == 0, proc.stderr[-3000:]
    c = s["links"]["ardupilot"]["counts"]
    assert c["restarts"] == 1 and c["vanished"] == 1
    events = s["links"]["ardupilot"]["events"]
    assert any("restarted" in e for e in events) and any("back" in e for e in events)
    # the physics' timeline went on across both: no frame lost, none answered twice
    assert s["sim_seconds"] == 3.6  # whole control cycles of 0.2 s
    assert s["links"]["ardupilot"]["frames"] == round(3.6 * FRAMES_PER_S) and r["stale_replies"] == 0


def test_the_benchmarks_compiled_sitl_client_is_answered_by_the_compiled_frame_loop(tmp_path: Path) -> None:
    """``scripted_peers ardusub --compiled`` (the links benchmark's SITL stand-in, its loop compiled)
    against ``hil-bridge run ardusub-sitl`` in another process: every frame answered with a JSON line,
    none re-sent, and the bridge answered nearly all of them in its compiled loop (constant PWM)."""
    port = _free_port(socket.SOCK_DGRAM)
    rig = _rig(tmp_path, "ardusub-sitl", f"udp://127.0.0.1:{port}?listen")
    s, r, proc = _fly(tmp_path, rig, ["ardusub", "--compiled", "--port", str(port), "--frames",
                                      str(3 * FRAMES_PER_S), "--reply-timeout", "0.2"], "--duration", "2s")
    assert proc.returncode == 0, proc.stderr[-3000:]
    link = s["links"]["ardupilot"]
    # the bridge ends its run at 2 s: the client sees every frame until then answered, then silence
    assert r["error"] is None and r["ended"] is not None and r["bad_replies"] == 0
    # (10 timeouts end the client; more when a kernel still compiled mid-run on a fresh install's empty
    # cache made it re-send a frame, which the bridge answers again without a step)
    assert r["frames"] == link["frames"] >= 2 * FRAMES_PER_S and r["timeouts"] >= 10
    assert link["frames_compiled"] >= link["frames"] - 2 * round(link["frames"] / (FRAMES_PER_S * 0.2))
