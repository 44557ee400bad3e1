"""The real autopilots against the bridge's links, when the environment names them:

* ``HIL_ARDUSUB=/path/to/ardusub`` (ArduSub SITL, e.g. ``build/sitl/bin/ardusub``), with
  ``HIL_ARDUSUB_PARM`` (default ``../shared/tools/ardupilot/sub.parm``, upstream's
  ``Tools/autotest/default_params/sub.parm``): ``hil-bridge run ardusub-sitl`` as a process and ArduSub
  started with the README's command line against the run folder's ptys;
* ``HIL_PX4=/path/to/px4/build/px4_sitl_default`` (``bin/px4`` and ``etc`` inside), with
  ``HIL_PX4_AIRFRAME`` (default 1021, PX4's UUV airframe HippoCampus): ``hil-bridge run px4-sitl``
  as a process and PX4 SITL started with the README's command line and ``px4-glider.params``.

Without them each test skips and says why; the same sequences run against the scripted peers in
``test_px4_link.py``, ``test_ardupilot_json.py`` and ``test_run_autopilots.py``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.paths import PROFILES_DIR as PROFILES

ARDUSUB = os.environ.get("HIL_ARDUSUB")
PX4 = os.environ.get("HIL_PX4")
REPO = Path(__file__).resolve().parents[3]
GLIDER_PARM = REPO / "device_profiles" / "flight_computers" / "ardusub-glider.parm"
LAT, LON = 47.5, -53.0  # the ardusub-sitl rig's start: ArduSub's --home (altitude 0, the surface)
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
PX4_PARAMS = REPO / "device_profiles" / "flight_computers" / "px4-glider.params"
ARM_DISARM, DO_SET_MODE, DO_SET_ACTUATOR = 400, 176, 187
"""MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE, MAV_CMD_DO_SET_ACTUATOR."""
SET_ACTUATOR = (0.5, -0.5, 0.25, 0.8)
"""What the PX4 test's ground station sets outputs 1-4 to, once armed: px4-hil.toml maps them to
150 cc of pump, -15 mm of battery, 0.1125 rad of rudder and 80 % thrust."""
THRUST_S = 40.0
"""PX4's seconds of full forward thrust once armed."""
HOLD_S = 60.0
"""ALT_HOLD is held this long (ArduSub's seconds) after the dive."""
SPEEDUP = os.environ.get("HIL_ARDUSUB_SPEEDUP", "1")
"""ArduSub's --speedup (lockstep over JSON: the bridge follows; the GCS times its steps on ArduSub's clock)."""
PUMP_RATE_CC_S = 32.0
"""The glider's pump rate (device_profiles/vehicles/slocum-hybrid.toml ``pump_rate_cc_s``)."""
HOLD_END_TOL_M = 0.15
"""Mean depth of the hold's last 10 s within this of the target: it came back (baro noise, ~cm)."""


def _parm(path: Path, name: str) -> float:
    for line in path.read_text().splitlines():
        f = line.split("#")[0].split()
        if len(f) == 2 and f[0] == name:
            return float(f[1])
    raise KeyError(name)


def hold_tolerance_m(v_switch_m_s: float, pump_switch_cc: float, velz_p: float) -> float:
    """How far past its target a buoyancy-driven glider may go after ALT_HOLD is engaged mid-dive.

    At the switch it sinks at ``v_switch`` with the pump at ``pump_switch`` (the dive's setting). It
    cannot stop before the pump has come back through neutral, ``|pump_switch| / 32 cc/s`` seconds
    at the pump's full rate, and ArduSub's velocity loop (``PSC_VELZ_P``, 1/s) asks for that only
    gradually: its time constant ``1 / PSC_VELZ_P`` adds its own coast. Both at the switch speed
    bound the overshoot (the real decay is slower than linear, so this is an upper bound), plus 0.1 m
    for the depth sensor and the EKF."""
    return abs(v_switch_m_s) * (1.0 / velz_p + abs(pump_switch_cc) / PUMP_RATE_CC_S) + 0.1


