"""ArduPilot (ArduSub) as the flight computer: the bridge is the physics behind SITL's JSON backend.

Protocol (``libraries/SITL/SIM_JSON.cpp`` and ``SIM_JSON.h`` upstream, observed with ArduSub SITL:
``../shared/tools/ardupilot/README.md``):

* SITL sends servo packets to UDP 127.0.0.1:9002 (+10 per ``-I`` instance): little-endian
  ``<HHI16H`` (magic 18458, 40 bytes) or ``<HHI32H`` (magic 29569, 72 bytes, ``SERVO_32_ENABLE``):
  magic, frame_rate (Hz), frame_count, PWM (us). ArduSub runs at 1200 Hz. It re-sends a frame
  unchanged (same count) after about 1 s without a reply; frame_count restarts when SITL restarts.
* The physics replies to the packet's source with one JSON object framed ``"\\n" + json + "\\n"``.
  SITL's parser is strstr/sscanf based: ``p += strlen(key) + 2`` lands right after ``"key":`` and
  ``sscanf(p, "[%f, %f, %f]")`` needs the ``[`` there, so the separators must be compact
  (``json.dumps(obj, separators=(",", ":"))``; the default ``": "`` breaks every vector).
  Required: ``timestamp`` (s, physics time: it drives SITL's clock), ``imu.gyro`` (rad/s body),
  ``imu.accel_body`` (m/s^2 specific force, body), ``velocity`` (NED m/s); then ``position`` (NED m
  from home) and ``attitude`` (roll, pitch, yaw rad); optional ``rng_1`` (m).

Exactly one frame per servo packet: ArduPilot drives the clock, lockstep by construction. Frame j's
time is ``base + j / frame_rate`` from an integer counter (:class:`~hil_bridge.links.frames.FrameClock`),
never a sum of 1/rate; a frame-rate change rebases the clock at the last frame's time; a restart of
SITL (frame_count going back) keeps the physics' timeline (SITL takes a jump of timestamp as
elapsed time) and is counted; a re-sent frame gets the same reply again (no step).

Frames map onto the run loop's control cycles as :mod:`hil_bridge.links.frames` says: a frame whose
time falls in the cycle already simulated is answered at once from the interpolated state; the first
frame beyond it waits until the loop has simulated the next cycle (with the setpoints from the PWM
of the latest frame). 1200 Hz and a 0.2 s cycle: 240 frames per cycle, exactly.

The frames of a cycle whose servo packets repeat the last one handled here (the expected next
frame_count, the same size, magic, rate and PWM, so the same setpoints) are answered by one compiled
call (:mod:`hil_bridge.links._json_kernel`: ``recvfrom``/``sendto`` from numba, the GIL released);
anything else comes back to the Python path below, which handles it as it handles every packet with
``[ardupilot] compiled = false``. Against ArduSub SITL nearly every frame takes the compiled loop (its
PWM changes far slower than its 1200 Hz frames). A tap, recorder or fault wrapper on the port keeps
every datagram in Python (they must see each one).

PWM to the glider (``[ardupilot]`` of the profile): a mapping field is a raw ``servoN`` (us) or a
named axis ``sum(weight * (pwm - pwm_neutral) / pwm_half_range)`` over servos, so the profile can
undo ArduSub's motor mixer (``ardusub-json.toml`` demixes the vectored frame).
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import struct
import threading
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError
from hil_bridge.links import _json_kernel as jk
from hil_bridge.links._json_kernel import format_frames
from hil_bridge.links._recv_timeout import RecvTimeout
from hil_bridge.links.autopilot import AutopilotLink, Settings
from hil_bridge.links.frames import NS, FrameClock, Kinematics, KinematicsBatch
from hil_bridge.links.frames import warm as warm_interpolation
from hil_bridge.links.mavlink_hil import ChannelMap
from hil_bridge.links.profile import FlightComputerProfile
from hil_bridge.run.peer import Hold, RunContext
from hil_bridge.transports.base import Transport
from hil_bridge.transports.net import UdpTransport
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = [
    "MAGIC_16",
    "MAGIC_32",
    "ArduPilotJsonLink",
    "JsonSettings",
    "ServoPacket",
    "encode_state",
    "encode_states",
    "make_link",
    "parse_servo_packet",
]

MAGIC_16, MAGIC_32 = 18458, 29569
_PKT16 = struct.Struct("<HHI16H")
_PKT32 = struct.Struct("<HHI32H")


class ServoPacket:
    """One decoded servo packet."""

    __slots__ = ("frame_count", "frame_rate", "pwm")

    def __init__(self, frame_rate: int, frame_count: int, pwm: tuple[int, ...]) -> None:
        self.frame_rate = frame_rate
        self.frame_count = frame_count
        self.pwm = pwm


def parse_servo_packet(data: bytes) -> ServoPacket | str:
    """The packet, or why it is not one (``bad_size``, ``bad_magic``, ``bad_rate``)."""
    n = len(data)
    if n == _PKT16.size:
        magic, rate, count, *pwm = _PKT16.unpack(data)
        want = MAGIC_16
    elif n == _PKT32.size:
        magic, rate, count, *pwm = _PKT32.unpack(data)
        want = MAGIC_32
    else:
        return "bad_size"
    if magic != want:
        return "bad_magic"
    if rate == 0:
        return "bad_rate"
    return ServoPacket(rate, count, tuple(pwm))


_REPLY_COLUMNS = [16, 17, 18, 19, 20, 21, 0, 1, 2, 3, 4, 5, 9, 10, 11]
"""The :class:`~hil_bridge.links.frames.KinematicsBatch` columns of the reply's vectors, in its order:
gyro, accel_body, position, velocity, attitude."""


def encode_states(timestamps_s: Sequence[float], k: KinematicsBatch, home_ne: tuple[float, float],
                  rng_m: float | None) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """The JSON replies of many frames in one compiled call (:func:`~hil_bridge.links._json_kernel.format_frames`):
    (bytes, offsets), frame i at ``buf[offs[i]:offs[i + 1]]``, each ``"\n" + object + "\n"`` with
    compact separators, the vectors gyro, accel_body, position (NED from home), velocity, attitude, and
    ``rng_1`` unless ``rng_m`` is None; the timestamp exact (``repr``), the other numbers to 15
    significant digits, non-finite as 0.0."""
    rows = np.ascontiguousarray(k.rows[:, _REPLY_COLUMNS])
    # exact: repr is the shortest decimal that reads back as the same double
    ts = np.frombuffer(",".join(map(float.__repr__, timestamps_s)).encode("ascii"), dtype=np.uint8)
    return format_frames(ts, rows, float(home_ne[0]), float(home_ne[1]), 0.0 if rng_m is None else float(rng_m),
                         rng_m is not None)


def encode_state(timestamp_s: float, k: Kinematics, home_ne: tuple[float, float],
                 rng_m: float | None) -> bytes:
    """The JSON reply for one frame: :func:`encode_states` of one row."""
    one = KinematicsBatch([0], np.concatenate([k.position_ned_m, k.velocity_ned_m_s, k.velocity_body_m_s,
                                               k.attitude_rad, k.quaternion, k.rates_body_rad_s,
                                               k.specific_force_body_m_s2, k.accel_ned_m_s2])[None, :])
    buf, offs = encode_states([float(timestamp_s)], one, home_ne, rng_m)
    return bytes(buf[offs[0]:offs[1]])


class _Frames:
    """Frames ``j0..j1`` of the cycle just simulated: their times and replies, worked out at once
    (one interpolation call, one formatting call) when the first of them is answered. ``alt``: the
    altimeter sample ``rng_1`` came from (a new one makes the table stale)."""

    __slots__ = ("alt", "buf", "gen", "j0", "j1", "offs", "t_ns")

    def __init__(self, j0: int, gen: int, t_ns: list[int], buf: npt.NDArray[np.uint8],  # noqa: PLR0917
                 offs: npt.NDArray[np.int64], alt: object) -> None:
        self.j0, self.j1, self.gen, self.t_ns, self.buf, self.offs = j0, j0 + len(t_ns) - 1, gen, t_ns, buf, offs
        self.alt = alt

    def reply(self, i: int) -> bytes:
        return bytes(self.buf[self.offs[i]:self.offs[i + 1]])


class _FastState(RecvTimeout):
    """The compiled path's buffers for one socket (:func:`~hil_bridge.links._json_kernel.serve_frames`)."""

    __slots__ = ("addr", "alen", "last", "pkt", "raw", "res")

    def __init__(self, sock: socket.socket) -> None:
        super().__init__(sock)
        self.pkt = np.zeros(2048, np.uint8)
        self.addr = np.zeros(128, np.uint8)  # struct sockaddr_storage
        self.alen = np.zeros(1, np.uint32)
        self.res = np.zeros(5, np.int64)
        self.raw: bytes | None = None
        self.last = np.zeros(0, np.uint8)


