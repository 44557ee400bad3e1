"""The ArduPilot JSON physics link against a scripted ArduSub-SITL-like peer over real UDP (a thread
with its own socket, checking each reply by SITL's own key rule), driven through the peer hooks."""

from __future__ import annotations

import ctypes
import json
import math
import socket
import struct
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.links._json_kernel import format_number
from hil_bridge.links.ardupilot_json import ArduPilotJsonLink, encode_state, parse_servo_packet
from hil_bridge.links.frames import CycleInterpolator
from hil_bridge.links.peer_loop import HeaveModel, PeerLoop, make_context
from hil_bridge.links.scripted_peers import ArduSubScript, ScriptedArduSub
from hil_bridge.run.peer import CycleState
from sim_core.vehicles.base import ActuatorSetpoints
from tests.hil_bridge.links._helpers import free_port, profile


def _fly(tmp: Path, script: ArduSubScript, log: list[str] | None = None,
         **settings: Any) -> tuple[PeerLoop, ScriptedArduSub, dict[str, Any]]:
    prof = profile("ardusub-json", **settings)
    port = free_port(socket.SOCK_DGRAM)
    link = ArduPilotJsonLink("ardupilot", prof, f"udp://127.0.0.1:{port}?listen")
    ctx = make_context(tmp, period_ns=prof.control_period_ns)
    if log is not None:
        ctx.log = log.append
    loop = PeerLoop(link, ctx, HeaveModel(depth_m=10.0))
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


def _without(summary: dict[str, Any], key: str) -> dict[str, Any]:
    link = {k: v for k, v in summary["links"]["ardupilot"].items() if k not in (key, "port")}
    return {**summary, "links": {"ardupilot": link}}


def test_the_compiled_frame_loop_sends_the_bytes_and_counts_of_the_python_path(tmp_path: Path) -> None:
    """The frames whose packets repeat the last one are answered by the compiled loop (recvfrom/sendto
    from numba); everything unusual goes back to Python. With it on and off, SITL must get the same
    replies byte for byte and the link must count the same, through a restart, a rate change, bad
    packets, a lost reply (SITL re-sends the frame), 32-channel packets and PWM that changes mid-cycle."""
    for script in (ArduSubScript(frames=1800, rate_hz=1200, restart_at=600, rate_change_at=1200, new_rate_hz=400,
                                 bad_packets_at=(5, 700, 1500), drop_reply_at=900, resend_s=0.2),
                   ArduSubScript(frames=2400, rate_hz=400, servo32=True, target_depth_m=9.0, kp=0.2)):
        runs = {}
        for compiled in (True, False):
            d = tmp_path / f"{script.rate_hz}-{compiled}"
            d.mkdir()
            loop, sub, summary = _fly(d, script, compiled=compiled)
            assert sub.error is None and sub.parse_failures == 0
            runs[compiled] = (sub.raw_replies, sub.pwm_log, summary, loop.t_ns)
        fast, slow = runs[True], runs[False]
        n = script.frames
        assert fast[2]["links"]["ardupilot"]["frames_compiled"] > n // 2  # most frames took the compiled loop
        assert slow[2]["links"]["ardupilot"]["frames_compiled"] == 0
        assert len(set(fast[1])) > 1 or script.rate_hz == 1200  # the depth hold moved the PWM
        assert fast[0] == slow[0] and len(fast[0]) >= n
        assert fast[1] == slow[1] and fast[3] == slow[3]
        assert _without(fast[2], "frames_compiled") == _without(slow[2], "frames_compiled")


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


def _libc_sitl_parse(reply: bytes) -> dict[str, list[float]]:
    """SITL's own parse of a reply (``SIM_JSON.cpp`` ``parse_sensors``), with the C library it calls:
    ``p = strstr(buf, "\"key\""); p += strlen(key) + 2`` (after ``"key":``), then ``atof`` for the
    doubles and ``sscanf(p, "[%f, %f, %f]")`` for the float vectors (``%lf`` for position)."""
    libc = ctypes.CDLL(None)
    libc.atof.restype = ctypes.c_double
    text = reply.decode("ascii")
    out: dict[str, list[float]] = {}
    for key, kind in (("timestamp", "d"), ("gyro", "f"), ("accel_body", "f"), ("position", "lf"),
                      ("velocity", "f"), ("attitude", "f"), ("rng_1", "d")):
        at = text.find(f'"{key}"')
        if at < 0:
            continue
        p = text[at + len(key) + 3:].encode("ascii")  # strlen(key) + 2 past the key's opening quote
        if kind == "d":
            out[key] = [libc.atof(p)]
            continue
        ct = ctypes.c_double if kind == "lf" else ctypes.c_float
        v = (ct(), ct(), ct())
        fmt = b"[%lf, %lf, %lf]" if kind == "lf" else b"[%f, %f, %f]"
        assert libc.sscanf(p, fmt, *(ctypes.byref(x) for x in v)) == 3, (key, p[:40])
        out[key] = [x.value for x in v]
    return out


