"""Autopilot frames inside the run loop's control cycles: exact frame times and the state at each.

An autopilot's simulator link runs at its own rate (PX4 250 Hz, ArduSub 1200 Hz), much faster than
the glider model's step (0.2 s by default). The run loop advances the world one control cycle at a
time (the flight-computer profile's ``control_period_s``, a multiple of the model step); the
autopilot links then play the autopilot frames whose times fall inside the cycle just simulated:

* a frame's time is exact: ``t_j = base + j * period`` with the period a fraction of integer
  nanoseconds (1/1200 s is 833333 1/3 ns), kept as integers (:class:`FrameClock`), never a sum of
  floats; a change of rate rebases the clock at the last frame's time;
* the state at a frame time is interpolated between the states at the cycle's two ends
  (:class:`CycleInterpolator`): position, attitude (yaw unwrapped) and body velocities linearly, the
  specific force from the cycle's mean acceleration plus gravity in the body frame at that attitude;
* the actuator commands the autopilot gave during a cycle take effect for the next cycle (the world
  has already simulated this one): a sample-and-hold actuator latency of at most one control
  cycle, as the glider's pump, battery and rudder (seconds to move) tolerate. With
  ``control_period_s`` equal to the autopilot step (PX4: 0.004 s and a vehicle ``dt_s`` of 0.004)
  there is one frame per cycle and this is exactly the classic simulator lockstep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import gcd

from hil_bridge.run.peer import CycleState

__all__ = ["GRAVITY_M_S2", "CycleInterpolator", "FrameClock", "Kinematics", "euler_to_quaternion"]

GRAVITY_M_S2 = 9.80665
NS = 1_000_000_000

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]


class FrameClock:
    """Exact frame times ``t_j = base + j * period`` (ns as integer fractions ``num / den``)."""

    __slots__ = ("_bd", "_bn", "_pd", "_pn", "index", "rate_key")

    def __init__(self, base_ns: int) -> None:
        self._bn, self._bd = int(base_ns), 1
        self._pn, self._pd = 0, 1
        self.index = 0
        """Frames since the base (the next frame is ``index + 1``)."""
        self.rate_key: tuple[int, int] | None = None

    def set_period(self, num_ns: int, den: int = 1) -> bool:
        """The frame period as ``num_ns / den`` ns; True if it changed (then the clock is rebased)."""
        g = gcd(num_ns, den)
        key = (num_ns // g, den // g)
        if key == self.rate_key:
            return False
        if self.rate_key is not None and self.index:
            n, d = self.time(self.index)
            g = gcd(n, d)
            self._bn, self._bd = n // g, d // g
            self.index = 0
        self._pn, self._pd = key
        self.rate_key = key
        return True

    def set_rate_hz(self, rate_hz: int) -> bool:
        return self.set_period(NS, rate_hz)

    def time(self, j: int) -> tuple[int, int]:
        """Frame ``j``'s time as ``(num, den)`` ns."""
        return self._bn * self._pd + j * self._pn * self._bd, self._bd * self._pd

    def time_ns(self, j: int) -> int:
        """Frame ``j``'s time, floored to whole ns."""
        n, d = self.time(j)
        return n // d

    def time_s(self, j: int) -> float:
        """Frame ``j``'s time in seconds, correctly rounded (integer true division)."""
        n, d = self.time(j)
        return n / (d * NS)

    def due(self, j: int, t_ns: int) -> bool:
        """Whether frame ``j`` falls at or before ``t_ns``."""
        n, d = self.time(j)
        return n <= t_ns * d


