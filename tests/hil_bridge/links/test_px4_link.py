"""The PX4 simulator link against a scripted PX4-SITL-like peer over real TCP (a thread with its own
sockets and pymavlink parser), driven through the peer hooks in the run loop's order."""

from __future__ import annotations

import dataclasses
import itertools
import socket
import statistics
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from hil_bridge.errors import ConfigError
from hil_bridge.links.mavlink_hil import FIELDS_BARO, altitude_from_air_hpa, read_tlog
from hil_bridge.links.peer_loop import HeaveModel, PeerLoop, make_context
from hil_bridge.links.px4 import Px4Link
from hil_bridge.links.scripted_peers import ScriptedPx4
from sim_core.vehicles.base import ActuatorSetpoints
from tests.hil_bridge.links._helpers import free_port, profile


def _run(tmp: Path, cycles: int, peer_kw: dict[str, object], *, initial: ActuatorSetpoints | None = None,
         log: list[str] | None = None, **settings: object) -> tuple[PeerLoop, ScriptedPx4, dict]:
    prof = profile("px4-hil", **settings)
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen", initial=initial)
    ctx = make_context(tmp, period_ns=prof.control_period_ns)
    if log is not None:
        ctx = dataclasses.replace(ctx, log=log.append)
    loop = PeerLoop(link, ctx, HeaveModel(depth_m=10.0))
    px4 = ScriptedPx4(port, **peer_kw)  # type: ignore[arg-type]
    px4.start()
    loop.start()
    loop.run(cycles)
    px4.stop.set()
    px4.join(5)
    return loop, px4, loop.finish()


def test_lockstep_every_step_answered_at_exact_times(tmp_path: Path) -> None:
    loop, px4, summary = _run(tmp_path, 10, {"armed": True, "boot_steps": 3})
    s = summary["links"]["px4"]
    assert px4.error is None
    assert px4.steps == 10 * 50  # 0.2 s cycles of 4 ms steps
    assert px4.sensor_times == [4000 * (i + 1) for i in range(500)]  # time_usec = simulation time
    assert px4.answers == 500 - 3 and s["counts"]["commands"] == 497
    assert 0x1BFF in px4.fields and 0x1FF in px4.fields  # IMU + mag + baro at 50 Hz, IMU + mag between
    assert (511, 0) in px4.acks  # SET_MESSAGE_INTERVAL(HIL_STATE_QUATERNION, 5000 us) accepted
    assert px4.types["HIL_STATE_QUATERNION"] == 401  # ticks 0, 5 ms, ..., 2 s on an absolute schedule
    assert px4.types["DISTANCE_SENSOR"] == 10  # one altimeter sample per cycle
    assert loop.model.pump_cc > 0  # too deep for the 5 m target: PX4's controls pumped buoyancy in


def test_arms_only_after_a_gcs_heartbeat_and_then_moves_the_glider(tmp_path: Path) -> None:
    gcs_port = free_port(socket.SOCK_DGRAM)
    prof = profile("px4-hil")
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), HeaveModel(depth_m=10.0))
    px4 = ScriptedPx4(port, gcs_port=gcs_port)
    px4.start()
    loop.start()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = mavlink2.MAVLink(None, 255, 190)
    arm = mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)
    try:
        gcs.sendto(arm, ("127.0.0.1", gcs_port))  # no GCS heartbeat yet: refused
        deadline = time.monotonic() + 5
        while not px4.arm_results and time.monotonic() < deadline:
            loop.cycle()
        loop.run(5)
        assert px4.arm_results == [1] and not link.armed and loop.model.pump_cc == 0.0
        gcs.sendto(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav), ("127.0.0.1", gcs_port))
        time.sleep(0.1)
        gcs.sendto(arm, ("127.0.0.1", gcs_port))
        deadline = time.monotonic() + 5
        while not link.armed and time.monotonic() < deadline:
            loop.cycle()
        assert px4.arm_results[-1] == 0 and link.armed
        pump0 = loop.model.pump_cc
        loop.run(10)
        assert loop.model.pump_cc > pump0 + 10  # the armed controls move the buoyancy
    finally:
        gcs.close()
        px4.stop.set()
        px4.join(5)
        loop.finish()