def test_the_formatted_reply_is_compact_json_that_sitls_own_parser_reads() -> None:
    """encode_state formats the reply in a compiled call: it is compact JSON (json.loads reads it, keys
    in SITL's order), every number within 5e-15 of the state relative to it (the timestamp exact),
    non-finite values as 0.0, and libc's atof/sscanf with SITL's format strings read the same values
    (to float precision for SITL's float vectors)."""
    ip = CycleInterpolator()
    for t, d in ((0, 10.0), (200_000_000, 10.05)):
        ip.push(CycleState(t, "glider", np.array([1.5, -2.25, d, 0.01, -0.3, 3.1]),
                           np.array([0.4, 0.0, 0.25, 0.0, 0.001, -0.002]), np.zeros(5), ActuatorSetpoints()))
    for j, rng in enumerate((12.345, None, -1.0, np.float64(7.5), math.nan)):
        k = ip.at(j * 40_000_000)
        got = encode_state(j / 1200, k, (0.5, -0.25), rng)
        assert got.startswith(b"\n{") and got.endswith(b"}\n") and b" " not in got
        p, v, f, w, a = k.position_ned_m, k.velocity_ned_m_s, k.specific_force_body_m_s2, k.rates_body_rad_s, \
            k.attitude_rad
        want: dict[str, Any] = {"timestamp": j / 1200, "imu": {"gyro": list(w), "accel_body": list(f)},
                                "position": [p[0] - 0.5, p[1] + 0.25, p[2]], "velocity": list(v),
                                "attitude": list(a)}
        if rng is not None:
            want["rng_1"] = float(rng) if math.isfinite(rng) else 0.0
        obj = json.loads(got)
        assert list(obj) == list(want) and list(obj["imu"]) == ["gyro", "accel_body"]
        assert obj["timestamp"] == j / 1200
        flat = [*obj["imu"]["gyro"], *obj["imu"]["accel_body"], *obj["position"], *obj["velocity"], *obj["attitude"],
                *([obj["rng_1"]] if rng is not None else [])]
        ref = [*want["imu"]["gyro"], *want["imu"]["accel_body"], *want["position"], *want["velocity"],
               *want["attitude"], *([want["rng_1"]] if rng is not None else [])]
        assert len(flat) == len(ref)
        for x, y in zip(flat, ref, strict=True):
            assert abs(x - y) <= 5.1e-15 * abs(y), (x, y)
        sitl = _libc_sitl_parse(got)
        assert sitl["timestamp"] == [j / 1200]
        assert sitl["position"] == obj["position"]  # doubles: the same value as Python's parser
        for key, vals in (("gyro", obj["imu"]["gyro"]), ("accel_body", obj["imu"]["accel_body"]),
                          ("velocity", obj["velocity"]), ("attitude", obj["attitude"])):
            assert sitl[key] == [float(np.float32(x)) for x in vals], key  # floats: the nearest float
        assert ("rng_1" in sitl) == (rng is not None)


def test_numbers_are_printed_to_15_significant_digits_and_read_back_within_5e_15() -> None:
    """The compiled number format over 40,000 values from 1e-29 to 1e29 (and the edges): json reads
    each, within 5e-15 relative (half a unit of the 15th digit, plus the one rounding of scaling);
    positional between 1e-5 and 1e15, exponent form outside; non-finite, tiny and absurd as 0.0."""
    rng = np.random.default_rng(9)
    xs = [float(x) for x in rng.choice([-1.0, 1.0], 40_000) * 10.0 ** rng.uniform(-29, 29, 40_000)]
    xs += [1.0, -1.0, 0.1, 1e-5, 9.999999999999999e-6, 1e14, 1e15, 999999999999999.9, 0.000833333333333333,
           1 / 3, 2.5e-7, -1e22, 1e23, 1e299]
    for x in xs:
        s = format_number(x)
        y = json.loads(s)
        assert isinstance(y, float) and abs(y - x) <= 5.1e-15 * abs(x), (x, s)
        digits = s.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
        assert len(digits.rstrip("0") or "0") <= 15, s
        assert ("e" in s) == (not 1e-5 <= abs(y) < 1e15), s  # by the printed value (x may round across)
    assert [format_number(x) for x in (0.0, -0.0, math.nan, math.inf, -math.inf, 1e-31, 1.7976931348623157e308)] \
        == ["0.0"] * 7
    assert [format_number(x) for x in (1.0, 10.0, 0.1, -47.25, 1.2345e-6, 1e23, 1 / 3)] == \
        ["1.0", "10.0", "0.1", "-47.25", "1.2345e-6", "1.0e23", "0.333333333333333"]


