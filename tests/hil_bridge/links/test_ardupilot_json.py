"""The ArduPilot JSON physics link against a scripted ArduSub-SITL-like peer over real UDP (a thread
with its own socket, checking each reply by SITL's own key rule), driven through the peer hooks."""

from __future__ import annotations

import json
import math
import socket
import struct
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.links.ardupilot_json import ArduPilotJsonLink, encode_state, parse_servo_packet
from hil_bridge.links.frames import CycleInterpolator
from hil_bridge.links.peer_loop import HeaveModel, PeerLoop, make_context
from hil_bridge.links.scripted_peers import ArduSubScript, ScriptedArduSub
from hil_bridge.run.peer import CycleState
from sim_core.vehicles.base import ActuatorSetpoints
from tests.hil_bridge.links._helpers import free_port, profile


def _fly(tmp: Path, script: ArduSubScript, **settings: Any) -> tuple[PeerLoop, ScriptedArduSub, dict[str, Any]]:
    prof = profile("ardusub-json", **settings)
    port = free_port(socket.SOCK_DGRAM)
    link = ArduPilotJsonLink("ardupilot", prof, f"udp://127.0.0.1:{port}?listen")
    loop = PeerLoop(link, make_context(tmp, period_ns=prof.control_period_ns), HeaveModel(depth_m=10.0))
    sub = ScriptedArduSub(port, script)
    sub.start()
    loop.start()
    while sub.is_alive() and loop.cycle(until=lambda: not sub.is_alive()):
        pass
    sub.join(5)
    return loop, sub, loop.finish()


def test_packets_and_reply_framing() -> None:
    pkt = struct.pack("<HHI16H", 18458, 1200, 7, *range(1000, 1016))
    got = parse_servo_packet(pkt)
    assert not isinstance(got, str) and got.frame_rate == 1200 and got.frame_count == 7 and got.pwm[15] == 1015
    got32 = parse_servo_packet(struct.pack("<HHI32H", 29569, 400, 1, *([1500] * 32)))
    assert not isinstance(got32, str) and len(got32.pwm) == 32
    assert parse_servo_packet(pkt[:-1]) == "bad_size"
    assert parse_servo_packet(struct.pack("<HHI16H", 29569, 1200, 7, *([0] * 16))) == "bad_magic"
    ip = CycleInterpolator()
    ip.push(CycleState(0, "glider", np.array([1.0, 2.0, 3.0, 0, 0, 0]), np.zeros(6), np.zeros(5), ActuatorSetpoints()))
    line = encode_state(0.25, ip.at(0), (1.0, 0.0), 4.5)
    assert line.startswith(b"\n{") and line.endswith(b"}\n")
    text = line.decode()
    assert '"accel_body":[0.0,0.0,-9.80665]' in text and '"position":[0.0,2.0,3.0]' in text  # compact
    assert json.loads(text)["rng_1"] == 4.5 and json.loads(text)["timestamp"] == 0.25


def test_one_frame_per_packet_exact_timestamps_restart_rate_change_and_bad_packets(tmp_path: Path) -> None:
    script = ArduSubScript(frames=1800, rate_hz=1200, restart_at=600, rate_change_at=1200, new_rate_hz=400,
                           bad_packets_at=(5, 700), drop_reply_at=900, resend_s=0.2)
    loop, sub, summary = _fly(tmp_path, script)
    s = summary["links"]["ardupilot"]
    assert sub.error is None and sub.parse_failures == 0
    ts = [r.timestamp for r in sub.replies]
    assert len(ts) == 1800
    assert ts[:1200] == [(j + 1) / 1200 for j in range(1200)]  # from an integer counter, exactly
    assert ts[1200:] == [(401 + j) / 400 for j in range(600)]  # rebased at 1 s, still exact
    c = s["counts"]
    assert c["restarts"] == 1 and c["rate_changes"] == 1 and c["bad_size"] == 2 and c["bad_magic"] == 2
    assert c["resent_frames"] >= 1 and sub.resends >= 1  # the dropped reply: the same frame again, no step
    assert s["frames"] == 1800 and c["packets"] == 1800
    assert loop.t_ns >= 2_500_000_000 - loop.period_ns


def test_depth_hold_moves_the_buoyancy(tmp_path: Path) -> None:
    # ArduSub-like depth hold at 400 Hz for 20 s: too deep for its 5 m target, it drives the vertical
    # thrusters up (PWM below 1500), which the profile demixes to the pump
    loop, sub, _ = _fly(tmp_path, ArduSubScript(frames=8000, rate_hz=400, target_depth_m=5.0))
    assert sub.error is None
    assert min(sub.pwm_log) < 1300
    assert loop.model.pump_cc > 200  # buoyancy pumped in
    assert loop.model.depth_m < 9.0 and sub.replies[-1].position[2] < sub.replies[0].position[2] - 1.0


def test_sitl_vanishing_and_coming_back_is_counted(tmp_path: Path) -> None:
    script = ArduSubScript(frames=600, rate_hz=400, vanish_at=300, vanish_s=0.6)
    _, sub, summary = _fly(tmp_path, script, vanish_s=0.2)
    c = summary["links"]["ardupilot"]["counts"]
    assert sub.error is None and c["vanished"] >= 1 and summary["links"]["ardupilot"]["frames"] == 600
    assert any("back" in e for e in summary["links"]["ardupilot"]["events"])


