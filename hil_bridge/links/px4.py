"""PX4 as the flight computer: the bridge is PX4's simulator over MAVLink HIL (SITL on TCP, HITL on serial).

PX4 SITL connects as a TCP client to the simulator on 4560 + instance (``-i N``); HITL is the same
link on the Pixhawk's USB port (``serial:///dev/ttyACM0?baud=921600``). The simulator owns time
(``src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp``):

1. PX4 sends HEARTBEAT and COMMAND_LONG SET_MESSAGE_INTERVAL(HIL_STATE_QUATERNION, 5000 us); we ack
   and honour the interval for ground truth (and for HIL_SENSOR if asked: that sets the step);
2. per autopilot step the bridge sends, in one write, HIL_GPS, DISTANCE_SENSOR, ODOMETRY (DVL) and
   HIL_STATE_QUATERNION when due, then HIL_SENSOR (``time_usec`` = simulation time: PX4 sets its
   clock from it, and steps on it);
3. PX4 answers HIL_ACTUATOR_CONTROLS; with its lockstep flag (``flags`` bit 0) the bridge sends the
   next step only once the answer for this one is in. Before PX4's first answer (it boots, its
   outputs are not yet published) steps go out at the profile's ``boot_step_wall_s`` of wall time.

Steps map onto the run loop's control cycles as :mod:`hil_bridge.links.frames` describes: every
step whose time falls in the cycle just simulated is played against the interpolated state; the
last answer of a cycle sets the glider's actuators for the next cycle. ``control_period_s`` = the
step (0.004 s, with a vehicle ``dt_s`` of 0.004) is exact classic lockstep; the shipped profile
uses a 0.2 s cycle (50 PX4 steps per model step) so the 6-DOF model runs at its own step.

Every MAVLink message both ways is written to ``<run_dir>/<name>.tlog`` (simulation-time stamps).

The per-step work is small because the cycle's is done at once (:class:`_Steps`): when a cycle is
ready, its steps' states are interpolated in one compiled call, the HIL_SENSOR and
HIL_STATE_QUATERNION payloads built as numpy wire tables, and every step's frames, CRCs and tlog
records written by one compiled framer (the bytes pymavlink writes for the same fields: see the
tests). A step is then two slices, one write, and its answer read through a one-frame fast path;
in the unpaced modes on a bare TCP connection the steps up to the next one with GPS, rangefinder or
DVL messages due are played by one compiled call (:mod:`~hil_bridge.links._px4_kernel`), which
moves everything as this path does.

Checked against a real PX4 SITL (main, 2026-06): HIL_SENSOR carries seeded white noise (PX4 flags a
sensor whose value repeats 100 times STALE), the baro group is by default the standard-atmosphere
pressure of altitude -depth (PX4 reads every barometer as air), and a disarmed PX4's zero outputs
command nothing (``apply_disarmed``); see :class:`Px4Settings`.

In the run loop: the clock starts at PX4's first HEARTBEAT (:meth:`Px4Link.ready`); while a step is
out the link holds the loop (``lockstep``: an error after ``--lockstep-timeout``; ``flow`` while PX4
boots or is not connected, which the link keeps holding: the world must not run ahead of PX4's
clock). In the unpaced modes :meth:`Px4Link.service` plays a cycle's steps back to back, waiting on
PX4's socket for each answer (``burst_wall_s`` per call), instead of one trip through the loop's
select per step.
"""

from __future__ import annotations

import bisect
import contextlib
import math
import select
import socket
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar
from urllib.parse import urlsplit, urlunsplit

import numpy as np
import numpy.typing as npt

from hil_bridge.links._recv_timeout import RecvTimeout
from hil_bridge.links.autopilot import AutopilotLink, Settings
from hil_bridge.links.frames import FrameClock, KinematicsBatch
from hil_bridge.links.mavlink_hil import (
    FLAG_LOCKSTEP,
    HIL_GPS,
    HIL_STATE_QUATERNION,
    MODE_ARMED,
    ChannelMap,
    EarthField,
    MavlinkCodec,
    TlogWriter,
    air_pressure_hpa,
    distance_sensor,
    frame_px4_steps,
    hil_gps_args,
    hil_sensor_rows,
    hil_state_quaternion_rows,
    odometry_from_dvl,
    sensor_noise,
)
from hil_bridge.links.profile import FlightComputerProfile
from hil_bridge.run.peer import Hold, RunContext
from hil_bridge.transports.base import Transport
from hil_bridge.transports.net import TcpTransport
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["Px4Link", "Px4Settings", "make_link"]

MSG_HIL_SENSOR = 107
MSG_HIL_STATE_QUATERNION = 115
MSG_HIL_GPS = 113
MSG_DISTANCE_SENSOR = 132
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_RESULT_ACCEPTED, MAV_RESULT_UNSUPPORTED = 0, 3
_STATE_BYTES = HIL_STATE_QUATERNION.unpacker.size