def _free_instance() -> int:
    """An ArduPilot ``-I N`` whose ports are free here (TCP 5760+10N..5763+10N, UDP 9002+10N, 5501+10N)."""
    for n in range(1, 50):
        try:
            for kind, port in ((socket.SOCK_STREAM, 5760), (socket.SOCK_STREAM, 5762), (socket.SOCK_STREAM, 5763),
                               (socket.SOCK_DGRAM, 9002), (socket.SOCK_DGRAM, 5501)):
                with socket.socket(socket.AF_INET, kind) as s:
                    s.bind(("127.0.0.1", port + 10 * n))
        except OSError:
            continue
        return n
    raise RuntimeError("no free ArduPilot SITL instance ports")


def _rig_at_instance(tmp: Path, rig: str, profile: str, n: int) -> None:
    """``tmp/rig.toml``: the shipped rig with its flight-computer profile copied to ``tmp`` at autopilot
    instance ``n`` (the profile's ``instance = 0``), so that parallel runs do not share ports."""
    prof = (PROFILES / "flight_computers" / f"{profile}.toml").read_text()
    assert "instance = 0 " in prof
    (tmp / f"{profile}.toml").write_text(prof.replace("instance = 0 ", f"instance = {n} "))
    text = (PROFILES / "rigs" / f"{rig}.toml").read_text()
    assert f'profile = "{profile}"' in text
    (tmp / "rig.toml").write_text(text.replace(f'profile = "{profile}"', f'profile = "{tmp / f"{profile}.toml"}"'))


