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
* a whole cycle's frames are interpolated at once (:meth:`CycleInterpolator.at_many`, numpy over
  the frames: the per-frame work of a link is then an index into arrays, see
  :class:`KinematicsBatch`); :meth:`CycleInterpolator.at` is the same arithmetic for one time;
* the actuator commands the autopilot gave during a cycle take effect for the next cycle (the world
  has already simulated this one): a sample-and-hold actuator latency of at most one control
  cycle, as the glider's pump, battery and rudder (seconds to move) tolerate. With
  ``control_period_s`` equal to the autopilot step (PX4: 0.004 s and a vehicle ``dt_s`` of 0.004)
  there is one frame per cycle and this is exactly the classic simulator lockstep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from math import gcd

import numba
import numpy as np
import numpy.typing as npt

from hil_bridge.run.peer import CycleState

__all__ = ["GRAVITY_M_S2", "CycleInterpolator", "FrameClock", "Kinematics", "KinematicsBatch", "euler_to_quaternion",
           "warm"]

F64 = npt.NDArray[np.float64]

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

    def last_due(self, t_ns: int) -> int:
        """The last frame at or before ``t_ns`` (``due(j, t_ns)`` exactly for ``j <= last_due(t_ns)``)."""
        if self._pn == 0:
            return self.index
        # time(j) <= t  <=>  bn*pd + j*pn*bd <= t*bd*pd
        return (t_ns * self._bd * self._pd - self._bn * self._pd) // (self._pn * self._bd)

    def times(self, j0: int) -> tuple[int, int, int]:
        """Frame ``j0``'s time as ``(num, step, den)``: frame ``j0 + k`` is at ``(num + k * step) / den`` ns."""
        n0, d = self.time(j0)
        return n0, self._pn * self._bd, d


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