def test_32_channel_packets_and_identical_replies_across_two_runs(tmp_path: Path) -> None:
    runs = []
    for name in ("a", "b"):
        d = tmp_path / name
        d.mkdir()
        _, sub, summary = _fly(d, ArduSubScript(frames=480, rate_hz=1200, servo32=True, restart_at=300))
        assert sub.error is None and summary["links"]["ardupilot"]["counts"]["packets"] == 480
        runs.append(b"".join(sub.raw_replies))
    assert runs[0] == runs[1] and runs[0].count(b"\n{") == 480


def test_the_formatted_reply_is_the_compact_json_of_the_state() -> None:
    """encode_state formats the reply directly; it must be byte for byte what json.dumps writes with
    compact separators (the form SITL's parser needs), numpy scalars and non-finite values included."""
    ip = CycleInterpolator()
    for t, d in ((0, 10.0), (200_000_000, 10.05)):
        ip.push(CycleState(t, "glider", np.array([1.5, -2.25, d, 0.01, -0.3, 3.1]),
                           np.array([0.4, 0.0, 0.25, 0.0, 0.001, -0.002]), np.zeros(5), ActuatorSetpoints()))
    for j, rng in enumerate((12.345, None, -1.0, np.float64(7.5), math.nan)):
        k = ip.at(j * 40_000_000)
        got = encode_state(j / 1200, k, (0.5, -0.25), rng)
        p, v, f, w, a = k.position_ned_m, k.velocity_ned_m_s, k.specific_force_body_m_s2, k.rates_body_rad_s, \
            k.attitude_rad
        obj: dict[str, Any] = {"timestamp": j / 1200, "imu": {"gyro": list(w), "accel_body": list(f)},
                               "position": [p[0] - 0.5, p[1] + 0.25, p[2]], "velocity": list(v),
                               "attitude": list(a)}
        if rng is not None:
            obj["rng_1"] = float(rng) if math.isfinite(rng) else 0.0
        assert got == b"\n" + json.dumps(obj, separators=(",", ":")).encode() + b"\n"
        assert json.loads(got) == obj


def test_a_cycles_replies_formatted_at_once_are_encode_states_bytes() -> None:
    """The link formats a cycle's replies in one pass (encode_states); each must be encode_state's bytes
    (itself checked against json.dumps above) and keep SITL's key rule: ``"key":[`` with no space."""
    from hil_bridge.links.ardupilot_json import encode_states
    from hil_bridge.links.frames import FrameClock

    ip = CycleInterpolator()
    for t, d in ((0, 10.0), (200_000_000, 10.05)):
        ip.push(CycleState(t, "glider", np.array([1.5, -2.25, d, 0.01, -0.3, 3.1]),
                           np.array([0.4, 0.0, 0.25, 0.0, 0.001, -0.002]), np.zeros(5), ActuatorSetpoints()))
    c = FrameClock(0)
    c.set_rate_hz(1200)
    n0, step, den = c.times(1)
    k = ip.at_frames(n0, step, 240, den)
    texts = encode_states([c.time_s(j) for j in range(1, 241)], k, (0.5, -0.25))
    for i in (0, 1, 100, 239):
        want = encode_state(c.time_s(i + 1), k.row(i), (0.5, -0.25), 3.5)
        got = (texts[i] + ',"rng_1":3.5}\n').encode()
        assert got == want
        obj = json.loads(got)
        assert set(obj) == {"timestamp", "imu", "position", "velocity", "attitude", "rng_1"}
        for key in ('"gyro":[', '"accel_body":[', '"position":[', '"velocity":[', '"attitude":[', '"timestamp":'):
            assert key in got.decode()


def test_scripted_sitl_resends_its_frame_after_a_reply_it_cannot_parse() -> None:
    """As SITL (SIM_JSON.cpp recv_fdm): a reply without the mandatory keys in SITL's form (here the
    default ``": "`` separators) does not advance the frame; the same frame_count comes again at once."""
    phys = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    phys.bind(("127.0.0.1", 0))
    phys.settimeout(10)
    sub = ScriptedArduSub(phys.getsockname()[1], ArduSubScript(frames=2, resend_s=5.0))
    sub.start()
    counts = []
    try:
        for i in range(3):
            data, addr = phys.recvfrom(100)
            got = parse_servo_packet(data)
            assert not isinstance(got, str)
            counts.append(got.frame_count)
            state = {"timestamp": (got.frame_count + 1) / 1200, "imu": {"gyro": [0, 0, 0], "accel_body": [0, 0, -9.8]},
                     "position": [0, 0, 1], "velocity": [0, 0, 0], "attitude": [0, 0, 0]}
            sep = (", ", ": ") if i == 0 else (",", ":")
            phys.sendto(("\n" + json.dumps(state, separators=sep) + "\n").encode(), addr)
        sub.join(5)
    finally:
        phys.close()
    assert counts == [0, 0, 1]
    assert sub.parse_failures == 1 and sub.error is None and len(sub.replies) == 2
