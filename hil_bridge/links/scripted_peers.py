"""Scripted autopilots that speak the real wire protocols over real sockets, following what PX4 SITL and
ArduSub SITL were observed to do (``../shared/specs/interfaces.md``, ``../shared/tools/ardupilot/README.md``).

They stand in for the real binaries in tests and benchmarks when those are absent (tests with the
real ones run when ``HIL_PX4`` / ``HIL_ARDUSUB`` name them). Each runs in its own thread with its
own sockets and its own parser (pymavlink; ``json`` plus ArduPilot's own key lookup rule), and holds
a small depth controller so the glider's buoyancy answers it.

* :class:`ScriptedPx4`: TCP client of the simulator port; HEARTBEAT and SET_MESSAGE_INTERVAL
  (HIL_STATE_QUATERNION, 5000 us) first; one HIL_ACTUATOR_CONTROLS per HIL_SENSOR from step
  ``boot_steps`` on (PX4 publishes no outputs while it boots), ``flags`` 1 (lockstep), ``mode``
  1 | 128 once armed; arms only after a GCS HEARTBEAT on its GCS UDP port and an ARM command there
  (PX4: "No connection to the GCS" otherwise); controls are zero while disarmed.
* :class:`ScriptedArduSub`: UDP servo packets ``<HHI16H`` at ``rate_hz`` (ArduSub: 1200), waits for
  each reply and re-sends the same frame after ``resend_s`` without one; can restart (frame_count
  back to 0), change its rate, and send malformed packets; checks each reply as SITL's parser
  would (``"key":[`` with no space after the colon).
"""

from __future__ import annotations

import contextlib
import json
import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from hil_bridge.links.mavlink_hil import altitude_from_air_hpa

__all__ = ["ScriptedArduSub", "ScriptedPx4", "compiled_px4", "compiled_sitl", "depth_from_hpa"]


def depth_from_hpa(p_hpa: float) -> float:
    """Depth (m) from HIL_SENSOR's abs_pressure as PX4 takes it: the standard-atmosphere altitude of
    that pressure (PX4's ``getAltitudeFromPressure``), negated; right for the profile's ``baro = "air"``."""
    return -altitude_from_air_hpa(p_hpa)