def test_two_runs_with_one_seed_write_the_same_tlog(tmp_path: Path) -> None:
    logs = []
    for run in ("a", "b"):
        d = tmp_path / run
        d.mkdir()
        # the first step waits for PX4's first answer (boot_step_wall_s): no wall-clock race at start
        _run(d, 8, {"armed": True, "boot_steps": 0}, boot_step_wall_s=1.0, answer_timeout_s=30.0)
        logs.append((d / "px4.tlog").read_bytes())
    assert logs[0] == logs[1] and len(logs[0]) > 10000
    msgs = read_tlog(tmp_path / "a" / "px4.tlog")
    types = {m.get_type() for m in msgs}
    assert {"HIL_SENSOR", "HIL_ACTUATOR_CONTROLS", "HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK"} <= types


def test_bad_mavlink_input_is_counted_not_fatal(tmp_path: Path) -> None:
    prof = profile("px4-hil")
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
    ctx = make_context(tmp_path, period_ns=prof.control_period_ns)
    link.open(ctx)
    tx = mavlink2.MAVLink(None, 1, 1)
    good = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(tx)
    bad = bytearray(good)
    bad[-2] ^= 0x55
    s = socket.create_connection(("127.0.0.1", port))
    try:
        s.sendall(b"garbage" + bytes(bad) + good + bytes(range(256)))
        deadline = time.monotonic() + 5
        while not link.ready() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05)
        link.service(0)
        c = link.summary()["links"]["px4"]["mavlink"]
        assert c["in_HEARTBEAT"] == 1 and c["crc_errors"] >= 1 and c["bad_frames"] >= 1
    finally:
        s.close()
        link.close()


def test_set_message_interval_for_hil_sensor_sets_the_step(tmp_path: Path) -> None:
    _, px4, summary = _run(tmp_path, 5, {"armed": True, "sensor_interval_us": 2500}, boot_step_wall_s=1.0)
    times = px4.sensor_times
    assert summary["links"]["px4"]["step_us"] == 2500
    # (the request may land a step or two after the first HIL_SENSOR, as with a real simulator)
    assert times[-1] == 1_000_000 and all(b - a == 2500 for a, b in itertools.pairwise(times[50:]))


def test_rejected_controls_then_the_watchdog_surfaces(tmp_path: Path) -> None:
    loop, _, summary = _run(tmp_path, 35, {"armed": True, "nan_after": 50})
    c = summary["links"]["px4"]["counts"]
    assert c["commands_rejected"] >= 1000 and c["watchdog_events"] == 1
    assert loop.watchdog and "failsafe surface" in loop.watchdog[0]
    assert summary["links"]["px4"]["setpoints"]["pump_cc"] == 300.0  # pump full up


@pytest.mark.parametrize(("depth", "fix"), [(0.0, 3), (10.0, 0)])
def test_hil_gps_has_a_fix_only_at_the_surface(tmp_path: Path, depth: float, fix: int) -> None:
    prof = profile("px4-hil")
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), HeaveModel(depth_m=depth))
    px4 = ScriptedPx4(port, armed=False)
    px4.start()
    loop.start()
    loop.run(10)
    px4.stop.set()
    px4.join(5)
    loop.finish()
    # receiver epochs at 1 s and 2 s, the latest re-sent at 10 Hz in between
    assert len(px4.gps_fix_types) >= 10 and set(px4.gps_fix_types) == {fix}