@dataclass(frozen=True, slots=True)
class Kinematics:
    """The glider at one frame time: what an autopilot's inertial sensors and ground truth are made of.

    NED frame about the world origin; body frame x forward, y starboard, z down.
    """

    t_ns: int
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    velocity_body_m_s: Vec3
    attitude_rad: Vec3
    """Roll, pitch, yaw."""
    quaternion: Vec4
    """w, x, y, z (body to NED)."""
    rates_body_rad_s: Vec3
    specific_force_body_m_s2: Vec3
    """Accelerometer: acceleration minus gravity, body frame (level and still: (0, 0, -g))."""
    accel_ned_m_s2: Vec3


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> Vec4:
    """zyx Euler angles to the body-to-NED quaternion (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _rotation(roll: float, pitch: float, yaw: float) -> tuple[Vec3, Vec3, Vec3]:
    """Rows of R_nb (body to NED)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


class CycleInterpolator:
    """The state at any time inside the last simulated control cycle (see the module docstring).

    :meth:`push` takes each cycle's end state; before the second push the first state is held
    (the loop does not hand peers the state at the start of the run).
    """

    def __init__(self) -> None:
        self.t0_ns: int | None = None
        self.t1_ns: int | None = None
        self._a: tuple[float, ...] = ()
        self._b: tuple[float, ...] = ()
        self._acc_body: Vec3 = (0.0, 0.0, 0.0)

    @property
    def ready(self) -> bool:
        return self.t1_ns is not None

    def push(self, state: CycleState) -> None:
        eta = [float(x) for x in state.eta[:6]]
        nu = [float(x) for x in state.nu[:6]]
        row = (*eta, *nu)
        if self.t1_ns is None:
            self.t0_ns, self._a = state.t_ns, row
        else:
            self.t0_ns, self._a = self.t1_ns, self._b
            # unwrap yaw so a crossing of +-pi interpolates the short way
            dyaw = row[5] - self._a[5]
            if dyaw > math.pi or dyaw < -math.pi:
                row = (*row[:5], self._a[5] + math.remainder(dyaw, 2 * math.pi), *row[6:])
        self.t1_ns, self._b = state.t_ns, row
        span = (self.t1_ns - self.t0_ns) * 1e-9
        if span > 0:
            # mean body-frame acceleration of the cycle (nu is body-frame over ground)
            a, b = self._a, self._b
            self._acc_body = ((b[6] - a[6]) / span, (b[7] - a[7]) / span, (b[8] - a[8]) / span)
        else:
            self._acc_body = (0.0, 0.0, 0.0)

    def at(self, num: int, den: int = 1) -> Kinematics:
        """The state at time ``num / den`` ns (clamped to the cycle)."""
        if self.t1_ns is None or self.t0_ns is None:
            raise RuntimeError("CycleInterpolator: no state yet")
        span = self.t1_ns - self.t0_ns
        alpha = 1.0 if span <= 0 else min(1.0, max(0.0, (num - self.t0_ns * den) / (span * den)))
        a, b = self._a, self._b
        s = [x + (y - x) * alpha for x, y in zip(a, b, strict=True)]
        roll, pitch, yaw = s[3], s[4], math.remainder(s[5], 2 * math.pi)
        u, v, w, p, q, r = s[6:12]
        r0, r1, r2 = _rotation(roll, pitch, yaw)
        vel_ned = (r0[0] * u + r0[1] * v + r0[2] * w, r1[0] * u + r1[1] * v + r1[2] * w,
                   r2[0] * u + r2[1] * v + r2[2] * w)
        # f_b = nu_dot + omega x v - R^T (0, 0, g)  (sim_core.sensors.inertial)
        ax, ay, az = self._acc_body
        ax += q * w - r * v
        ay += r * u - p * w
        az += p * v - q * u
        g = GRAVITY_M_S2
        f = (ax - r2[0] * g, ay - r2[1] * g, az - r2[2] * g)
        acc_ned = (r0[0] * ax + r0[1] * ay + r0[2] * az, r1[0] * ax + r1[1] * ay + r1[2] * az,
                   r2[0] * ax + r2[1] * ay + r2[2] * az)
        return Kinematics(num // den, (s[0], s[1], s[2]), vel_ned, (u, v, w), (roll, pitch, yaw),
                          euler_to_quaternion(roll, pitch, yaw), (p, q, r), f, acc_ned)