def _sockaddr(addr: npt.NDArray[np.uint8], n: int) -> tuple[str, int] | None:
    """(host, port) of a ``struct sockaddr_in``/``sockaddr_in6`` (Linux layout), None for another family."""
    family = int(addr[0]) | int(addr[1]) << 8
    port = int(addr[2]) << 8 | int(addr[3])
    if family == socket.AF_INET and n >= 8:
        return socket.inet_ntop(socket.AF_INET, bytes(addr[4:8])), port
    if family == socket.AF_INET6 and n >= 24:
        return socket.inet_ntop(socket.AF_INET6, bytes(addr[8:24])), port
    return None


class JsonSettings:
    """The ``[ardupilot]`` table of a flight-computer profile."""

    def __init__(self, profile: FlightComputerProfile) -> None:
        s = Settings(profile, "ardupilot")
        self.instance = s.integer("instance", 0, lo=0, hi=100)
        """SITL's ``-I N``: the UDP port is the port's plus 10 N."""
        self.pwm_neutral = s.number("pwm_neutral", 1500.0, lo=800.0, hi=2200.0)
        self.pwm_half_range = s.number("pwm_half_range", 400.0, lo=1.0, hi=1000.0)
        self.vanish_s = s.number("vanish_s", 3.0, lo=0.1, hi=600.0)
        """Wall seconds without a servo packet before SITL counts as gone (the run waits for it)."""
        self.burst_wall_s = s.number("burst_wall_s", 0.02, lo=0.0, hi=1.0)
        """Unpaced modes: how long one service() call may answer frames back to back, waiting on SITL."""
        self.compiled = s.flag("compiled", True)
        """Answer the packets that repeat the last one in the compiled loop (:mod:`~hil_bridge.links._json_kernel`);
        false: every packet through Python (the same bytes and counts, 3-4x the CPU per frame measured)."""
        self.rangefinder = s.flag("rangefinder", True)
        """Send ``rng_1`` from the altimeter; -1 when it has no return (``AP_RangeFinder_SITL``: "negative
        distance means nothing is connected", status NoData)."""
        axes = s.raw.get("axes", {})
        s.used.add("axes")
        if not isinstance(axes, dict):
            raise ConfigError(f"{profile.source}: ardupilot.axes: expected a table of axes, got {axes!r}")
        self.axes: dict[str, tuple[tuple[int, float], ...]] = {}
        for name, weights in axes.items():
            if not isinstance(weights, dict) or not weights:
                raise ConfigError(f"{profile.source}: ardupilot.axes.{name}: expected a table servoN = weight, "
                                  f"got {weights!r}")
            terms = []
            for key, w in weights.items():
                idx = int(key[5:]) if key.startswith("servo") and key[5:].isdigit() else 0
                if not 1 <= idx <= 32 or isinstance(w, bool) or not isinstance(w, int | float):
                    raise ConfigError(f"{profile.source}: ardupilot.axes.{name}.{key}: expected servo1..servo32 "
                                      f"= a number, got {w!r}")
                terms.append((idx - 1, float(w)))
            self.axes[name] = tuple(terms)
        s.done()