class KinematicsBatch:
    """:class:`Kinematics` at n frame times as one (n, 25) array ``rows`` (row i is frame i; the units
    and frames of :class:`Kinematics`), with views by quantity.

    Columns: position 0:3, NED velocity 3:6, body velocity 6:9, roll/pitch/yaw 9:12 (yaw in
    [-pi, pi]), quaternion w, x, y, z 12:16, body rates 16:19, specific force 19:22, NED acceleration 22:25.
    """

    __slots__ = ("rows", "t_ns")

    def __init__(self, t_ns: list[int], rows: F64) -> None:
        self.t_ns = t_ns
        self.rows = rows

    @property
    def position_ned_m(self) -> F64:
        return self.rows[:, 0:3]

    @property
    def velocity_ned_m_s(self) -> F64:
        return self.rows[:, 3:6]

    @property
    def velocity_body_m_s(self) -> F64:
        return self.rows[:, 6:9]

    @property
    def attitude_rad(self) -> F64:
        return self.rows[:, 9:12]

    @property
    def quaternion(self) -> F64:
        return self.rows[:, 12:16]

    @property
    def rates_body_rad_s(self) -> F64:
        return self.rows[:, 16:19]

    @property
    def specific_force_body_m_s2(self) -> F64:
        return self.rows[:, 19:22]

    @property
    def accel_ned_m_s2(self) -> F64:
        return self.rows[:, 22:25]

    def __len__(self) -> int:
        return len(self.t_ns)

    def row(self, i: int) -> Kinematics:
        """Frame ``i`` as one :class:`Kinematics` (plain floats)."""
        r = self.rows[i].tolist()
        return Kinematics(self.t_ns[i], (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]),
                          (r[9], r[10], r[11]), (r[12], r[13], r[14], r[15]), (r[16], r[17], r[18]),
                          (r[19], r[20], r[21]), (r[22], r[23], r[24]))


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> Vec4:
    """zyx Euler angles to the body-to-NED quaternion (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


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
        self._a_arr = self._b_arr = self._acc_arr = np.zeros(0)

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
        self._a_arr, self._b_arr = np.array(self._a), np.array(self._b)
        self._acc_arr = np.array(self._acc_body)

    def at(self, num: int, den: int = 1) -> Kinematics:
        """The state at time ``num / den`` ns (clamped to the cycle)."""
        return self.at_many((num,), den).row(0)

    def at_many(self, nums: Sequence[int], den: int = 1) -> KinematicsBatch:
        """The state at many times ``nums[i] / den`` ns at once, each clamped to the cycle: one
        compiled call for a whole cycle's frames (:func:`_kinematics_kernel`)."""
        base = self._base(den)
        return self._batch([n // den for n in nums], np.array([n - base for n in nums], dtype=np.float64), den)

    def at_frames(self, n0: int, step: int, count: int, den: int = 1) -> KinematicsBatch:
        """:meth:`at_many` at the ``count`` times ``(n0 + k * step) / den`` ns (a :class:`FrameClock`'s
        frames: :meth:`FrameClock.times`)."""
        base = self._base(den)
        off = np.arange(count, dtype=np.float64) * float(step) + float(n0 - base)  # exact integers < 2**53
        t_ns = list(range(n0, n0 + count * step, step)) if den == 1 else \
            [(n0 + k * step) // den for k in range(count)]
        return self._batch(t_ns, off, den)

    def _base(self, den: int) -> int:
        if self.t1_ns is None or self.t0_ns is None:
            raise RuntimeError("CycleInterpolator: no state yet")
        return self.t0_ns * den

    def _batch(self, t_ns: list[int], off: F64, den: int) -> KinematicsBatch:
        assert self.t0_ns is not None and self.t1_ns is not None
        span = self.t1_ns - self.t0_ns
        # exact integer offsets from the cycle's start, then one correctly rounded division each
        # (float(a) / float(b) is the exact quotient rounded while both fit in 53 bits, as ``a / b``)
        alpha = np.ones(len(t_ns)) if span <= 0 else off / float(span * den)
        return KinematicsBatch(t_ns, _kinematics_kernel(self._a_arr, self._b_arr, self._acc_arr, alpha))


def warm() -> None:
    """Load (or, once after an install, compile) the interpolation kernel before an autopilot's first
    frame: compiled at a frame instead, it stalls the link past the autopilot's re-send timeout."""
    z = np.zeros(12)
    _kinematics_kernel(z, z, np.zeros(3), np.zeros(1))


@numba.njit(cache=True)
def _kinematics_kernel(a: F64, b: F64, acc_body: F64, alpha: F64) -> F64:  # pragma: no cover (compiled)
    """Row i: the glider at ``alpha[i]`` (clamped to [0, 1]) of the way from state ``a`` to ``b``
    (eta then nu, yaw unwrapped), columns as :data:`KinematicsBatch` lays them out.

    Attitude, position and body velocities linearly; NED velocity and acceleration through R_nb
    (zyx Euler, Fossen 2011 eq. 2.18); specific force f_b = nu_dot + omega x v - R^T (0, 0, g)
    (as :mod:`sim_core.sensors.inertial`); the quaternion from the Euler angles."""
    n = alpha.shape[0]
    out = np.empty((n, 25))
    g = GRAVITY_M_S2
    two_pi = 2.0 * math.pi
    for i in range(n):
        al = min(1.0, max(0.0, alpha[i]))
        o = out[i]
        for c in range(3):
            o[c] = a[c] + (b[c] - a[c]) * al  # position
        roll = a[3] + (b[3] - a[3]) * al
        pitch = a[4] + (b[4] - a[4]) * al
        yaw = a[5] + (b[5] - a[5]) * al
        u = a[6] + (b[6] - a[6]) * al
        v = a[7] + (b[7] - a[7]) * al
        w = a[8] + (b[8] - a[8]) * al
        p = a[9] + (b[9] - a[9]) * al
        q = a[10] + (b[10] - a[10]) * al
        r = a[11] + (b[11] - a[11]) * al
        if yaw > math.pi or yaw < -math.pi:  # the IEEE remainder by 2 pi (exact: Sterbenz within 3 pi)
            if -3.0 * math.pi <= yaw <= 3.0 * math.pi:
                yaw = yaw - two_pi if yaw > 0 else yaw + two_pi
            else:
                yaw = yaw - two_pi * np.rint(yaw / two_pi)
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        r20, r21, r22 = -sp, cp * sr, cp * cr
        ax = acc_body[0] + (q * w - r * v)
        ay = acc_body[1] + (r * u - p * w)
        az = acc_body[2] + (p * v - q * u)
        cr2, sr2 = math.cos(roll / 2), math.sin(roll / 2)
        cp2, sp2 = math.cos(pitch / 2), math.sin(pitch / 2)
        cy2, sy2 = math.cos(yaw / 2), math.sin(yaw / 2)
        o[3] = r00 * u + r01 * v + r02 * w
        o[4] = r10 * u + r11 * v + r12 * w
        o[5] = r20 * u + r21 * v + r22 * w
        o[6], o[7], o[8] = u, v, w
        o[9], o[10], o[11] = roll, pitch, yaw
        o[12] = cr2 * cp2 * cy2 + sr2 * sp2 * sy2
        o[13] = sr2 * cp2 * cy2 - cr2 * sp2 * sy2
        o[14] = cr2 * sp2 * cy2 + sr2 * cp2 * sy2
        o[15] = cr2 * cp2 * sy2 - sr2 * sp2 * cy2
        o[16], o[17], o[18] = p, q, r
        o[19], o[20], o[21] = ax - r20 * g, ay - r21 * g, az - r22 * g
        o[22] = r00 * ax + r01 * ay + r02 * az
        o[23] = r10 * ax + r11 * ay + r12 * az
        o[24] = r20 * ax + r21 * ay + r22 * az
    return out
