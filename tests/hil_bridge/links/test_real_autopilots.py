"""The real autopilots against the bridge's links, when the environment names them:

* ``HIL_ARDUSUB=/path/to/ardusub`` (ArduSub SITL, e.g. ``build/sitl/bin/ardusub``), with
  ``HIL_ARDUSUB_PARM`` (default ``../shared/tools/ardupilot/sub.parm``, upstream's
  ``Tools/autotest/default_params/sub.parm``);
* ``HIL_PX4=/path/to/px4/build/px4_sitl_default`` (``bin/px4`` and ``etc`` inside), with
  ``HIL_PX4_AIRFRAME`` (default 1038, the glider airframe observed to arm).

Without them each test skips and says why; the same sequences run against the scripted peers in
``test_px4_link.py`` and ``test_ardupilot_json.py``. The physics is :class:`~hil_bridge.links.peer_loop.HeaveModel`
behind the link's hooks (the run loop drives the 6-DOF world in ``hil-bridge run ardusub-sitl``).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import threading
import time
import tty
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.codecs.nmea0183 import Options, encode_dbt, encode_dpt, encode_gga, encode_rmc
from hil_bridge.links.ardupilot_json import ArduPilotJsonLink
from hil_bridge.links.peer_loop import HeaveModel, PeerLoop, make_context
from hil_bridge.links.profile import load_flight_computer
from hil_bridge.links.px4 import Px4Link
from sim_core.samples import AltimeterSample, GpsSample

ARDUSUB = os.environ.get("HIL_ARDUSUB")
PX4 = os.environ.get("HIL_PX4")
REPO = Path(__file__).resolve().parents[3]
GLIDER_PARM = REPO / "device_profiles" / "flight_computers" / "ardusub-glider.parm"
LAT, LON = 47.5, -53.0


def _raw_pty(link: Path) -> tuple[int, int]:
    m, s = os.openpty()
    tty.setraw(m)
    tty.setraw(s)
    link.symlink_to(os.ttyname(s))
    os.set_blocking(m, False)
    return m, s


def _write(fd: int, data: bytes) -> None:
    with contextlib.suppress(BlockingIOError, OSError):  # not read yet: dropped, as the pty transport does
        os.write(fd, data)


@pytest.mark.skipif(not ARDUSUB, reason="HIL_ARDUSUB is not set: no ArduSub SITL binary to run")
def test_real_ardusub_gps_fix_rangefinder_arming_and_depth_hold(tmp_path: Path) -> None:
    from pymavlink import mavutil

    parm = Path(os.environ.get("HIL_ARDUSUB_PARM", REPO.parent / "shared" / "tools" / "ardupilot" / "sub.parm"))
    assert parm.is_file(), f"ArduSub defaults file {parm} (set HIL_ARDUSUB_PARM)"
    gps_m, _gps_s = _raw_pty(tmp_path / "ttyGPS")
    snd_m, _snd_s = _raw_pty(tmp_path / "ttySND")
    prof = load_flight_computer("ardusub-json")
    link = ArduPilotJsonLink("ardupilot", prof, "udp://127.0.0.1:9002?listen")
    model = HeaveModel(depth_m=0.0, seabed_m=60.0)
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), model, hold_timeout_s=30)
    link.open(loop.ctx)
    cmd = [str(ARDUSUB), "--model", "JSON:127.0.0.1", "--speedup", "1", "-I0", "-w",
           "--home", f"{LAT},{LON},0,0", "--defaults", f"{parm},{GLIDER_PARM}",
           f"--serial3=uart:{tmp_path / 'ttyGPS'}:9600", f"--serial5=uart:{tmp_path / 'ttySND'}:4800"]
    log = (tmp_path / "sitl.log").open("w")
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    seen: dict[str, Any] = {}
    done = threading.Event()

    def gcs() -> None:
        try:
            mav = None
            for _ in range(60):
                try:
                    mav = mavutil.mavlink_connection("tcp:127.0.0.1:5760", source_system=255)
                    break
                except OSError:
                    time.sleep(0.5)
            assert mav is not None
            mav.wait_heartbeat(timeout=60)
            mav.mav.request_data_stream_send(mav.target_system, mav.target_component,
                                             mavutil.mavlink.MAV_DATA_STREAM_ALL, 5, 1)
            end = time.monotonic() + 90
            while time.monotonic() < end and not ("gps" in seen and "range" in seen):
                m = mav.recv_match(type=["GPS_RAW_INT", "RANGEFINDER", "DISTANCE_SENSOR"], blocking=True, timeout=1)
                if m is not None and m.get_type() == "GPS_RAW_INT" and m.fix_type >= 3:
                    seen["gps"] = m
                elif m is not None and m.get_type() in ("RANGEFINDER", "DISTANCE_SENSOR"):
                    seen["range"] = m
            mav.set_mode("MANUAL")
            for _ in range(10):
                mav.mav.command_long_send(mav.target_system, mav.target_component,
                                          mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                ack = mav.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
                if ack is not None and ack.result == 0:
                    seen["armed"] = True
                    break
                time.sleep(2)
            end = time.monotonic() + 8  # dive: vertical thrusters down (z < 500) -> pump out
            while time.monotonic() < end:
                mav.mav.manual_control_send(mav.target_system, 0, 0, 200, 0, 0)
                time.sleep(0.05)
            mav.set_mode("ALT_HOLD")
            seen["hold_depth"] = model.depth_m
            seen["pump_at_hold"] = model.pump_cc
            end = time.monotonic() + 40
            while time.monotonic() < end:
                mav.mav.manual_control_send(mav.target_system, 0, 0, 500, 0, 0)
                time.sleep(0.05)
            seen["final_depth"] = model.depth_m
            seen["pump_moves"] = abs(model.pump_cc - seen["pump_at_hold"])
        except Exception as exc:
            seen["error"] = repr(exc)
        finally:
            done.set()

    t = threading.Thread(target=gcs, daemon=True)
    t.start()
    try:
        opts = Options(talker="GP")
        snd = Options(talker="SD")
        last_s = -1
        while not done.is_set() and proc.poll() is None:
            loop.cycle(until=done.is_set)
            sec = loop.t_ns // 1_000_000_000
            if sec != last_s:  # once a simulated second: GGA + RMC (fix at the surface) and DPT + DBT
                last_s = sec
                utc = loop.ctx.start_utc_ns + loop.t_ns
                fix = 1 if model.depth_m < 0.2 else 0
                g = GpsSample(loop.t_ns, utc, LAT, LON, fix_quality=fix, num_sats=10, hdop=0.8)
                _write(gps_m, encode_gga(g, opts) + encode_rmc(g, opts))
                a = AltimeterSample(loop.t_ns, model.seabed_m - model.depth_m)
                _write(snd_m, encode_dpt(a, snd) + encode_dbt(a, snd))
    finally:
        proc.terminate()
        proc.wait(10)
        log.close()
        loop.finish()
    assert "error" not in seen, seen.get("error")
    assert "gps" in seen, "no 3D fix from our NMEA in GPS_RAW_INT"
    assert "range" in seen, "ArduSub's NMEA rangefinder reported nothing"
    assert seen.get("armed"), "ArduSub did not arm"
    # depth hold on buoyancy alone: the pump (20 cc/s in the heave model) is slow, and ALT_HOLD's
    # target is the depth at the switch; within 1.5 m after 40 s, and the pump must have moved
    assert seen["pump_moves"] > 10.0
    assert abs(seen["final_depth"] - seen["hold_depth"]) < 1.5


@pytest.mark.skipif(not PX4, reason="HIL_PX4 is not set: no PX4 SITL build directory to run")
def test_real_px4_connects_runs_lockstep_arms_with_a_gcs_and_moves_the_glider(tmp_path: Path) -> None:
    from pymavlink import mavutil

    build = Path(str(PX4))
    assert (build / "bin" / "px4").is_file(), f"{build}/bin/px4 (HIL_PX4 is the PX4 build directory)"
    prof = load_flight_computer("px4-hil")
    link = Px4Link("px4", prof, "tcp://127.0.0.1:4560?listen")
    model = HeaveModel(depth_m=5.0)
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), model, hold_timeout_s=30)
    work = tmp_path / "px4"
    work.mkdir()
    env = {**os.environ, "PX4_SYS_AUTOSTART": os.environ.get("HIL_PX4_AIRFRAME", "1038")}
    log = (tmp_path / "px4.log").open("w")
    proc = subprocess.Popen([str(build / "bin" / "px4"), "-d", "-w", str(work), str(build / "etc")], cwd=work,
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    seen: dict[str, Any] = {}
    done = threading.Event()

    def gcs() -> None:
        try:
            mav = mavutil.mavlink_connection("udpin:127.0.0.1:14550", source_system=255, source_component=190)
            mav.wait_heartbeat(timeout=60)
            end = time.monotonic() + 60
            while time.monotonic() < end and not link.armed:
                mav.mav.heartbeat_send(6, 8, 0, 0, 0)
                mav.mav.command_long_send(mav.target_system, mav.target_component, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                time.sleep(1.0)
            seen["armed"] = link.armed
            sp0 = link.setpoints
            end = time.monotonic() + 20
            while time.monotonic() < end:
                mav.mav.heartbeat_send(6, 8, 0, 0, 0)
                time.sleep(1.0)
            seen["moved"] = link.setpoints != sp0 or model.pump_cc != 0.0
        except Exception as exc:
            seen["error"] = repr(exc)
        finally:
            done.set()

    try:
        loop.start(timeout_s=60)
        threading.Thread(target=gcs, daemon=True).start()
        while not done.is_set() and proc.poll() is None:
            loop.cycle(until=done.is_set)
    finally:
        proc.terminate()
        proc.wait(10)
        log.close()
        s = loop.finish()
    c = s["links"]["px4"]["counts"]
    assert "error" not in seen, seen.get("error")
    assert c["steps"] > 1000 and c["commands"] >= 0.99 * c["steps"] - 50  # lockstep: an answer per step
    assert seen.get("armed"), "PX4 did not arm with a GCS heartbeat present"
    assert seen.get("moved"), "PX4's actuator controls did not move the glider"