def test_a_cycles_replies_formatted_at_once_are_encode_states_of_each_frame() -> None:
    """The link formats a cycle's replies in one call (encode_states); each must be encode_state's bytes
    for its frame and keep SITL's key rule: ``"key":[`` with no space."""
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
    buf, offs = encode_states([c.time_s(j) for j in range(1, 241)], k, (0.5, -0.25), 3.5)
    assert len(offs) == 241 and offs[0] == 0 and offs[-1] <= len(buf)
    for i in (0, 1, 100, 239):
        want = encode_state(c.time_s(i + 1), k.row(i), (0.5, -0.25), 3.5)
        got = bytes(buf[offs[i]:offs[i + 1]])
        assert got == want
        obj = json.loads(got)
        assert set(obj) == {"timestamp", "imu", "position", "velocity", "attitude", "rng_1"}
        assert obj["timestamp"] == c.time_s(i + 1)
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


def test_the_compiled_loop_waits_in_recvfrom_then_leaves_the_socket_non_blocking() -> None:
    """serve_frames on a real UDP socket: with SITL silent it ends with TIMEOUT (the socket made blocking
    with a receive timeout only around the call, non-blocking again after it, as the transport needs);
    a packet other than the expected frame comes back whole for the Python path; the expected one is
    answered with the table's reply, to its sender."""
    import fcntl
    import os

    from hil_bridge.links import _json_kernel as jk
    from hil_bridge.links.ardupilot_json import _FastState

    srv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    srv.bind(("127.0.0.1", 0))
    srv.setblocking(False)
    cli = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cli.bind(("127.0.0.1", 0))
    cli.settimeout(2.0)
    try:
        f = _FastState(srv)
        last = struct.pack("<HHI16H", 18458, 1200, 7, *([1500] * 16))
        f.last = np.frombuffer(last, dtype=np.uint8)
        out = np.frombuffer(b"reply-8reply-9", dtype=np.uint8).copy()
        offs = np.array([0, 7, 14], np.int64)

        def serve(expect: int, timeout_ms: int) -> int:
            with f.waiting(timeout_ms):
                assert bool(fcntl.fcntl(srv.fileno(), fcntl.F_GETFL) & os.O_NONBLOCK) == (timeout_ms == 0)
                r = jk.serve_frames(srv.fileno(), timeout_ms > 0, 0, 2, out, offs, f.last, expect, f.pkt, f.addr,
                                    f.alen, f.res)
            assert fcntl.fcntl(srv.fileno(), fcntl.F_GETFL) & os.O_NONBLOCK
            return int(r)

        assert serve(8, 5) == jk.TIMEOUT and f.res[0] == 0
        cli.sendto(struct.pack("<HHI16H", 18458, 1200, 8, *([1500] * 16)), srv.getsockname())
        cli.sendto(struct.pack("<HHI16H", 18458, 1200, 9, *([1600] + [1500] * 15)), srv.getsockname())
        assert serve(8, 50) == jk.PACKET
        assert f.res[0] == 1 and f.res[1] == 8 and f.res[2] == 7 and f.res[4] == 40
        assert cli.recvfrom(100)[0] == b"reply-8"
        assert bytes(f.pkt[:40]) == struct.pack("<HHI16H", 18458, 1200, 9, *([1600] + [1500] * 15))
        assert serve(9, 0) == jk.TIMEOUT  # nothing queued: timeout 0 reads without waiting
    finally:
        srv.close()
        cli.close()


def test_without_the_compiled_loop_the_link_flies_through_python(tmp_path: Path, monkeypatch: Any) -> None:
    """When the compiled kernels cannot be loaded (numba, the C library), the link says so in one line
    and answers every packet through Python (the kernel is replaced by one that fails: a mock of a
    failure that cannot be produced on purpose here)."""
    from hil_bridge.links import _json_kernel as jk

    def broken() -> None:
        raise OSError("undefined symbol: recvfrom")

    monkeypatch.setattr(jk, "warm", broken)
    lines: list[str] = []
    _, sub, summary = _fly(tmp_path, ArduSubScript(frames=480, rate_hz=1200), lines)
    s = summary["links"]["ardupilot"]
    assert sub.error is None and s["frames"] == 480 and s["frames_compiled"] == 0
    assert "ardupilot: compiled frame loop unavailable (OSError: undefined symbol: recvfrom); every packet goes " \
           "through Python" in lines