def _with_instance(url: str, instance: int) -> str:
    from urllib.parse import urlsplit, urlunsplit

    parts = urlsplit(url)
    if instance == 0 or parts.scheme != "udp" or parts.port is None:
        return url
    return urlunsplit((parts.scheme, f"{parts.hostname}:{parts.port + 10 * instance}", parts.path, parts.query,
                       parts.fragment))


class ArduPilotJsonLink(AutopilotLink):
    """The bridge as ArduPilot's JSON physics backend (see the module docstring)."""

    kind: ClassVar[str] = "flight_computer"

    def __init__(self, name: str, profile: FlightComputerProfile, port: str,
                 initial: ActuatorSetpoints | None = None) -> None:
        super().__init__(name, profile, port, initial)
        self.cfg = JsonSettings(profile)
        index = {f"servo{i}": i - 1 for i in range(1, 33)}
        index.update({a: 32 + n for n, a in enumerate(self.cfg.axes)})
        self.channels = ChannelMap(profile, index)
        self.port: Transport[Any] | None = None
        self.clock: FrameClock | None = None
        self._world_ns: int | None = None
        self._pending: ServoPacket | None = None
        self._last_count: int | None = None
        self._last_reply = b""
        self._last_packet_wall = 0
        self._gone = False
        self._home: tuple[float, float] | None = None
        self.rate_hz: int | None = None
        self.frames = 0
        self.frames_compiled = 0
        """Of :attr:`frames`, those answered by the compiled path."""
        self._last_pwm: tuple[int, ...] = ()
        self._last_sp: tuple[Any, tuple[str, ...]] = (None, ())
        self._burst_ns = 0
        self._said_waiting = False
        self._frames: _Frames | None = None
        self._last_raw: bytes | None = None
        """The last servo packet handled in Python: the compiled path answers the packets that repeat it."""
        self._fast: _FastState | None = None
        self._compiled = self.cfg.compiled
        self._gen = 0
        """Bumped when the frame clock is rebased (a new frame rate): the table is stale."""

    # ------------------------------------------------------------------ lifecycle
    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.port = ctx.open_port(self.name, _with_instance(self.port_url, self.cfg.instance))
        self.address = self.port.address
        """Where the link listens (host:port as bound), for the summary."""
        self.clock = FrameClock(ctx.t0_ns)
        timer = threading.Timer(1.5, ctx.log, args=(f"{self.name}: compiling the JSON link's kernels, once after an "
                                                    "install (about 8 s; SITL re-sends its first packet meanwhile)",))
        timer.daemon = True
        timer.start()
        try:
            warm_interpolation()
            jk.warm()
        except Exception as exc:  # a numba or C-library failure must not stop the link
            self._compiled = False
            ctx.log(f"{self.name}: compiled frame loop unavailable ({type(exc).__name__}: {exc}); "
                    "every packet goes through Python")
        finally:
            timer.cancel()
        # waiting inside service() only where nothing is paced on the wall clock (lockstep, max)
        self._burst_ns = 0 if ctx.pacing_clock is not None else round(self.cfg.burst_wall_s * 1e9)
        ctx.log(f"{self.name}: ArduPilot JSON physics on udp {self.port.address} (waiting for SITL's servo packets)")

    def ready(self) -> bool:
        self.service(self.context.sim_clock())
        return self._pending is not None or self.frames > 0

    def waitables(self) -> list[int]:
        fd = self.port.fileno() if self.port is not None else None
        return [fd] if fd is not None else []

    def close(self) -> None:
        if self.port is not None:
            with contextlib.suppress(Exception):  # close never raises
                self.port.close()
            self.port = None

    # ------------------------------------------------------------------ frames
    def cycle_ready(self, t_ns: int) -> None:
        self._world_ns = t_ns
        self._frames = None  # a new cycle: new states
        if self._home is None and self.interp.ready:
            k = self.interp.at(self.interp.t1_ns or 0)
            self._home = (k.position_ned_m[0], k.position_ned_m[1])
        self._answer_pending()

    def _answer_pending(self) -> None:
        pkt = self._pending
        c = self.clock
        if pkt is None or c is None or self._world_ns is None or not self.interp.ready:
            return
        j = c.index + 1
        if not c.due(j, self._world_ns):
            return
        self._pending = None
        tab = self._table_at(j)
        i = j - tab.j0
        c.index = j
        reply = tab.reply(i)
        self._last_reply = reply
        assert self.port is not None
        if not self.port.send(reply):
            self.counts["dropped_out"] += 1
        self.frames += 1
        self._acked_ns = tab.t_ns[i]

    def _table_at(self, j: int) -> _Frames:
        """The table holding frame ``j``: the current one while it is valid, else a new one from ``j``."""
        tab = self._frames
        if tab is None or tab.gen != self._gen or not tab.j0 <= j <= tab.j1 or tab.alt is not self.altimeter:
            tab = self._table(j)
        return tab

    def _table(self, j: int) -> _Frames:
        """Frames ``j`` to the last one due at the simulated time, worked out at once (:class:`_Frames`)."""
        c = self.clock
        assert c is not None and self._world_ns is not None
        n0, step, den = c.times(j)
        count = c.last_due(self._world_ns) - j + 1
        k = self.interp.at_frames(n0, step, count, den)
        dn = den * NS
        ts = [(n0 + m * step) / dn for m in range(count)]  # correctly rounded, as FrameClock.time_s
        alt = self.altimeter
        rng: float | None = None
        if self.cfg.rangefinder and alt is not None:
            rng = alt.range_m if alt.valid and math.isfinite(alt.range_m) else -1.0
        buf, offs = encode_states(ts, k, self._home or (0.0, 0.0), rng)
        tab = _Frames(j, self._gen, k.t_ns, buf, offs, alt)
        self._frames = tab
        return tab

    def _packet(self, pkt: ServoPacket, t_ns: int) -> None:
        c = self.clock
        assert c is not None
        last = self._last_count
        if last is not None and pkt.frame_count == last:
            self.counts["resent_frames"] += 1
            if self._pending is None and self._last_reply and self.port is not None:
                self.port.send(self._last_reply)  # our reply was lost: the same one again, no step
            return
        if last is not None and pkt.frame_count < last:
            self.counts["restarts"] += 1
            self.events.append(f"t={t_ns / 1e9:.3f}s: SITL restarted (frame_count {last} -> {pkt.frame_count})")
        elif last is not None and pkt.frame_count > last + 1:
            self.counts["frames_skipped"] += pkt.frame_count - last - 1
        if self._pending is not None:
            self.counts["overrun_packets"] += 1  # a new frame before we answered the last: replace it
        self._last_count = pkt.frame_count
        if pkt.frame_rate != self.rate_hz:
            if self.rate_hz is not None:
                self.counts["rate_changes"] += 1
                self.events.append(f"t={t_ns / 1e9:.3f}s: frame rate {self.rate_hz} -> {pkt.frame_rate} Hz")
            self.rate_hz = pkt.frame_rate
            if c.set_rate_hz(pkt.frame_rate):
                self._gen += 1
        self.counts["packets"] += 1
        if pkt.pwm == self._last_pwm:  # SITL's outputs change far slower than its 1200 Hz frames
            sp, clamped = self._last_sp
        else:
            sp, clamped, _why = self.channels.apply(self._values(pkt.pwm))
            self._last_pwm, self._last_sp = pkt.pwm, (sp, clamped)
        if sp is None:
            self.counts["commands_rejected"] += 1
        else:
            if clamped:
                self.counts["commands_clamped"] += 1
            self.counts["commands"] += 1
            self.command(c.time_ns(c.index), sp)
        self._pending = pkt
        self._answer_pending()

    def _values(self, pwm: tuple[int, ...]) -> list[float]:
        vals = [float(x) for x in pwm] + [math.nan] * (32 - len(pwm))
        n0, hr = self.cfg.pwm_neutral, self.cfg.pwm_half_range
        for terms in self.cfg.axes.values():
            acc = 0.0
            for i, w in terms:
                x = vals[i]
                # an output SITL does not drive (0 us) counts as neutral
                acc += 0.0 if not x else w * (x - n0) / hr
            vals.append(acc)
        return vals

    # ------------------------------------------------------------------ input
    def service(self, t_ns: int) -> None:
        """Answer SITL's servo packets. In the unpaced modes, while the next frame still falls in the
        simulated cycle, wait here on the socket for SITL's next packet (at most ``burst_wall_s`` per
        wait): SITL sends it right after our reply, and a trip through the run loop's select (which
        services every peer) between two frames costs more than the frame. The frames of a cycle whose
        packets repeat the last one (:mod:`~hil_bridge.links._json_kernel`) are answered by one
        compiled call; any other packet comes back here."""
        p = self.port
        if p is None:
            return
        deadline = 0
        # the compiled path reads the socket itself: only a bare UDP transport (no tap, recorder or
        # fault wrapper between, which must see every datagram) that answers whoever sent
        fast = self._compiled and isinstance(p, UdpTransport) and type(p) is UdpTransport and p.replies_to_sender
        while True:
            self._read(p, t_ns)
            c = self.clock
            if (self._pending is not None or self._gone or not self.frames or c is None
                    or self._world_ns is None or not c.due(c.index + 1, self._world_ns)):
                break
            now = self.wall_ns()
            if not deadline:
                deadline = now + self._burst_ns
            if fast and self._last_raw is not None and self._last_count is not None:
                assert isinstance(p, UdpTransport)
                outcome, data = self._serve(p, c, -(-max(0, deadline - now) // 1_000_000))
                if outcome == jk.PACKET and data is not None:
                    self._handle(data, t_ns)
                elif outcome == jk.TIMEOUT:
                    break
                elif outcome == jk.ERROR:
                    fast = False  # the Python read sees the socket's error (it knows which to ignore)
                continue
            if not self._burst_ns:
                break
            fd = p.fileno()
            if now >= deadline or fd is None or not select.select([fd], [], [], (deadline - now) / 1e9)[0]:
                break
        if (not self._gone and self.frames and self._pending is None
                and self.wall_ns() - self._last_packet_wall > self.cfg.vanish_s * 1e9):
            self._gone = True
            self.counts["vanished"] += 1
            self.events.append(f"t={t_ns / 1e9:.3f}s: no servo packet for {self.cfg.vanish_s:g} s: SITL gone")

    def _serve(self, p: UdpTransport, c: FrameClock, timeout_ms: int) -> tuple[int, bytes | None]:
        """Frames from ``c.index + 1`` to the table's last, in one compiled call (module docstring);
        the counters, the clock and the transport's statistics then move as if each had come through
        :meth:`_handle`. Returns the outcome and the packet it stopped at, if any."""
        sock = p.sock
        raw = self._last_raw
        assert sock is not None and raw is not None and self._last_count is not None
        j = c.index + 1
        tab = self._table_at(j)
        i0 = j - tab.j0
        f = self._fast
        if f is None or f.sock is not sock:
            f = self._fast = _FastState(sock)
        if f.raw is not raw:
            f.raw, f.last = raw, np.frombuffer(raw, dtype=np.uint8)
        with f.waiting(timeout_ms):
            outcome = jk.serve_frames(f.fd, timeout_ms > 0, i0, tab.j1 - tab.j0 + 1, tab.buf, tab.offs, f.last,
                                      self._last_count + 1, f.pkt, f.addr, f.alen, f.res)
        k, last_count, sent, refused, got = (int(x) for x in f.res)
        if k:
            sp, clamped = self._last_sp
            self.counts["packets"] += k
            if sp is None:
                self.counts["commands_rejected"] += k
            else:
                if clamped:
                    self.counts["commands_clamped"] += k
                self.counts["commands"] += k
                self.command(c.time_ns(j + k - 2), sp)  # the last packet came while frame j + k - 2 was the latest
            c.index = j + k - 1
            self.frames += k
            self.frames_compiled += k
            self._acked_ns = tab.t_ns[i0 + k - 1]
            self._last_count = last_count
            self._last_reply = tab.reply(i0 + k - 1)
            self._last_packet_wall = self.wall_ns()
            p.peer = _sockaddr(f.addr, int(f.alen[0])) or p.peer
            st = p.stats
            st.messages_in += k
            st.bytes_in += k * len(raw)
            st.messages_out += k - refused
            st.bytes_out += sent
            if refused:
                for _ in range(refused):
                    p.drop(0, "send failed")
                self.counts["dropped_out"] += refused
        if outcome != jk.PACKET:
            return outcome, None
        p.stats.messages_in += 1  # the packet handed back, as the transport's recv counts it
        p.stats.bytes_in += got
        p.peer = _sockaddr(f.addr, int(f.alen[0])) or p.peer
        return outcome, bytes(f.pkt[:got])

    def _read(self, p: Transport[Any], t_ns: int) -> None:
        while True:
            data = p.recv()
            if data is None:
                return
            if self._handle(data, t_ns) and self._pending is None:
                return  # answered: SITL sends its next packet only now (another read would find nothing)

    def _handle(self, data: bytes, t_ns: int) -> bool:
        """One datagram from SITL (the transport's statistics already count it); whether it was a servo packet."""
        got = parse_servo_packet(data)
        if isinstance(got, str):
            self.counts[got] += 1
            return False
        self._last_packet_wall = self.wall_ns()
        if self._gone:
            self._gone = False
            self._said_waiting = False
            self.events.append(f"t={t_ns / 1e9:.3f}s: SITL is back")
        self._packet(got, t_ns)
        # what the compiled loop compares with: a packet whose PWM gave the cached setpoints (a re-sent
        # frame with other PWM would not have)
        self._last_raw = data if got.pwm == self._last_pwm else None
        return True

    def holds(self, t_ns: int) -> Hold | None:
        c = self.clock
        if c is None or self._world_ns is None:
            return None
        if self._pending is not None:
            return None  # its frame is beyond the simulated cycle: the loop simulates the next one
        if c.due(c.index + 1, self._world_ns):
            if self._gone:
                return Hold("flow", "ArduPilot SITL gone: waiting for it to come back")
            return Hold("lockstep", f"ArduPilot frame {c.index + 1}")
        return None

    def release(self, hold: Hold) -> None:
        """After 5 s of waiting for a vanished SITL the loop would fly on; ArduPilot drives the clock,
        so the link keeps holding (the run waits for SITL to come back) and says so once per absence."""
        if self._gone and not self._said_waiting:
            self._said_waiting = True
            self.context.log(f"{self.name}: no servo packets from ArduPilot SITL: the simulation waits for it "
                             "(Ctrl-C ends the run)")

    def summary(self) -> dict[str, Any]:
        return self.run_summary({
            "kind": "ardupilot_json", "port": self.address,
            "frame_rate_hz": self.rate_hz, "frames": self.frames,
            "frames_compiled": self.frames_compiled})


def make_link(spec: Any, fc: Any) -> ArduPilotJsonLink:
    """The link kind ``ardupilot_json`` (``hil_bridge.run.registry.LINK_KINDS``)."""
    from hil_bridge.run.build import initial_setpoints

    return ArduPilotJsonLink("ardupilot", fc.profile, fc.port, initial_setpoints(spec))