def test_px4_that_goes_away_and_comes_back_is_counted_and_the_run_goes_on(tmp_path: Path) -> None:
    prof = profile("px4-hil")
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), HeaveModel(depth_m=10.0))
    first = ScriptedPx4(port, armed=True, max_steps=120)  # PX4 exits after 120 steps (0.48 s)
    second = ScriptedPx4(port, armed=True)

    def restart() -> None:
        first.join(20)
        second.start()  # PX4 started again: it connects, says HEARTBEAT, and is answered from there on

    first.start()
    threading.Thread(target=restart, daemon=True).start()
    loop.start()
    loop.run(10)
    second.stop.set()
    second.join(5)
    s = loop.finish()["links"]["px4"]
    assert s["counts"]["disconnects"] == 1 and any("disconnected" in e for e in s["events"])
    # every step of the 2 s went out; the one sent into the closing connection is lost with it
    assert s["counts"]["steps"] == 500 and first.steps == 120 and first.steps + second.steps >= 499


def test_hitl_over_a_serial_port_without_lockstep(tmp_path: Path) -> None:
    """HITL: the same link on ``serial://`` (a real pty standing in for the Pixhawk's USB port); PX4 on
    hardware runs its own clock (flags 0), so every step of a cycle goes out at once and nothing holds."""
    import dataclasses
    import os
    import select as sel
    import tty

    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    prof = dataclasses.replace(profile("px4-hil"), lockstep=False)
    link = Px4Link("px4", prof, f"serial://{os.ttyname(slave)}?baud=921600&max_backlog=65536")
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), HeaveModel(depth_m=10.0))
    got: list[int] = []
    stop = threading.Event()

    def pixhawk() -> None:
        mav = mavlink2.MAVLink(None, 1, 1)
        while not stop.is_set():
            if not got:  # PX4 sends HEARTBEAT at 1 Hz; pyserial flushes what came before it opened
                os.write(master, mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav))
            if not sel.select([master], [], [], 0.05)[0]:
                continue
            for m in mav.parse_buffer(os.read(master, 65536)) or []:
                if m.get_type() == "HIL_SENSOR":
                    got.append(m.time_usec)
                    if len(got) % 10 == 0:
                        out = mavlink2.MAVLink_hil_actuator_controls_message(m.time_usec, [-0.5] + [0.0] * 15, 129, 0)
                        os.write(master, out.pack(mav))

    t = threading.Thread(target=pixhawk, daemon=True)
    t.start()
    try:
        loop.start()
        loop.run(3)
        assert loop.hold_waits == 0  # HITL never holds the world
        deadline = time.monotonic() + 5
        while len(got) < 150 and time.monotonic() < deadline:
            time.sleep(0.02)
            link.service(loop.t_ns)
        assert got == [4000 * (i + 1) for i in range(150)]
        s = link.summary()["links"]["px4"]
        assert s["counts"]["commands"] >= 10 and s["setpoints"]["pump_cc"] == -150.0
    finally:
        stop.set()
        t.join(2)
        loop.finish()
        os.close(master)
        os.close(slave)


def test_ground_truth_position_matches_the_geodesy(tmp_path: Path) -> None:
    from hil_bridge.links.peer_loop import make_context as mk

    prof = profile("px4-hil")
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
    ctx = mk(tmp_path, period_ns=prof.control_period_ns)
    loop = PeerLoop(link, ctx, HeaveModel(depth_m=10.0))
    px4 = ScriptedPx4(port, armed=True)
    px4.start()
    loop.start()
    loop.run(3)
    px4.stop.set()
    px4.join(5)
    loop.finish()
    msgs = [m for m in read_tlog(tmp_path / "px4.tlog") if m.get_type() == "HIL_STATE_QUATERNION"]
    lat, lon, _ = ctx.frame.to_geodetic(0.0, 0.0, 0.0)
    assert msgs and all(m.lat == round(float(lat) * 1e7) and m.lon == round(float(lon) * 1e7) for m in msgs)
    assert all(abs(m.alt + 10_000) < 1000 for m in msgs)  # alt = -depth, mm