class ScriptedPx4(threading.Thread):
    """A PX4-SITL-like MAVLink client (see the module docstring)."""

    def __init__(self, port: int, *, boot_steps: int = 0, target_depth_m: float = 5.0, kp: float = 0.5,
                 armed: bool = False, gcs_port: int | None = None, max_steps: int | None = None,
                 answer_every: int = 1, sensor_interval_us: int | None = None, nan_after: int | None = None,
                 silent_after: int | None = None, connect_timeout_s: float = 10.0,
                 garbage_every: int | None = None) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.connect_timeout_s = connect_timeout_s
        self.silent_after = silent_after
        self.garbage_every = garbage_every
        """Every N steps, bad input before the answer: a copy of it with a broken CRC, bytes that start no
        frame, and a frame of an unknown message id (a link must count and skip all three)."""
        """Stop answering after this many steps (PX4 hung): the bridge's lockstep or watchdog takes over."""
        self.boot_steps = boot_steps
        self.target = target_depth_m
        self.kp = kp
        self.armed = armed
        self.gcs_port = gcs_port
        self.max_steps = max_steps
        self.answer_every = answer_every
        self.sensor_interval_us = sensor_interval_us
        self.nan_after = nan_after
        self.steps = 0
        self.answers = 0
        self.sensor_times: list[int] = []
        self.fields: set[int] = set()
        self.gps_fix_types: list[int] = []
        self.types: dict[str, int] = {}
        self.acks: list[tuple[int, int]] = []
        self.depth = math.nan
        self.gcs_seen = False
        self.arm_results: list[int] = []
        self.stop = threading.Event()
        self.error: str | None = None
        self.connected = threading.Event()

    def _connect(self) -> socket.socket:
        end = time.monotonic() + self.connect_timeout_s
        while True:
            try:
                s = socket.create_connection(("127.0.0.1", self.port), timeout=1.0)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                return s
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.05)

    def run(self) -> None:
        try:
            sock = self._connect()
        except OSError as exc:
            self.error = f"connect: {exc}"
            return
        self.connected.set()
        mav = mavlink2.MAVLink(None, 1, 1)
        mav.robust_parsing = True
        gcs: socket.socket | None = None
        gcs_mav = mavlink2.MAVLink(None, 1, 1)
        if self.gcs_port is not None:
            gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            gcs.bind(("127.0.0.1", self.gcs_port))
            gcs.setblocking(False)
        sock.sendall(mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav))
        sock.sendall(mavlink2.MAVLink_command_long_message(0, 0, 511, 0, 115, 5000, 0, 0, 0, 0, 0).pack(mav))
        if self.sensor_interval_us is not None:  # a simulator-side request some setups make for HIL_SENSOR
            sock.sendall(mavlink2.MAVLink_command_long_message(0, 0, 511, 0, 107, self.sensor_interval_us,
                                                               0, 0, 0, 0, 0).pack(mav))
        sock.setblocking(False)
        try:
            while not self.stop.is_set():
                r, _, _ = select.select([sock] + ([gcs] if gcs else []), [], [], 0.1)
                if gcs is not None and gcs in r:
                    self._gcs(gcs, gcs_mav)
                if sock not in r:
                    continue
                try:
                    data = sock.recv(65536)
                except BlockingIOError:
                    continue
                if not data:
                    break
                for m in mav.parse_buffer(data) or []:
                    t = m.get_type()
                    self.types[t] = self.types.get(t, 0) + 1
                    if t == "COMMAND_ACK":
                        self.acks.append((m.command, m.result))
                    elif t == "HIL_GPS":
                        self.gps_fix_types.append(m.fix_type)
                    elif t == "HIL_SENSOR":
                        self._sensor(sock, mav, m)
                if self.max_steps is not None and self.steps >= self.max_steps:
                    break
        finally:
            sock.close()
            if gcs is not None:
                gcs.close()

    def _sensor(self, sock: socket.socket, mav: mavlink2.MAVLink, m: mavlink2.MAVLink_message) -> None:
        self.steps += 1
        self.sensor_times.append(m.time_usec)
        self.fields.add(m.fields_updated)
        if m.fields_updated & 0x1A00 == 0x1A00:
            self.depth = depth_from_hpa(m.abs_pressure)
        if self.steps <= self.boot_steps or self.steps % self.answer_every:
            return
        if self.silent_after is not None and self.steps > self.silent_after:
            return
        controls = [0.0] * 16
        if self.armed and math.isfinite(self.depth):
            # too deep -> more buoyant (pump +), as PX4's depth controller would ask its mixer
            controls[0] = max(-1.0, min(1.0, self.kp * (self.depth - self.target)))
        if self.nan_after is not None and self.steps > self.nan_after:
            controls[0] = math.nan  # a broken output: the bridge must reject it, then fail safe
        mode = 1 | (128 if self.armed else 0)
        out = bytes(mavlink2.MAVLink_hil_actuator_controls_message(m.time_usec, controls, mode, 1).pack(mav))
        if self.garbage_every and self.steps % self.garbage_every == 0:
            bad_crc = out[:-2] + bytes([out[-2] ^ 0xFF, out[-1]])
            unknown = bytes([0xFD, 1, 0, 0, 0, 1, 1, 0x60, 0xEA, 0x00, 7, 0x12, 0x34])  # msgid 60000
            sock.sendall(bad_crc + b"\x01\x02garbage\x03" + unknown)
        sock.sendall(out)
        self.answers += 1

    def _gcs(self, gcs: socket.socket, mav: mavlink2.MAVLink) -> None:
        while True:
            try:
                data, addr = gcs.recvfrom(4096)
            except BlockingIOError:
                return
            for m in mav.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT" and m.type == 6:  # MAV_TYPE_GCS
                    self.gcs_seen = True
                elif m.get_type() == "COMMAND_LONG" and m.command == 400:
                    ok = self.gcs_seen and m.param1 == 1
                    if ok:
                        self.armed = True
                    result = 0 if ok else 1  # MAV_RESULT_TEMPORARILY_REJECTED: no GCS connection
                    self.arm_results.append(result)
                    gcs.sendto(mavlink2.MAVLink_command_ack_message(400, result, 0, 0, 255, 0).pack(mav), addr)