class _Steps:
    """The steps ``j0..j1`` of the cycle just simulated, worked out at once when the cycle is ready:
    the interpolated states (:meth:`~hil_bridge.links.frames.CycleInterpolator.at_frames`), the
    magnetometer, the HIL_SENSOR (with and without the baro group) and HIL_STATE_QUATERNION payloads,
    then every step's frames and tlog records by one compiled call (:func:`frame_px4_steps`, with the
    sequence numbers and the state/baro schedules as they will run). Playing a step is then slicing
    two byte strings. Anything else the link sends (GPS, rangefinder, DVL, an ack) moves the sequence
    number: the steps from there are framed again (``valid_next``)."""

    __slots__ = ("baro", "depth", "ends", "gen", "j0", "j1", "k", "out", "plain", "state", "t_ns", "tlog",
                 "tlog_b", "tlog_us", "us", "us_arr", "valid_next", "wire", "wire_b")

    def __init__(self, j0: int, gen: int, k: KinematicsBatch, tlog_base_us: int, t0_ns: int) -> None:
        self.j0, self.j1, self.gen, self.k = j0, j0 + len(k) - 1, gen, k
        self.t_ns = k.t_ns
        self.us = [t // 1000 for t in k.t_ns]
        self.us_arr = np.array(self.us, dtype=np.int64)
        self.tlog_us = np.array([tlog_base_us + (t - t0_ns) // 1000 for t in k.t_ns], dtype=np.int64)
        self.depth: list[float] = k.rows[:, 2].tolist()
        self.plain = self.baro = np.zeros((0, 0), np.uint8)
        self.state: npt.NDArray[np.uint8] | None = None
        n = len(k)
        self.wire = np.zeros(n * 2 * 80, np.uint8)
        self.tlog = np.zeros(n * 2 * 88, np.uint8)
        self.out = np.zeros((n, 6), np.int64)
        self.ends: list[list[int]] = []
        self.wire_b = self.tlog_b = b""
        self.valid_next = -1
        """The step whose frames are valid now (the link's sequence number and schedules are what the
        framing assumed), -1 for none."""


class Px4Settings:
    """The ``[px4]`` table of a flight-computer profile (every key optional)."""

    def __init__(self, profile: FlightComputerProfile) -> None:
        s = Settings(profile, "px4")
        self.sensor_interval_us = s.integer("sensor_interval_us", 4000, lo=500, hi=1_000_000)
        """The autopilot step: one HIL_SENSOR per step (PX4 SITL's default 250 Hz)."""
        self.instance = s.integer("instance", 0, lo=0, hi=100)
        """PX4's ``-i N``: the TCP port is the port's plus N."""
        self.baro_interval_us = s.integer("baro_interval_us", 20000, lo=500, hi=10_000_000)
        self.gps_interval_us = s.integer("gps_interval_us", 100_000, lo=1000, hi=10_000_000)
        """HIL_GPS re-sends the latest receiver epoch this often (the GPS instrument's own rate is slower)."""
        self.state_interval_us = s.integer("state_interval_us", 0, lo=0, hi=10_000_000)
        """HIL_STATE_QUATERNION interval until PX4 asks (0: only once PX4 sets it)."""
        self.boot_step_wall_s = s.number("boot_step_wall_s", 0.004, lo=0.0, hi=1.0)
        self.answer_timeout_s = s.number("answer_timeout_s", 2.0, lo=0.01, hi=60.0)
        """Wall seconds to wait for a lockstep answer before counting a timeout and going on."""
        self.burst_wall_s = s.number("burst_wall_s", 0.02, lo=0.0, hi=1.0)
        """Unpaced modes: how long one service() call may play steps back to back, waiting on PX4."""
        self.noise = (s.number("accel_noise_m_s2", 0.06, lo=0.0, hi=10.0),
                      s.number("gyro_noise_rad_s", 0.005, lo=0.0, hi=1.0),
                      s.number("mag_noise_gauss", 0.006, lo=0.0, hi=1.0),
                      s.number("baro_noise_m", 0.002, lo=0.0, hi=10.0))
        """Standard deviations of the white noise added to HIL_SENSOR per step (0 turns a group's off):
        accel and gyro as PX4's Gazebo IMU plugin at 250 Hz (0.004 m/s^2 and 0.00034 rad/s per sqrt(Hz)),
        mag as its magnetometer plugin (0.0004 gauss per sqrt(Hz)), the baro as a depth noise of 2 mm
        (an MS5837-30BA, 0.2 mbar RMS)."""
        self.baro = s.text("baro", "air")
        """``air``: abs_pressure is the standard-atmosphere pressure of altitude -depth, what PX4's
        estimator turns back into the depth (PX4 reads every barometer as air, and its Gazebo UUV
        models send it so); ``water``: the water pressure itself (hPa), as a pressure sensor in the
        water would read: PX4 then takes 1 m of depth for ~850 m of altitude."""
        if self.baro not in ("air", "water"):
            raise s.fail("baro", '"air" or "water"', self.baro)
        self.system_id = s.integer("system_id", 1, lo=1, hi=255)
        self.component_id = s.integer("component_id", 51, lo=0, hi=255)
        self.rangefinder_min_m = s.number("rangefinder_min_m", 0.3, lo=0.0, hi=100.0)
        self.rangefinder_max_m = s.number("rangefinder_max_m", 100.0, lo=0.1, hi=655.0)
        self.dvl_std_m_s = s.number("dvl_std_m_s", 0.01, lo=0.0, hi=10.0)
        self.tlog = s.flag("tlog", True)
        self.compiled = s.flag("compiled", True)
        """Play a cycle's lockstep steps in one compiled call (:mod:`~hil_bridge.links._px4_kernel`)
        where nothing else is due; false: every step through Python (the same bytes and counts)."""
        self.apply_disarmed = s.flag("apply_disarmed", False)
        """Whether the outputs of a disarmed PX4 (all zero) drive the glider. By default they do not:
        a disarmed autopilot commands nothing, so the pump, the battery and the rudder stay where they
        are (the rig's start, or the last armed command) instead of going to the middle of their
        travel; only the thruster stops, as a disarmed ESC does."""
        s.done()
        if self.sensor_interval_us * 1000 > profile.control_period_ns:
            raise s.fail("sensor_interval_us", f"at most the control period ({profile.control_period_s:g} s)",
                          self.sensor_interval_us)


def _next_tick(tick: int, interval: int, now: int) -> int:
    """The next tick of an absolute schedule (a 5 ms interval over 4 ms steps keeps 200 per second)."""
    tick += interval
    return tick if tick > now else now - now % interval + interval


def _with_instance(url: str, instance: int) -> str:
    if instance == 0:
        return url
    parts = urlsplit(url)
    if parts.scheme not in ("tcp", "udp") or parts.port is None:
        return url
    host = parts.hostname or ""
    return urlunsplit((parts.scheme, f"{host}:{parts.port + instance}", parts.path, parts.query, parts.fragment))


class Px4Link(AutopilotLink):
    """The bridge as PX4's MAVLink simulator (see the module docstring)."""

    kind: ClassVar[str] = "flight_computer"

    def __init__(self, name: str, profile: FlightComputerProfile, port: str,
                 initial: ActuatorSetpoints | None = None) -> None:
        super().__init__(name, profile, port, initial)
        self.cfg = Px4Settings(profile)
        self.channels = ChannelMap(profile)
        self._map_table = self.channels.table()
        self.codec = MavlinkCodec(self.cfg.system_id, self.cfg.component_id)
        a, g, m, b = self.cfg.noise
        self._sigma = (a, a, a, g, g, g, m, m, m, b) if any(self.cfg.noise) else ()
        """HIL_SENSOR's noise per field (accel xyz, gyro xyz, mag xyz, depth for the baro): PX4's simulator
        adds none (Gazebo's sensor plugins do), and PX4 rejects a sensor whose value repeats exactly (STALE)."""
        self._baro_air = self.cfg.baro == "air"
        self.port: Transport[Any] | None = None
        self.tlog: TlogWriter | None = None
        self.clock: FrameClock | None = None
        self.earth: EarthField | None = None
        self.interval_us = self.cfg.sensor_interval_us
        self.state_interval_us = self.cfg.state_interval_us
        self._next_state_us = 0
        self._next_baro_us = 0
        self._next_gps_us = 0
        self._world_ns: int | None = None
        self._awaiting = False
        self._sent_wall_ns = 0
        self._answered_first = False
        self._lockstep_peer = False
        self._heartbeats = 0
        self._disconnects_seen = 0
        self.armed = False
        self._fd: int | None = None
        self._said_waiting = False
        self._tlog_base_us = self._t0_ns = 0
        self._boot_step_ns = round(self.cfg.boot_step_wall_s * 1e9)
        self._burst_ns = 0
        self._out: list[bytes] = []
        self._geo0: tuple[int, float, float] | None = None
        self._geo1: tuple[int, float, float] | None = None
        self._steps: _Steps | None = None
        self._gen = 0
        """Bumped when the step clock is rebased (a new HIL_SENSOR interval): the table is stale."""
        self._due_last = -1
        """The last step due at the simulated time (``clock.last_due(world_ns)``)."""
        self._frame_ns = 0
        """The time of the last step played (``clock.time_ns(clock.index)``)."""
        self._kernel: Any = None
        """:mod:`~hil_bridge.links._px4_kernel` once loaded (``compiled``), else None."""
        self._fast: _FastSteps | None = None
        self.steps_compiled = 0

    # ------------------------------------------------------------------ lifecycle
    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.port = ctx.open_port(self.name, _with_instance(self.port_url, self.cfg.instance))
        self.address = self.port.address
        """Where the link listens (host:port as bound), for the summary."""
        if self.cfg.tlog:
            self.tlog = TlogWriter(Path(ctx.run_dir) / f"{self.name}.tlog")
        self.clock = FrameClock(ctx.t0_ns)
        self.clock.set_period(self.interval_us * 1000)
        self._frame_ns = ctx.t0_ns
        self._tlog_base_us, self._t0_ns = ctx.start_utc_ns // 1000, ctx.t0_ns
        # waiting inside service() only where nothing is paced on the wall clock (lockstep, max)
        self._burst_ns = 0 if ctx.pacing_clock is not None else round(self.cfg.burst_wall_s * 1e9)
        lat, lon, _ = ctx.frame.to_geodetic(0.0, 0.0, 0.0)
        self.earth = EarthField.dipole(float(lat), float(lon))
        if self.cfg.compiled and self.profile.lockstep and self._burst_ns:
            self._kernel = _load_kernel(ctx.log, self.name)
        ctx.log(f"{self.name}: PX4 simulator link on {self.port.address} (waiting for PX4 to connect)")

    def ready(self) -> bool:
        """The clock starts once PX4 has connected and sent its HEARTBEAT."""
        self.service(self.context.sim_clock())
        return self._heartbeats > 0

    def waitables(self) -> list[int]:
        fd = self.port.fileno() if self.port is not None else None
        return [fd] if fd is not None else []

    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()
        if self.port is not None:
            with contextlib.suppress(Exception):  # close never raises
                self.port.close()
            self.port = None

    # ------------------------------------------------------------------ time
    def _usec(self, t_ns: int) -> int:
        return t_ns // 1000

    def _tlog_usec(self, t_ns: int) -> int:
        return self._tlog_base_us + (t_ns - self._t0_ns) // 1000

    def _send(self, msg: Any, t_ns: int, *, flush: bool = True) -> None:
        self._queue(self.codec.pack(msg), t_ns)
        if flush:
            self._flush()

    def _queue(self, buf: bytes, t_ns: int) -> None:
        if self.tlog is not None:
            self.tlog.write(self._tlog_usec(t_ns), buf)
        self._out.append(buf)
        if self._steps is not None:
            self._steps.valid_next = -1  # the sequence number moved: the table's framing is stale

    def _flush(self) -> None:
        """One write per step: the step's messages leave together (one segment, one wake-up of PX4)."""
        if self._out and self.port is not None:
            if not self.port.send(b"".join(self._out)):
                self.counts["dropped_out"] += 1
            self._out.clear()

    # ------------------------------------------------------------------ frames
    def cycle_ready(self, t_ns: int) -> None:
        self._world_ns = t_ns
        # ground-truth lat/lon: the full geodesy once per cycle end, linear in between (a glider moves
        # well under a metre in a cycle: the interpolation error is far below HIL_STATE's 1e-7 degree)
        k1 = self.interp.at(t_ns)
        lat, lon, _ = self.context.frame.to_geodetic(k1.position_ned_m[0], k1.position_ned_m[1], 0.0)
        self._geo0 = self._geo1 if self._geo1 is not None else (t_ns, float(lat), float(lon))
        self._geo1 = (t_ns, float(lat), float(lon))
        self._steps = None  # a new cycle: new states
        self._set_due()
        if not self.profile.lockstep:  # HITL: PX4 runs on its own clock, every due step goes out now
            while self._frame_due():
                self._play_frame()
        elif self._lockstep_wanted() and not self._awaiting and self._frame_due():
            self._play_frame()  # the cycle's first step at once; the rest as PX4 answers

    def on_samples(self, t_ns: int, items: Any) -> None:
        super().on_samples(t_ns, items)
        self._steps = None  # the baro group is made from the latest pressure and temperature

    def _lockstep_wanted(self) -> bool:
        return self.profile.lockstep and self._answered_first and self._lockstep_peer

    def _set_due(self) -> None:
        c = self.clock
        self._due_last = c.last_due(self._world_ns) if c is not None and self._world_ns is not None else -1

    def _frame_due(self) -> bool:
        c = self.clock
        return c is not None and c.index < self._due_last

    def _table(self, j: int) -> _Steps:
        """The steps from ``j`` to the last one due, worked out at once (see :class:`_Steps`)."""
        c = self.clock
        assert c is not None and self.earth is not None
        n0, step, den = c.times(j)
        k = self.interp.at_frames(n0, step, self._due_last - j + 1, den)
        tab = _Steps(j, self._gen, k, self._tlog_base_us, self._t0_ns)
        noise = sensor_noise(self.context.seed, j, len(tab.us), self._sigma) if self._sigma else None
        depth = k.rows[:, 2] if noise is None else k.rows[:, 2] + noise[:, 9]
        hpa = air_pressure_hpa(-depth) if self._baro_air else self.abs_pressure_hpa_many(depth)
        tab.plain, tab.baro = hil_sensor_rows(tab.us, k, self.earth.body_many(k), abs_pressure_hpa=hpa,
                                              temperature_c=self.temperature_c,
                                              noise=None if noise is None else noise[:, :9])
        self._steps = tab
        return tab

    def _state_rows(self, tab: _Steps) -> npt.NDArray[np.uint8]:
        """The table's HIL_STATE_QUATERNION payloads (lat/lon linear between the cycle ends' geodesy)."""
        g0, g1 = self._geo0, self._geo1
        assert g0 is not None and g1 is not None
        if g1[0] == g0[0]:
            a = np.ones(len(tab.t_ns))
        else:  # exact integer offsets, one correctly rounded division each (as int / int)
            a = np.array([t - g0[0] for t in tab.t_ns], dtype=np.float64) / float(g1[0] - g0[0])
        lat, lon = g0[1] + (g1[1] - g0[1]) * a, g0[2] + (g1[2] - g0[2]) * a
        tab.state = hil_state_quaternion_rows(tab.us, tab.k, lat, lon)
        return tab.state

    def _frame_from(self, tab: _Steps, i: int) -> None:
        """Frame the table's steps from ``i`` with the sequence number and schedules as they are now."""
        state = tab.state
        if state is None:
            state = self._state_rows(tab) if self.state_interval_us else np.zeros((len(tab.us), 1), np.uint8)
        frame_px4_steps(self.codec, i, tab.us_arr, tab.tlog_us, state, tab.plain, tab.baro,
                        (self._next_state_us, self.state_interval_us, self._next_baro_us, self.cfg.baro_interval_us),
                        tab.wire, tab.tlog, tab.out)
        tab.wire_b, tab.tlog_b = tab.wire.tobytes(), tab.tlog.tobytes()
        tab.ends = tab.out.tolist()
        tab.valid_next = i

    def _play_frame(self) -> None:
        """Send the next step's messages (GPS, rangefinder and DVL when due, HIL_STATE_QUATERNION when
        due, HIL_SENSOR last: it is what PX4 steps on) in one write."""
        c = self.clock
        assert c is not None
        j = c.index + 1
        tab = self._steps
        if tab is None or tab.gen != self._gen or not tab.j0 <= j <= tab.j1:
            tab = self._table(j)
        i = j - tab.j0
        c.index = j
        t_ns = tab.t_ns[i]
        self._frame_ns = t_ns
        us = tab.us[i]
        if self._extras_due(us, t_ns):
            self._extras(us, t_ns, tab, i)
        if tab.valid_next != i:
            self._frame_from(tab, i)
        end = tab.ends[i]
        start = tab.ends[i - 1] if i else (0, 0)  # (the framer writes step i after step i - 1's end)
        wire = tab.wire_b[start[0]:end[0]]
        if self.tlog is not None:
            self.tlog.write_records(tab.tlog_b[start[1]:end[1]], end[2])
        self.codec.mav.seq, self._next_state_us, self._next_baro_us = end[3], end[4], end[5]
        tab.valid_next = i + 1
        out = self._out
        if out:
            out.append(wire)
            self._flush()
        elif self.port is not None and not self.port.send(wire):
            self.counts["dropped_out"] += 1
        self.counts["steps"] += 1
        self._awaiting = True
        self._sent_wall_ns = self.wall_ns()

    def _extras_due(self, us: int, t_ns: int) -> bool:
        """Whether the step at ``us`` / ``t_ns`` carries GPS, rangefinder or DVL messages."""
        if self.gps is not None and ((self.gps_new and self.gps_new[0].t_ns <= t_ns) or us >= self._next_gps_us):
            return True
        return bool((self.alt_new and self.alt_new[0].t_ns <= t_ns) or (self.dvl_new and self.dvl_new[0].t_ns <= t_ns))

    def _extras(self, us: int, t_ns: int, tab: _Steps, i: int) -> None:
        """The step's GPS, rangefinder and DVL messages (queued before the step's own frames)."""
        if self.gps is not None:
            self._gps_messages(us, t_ns, tab, i)
        for a in self._take(self.alt_new, t_ns):
            self._send(distance_sensor(us // 1000, a, min_m=self.cfg.rangefinder_min_m,
                                       max_m=self.cfg.rangefinder_max_m), t_ns, flush=False)
        for d in self._take(self.dvl_new, t_ns):
            m = odometry_from_dvl(us, d, std_m_s=self.cfg.dvl_std_m_s)
            if m is not None:
                self._send(m, t_ns, flush=False)
            else:
                self.counts["dvl_without_bottom"] += 1

    @staticmethod
    def _take(queue: list[Any], t_ns: int) -> Iterator[Any]:
        while queue and queue[0].t_ns <= t_ns:
            yield queue.pop(0)

    def _gps_messages(self, us: int, t_ns: int, tab: _Steps, i: int) -> None:
        fresh = list(self._take(self.gps_new, t_ns)) if self.gps_new else []
        if self.gps is None or self.gps.t_ns > t_ns:
            return
        if fresh or us >= self._next_gps_us:
            vn, ve, vd = tab.k.velocity_ned_m_s[i].tolist()
            args = hil_gps_args(us, fresh[-1] if fresh else self.gps, (vn, ve, vd))
            self._queue(self.codec.pack_args(HIL_GPS, *args), t_ns)
            self._next_gps_us = _next_tick(self._next_gps_us, self.cfg.gps_interval_us, us)

    # ------------------------------------------------------------------ input
    def service(self, t_ns: int) -> None:
        """Read PX4's messages and play the steps that are due.

        In lockstep (PX4's flag, once it answers) one step goes out per answer; before its first
        answer (PX4 boots) one per ``boot_step_wall_s`` of wall time. In the unpaced modes the steps of
        the cycle are played back to back here, waiting on PX4's socket for each answer, for at most
        ``burst_wall_s`` per call: going back to the run loop's select (which services every peer)
        between two steps costs more than the step itself. In the wall-paced modes it never waits.
        """
        p = self.port
        if p is None:
            return
        if self._heartbeats == 0:
            p.pump()  # accept PX4's connection (recv and send pump themselves once it is there)
        self._read(p, t_ns)
        if self._world_ns is None or not self._heartbeats:
            return
        deadline = 0
        while True:
            now = self.wall_ns()
            if self._lockstep_wanted():
                if not self._awaiting:
                    if not self._frame_due():
                        return
                    if self._kernel is not None and type(p) is TcpTransport:
                        if not deadline:
                            deadline = now + self._burst_ns
                        played = self._serve(p, t_ns, max(1, (deadline - now) // 1_000_000))
                        if played is None:
                            self._read(p, t_ns)  # the peer closed or the socket failed: the transport sees it
                            return
                        if played:
                            continue
                    self._play_frame()
                    continue
                if now - self._sent_wall_ns > self.cfg.answer_timeout_s * 1e9:
                    self.counts["lockstep_timeouts"] += 1
                    self._awaiting = False
                    continue
                wait_ns = None
            else:
                if not self._frame_due():
                    return
                wait_ns = self._sent_wall_ns + self._boot_step_ns - now
                if wait_ns <= 0:
                    self._play_frame()
                    continue
            # PX4's answer (lockstep) or the next boot step's time: wait here, within the burst budget
            if not self._burst_ns:
                return
            if not deadline:
                deadline = now + self._burst_ns
            left = deadline - now
            fd = p.fileno()
            if left <= 0 or fd is None:
                return
            timeout = left if wait_ns is None else min(left, wait_ns)
            if select.select([fd], [], [], timeout / 1e9)[0]:
                self._read(p, t_ns)
                if not self._heartbeats:
                    return

    def _read(self, p: Transport[Any], t_ns: int) -> None:
        """Everything PX4 has sent (bounded: a flood cannot starve the loop); notices a disconnect."""
        for _ in range(64):
            data = p.recv()
            if data is None:
                break
            self._ingest(data, t_ns)
            if not self._awaiting and self._lockstep_wanted():
                break  # the answer is in: the next step goes out now (the next read would find EAGAIN)
        fd = p.fileno()
        if fd != self._fd:  # the connection changed (closed, or a new one): look at the counters
            self._fd = fd
            st = p.status()
            d = st.get("disconnects", 0)
            disc = d if isinstance(d, int) else 0
            if disc != self._disconnects_seen:
                self.counts["disconnects"] += disc - self._disconnects_seen
                self._disconnects_seen = disc
                self._awaiting = False
                self._answered_first = False
                self._heartbeats = 0
                self.events.append(f"t={t_ns / 1e9:.3f}s: PX4 disconnected")

    def _ingest(self, data: bytes, t_ns: int) -> None:
        """One read of PX4's bytes: the fast path for a lone HIL_ACTUATOR_CONTROLS, else the parser."""
        v = self.codec.actuator_controls(data)
        if v is not None:  # the usual read: exactly one step's answer
            if self.tlog is not None:
                self.tlog.write(self._tlog_usec(self._frame_ns), data)
            self._controls(v[1], v[2:18], v[18])
        else:
            for msg in self.codec.parse(data):
                self._handle(msg, t_ns)

    # ------------------------------------------------------------------ the compiled path
    def _extras_from(self, tab: _Steps, i: int) -> int:
        """The first step of the table from ``i`` on that has GPS, rangefinder or DVL messages due
        (:meth:`_play_frame`'s test), or the table's length."""
        first = len(tab.t_ns)
        if self.gps is not None:
            first = min(first, bisect.bisect_left(tab.us, self._next_gps_us, i))
            if self.gps_new:
                first = min(first, bisect.bisect_left(tab.t_ns, self.gps_new[0].t_ns, i))
        for q in (self.alt_new, self.dvl_new):
            if q:
                first = min(first, bisect.bisect_left(tab.t_ns, q[0].t_ns, i))
        return first

    def _serve(self, p: TcpTransport, t_ns: int, timeout_ms: int) -> bool | None:
        """Play the due steps from the next one (with its extras, if due) up to the next with extras due in
        one compiled call;
        the clock, sequence numbers, tlog, counters and transport statistics then move as if each step
        had gone through :meth:`_play_frame` and its answer through :meth:`_ingest`. Returns whether it
        played a step (False: the next one goes through Python), None when the peer closed or the
        socket failed (the caller reads, so that the transport notices)."""
        sock = p.stream_sock
        c = self.clock
        if sock is None or c is None:
            return False
        pk = self._kernel
        j = c.index + 1
        tab = self._steps
        if tab is None or tab.gen != self._gen or not tab.j0 <= j <= tab.j1:
            tab = self._table(j)
        i = j - tab.j0
        first = b""
        if self._extras_due(tab.us[i], tab.t_ns[i]):  # this step's extras go out with it, in one write
            self._extras(tab.us[i], tab.t_ns[i], tab, i)
            first = b"".join(self._out)
            self._out.clear()
        stop = min(self._due_last - tab.j0 + 1, self._extras_from(tab, i + 1))
        if tab.valid_next != i:
            self._frame_from(tab, i)
        if first:
            first += tab.wire_b[tab.ends[i - 1][0] if i else 0:tab.ends[i][0]]
        f = self._fast
        if f is None or f.sock is not sock or f.capacity < stop - i:
            f = self._fast = _FastSteps(sock, max(len(tab.t_ns), 64))
        with f.waiting(timeout_ms):
            outcome = pk.serve_steps(f.fd, True, i, stop, np.frombuffer(first, np.uint8), tab.wire, f.col(tab.out, 0),
                                     tab.tlog, f.col(tab.out, 1), tab.tlog_us, f.buf, f.ctl, f.tlog_out,
                                     self._map_table, self.channels.reject, not self.cfg.apply_disarmed, f.res)
        sent, answered, nbytes, have, tpos, trec, last_sent = f.res[:7].tolist()
        if sent:
            k = i + sent - 1
            c.index = tab.j0 + k
            self._frame_ns = tab.t_ns[k]
            end = tab.ends[k]
            self.codec.mav.seq, self._next_state_us, self._next_baro_us = end[3], end[4], end[5]
            tab.valid_next = k + 1
            self.counts["steps"] += sent
            self.steps_compiled += sent
            st = p.stats
            st.messages_out += sent
            st.bytes_out += nbytes
            if self.tlog is not None:
                self.tlog.write_records(f.tlog_out[:tpos].tobytes(), int(tab.out[i:i + sent, 2].sum()) + trec)
            if outcome == pk.SHORT_SEND:  # the rest of the step after what the socket took, queued
                step = first if k == i and first else tab.wire_b[tab.ends[k - 1][0] if k else 0:end[0]]
                p.send(step[last_sent:])
                st.messages_out -= 1
        if answered:
            self._answers(tab, i, answered, f)
            st = p.stats
            st.messages_in += answered
            st.bytes_in += answered * pk.ANSWER_SIZE
        self._awaiting = sent > answered
        if self._awaiting:
            self._sent_wall_ns = self.wall_ns() - (timeout_ms * 1_000_000 if outcome == pk.TIMEOUT else 0)
        if outcome == pk.PACKET:
            p.stats.messages_in += 1
            p.stats.bytes_in += have
            self._ingest(f.buf[:have].tobytes(), t_ns)
        elif outcome in (pk.CLOSED, pk.ERROR):
            return None
        return sent > 0

    def _answers(self, tab: _Steps, i: int, n: int, f: _FastSteps) -> None:
        """The compiled path's ``n`` answers (steps ``i ..`` of the table), as :meth:`_controls` takes
        them one by one: counted per kind (the kernel's verdicts), then the setpoints of the last armed
        one and, when a disarmed one follows it, the disarmed effect (the tests compare the two paths)."""
        rej, dis, cmd, clamped, last_cmd, last_dis, armed, lockstep = f.res[7:15].tolist()
        c = self.counts
        self.codec.counts["frames_in"] += n
        self.codec.counts["in_HIL_ACTUATOR_CONTROLS"] += n
        for key, k in (("commands_rejected", rej), ("commands_disarmed", dis), ("commands", cmd),
                       ("commands_clamped", clamped)):
            if k:
                c[key] += k
        if last_cmd >= 0:
            sp, _clamped, _why = self.channels.apply_cached(tuple(f.ctl[last_cmd].view("<f4").tolist()))
            assert sp is not None
            self.command(tab.t_ns[i + last_cmd], sp)
        if last_dis > last_cmd:
            self._disarmed(tab.t_ns[i + last_dis])
        self.armed = bool(armed)
        self._lockstep_peer = bool(lockstep)
        self._acked_ns = tab.t_ns[i + n - 1]

    def _handle(self, msg: Any, t_ns: int) -> None:
        if self.tlog is not None:
            self.tlog.write(self._tlog_usec(self._frame_ns), bytes(msg.get_msgbuf()))
        t = msg.get_type()
        if t == "HEARTBEAT":
            self._heartbeats += 1
            self.armed = bool(msg.base_mode & 128)
        elif t == "HIL_ACTUATOR_CONTROLS":
            self._controls(int(msg.flags), tuple(msg.controls), int(msg.mode))
        elif t == "COMMAND_LONG":
            self._command_long(msg)
        else:
            self.counts["ignored"] += 1

    def _controls(self, flags: int, controls: tuple[float, ...], mode: int) -> None:
        """One HIL_ACTUATOR_CONTROLS (as :func:`~hil_bridge.links.mavlink_hil.decode_actuators`)."""
        sp, clamped, _why = self.channels.apply_cached(controls)
        lockstep = bool(flags & FLAG_LOCKSTEP)
        self._lockstep_peer = lockstep
        self.armed = bool(mode & MODE_ARMED)
        t = self._frame_ns
        if sp is None:
            self.counts["commands_rejected"] += 1
        elif not self.armed and not self.cfg.apply_disarmed:
            self.counts["commands_disarmed"] += 1
            self._disarmed(t)
        else:
            if clamped:
                self.counts["commands_clamped"] += 1
            self.counts["commands"] += 1
            self.command(t, sp)
        if not self._answered_first:
            self._answered_first = True
            self.events.append(f"t={t / 1e9:.3f}s: first HIL_ACTUATOR_CONTROLS "
                               f"(lockstep {'on' if lockstep else 'off'})")
        if self._awaiting:
            self._awaiting = False
            self._acked_ns = t

    def _disarmed(self, t_ns: int) -> None:
        """A disarmed PX4's answer at ``t_ns``: the link is alive (the watchdog is fed), nothing is
        commanded; the thruster stops, as a disarmed ESC does, while the pump, battery and rudder hold
        (and an active failsafe's setpoints stay)."""
        self.heard(t_ns)
        if self._setpoints.thruster != 0.0:
            self._setpoints = replace(self._setpoints, thruster=0.0)

    def _last_frame_ns(self) -> int:
        return self._frame_ns

    def _command_long(self, msg: Any) -> None:
        from pymavlink.dialects.v20 import common as mavlink2

        result = MAV_RESULT_UNSUPPORTED
        if msg.command == MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval = int(msg.param1), msg.param2
            if math.isfinite(interval):
                us = 0 if interval < 0 else int(interval)
                if mid == MSG_HIL_STATE_QUATERNION:
                    self.state_interval_us = us
                    if self._steps is not None:
                        self._steps.valid_next = -1
                    result = MAV_RESULT_ACCEPTED
                elif mid == MSG_HIL_SENSOR and us > 0 and self.clock is not None:
                    self.interval_us = us
                    if self.clock.set_period(us * 1000):
                        self._gen += 1
                        self._set_due()
                    result = MAV_RESULT_ACCEPTED
            self.counts["set_message_interval"] += 1
        ack = mavlink2.MAVLink_command_ack_message(msg.command, result, 0, 0, msg.get_srcSystem(),
                                                   msg.get_srcComponent())
        self._send(ack, self._last_frame_ns())

    # ------------------------------------------------------------------ loop hooks
    def holds(self, t_ns: int) -> Hold | None:
        if self.port is None:
            return None
        if not self._heartbeats:
            return Hold("flow", "waiting for PX4 to connect")
        if self._frame_due() or (self._awaiting and self._lockstep_wanted()):
            kind = "lockstep" if self._lockstep_wanted() else "flow"
            return Hold(kind, f"PX4 step {self.clock.index if self.clock else 0}")
        if self._world_ns is not None:
            self._acked_ns = self._world_ns if not self._awaiting else self._acked_ns
        return None

    def release(self, hold: Hold) -> None:
        """The loop would fly on after 5 s of a ``flow`` hold; the PX4 link keeps holding (the world must
        not run ahead of PX4's clock) and says once that it waits for PX4 to (re)connect."""
        if not self._heartbeats and not self._said_waiting:
            self._said_waiting = True
            self.context.log(f"{self.name}: PX4 is not connected: the simulation waits for it on "
                             f"{self.port.address if self.port is not None else self.port_url} (Ctrl-C ends the run)")

    def on_end(self, t_ns: int, reason: str) -> None:
        if self.tlog is not None:
            self.tlog.close()

    def summary(self) -> dict[str, Any]:
        c = dict(self.codec.counts)
        return self.run_summary({
            "kind": "px4", "port": self.address,
            "step_us": self.interval_us, "armed": self.armed, "mavlink": dict(sorted(c.items())),
            "steps_compiled": self.steps_compiled,
            "tlog": str(self.tlog.path) if self.tlog is not None else None,
            "tlog_records": self.tlog.records if self.tlog is not None else 0})


class _FastSteps(RecvTimeout):
    """The compiled path's buffers for one connection (:func:`~hil_bridge.links._px4_kernel.serve_steps`)."""

    __slots__ = ("buf", "capacity", "ctl", "res", "tlog_out")

    def __init__(self, sock: socket.socket, capacity: int) -> None:
        super().__init__(sock)
        self.capacity = capacity
        self.buf = np.zeros(65536, np.uint8)
        self.ctl = np.zeros((capacity, 64), np.uint8)
        self.tlog_out = np.zeros(capacity * (2 * 88 + 8 + 93), np.uint8)
        self.res = np.zeros(15, np.int64)

    @staticmethod
    def col(a: npt.NDArray[np.int64], k: int) -> npt.NDArray[np.int64]:
        return np.ascontiguousarray(a[:, k])


def _load_kernel(log: Any, name: str) -> Any:
    """The compiled step kernel, loaded now (compiled once after an install) rather than at PX4's first
    step; None, said in one line, when it cannot be (the link then plays every step through Python)."""
    try:
        from hil_bridge.links import _px4_kernel

        _px4_kernel.warm()
    except Exception as exc:  # numba missing or broken, a C library without those symbols
        log(f"{name}: compiled step path unavailable ({type(exc).__name__}: {exc}); every step goes through Python")
        return None
    return _px4_kernel


def make_link(spec: Any, fc: Any) -> Px4Link:
    """The link kind ``px4`` (``hil_bridge.run.registry.LINK_KINDS``)."""
    from hil_bridge.run.build import initial_setpoints

    return Px4Link("px4", fc.profile, fc.port, initial_setpoints(spec))