def test_a_disarmed_px4_commands_nothing_but_keeps_the_link_alive(tmp_path: Path) -> None:
    """PX4's outputs are all zero while it is disarmed: they must not pump the glider to the middle of
    its travel (it stays at the rig's start), and they still feed the watchdog (8 s > its 5 s)."""
    start = ActuatorSetpoints(pump_cc=200.0, battery_m=0.01, rudder_rad=0.0, thruster=0.0)
    for apply in (False, True):
        d = tmp_path / str(apply)
        d.mkdir()
        loop, px4, summary = _run(d, 40, {"armed": False}, initial=start, apply_disarmed=apply)
        link = loop.peer
        assert isinstance(link, Px4Link)
        s = summary["links"]["px4"]
        assert px4.error is None and px4.answers > 1900
        assert loop.watchdog == []
        c = s["counts"]
        if apply:
            assert c["commands"] == px4.answers and link.setpoints.pump_cc == 0.0
        else:
            assert c["commands_disarmed"] == px4.answers and c.get("commands", 0) == 0
            assert link.setpoints == start and loop.model.pump_cc > 150.0
        assert c.get("watchdog_events", 0) == 0


def _sensors(tmp: Path, **settings: object) -> list[mavlink2.MAVLink_hil_sensor_message]:
    _run(tmp, 10, {"armed": False}, **settings)
    return [m for m in read_tlog(tmp / "px4.tlog") if m.get_type() == "HIL_SENSOR"]


def _longest_repeat(values: list[float]) -> int:
    return max(len(list(g)) for _k, g in itertools.groupby(values))


def test_hil_sensor_never_repeats_a_value_as_px4_flags_stale_and_its_baro_reads_as_the_depth(tmp_path: Path) -> None:
    """PX4's sensor voter flags a sensor STALE after 100 equal values in a row (DataValidator.hpp,
    VALUE_EQUAL_COUNT_DEFAULT): a glider resting still would fail PX4's preflight checks on an exact
    dipole field and a held pressure sample. With the profile's noise nothing repeats, and the baro
    group, read back through PX4's own standard atmosphere, is the depth within its 2 mm noise."""
    (tmp_path / "noisy").mkdir()
    msgs = _sensors(tmp_path / "noisy")
    assert len(msgs) == 500
    for field in ("xmag", "ymag", "zmag", "xacc", "zacc", "xgyro"):
        assert _longest_repeat([getattr(m, field) for m in msgs]) < 5, field
    baro = [m for m in msgs if m.fields_updated & FIELDS_BARO == FIELDS_BARO]
    assert len(baro) == 101 and _longest_repeat([m.abs_pressure for m in baro]) < 5  # at 0, 20 ms, ... 2 s
    depth = [-altitude_from_air_hpa(m.abs_pressure) for m in baro]  # HeaveModel rests at 10 m
    assert abs(statistics.fmean(depth) - 10.0) < 0.002 and 0.001 < statistics.pstdev(depth) < 0.004
    assert all(abs(m.pressure_alt + 10.0) < 1e-4 for m in baro)
    # the control: without the noise the resting glider's field repeats for the whole run
    (tmp_path / "exact").mkdir()
    exact = _sensors(tmp_path / "exact", mag_noise_gauss=0.0, baro_noise_m=0.0, accel_noise_m_s2=0.0,
                     gyro_noise_rad_s=0.0)
    assert _longest_repeat([m.xmag for m in exact]) == 500


def test_baro_water_sends_the_water_pressure(tmp_path: Path) -> None:
    msgs = _sensors(tmp_path, baro="water", baro_noise_m=0.0)
    baro = [m for m in msgs if m.fields_updated & FIELDS_BARO == FIELDS_BARO]
    # 10 m of sea water (the pressure sensor's sample: within 1 hPa of rho 1025 hydrostatics), not the
    # 1014.45 hPa of the air-equivalent default
    assert baro and all(abs(m.abs_pressure - (1013.25 + 1025.0 * 9.80665 * 10.0 / 100.0)) < 1.0 for m in baro)
    with pytest.raises(ConfigError, match="baro"):
        Px4Link("px4", profile("px4-hil", baro="vacuum"), "tcp://127.0.0.1:1?listen")