def _sendto(sock: socket.socket, data: bytes, dest: tuple[str, int]) -> None:
    with contextlib.suppress(ConnectionRefusedError):  # a pending ICMP "port unreachable": nobody listens yet
        sock.sendto(data, dest)


@dataclass
class _Reply:
    timestamp: float
    position: list[float]
    velocity: list[float]
    accel: list[float]
    rng: float | None


@dataclass
class ArduSubScript:
    """What the scripted ArduSub does: frames, rate, when it restarts or changes rate, bad packets."""

    frames: int = 2400
    rate_hz: int = 1200
    restart_at: int | None = None
    rate_change_at: int | None = None
    new_rate_hz: int = 400
    bad_packets_at: tuple[int, ...] = ()
    servo32: bool = False
    target_depth_m: float = 5.0
    kp: float = 0.5
    drop_reply_at: int | None = None
    """Ignore the reply to this frame (SITL then re-sends it after ``resend_s``)."""
    resend_s: float = 1.0
    vanish_at: int | None = None
    vanish_s: float = 0.0
    connect_timeout_s: float = 10.0
    """How long the first frame is re-sent while no physics answers (the bridge still starting)."""


class ScriptedArduSub(threading.Thread):
    """An ArduSub-SITL-like JSON client (see the module docstring)."""

    def __init__(self, port: int, script: ArduSubScript | None = None) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.script = script or ArduSubScript()
        self.replies: list[_Reply] = []
        self.raw_replies: list[bytes] = []
        self.resends = 0
        self.stale_replies = 0
        self.parse_failures = 0
        self.error: str | None = None
        self.sent = 0
        self.pwm_log: list[int] = []

    def _packet(self, rate: int, count: int, pwm: list[int]) -> bytes:
        if self.script.servo32:
            return struct.pack("<HHI32H", 29569, rate, count, *(pwm + [0] * (32 - len(pwm))))
        return struct.pack("<HHI16H", 18458, rate, count, *pwm[:16])

    @staticmethod
    def _sitl_parse(line: bytes) -> _Reply | None:
        """SITL's rule: after ``"key":`` comes the value directly; vectors as ``[a,b,c]``."""
        text = line.decode("ascii")
        for key in ('"gyro":[', '"accel_body":[', '"position":[', '"velocity":[', '"attitude":[', '"timestamp":'):
            if key not in text:
                return None
        obj = json.loads(text)
        return _Reply(float(obj["timestamp"]), obj["position"], obj["velocity"], obj["imu"]["accel_body"],
                      obj.get("rng_1"))

    def run(self) -> None:
        sc = self.script
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(sc.resend_s)
        dest = ("127.0.0.1", self.port)
        rate, count = sc.rate_hz, 0
        depth = math.nan
        try:
            for i in range(sc.frames):
                if sc.restart_at is not None and i == sc.restart_at:
                    count = 0
                if sc.rate_change_at is not None and i == sc.rate_change_at:
                    rate = sc.new_rate_hz
                if i in sc.bad_packets_at:
                    _sendto(sock, b"\x00" * 17, dest)
                    _sendto(sock, struct.pack("<HHI16H", 1234, rate, count, *([1500] * 16)), dest)
                if sc.vanish_at is not None and i == sc.vanish_at:
                    time.sleep(sc.vanish_s)
                climb = 0.0 if not math.isfinite(depth) else max(-1.0, min(1.0, sc.kp * (depth - sc.target_depth_m)))
                vert = round(1500 - 400 * climb)  # climb up = PWM below 1500 on the vertical thrusters
                pwm = [1500, 1500, 1500, 1500, vert, vert, 0, 1500] + [0] * 8
                self.pwm_log.append(vert)
                pkt = self._packet(rate, count, pwm)
                _sendto(sock, pkt, dest)
                self.sent += 1
                reply = self._await(sock, pkt, dest, skip=(sc.drop_reply_at == i))
                if reply is None:
                    self.error = f"no reply to frame {i}"
                    return
                self.replies.append(reply)
                depth = reply.position[2]
                count += 1
        finally:
            sock.close()

    def _await(self, sock: socket.socket, pkt: bytes, dest: tuple[str, int], *, skip: bool) -> _Reply | None:
        tries = 0
        # before the first reply the physics may not be up yet: keep re-sending for connect_timeout_s
        first_until = time.monotonic() + self.script.connect_timeout_s if not self.replies else 0.0
        while tries < 10 or time.monotonic() < first_until:
            try:
                data, _ = sock.recvfrom(65536)
            except (TimeoutError, ConnectionRefusedError) as exc:
                # no reply within resend_s, or nobody listens yet (ICMP port unreachable): SITL re-sends
                # the same frame after about 1 s of silence
                if isinstance(exc, ConnectionRefusedError):
                    time.sleep(min(self.script.resend_s, 0.2))
                tries += 1
                self.resends += 1
                _sendto(sock, pkt, dest)
                continue
            if skip:
                skip = False
                continue
            lines = [x for x in data.split(b"\n") if x]
            if not lines:
                self.parse_failures += 1
                continue
            r = self._sitl_parse(lines[-1])
            if r is None:
                # SITL (SIM_JSON.cpp recv_fdm, 90700977): "Did not contain all mandatory fields", the frame
                # does not advance, and its next loop sends the same frame_count again at once
                self.parse_failures += 1
                tries += 1
                _sendto(sock, pkt, dest)
                continue
            if self.replies and r.timestamp <= self.replies[-1].timestamp:
                self.stale_replies += 1  # a second copy of an earlier reply (we re-sent its frame): no step
                continue
            self.raw_replies.append(data)
            return r
        return None