def _end(bridge: subprocess.Popen[bytes], autopilot: subprocess.Popen[bytes] | None) -> None:
    """End a real-autopilot test's processes: the bridge with SIGTERM (its run ends with the summary),
    the autopilot with SIGTERM, then SIGKILL after 10 s."""
    if bridge.poll() is None:
        bridge.send_signal(signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        bridge.wait(60)
    if autopilot is not None:
        autopilot.terminate()
        try:
            autopilot.wait(10)
        except subprocess.TimeoutExpired:
            autopilot.kill()
            autopilot.wait(10)
    if bridge.poll() is None:
        bridge.kill()


def _csv(path: Path) -> dict[str, list[float]]:
    rows = path.read_text().splitlines()
    head = rows[0].split(",")
    cols: dict[str, list[float]] = {h: [] for h in head}
    for r in rows[1:]:
        for h, x in zip(head, r.split(","), strict=True):
            cols[h].append(float(x) if x not in ("", "nan") else math.nan)
    return cols


class _SubGcs(threading.Thread):
    """The ground station of the ArduSub test: pymavlink on SITL's SERIAL0 (TCP 5760 + 10 N; SITL waits for
    it before its vehicle code starts). Times are ArduSub's own (``time_boot_ms``), not the wall clock:
    the run is lockstep, so SITL's clock is the simulation's."""

    def __init__(self, port: int, dive_to_m: float, hold_s: float, alive: Callable[[], bool]) -> None:
        super().__init__(daemon=True)
        self.port, self.dive_to_m, self.hold_s, self.alive = port, dive_to_m, hold_s, alive
        self.seen: dict[str, Any] = {"statustext": [], "depth": []}
        self.done = threading.Event()
        self._last_hb = 0.0

    def _depth(self, m: Any) -> None:
        self.seen["depth"].append((m.time_boot_ms / 1e3, -m.relative_alt / 1e3, self.seen.get("mode", "")))

    def _pump(self, mav: Any, types: list[str], timeout_s: float) -> Any:
        """Read messages (noting depth, status texts, GPS, range) until one of ``types`` or the timeout."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if time.monotonic() - self._last_hb > 1.0:  # a GCS heartbeat once a second, as QGroundControl's
                self._last_hb = time.monotonic()
                mav.mav.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID
            m = mav.recv_match(blocking=True, timeout=0.5)
            if m is None:
                continue
            t = m.get_type()
            if t == "GLOBAL_POSITION_INT":
                self._depth(m)
            elif t == "STATUSTEXT":
                self.seen["statustext"].append(m.text)
            elif t == "GPS_RAW_INT" and m.fix_type >= 3 and "gps" not in self.seen:
                self.seen["gps"] = m.to_dict()
            elif t in ("RANGEFINDER", "DISTANCE_SENSOR") and "range" not in self.seen:
                d = m.distance if t == "RANGEFINDER" else m.current_distance / 100.0
                if d > 0.0:
                    self.seen["range"] = (t, d, self.seen["depth"][-1][0] if self.seen["depth"] else None)
            elif t == "HEARTBEAT" and m.get_srcSystem() == mav.target_system:
                self.seen["armed"] = bool(m.base_mode & 128)
            if t in types:
                return m
        return None

    def _boot_s(self) -> float:
        return self.seen["depth"][-1][0] if self.seen["depth"] else 0.0

    def run(self) -> None:
        from pymavlink import mavutil

        try:
            # SITL opens its port once it has started up; no probe connection first: SITL takes its first
            # TCP client as the one it waits for
            end, mav = time.monotonic() + 120, None
            while mav is None:
                assert self.alive(), "ArduSub SITL exited before its MAVLink port opened (see sitl.log)"
                assert time.monotonic() < end, f"no MAVLink on TCP {self.port} within 120 s"
                try:
                    mav = mavutil.mavlink_connection(f"tcp:127.0.0.1:{self.port}", source_system=255, retries=0)
                except OSError:
                    time.sleep(0.5)
            mav.wait_heartbeat(timeout=120)
            mav.mav.request_data_stream_send(mav.target_system, mav.target_component,
                                             mavutil.mavlink.MAV_DATA_STREAM_ALL, 4, 1)
            end = time.monotonic() + 240  # the receiver acquires 20 s after surfacing; SITL boots first
            while time.monotonic() < end and not ("gps" in self.seen and "range" in self.seen):
                self._pump(mav, [], 1.0)
            self.seen["mode"] = "MANUAL"
            mav.set_mode("MANUAL")
            end = time.monotonic() + 120
            while time.monotonic() < end and not self.seen.get("armed"):
                mav.mav.command_long_send(mav.target_system, mav.target_component,
                                          mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                self._pump(mav, ["HEARTBEAT"], 2.0)
            if not self.seen.get("armed"):
                return
            self.seen["armed_at_s"] = self._boot_s()
            # dive in MANUAL: full down on the vertical thrusters (z 0 of 0..1000) -> the pump to negative
            t0, wall_end = self._boot_s(), time.monotonic() + 600  # the wall cap only for a SITL that stalls
            while ((not self.seen["depth"] or self.seen["depth"][-1][1] < self.dive_to_m) and self._boot_s() - t0 < 120
                   and self.alive() and time.monotonic() < wall_end):
                mav.mav.manual_control_send(mav.target_system, 0, 0, 0, 0, 0)
                self._pump(mav, ["GLOBAL_POSITION_INT"], 1.0)
            self.seen["mode"] = "ALT_HOLD"
            mav.set_mode("ALT_HOLD")
            self.seen["hold_from_s"] = self._boot_s()
            wall_end = time.monotonic() + 600
            while (self._boot_s() - self.seen["hold_from_s"] < self.hold_s and self.alive()
                   and time.monotonic() < wall_end):
                mav.mav.manual_control_send(mav.target_system, 0, 0, 500, 0, 0)  # sticks centred: hold
                self._pump(mav, ["GLOBAL_POSITION_INT"], 1.0)
            mav.mav.command_long_send(mav.target_system, mav.target_component,
                                      mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
            self._pump(mav, [], 1.0)
        except Exception as exc:
            self.seen["error"] = repr(exc)
        finally:
            self.done.set()


@pytest.mark.skipif(not ARDUSUB, reason="HIL_ARDUSUB is not set: no ArduSub SITL binary to run")
def test_real_ardusub_through_hil_bridge_run(tmp_path: Path) -> None:
    """``hil-bridge run ardusub-sitl`` as a process, ArduSub SITL started with the README's command line
    against its run folder: JSON physics, its own NMEA GPS and rangefinder drivers on the rig's ptys,
    a pymavlink ground station that waits for a 3D fix and a range, arms, dives and holds depth."""
    parm = Path(os.environ.get("HIL_ARDUSUB_PARM", REPO.parent / "shared" / "tools" / "ardupilot" / "sub.parm"))
    assert parm.is_file(), f"ArduSub defaults file {parm} (set HIL_ARDUSUB_PARM)"
    n = _free_instance()
    _rig_at_instance(tmp_path, "ardusub-sitl", "ardusub-json", n)
    run_dir, cap, summary = tmp_path / "run", tmp_path / "cap", tmp_path / "summary.json"
    blog = (tmp_path / "bridge.log").open("w")
    bridge = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "run", str(tmp_path / "rig.toml"),
                               "--no-progress", "--run-dir", str(run_dir), "--keep", "--summary", str(summary),
                               "--capture", str(cap), "--duration", "900s", "--lockstep-timeout", "60"],
                              cwd=REPO, env=ENV, stdout=blog, stderr=subprocess.STDOUT)
    sitl_dir = tmp_path / "sitl"
    sitl_dir.mkdir()
    slog = (tmp_path / "sitl.log").open("w")
    sitl: subprocess.Popen[bytes] | None = None
    gcs = _SubGcs(5760 + 10 * n, dive_to_m=3.0, hold_s=HOLD_S,
                  alive=lambda: sitl is not None and sitl.poll() is None and bridge.poll() is None)
    try:
        for _ in range(600):  # the rig's ptys appear once the bridge has opened its ports
            if (run_dir / "ttyGPS").exists() and (run_dir / "ttySND").exists():
                break
            assert bridge.poll() is None, (tmp_path / "bridge.log").read_text()[-3000:]
            time.sleep(0.1)
        # the README's command line (start position of the rig, altitude 0: the water surface)
        sitl = subprocess.Popen([str(ARDUSUB), "--model", "JSON:127.0.0.1", "--speedup", SPEEDUP, f"-I{n}", "-w",
                                 "--home", f"{LAT},{LON},0,45", "--defaults", f"{parm},{GLIDER_PARM}",
                                 f"--serial3=uart:{run_dir / 'ttyGPS'}:9600",
                                 f"--serial5=uart:{run_dir / 'ttySND'}:4800"],
                                cwd=sitl_dir, stdout=slog, stderr=subprocess.STDOUT)
        gcs.start()
        gcs.done.wait(900)
    finally:
        _end(bridge, sitl)  # (ArduSub SITL 90700977 did not exit on SIGTERM within 10 s here: then SIGKILL)
        blog.close()
        slog.close()
    seen = gcs.seen
    (tmp_path / "seen.json").write_text(json.dumps(seen, indent=1, default=str))
    assert "error" not in seen, seen.get("error")
    assert summary.exists(), (tmp_path / "bridge.log").read_text()[-3000:]
    s = json.loads(summary.read_text())
    link = s["links"]["ardupilot"]
    assert link["frame_rate_hz"] == 1200 and link["port"] == f"127.0.0.1:{9002 + 10 * n}"
    assert link["counts"].get("bad_size", 0) == 0 and link["counts"].get("bad_magic", 0) == 0
    # one JSON reply per servo frame: SITL's clock is the bridge's frames (lockstep by construction)
    assert link["frames"] >= 1200 * s["sim_seconds"] - 240 - 1200
    # its NMEA GPS driver: a 3D fix from our GGA/RMC, at the rig's start position
    gps = seen.get("gps")
    assert gps is not None, f"no 3D fix in GPS_RAW_INT; SITL said {seen['statustext'][-10:]}"
    assert gps["lat"] / 1e7 == pytest.approx(LAT, abs=1e-3) and gps["lon"] / 1e7 == pytest.approx(LON, abs=1e-3)
    # its NMEA rangefinder: our DPT/DBT, i.e. the echo sounder's slant range along its beam (seabed
    # depth minus depth, over cos(pitch) cos(roll): the glider floats 18 deg nose-up at the surface),
    # within 0.5 m of the truth's within 2 s of ArduSub's message
    truth = _csv(cap / "truth.csv")
    assert "range" in seen, "ArduSub's NMEA rangefinder reported nothing"
    _kind, rng, t_rng = seen["range"]
    slant = [(b - d) / (math.cos(math.radians(p)) * math.cos(math.radians(r)))
             for t, b, d, p, r in zip(truth["t_s"], truth["seabed_depth_m"], truth["depth_m"], truth["pitch_deg"],
                                      truth["roll_deg"], strict=True) if t_rng is None or abs(t - t_rng) <= 2.0]
    assert slant and min(slant) - 0.5 < rng < max(slant) + 0.5, (rng, min(slant), max(slant))
    assert "armed_at_s" in seen, f"ArduSub did not arm; SITL said {seen['statustext'][-10:]}"
    # depth hold on buoyancy alone: within the overshoot the pump and ArduSub's velocity loop allow
    # (hold_tolerance_m), and back at the target by the end
    hold = [(t, d) for t, d, mode in seen["depth"] if mode == "ALT_HOLD"]
    assert hold and hold[-1][0] - hold[0][0] >= HOLD_S - 2
    t_sw, target = hold[0]
    before = [(t, d) for t, d, mode in seen["depth"] if mode == "MANUAL" and t >= t_sw - 5.0]
    v_switch = (before[-1][1] - before[0][1]) / (before[-1][0] - before[0][0])
    act = _csv(cap / "actuators.csv")
    pump_sw = [p for t, p in zip(act["t_s"], act["achieved_pump_cc"], strict=True) if t <= t_sw][-1]
    tol = hold_tolerance_m(v_switch, pump_sw, _parm(GLIDER_PARM, "PSC_VELZ_P"))
    worst = max(abs(d - target) for _t, d in hold)
    assert worst < tol, (target, worst, tol, v_switch, pump_sw)
    end = [d for t, d in hold if t >= hold[-1][0] - 10.0]
    assert abs(sum(end) / len(end) - target) < HOLD_END_TOL_M, (target, end)
    # ... and it is the buoyancy that held it: the pump moved, and ArduSub's depth is the glider's
    t_hold = [t for t in act["t_s"] if t >= 0]
    pump = [p for t, p in zip(act["t_s"], act["cmd_pump_cc"], strict=True) if t >= 0]
    assert t_hold and max(pump) - min(pump) > 50.0
    # ArduSub's depth moved as the glider's did over the hold (compared as changes: its relative_alt is
    # from a home whose altitude it took from a GGA, +-3 m noise per fix: observed offset 1.16 m)
    def true_depth(t: float) -> float:
        return min(zip(truth["t_s"], truth["depth_m"], strict=True), key=lambda r: abs(r[0] - t))[1]

    t_end, d_end = hold[-1]
    assert abs((d_end - target) - (true_depth(t_end) - true_depth(t_sw))) < 0.2
    assert abs(true_depth(t_sw) - true_depth(t_sw - 60.0) - (target - [d for t, d, _m in seen["depth"]
                                                                      if t <= t_sw - 60.0][-1])) < 0.3


def _free_px4_instance() -> int:
    """A PX4 ``-i N`` whose ports are free here (TCP 4560+N, UDP 18570+N and 14580+N); PX4's GCS link
    sends to UDP 14550 for every instance, which the test's ground station binds."""
    for n in range(1, 50):
        try:
            for kind, port in ((socket.SOCK_STREAM, 4560), (socket.SOCK_DGRAM, 18570), (socket.SOCK_DGRAM, 14580)):
                with socket.socket(socket.AF_INET, kind) as s:
                    s.bind(("127.0.0.1", port + n))
        except OSError:
            continue
        return n
    raise RuntimeError("no free PX4 SITL instance ports")


def px4_params(path: Path) -> dict[str, str]:
    """``device_profiles/flight_computers/px4-glider.params`` as PX4 SITL's environment (PX4_PARAM_*)."""
    out = {}
    for line in path.read_text().splitlines():
        f = line.split("#")[0].split()
        if len(f) == 2:
            out[f"PX4_PARAM_{f[0]}"] = f[1]
    return out


class _Px4Gcs(threading.Thread):
    """The PX4 test's ground station: pymavlink on UDP 14550, where PX4 SITL's GCS link sends. PX4 runs in
    lockstep as fast as the bridge and it can, faster than the wall clock: heartbeats and sticks go out
    every 0.05 s of wall time so that PX4's own GCS and manual-control timeouts (in its time) never
    lapse. Times are PX4's (``time_boot_ms``: its clock is the simulation's, from HIL_SENSOR)."""

    def __init__(self, alive: Callable[[], bool], thrust_s: float) -> None:
        super().__init__(daemon=True)
        self.alive, self.thrust_s = alive, thrust_s
        self.seen: dict[str, Any] = {"statustext": [], "z": [], "acks": []}
        self.done = threading.Event()
        self._last = 0.0
        self._stick = 500  # MANUAL_CONTROL z (throttle 0..1000): 500 = none
        self._boot_s = 0.0
        self.sys: int | None = None

    def _pump(self, mav: Any, wall_s: float, until: Callable[[], bool] = lambda: False) -> None:
        end = time.monotonic() + wall_s
        while time.monotonic() < end and self.alive() and not until():
            if time.monotonic() - self._last > 0.05:
                self._last = time.monotonic()
                mav.mav.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID
                if self.sys is not None:
                    mav.mav.manual_control_send(self.sys, 0, 0, self._stick, 0, 0)
            m = mav.recv_match(blocking=True, timeout=0.05)
            if m is None:
                continue
            t = m.get_type()
            if self.sys is None and t == "HEARTBEAT" and m.autopilot == 12:  # MAV_AUTOPILOT_PX4
                self.sys = m.get_srcSystem()  # PX4 SITL's MAV_SYS_ID is its instance + 1
            if m.get_srcSystem() != self.sys:
                continue
            if t == "LOCAL_POSITION_NED":
                self._boot_s = m.time_boot_ms / 1e3
                self.seen["z"].append((self._boot_s, m.z, self.seen.get("armed", False)))
            elif t == "STATUSTEXT":
                self.seen["statustext"].append((self._boot_s, m.text))
            elif t == "COMMAND_ACK":
                self.seen["acks"].append((m.command, m.result))
            elif t == "GPS_RAW_INT" and m.fix_type >= 3 and "gps" not in self.seen:
                self.seen["gps"] = m.to_dict()
            elif t == "DISTANCE_SENSOR" and "range" not in self.seen and m.current_distance > 0:
                self.seen["range"] = (m.current_distance / 100.0, m.orientation, self._boot_s)
            elif t == "HEARTBEAT":
                self.seen["custom_mode"] = m.custom_mode
                armed = bool(m.base_mode & 128)
                if armed and "armed_at_s" not in self.seen:
                    self.seen["armed_at_s"] = self._boot_s
                if not armed and "armed_at_s" in self.seen and "disarmed_at_s" not in self.seen:
                    self.seen["disarmed_at_s"] = self._boot_s
                self.seen["armed"] = armed

    def run(self) -> None:
        from pymavlink import mavutil

        try:
            mav = mavutil.mavlink_connection("udpin:127.0.0.1:14550", source_system=255, source_component=190)
            self._pump(mav, 120, lambda: "gps" in self.seen and "range" in self.seen and len(self.seen["z"]) > 50)
            end = time.monotonic() + 120
            while time.monotonic() < end and self.alive() and not self.seen.get("armed"):
                # MANUAL (custom main mode 1): the sticks straight to the UUV's thrust and torques
                mav.mav.command_long_send(self.sys, 1, DO_SET_MODE, 0, 1, 1, 0, 0, 0, 0, 0)
                mav.mav.command_long_send(self.sys, 1, ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                self._pump(mav, 1.0, lambda: bool(self.seen.get("armed")))
            if not self.seen.get("armed"):
                return
            # the glider's four actuators, as a backseat computer would set them (px4-glider.params: outputs
            # 1-4 are Actuator Set 1-4), every 0.5 s of wall time (a lost command is simply re-sent)
            t0 = self._boot_s
            while self._boot_s - t0 < self.thrust_s and self.seen.get("armed") and self.alive():
                mav.mav.command_long_send(self.sys, 1, DO_SET_ACTUATOR, 0, *SET_ACTUATOR, math.nan, math.nan, 0)
                self._pump(mav, 0.5)
            self.seen["thrust_until_s"] = self._boot_s
            # PX4 refuses a plain disarm while its land detector says "flying" (a glider is never landed):
            # the forced one, as QGroundControl's
            mav.mav.command_long_send(self.sys, 1, ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)
            self._pump(mav, 2.0)
        except Exception as exc:
            self.seen["error"] = repr(exc)
        finally:
            self.done.set()


@pytest.mark.skipif(not PX4, reason="HIL_PX4 is not set: no PX4 SITL build directory to run")
def test_real_px4_through_hil_bridge_run(tmp_path: Path) -> None:
    """``hil-bridge run px4-sitl`` as a process and PX4 SITL started with the README's command line (UUV
    airframe 1021, ``px4-glider.params``): it connects to the bridge's TCP port, runs lockstep (an answer
    per step), takes our HIL_GPS (a 3D fix at the rig's start), our altimeter (DISTANCE_SENSOR) and our
    baro (its height estimate follows the glider's depth), arms once the ground station's heartbeats
    are there, and its actuator outputs move the glider (forward thrust); disarmed, it moves nothing."""
    from pymavlink import mavutil

    build = Path(str(PX4))
    assert (build / "bin" / "px4").is_file(), f"{build}/bin/px4 (HIL_PX4 is the PX4 build directory)"
    n = _free_px4_instance()
    _rig_at_instance(tmp_path, "px4-sitl", "px4-hil", n)
    run_dir, cap, summary = tmp_path / "run", tmp_path / "cap", tmp_path / "summary.json"
    blog = (tmp_path / "bridge.log").open("w")
    bridge = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "run", str(tmp_path / "rig.toml"),
                               "--no-progress", "--run-dir", str(run_dir), "--keep", "--summary", str(summary),
                               "--capture", str(cap), "--duration", "1800s", "--lockstep-timeout", "60"],
                              cwd=REPO, env=ENV, stdout=blog, stderr=subprocess.STDOUT)
    work = tmp_path / "px4"
    work.mkdir()
    # PX4 times its stick and GCS-link timeouts on its own clock, which in lockstep runs several times
    # faster than this wall-clock ground station's (seen: 9x): at its 0.5 s stick timeout a 20 Hz stick
    # stream looked lost now and then (a failsafe, then "Disarmed by landing"). As PX4's rcS does for
    # PX4_SIM_SPEED_FACTOR, the timeouts are lengthened for the test.
    env = {**os.environ, **px4_params(PX4_PARAMS), "PX4_PARAM_COM_RC_LOSS_T": "10", "PX4_PARAM_COM_DL_LOSS_T": "100",
           "PX4_SYS_AUTOSTART": os.environ.get("HIL_PX4_AIRFRAME", "1021")}
    plog = (tmp_path / "px4.log").open("w")
    px4: subprocess.Popen[bytes] | None = None
    gcs = _Px4Gcs(alive=lambda: px4 is not None and px4.poll() is None and bridge.poll() is None, thrust_s=THRUST_S)
    try:
        for _ in range(600):  # the bridge listens once it has opened its ports
            if "waiting for PX4" in (tmp_path / "bridge.log").read_text():
                break
            assert bridge.poll() is None, (tmp_path / "bridge.log").read_text()[-3000:]
            time.sleep(0.1)
        px4 = subprocess.Popen([str(build / "bin" / "px4"), "-d", "-i", str(n), "-w", str(work), str(build / "etc")],
                               cwd=work, env=env, stdout=plog, stderr=subprocess.STDOUT)
        gcs.start()
        gcs.done.wait(900)
    finally:
        _end(bridge, px4)
        blog.close()
        plog.close()
    seen = gcs.seen
    (tmp_path / "seen.json").write_text(json.dumps(seen, indent=1, default=str))
    assert "error" not in seen, seen.get("error")
    assert summary.exists(), (tmp_path / "bridge.log").read_text()[-3000:]
    s = json.loads(summary.read_text())
    link = s["links"]["px4"]
    c = link["counts"]
    assert link["port"] == f"127.0.0.1:{4560 + n}" and link["step_us"] == 4000
    # lockstep: every step answered (PX4's outputs, armed or not), but for its boot and the end
    answered = c.get("commands", 0) + c.get("commands_disarmed", 0)
    assert c["steps"] > 10_000 and answered >= 0.99 * c["steps"] - 300, c
    assert c.get("commands_rejected", 0) == 0 and link["mavlink"].get("crc_errors", 0) == 0
    # the tlog replays through pymavlink's own reader
    log = mavutil.mavlink_connection(str(run_dir / "px4.tlog"))
    want = {"HIL_SENSOR", "HIL_GPS", "HIL_ACTUATOR_CONTROLS", "HEARTBEAT", "DISTANCE_SENSOR"}
    types: set[str] = set()
    for _ in range(200_000):  # (the first 40 s or so; the whole log is millions of messages)
        m = log.recv_match()
        if m is None or want <= types:
            break
        types.add(m.get_type())
    assert want <= types, types
    texts = [t for _b, t in seen["statustext"]][-15:]
    # our HIL_GPS: a 3D fix at the rig's start
    gps = seen.get("gps")
    assert gps is not None, f"no 3D fix in PX4's GPS_RAW_INT; PX4 said {texts}"
    assert gps["lat"] / 1e7 == pytest.approx(LAT, abs=1e-3) and gps["lon"] / 1e7 == pytest.approx(LON, abs=1e-3)
    # our altimeter: PX4 reports its range, facing down, within 0.5 m of the truth's slant range there
    truth = _csv(cap / "truth.csv")
    assert "range" in seen, f"PX4 reported no DISTANCE_SENSOR; PX4 said {texts}"
    rng, orient, t_rng = seen["range"]
    slant = [(b - d) / (math.cos(math.radians(p)) * math.cos(math.radians(r)))
             for t, b, d, p, r in zip(truth["t_s"], truth["seabed_depth_m"], truth["depth_m"], truth["pitch_deg"],
                                      truth["roll_deg"], strict=True) if abs(t - t_rng) <= 2.0]
    assert orient == 25 and slant and min(slant) - 0.5 < rng < max(slant) + 0.5, (rng, min(slant), max(slant))
    # our baro: PX4's height estimate (LOCAL_POSITION_NED z, down) moves as the glider's depth does
    def true_depth(t: float) -> float:
        return min(zip(truth["t_s"], truth["depth_m"], strict=True), key=lambda r: abs(r[0] - t))[1]

    zs = [(t, z) for t, z, _a in seen["z"] if t > 5.0]
    assert len(zs) > 20
    dz = [z - zs[0][1] for _t, z in zs]
    dd = [true_depth(t) - true_depth(zs[0][0]) for t, _z in zs]
    assert max(abs(a - b) for a, b in zip(dz, dd, strict=True)) < 0.3, list(zip(dz, dd, strict=True))[::20]
    # it arms with the ground station's heartbeats, and its outputs then drive the glider
    assert "armed_at_s" in seen, f"PX4 did not arm; PX4 said {texts}, acks {seen['acks'][-5:]}"
    act = _csv(cap / "actuators.csv")
    cmds = ("cmd_pump_cc", "cmd_battery_mm", "cmd_rudder_deg", "cmd_thruster_pct")
    rows = [(t, *c) for t, *c in zip(act["t_s"], *(act[k] for k in cmds), strict=True)]
    t_arm, t_end = seen["armed_at_s"], seen.get("thrust_until_s", seen.get("disarmed_at_s", math.inf))
    before = [r for r in rows if r[0] < t_arm - 1.0]
    during = [r for r in rows if t_arm + 1.0 <= r[0] <= t_end]
    # disarmed, PX4's zero outputs commanded nothing: the rig's start setpoints held to the arming
    assert before and all(r[1:] == before[0][1:] for r in before), "a disarmed PX4 moved the glider"
    # armed, its outputs drove the glider: the values the ground station set, through px4-hil.toml's map
    # (float32 on the wire: within 1e-5 of full scale)
    cmd = (SET_ACTUATOR[0] * 300.0, SET_ACTUATOR[1] * 30.0, math.degrees(SET_ACTUATOR[2] * 0.45),
           SET_ACTUATOR[3] * 100.0)
    set_rows = [r for r in during if all(abs(a - b) < 1e-3 * abs(b) + 1e-6 for a, b in zip(r[1:], cmd, strict=True))]
    assert len(set_rows) > 0.5 * len(during), (cmd, during[::25])
    # ... and the glider answered: the pump went to 150 cc at its rate, the thruster pushed it faster
    t_set = set_rows[0][0]
    achieved = [(t, p) for t, p in zip(act["t_s"], act["achieved_pump_cc"], strict=True) if t_set <= t <= t_end]
    assert achieved and abs(achieved[-1][1] - cmd[0]) < 5.0, achieved[-1]
    speed = [(t, math.hypot(vn, ve)) for t, vn, ve in zip(truth["t_s"], truth["vn_m_s"], truth["ve_m_s"], strict=True)]
    v0 = statistics.fmean(v for t, v in speed if t_arm - 10.0 <= t < t_arm)
    v1 = statistics.fmean(v for t, v in speed if t_end - 10.0 <= t <= t_end)
    thrust = [n for t, n in zip(act["t_s"], act["achieved_thrust_n"], strict=True) if t_end - 5.0 <= t <= t_end]
    assert thrust and min(thrust) > 1.0, thrust
    assert v1 > v0 + 0.05, (v0, v1)  # (seen: 0.08 -> 0.18 m/s over ground in the 40 s, still accelerating)