@pytest.mark.parametrize("peer", [{"armed": True}, {"armed": False}, {"armed": True, "garbage_every": 7},
                                  {"armed": True, "nan_after": 300}],
                         ids=["armed", "disarmed", "garbage", "rejected"])
def test_the_compiled_step_loop_sends_and_counts_what_python_does(tmp_path: Path, peer: dict[str, object]) -> None:
    """The same scripted PX4 flown with the compiled step loop and without: every byte of the tlog (both
    ways, with their times), every count and the end state equal; only ``steps_compiled`` differs."""
    runs = {}
    for compiled in (True, False):
        d = tmp_path / str(compiled)
        d.mkdir()
        loop, px4, summary = _run(d, 20, {"boot_steps": 0, **peer}, boot_step_wall_s=1.0, answer_timeout_s=30.0,
                                  compiled=compiled)
        assert px4.error is None
        s = summary["links"]["px4"]
        runs[compiled] = ((d / "px4.tlog").read_bytes(), s, loop.model.pump_cc, px4.sensor_times)
    (log_c, s_c, pump_c, times_c), (log_p, s_p, pump_p, times_p) = runs[True], runs[False]
    assert s_c["steps_compiled"] > 0.5 * s_c["counts"]["steps"] and s_p["steps_compiled"] == 0
    assert log_c == log_p and len(log_c) > 100_000
    assert times_c == times_p and pump_c == pump_p
    for s in (s_c, s_p):
        for key in ("steps_compiled", "tlog", "port"):
            s.pop(key)
    assert s_c == s_p


def test_without_the_compiled_step_loop_the_link_plays_through_python(tmp_path: Path, monkeypatch: Any) -> None:
    """When the step kernel cannot be loaded the link says so in one line and plays every step through
    Python (the kernel is replaced by one that fails: a mock of a failure that cannot be produced here)."""
    from hil_bridge.links import _px4_kernel as pk

    def broken() -> None:
        raise OSError("undefined symbol: send")

    monkeypatch.setattr(pk, "warm", broken)
    lines: list[str] = []
    _, px4, summary = _run(tmp_path, 5, {"armed": True}, log=lines)
    s = summary["links"]["px4"]
    assert px4.error is None and s["counts"]["steps"] == 250 and s["steps_compiled"] == 0
    assert "px4: compiled step path unavailable (OSError: undefined symbol: send); every step goes through Python" \
        in lines


def test_the_benchmarks_compiled_px4_stand_in_answers_every_step(tmp_path: Path) -> None:
    """The links benchmark's PX4 stand-in (a compiled loop: one prebuilt answer per HIL_SENSOR) against
    the link: every step answered, its answer's pump output (0.5) through the profile's map."""
    from hil_bridge.links.scripted_peers import compiled_px4

    prof = profile("px4-hil")
    port = free_port()
    link = Px4Link("px4", prof, f"tcp://127.0.0.1:{port}?listen")
    loop = PeerLoop(link, make_context(tmp_path, period_ns=prof.control_period_ns), HeaveModel(depth_m=10.0))
    report: dict[str, object] = {}
    peer = threading.Thread(target=lambda: report.update(compiled_px4(port, 500)), daemon=True)
    peer.start()
    loop.start()
    loop.run(10)
    peer.join(10)
    s = loop.finish()["links"]["px4"]
    assert report.get("error") is None and report["steps"] == 500 and report["ended"] is None
    assert s["counts"]["steps"] == 500 and s["counts"]["commands"] == 500 and s["steps_compiled"] > 250
    assert s["setpoints"]["pump_cc"] == 150.0 and s["armed"]
    types = [m.get_type() for m in read_tlog(tmp_path / "px4.tlog")]
    sent = sum(types.count(t) for t in ("HIL_SENSOR", "DISTANCE_SENSOR", "ODOMETRY", "HIL_GPS"))
    assert types.count("HIL_SENSOR") == 500 and report["frames"] == sent  # it read every frame the link sent