def _digest(chunks: list[bytes]) -> str:
    import hashlib

    h = hashlib.sha256()
    for c in chunks:
        h.update(c)
    return h.hexdigest()


def px4_report(p: ScriptedPx4) -> dict[str, object]:
    """What a scripted PX4 saw and did, as JSON-able values (the report of ``main``)."""
    fix: dict[str, int] = {}
    for f in p.gps_fix_types:
        fix[str(f)] = fix.get(str(f), 0) + 1
    return {"steps": p.steps, "answers": p.answers, "types": dict(sorted(p.types.items())),
            "fields_updated": sorted(p.fields), "gps_fix_types": fix, "acks": p.acks,
            "first_time_usec": p.sensor_times[0] if p.sensor_times else None,
            "last_time_usec": p.sensor_times[-1] if p.sensor_times else None,
            "depth_m": p.depth if math.isfinite(p.depth) else None, "armed": p.armed,
            "gcs_seen": p.gcs_seen, "arm_results": p.arm_results, "error": p.error}


def ardusub_report(s: ScriptedArduSub) -> dict[str, object]:
    """What a scripted ArduSub saw and did (the report of ``main``)."""
    r = s.replies
    return {"sent": s.sent, "replies": len(r), "resends": s.resends, "stale_replies": s.stale_replies,
            "parse_failures": s.parse_failures, "error": s.error,
            "first_timestamp": r[0].timestamp if r else None, "last_timestamp": r[-1].timestamp if r else None,
            "depths_m": [x.position[2] for x in r[:: max(1, len(r) // 200)]],
            "last_depth_m": r[-1].position[2] if r else None,
            "rng_m": [x.rng for x in r[:: max(1, len(r) // 50)]], "replies_sha256": _digest(s.raw_replies)}


def compiled_sitl(port: int, frames: int, rate_hz: int, *, connect_timeout_s: float = 60.0,
                  reply_timeout_s: float = 1.0) -> dict[str, object]:
    """A SITL stand-in for the benchmarks, its loop compiled (:func:`~hil_bridge.links._json_kernel.sitl_client`):
    constant servo packets (16 channels at 1500 us), one per reply, so that the bridge, not the peer,
    sets the speed; a frame unanswered for ``reply_timeout_s`` is re-sent, and 10 in a row end it (the
    bridge ended its run: ``ended`` says so). Report: frames, wall seconds, frames per second, timeouts,
    replies not JSON lines."""
    import numpy as np

    from hil_bridge.links import _json_kernel as jk

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    try:
        pkt = np.frombuffer(struct.pack("<HHI16H", 18458, rate_hz, 0, *([1500] * 16)), dtype=np.uint8).copy()
        addr = np.zeros(16, np.uint8)  # struct sockaddr_in: family, port (network order), IPv4 address
        addr[0:2] = np.frombuffer(struct.pack("<H", socket.AF_INET), np.uint8)
        addr[2:4] = np.frombuffer(struct.pack(">H", port), np.uint8)
        addr[4:8] = np.frombuffer(socket.inet_aton("127.0.0.1"), np.uint8)
        buf = np.zeros(4096, np.uint8)
        res = np.zeros(4, np.int64)
        # the first frame through Python, re-sent until the bridge answers (it may still be starting)
        sock.settimeout(0.5)
        t_end = time.monotonic() + connect_timeout_s
        while True:
            sock.sendto(pkt.tobytes(), ("127.0.0.1", port))
            try:
                sock.recv(4096)
                break
            except TimeoutError:
                if time.monotonic() > t_end:
                    return {"error": f"no reply from 127.0.0.1:{port} in {connect_timeout_s:g} s"}
        # the bridge answers every copy of frame 0 it was sent while it started (a re-sent frame gets its
        # reply again): take those replies now, or the loop would count them as the next frames' answers
        sock.settimeout(0.3)
        with contextlib.suppress(TimeoutError):
            while True:
                sock.recv(4096)
        sock.setblocking(True)
        us = max(1000, round(reply_timeout_s * 1e6))
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("@ll", us // 1_000_000, us % 1_000_000))
        w0 = time.perf_counter()
        ok = jk.sitl_client(sock.fileno(), 1, frames, rate_hz, pkt, addr, 16, buf, res)  # frame 0 was answered
        wall = time.perf_counter() - w0
    finally:
        sock.close()
    n = int(res[0]) + 1
    return {"frames": n, "wall_s": wall, "frames_per_s": n / wall if wall > 0 else 0.0, "timeouts": int(res[1]),
            "bad_replies": int(res[2]), "reply_bytes": int(res[3]),
            "ended": None if ok == 0 else f"no reply in 10 x {reply_timeout_s:g} s after {n + 1} frames",
            "error": None}


def compiled_px4(port: int, steps: int, *, connect_timeout_s: float = 60.0,
                 answer_timeout_s: float = 2.0) -> dict[str, object]:
    """A PX4 stand-in for the benchmarks, its loop compiled (:func:`~hil_bridge.links._px4_kernel.px4_client`):
    it connects, sends one HEARTBEAT (the bridge's clock starts), then answers every HIL_SENSOR with
    the same HIL_ACTUATOR_CONTROLS (armed, lockstep, pump half up), so that the bridge, not the peer,
    sets the speed. Report: steps, wall seconds, steps per second, frames read."""
    import numpy as np

    from hil_bridge.links import _px4_kernel as pk

    mav = mavlink2.MAVLink(None, 1, 1)
    answer = np.frombuffer(bytes(mavlink2.MAVLink_hil_actuator_controls_message(
        0, [0.5] + [0.0] * 15, 1 | 128, 1).pack(mav)), np.uint8).copy()
    buf = np.zeros(65536, np.uint8)
    res = np.zeros(3, np.int64)
    # load the loop before connecting: compiled at its first step (after an install, seconds), it would
    # leave the bridge's first steps unanswered past its lockstep timeout
    pk.px4_client(-1, 0, answer, buf, res)
    t_end = time.monotonic() + connect_timeout_s
    while True:
        try:
            sock = socket.create_connection(("127.0.0.1", port), timeout=1.0)
            break
        except OSError:
            if time.monotonic() > t_end:
                return {"error": f"no simulator on 127.0.0.1:{port} in {connect_timeout_s:g} s"}
            time.sleep(0.1)
    try:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.sendall(bytes(mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav)))
        sock.setblocking(True)
        us = round(answer_timeout_s * 1e6)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("@ll", us // 1_000_000, us % 1_000_000))
        w0 = time.perf_counter()
        ok = pk.px4_client(sock.fileno(), steps, answer, buf, res)
        wall = time.perf_counter() - w0
    finally:
        sock.close()
    n = int(res[0])
    return {"steps": n, "wall_s": wall, "steps_per_s": n / wall if wall > 0 else 0.0, "frames": int(res[1]),
            "skipped_bytes": int(res[2]), "ended": None if ok == 0 else f"the stream ended after {n} steps",
            "error": None}


def main(argv: list[str] | None = None) -> int:
    """``python -m hil_bridge.links.scripted_peers {px4,ardusub} --port N ...``: one scripted autopilot in
    its own process against a running bridge (``hil-bridge run px4-sitl`` / ``ardusub-sitl``), a JSON
    report of what it saw on stdout or in ``--report``."""
    import argparse
    import sys
    from pathlib import Path

    ap = argparse.ArgumentParser(prog="python -m hil_bridge.links.scripted_peers", description=main.__doc__)
    sub = ap.add_subparsers(dest="which", required=True)
    px = sub.add_parser("px4", help="a PX4-SITL-like MAVLink client of the simulator port")
    px.add_argument("--port", type=int, default=4560)
    px.add_argument("--steps", type=int, help="exit after this many HIL_SENSOR steps")
    px.add_argument("--boot-steps", type=int, default=0, help="steps not answered while 'booting'")
    px.add_argument("--target-depth", type=float, default=5.0)
    px.add_argument("--disarmed", action="store_true", help="stay disarmed (controls zero)")
    px.add_argument("--gcs-port", type=int, help="arm only after a GCS heartbeat and ARM command on this UDP port")
    px.add_argument("--nan-after", type=int, help="answer NaN controls after this many steps")
    px.add_argument("--silent-after", type=int, help="stop answering after this many steps")
    px.add_argument("--garbage-every", type=int, help="bad input (CRC error, garbage, unknown id) every N steps")
    px.add_argument("--compiled", action="store_true",
                    help="benchmark client: constant answers from a compiled loop (only --port/--steps)")
    js = sub.add_parser("ardusub", help="an ArduSub-SITL-like JSON client (servo packets on UDP)")
    js.add_argument("--port", type=int, default=9002)
    js.add_argument("--frames", type=int, default=2400)
    js.add_argument("--rate", type=int, default=1200)
    js.add_argument("--target-depth", type=float, default=5.0)
    js.add_argument("--restart-at", type=int)
    js.add_argument("--rate-change-at", type=int)
    js.add_argument("--new-rate", type=int, default=400)
    js.add_argument("--bad-at", type=int, nargs="*", default=[], help="send two malformed packets before frame N")
    js.add_argument("--vanish-at", type=int)
    js.add_argument("--vanish-s", type=float, default=0.0)
    js.add_argument("--servo32", action="store_true")
    js.add_argument("--compiled", action="store_true",
                    help="benchmark client: constant packets from a compiled loop (only --port/--frames/--rate)")
    js.add_argument("--reply-timeout", type=float, default=1.0, help="--compiled: re-send a frame after this long")
    for p in (px, js):
        p.add_argument("--connect-timeout", type=float, default=60.0, help="how long to wait for the bridge")
        p.add_argument("--report", type=Path, help="write the JSON report here (default: stdout)")
    a = ap.parse_args(argv)
    report: dict[str, object]
    if a.which == "px4" and a.compiled:
        report = compiled_px4(a.port, a.steps or 10**9, connect_timeout_s=a.connect_timeout)
    elif a.which == "px4":
        p4 = ScriptedPx4(a.port, boot_steps=a.boot_steps, target_depth_m=a.target_depth, armed=not a.disarmed,
                         gcs_port=a.gcs_port, max_steps=a.steps, nan_after=a.nan_after, silent_after=a.silent_after,
                         connect_timeout_s=a.connect_timeout, garbage_every=a.garbage_every)
        p4.run()
        report = px4_report(p4)
    elif a.compiled:
        report = compiled_sitl(a.port, a.frames, a.rate, connect_timeout_s=a.connect_timeout,
                               reply_timeout_s=a.reply_timeout)
    else:
        s = ScriptedArduSub(a.port, ArduSubScript(
            frames=a.frames, rate_hz=a.rate, restart_at=a.restart_at, rate_change_at=a.rate_change_at,
            new_rate_hz=a.new_rate, bad_packets_at=tuple(a.bad_at), servo32=a.servo32,
            target_depth_m=a.target_depth, vanish_at=a.vanish_at, vanish_s=a.vanish_s,
            connect_timeout_s=a.connect_timeout))
        s.run()
        report = ardusub_report(s)
    text = json.dumps(report, indent=1)
    if a.report is not None:
        a.report.write_text(text + "\n")
    else:
        sys.stdout.write(text + "\n")
    return 1 if report.get("error") else 0


if __name__ == "__main__":
    raise SystemExit(main())
