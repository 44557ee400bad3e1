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

import json
import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

__all__ = ["ScriptedArduSub", "ScriptedPx4", "depth_from_hpa"]


def depth_from_hpa(p_hpa: float) -> float:
    """Depth (m) from absolute water pressure (hPa): the inverse of the bridge's hydrostatic rule."""
    return (p_hpa - 1013.25) * 100.0 / (1025.0 * 9.80665)


class ScriptedPx4(threading.Thread):
    """A PX4-SITL-like MAVLink client (see the module docstring)."""

    def __init__(self, port: int, *, boot_steps: int = 0, target_depth_m: float = 5.0, kp: float = 0.5,
                 armed: bool = False, gcs_port: int | None = None, max_steps: int | None = None,
                 answer_every: int = 1, sensor_interval_us: int | None = None, nan_after: int | None = None) -> None:
        super().__init__(daemon=True)
        self.port = port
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
        end = time.monotonic() + 10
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
        controls = [0.0] * 16
        if self.armed and math.isfinite(self.depth):
            # too deep -> more buoyant (pump +), as PX4's depth controller would ask its mixer
            controls[0] = max(-1.0, min(1.0, self.kp * (self.depth - self.target)))
        if self.nan_after is not None and self.steps > self.nan_after:
            controls[0] = math.nan  # a broken output: the bridge must reject it, then fail safe
        mode = 1 | (128 if self.armed else 0)
        out = mavlink2.MAVLink_hil_actuator_controls_message(m.time_usec, controls, mode, 1)
        sock.sendall(out.pack(mav))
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
                    sock.sendto(b"\x00" * 17, dest)
                    sock.sendto(struct.pack("<HHI16H", 1234, rate, count, *([1500] * 16)), dest)
                if sc.vanish_at is not None and i == sc.vanish_at:
                    time.sleep(sc.vanish_s)
                climb = 0.0 if not math.isfinite(depth) else max(-1.0, min(1.0, sc.kp * (depth - sc.target_depth_m)))
                vert = round(1500 - 400 * climb)  # climb up = PWM below 1500 on the vertical thrusters
                pwm = [1500, 1500, 1500, 1500, vert, vert, 0, 1500] + [0] * 8
                self.pwm_log.append(vert)
                pkt = self._packet(rate, count, pwm)
                sock.sendto(pkt, dest)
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
        while tries < 10:
            try:
                data, _ = sock.recvfrom(65536)
            except TimeoutError:
                tries += 1
                self.resends += 1
                sock.sendto(pkt, dest)  # SITL re-sends the same frame after about 1 s of silence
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
                self.parse_failures += 1
                return None
            if self.replies and r.timestamp <= self.replies[-1].timestamp:
                self.stale_replies += 1  # a second copy of an earlier reply (we re-sent its frame): no step
                continue
            self.raw_replies.append(data)
            return r
        return None
