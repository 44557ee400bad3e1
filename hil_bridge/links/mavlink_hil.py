"""MAVLink 2 for a simulator link (PX4's HIL/SITL): encoders from the simulation, the actuator decoder,
a counting parser and a ``.tlog`` writer.

Sources (PX4-Autopilot ``src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp``, main):

* HIL_SENSOR: PX4 takes a sensor group only when ALL its ``fields_updated`` bits are set (accel
  0x007, gyro 0x038, mag 0x1C0, baro 0x1A00 = abs_pressure + pressure_alt + temperature, diff pressure
  0x400); ``abs_pressure`` in hPa (PX4 multiplies by 100); ``time_usec`` of sensor id 0 SETS PX4's
  clock in lockstep (``px4_clock_settime``), so it is simulation time; mag in gauss, body frame.
* HIL_GPS: lat/lon degE7, alt mm, eph/epv cm, vel/vn/ve/vd cm/s, cog cdeg (65535 unknown). We send
  ``fix_type`` 0 while the antenna is under water, as a real receiver reports.
* ODOMETRY: PX4's simulator handles ODOMETRY (``handle_message_odometry``: child_frame_id
  MAV_FRAME_BODY_FRD velocities, NaN position/attitude ignored, estimator_type VISION published as
  ``vehicle_visual_odometry``, the EKF2 external-vision input) and VISION_POSITION_ESTIMATE, but NOT
  VISION_SPEED_ESTIMATE (only the GCS-side mavlink receiver parses that): so the DVL goes out as
  ODOMETRY with body-frame velocity only.
* HIL_ACTUATOR_CONTROLS: ``controls[16]`` (PX4's actuator outputs, zero while disarmed), ``mode``
  1 | 128 when armed, ``flags`` bit 0 = lockstep.
* DISTANCE_SENSOR: cm, orientation 25 (MAV_SENSOR_ROTATION_PITCH_270, down).

The dialect object is built directly (``dialects.v20.common.MAVLink(None, sys, comp)``): no
process-wide ``MAVLINK20`` or ``mavutil.set_dialect``. Encoders are pure functions of the
simulation's typed values; :class:`MavlinkCodec` owns the sequence numbers and the counters.
"""

from __future__ import annotations

import math
import re
import struct
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numba
import numpy as np
import numpy.typing as npt
from fastcrc.crc16 import mcrf4xx as _mcrf4xx
from pymavlink.dialects.v20 import common as mavlink2

from hil_bridge.links.frames import Kinematics, KinematicsBatch
from hil_bridge.links.profile import FieldMap, FlightComputerProfile, OutOfRange
from sim_core.samples import AltimeterSample, DvlSample, GpsSample
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = [
    "FIELDS_ACCEL",
    "FIELDS_BARO",
    "FIELDS_GYRO",
    "FIELDS_MAG",
    "HIL_GPS",
    "HIL_SENSOR",
    "HIL_STATE_QUATERNION",
    "ActuatorDecode",
    "ChannelMap",
    "EarthField",
    "MavlinkCodec",
    "TlogWriter",
    "air_pressure_hpa",
    "altitude_from_air_hpa",
    "distance_sensor",
    "frame_px4_steps",
    "heartbeat",
    "hil_gps",
    "hil_gps_args",
    "hil_sensor",
    "hil_sensor_rows",
    "hil_state_quaternion",
    "hil_state_quaternion_args",
    "hil_state_quaternion_rows",
    "odometry_from_dvl",
    "pack_hil_sensor",
    "read_tlog",
    "sensor_noise",
    "wire_dtype",
]

FIELDS_ACCEL = 0x007
FIELDS_GYRO = 0x038
FIELDS_MAG = 0x1C0
FIELDS_BARO = 0x1A00
"""abs_pressure (0x200), pressure_alt (0x800), temperature (0x1000): PX4 wants all three."""
MODE_ARMED = 128
FLAG_LOCKSTEP = 1
ORIENTATION_DOWN = mavlink2.MAV_SENSOR_ROTATION_PITCH_270  # 25, facing down
MAV_DISTANCE_SENSOR_ULTRASOUND = mavlink2.MAV_DISTANCE_SENSOR_ULTRASOUND
MAV_FRAME_LOCAL_NED = mavlink2.MAV_FRAME_LOCAL_NED
MAV_FRAME_BODY_FRD = mavlink2.MAV_FRAME_BODY_FRD
MAV_ESTIMATOR_TYPE_VISION = mavlink2.MAV_ESTIMATOR_TYPE_VISION  # PX4 publishes it as visual odometry
UINT16_UNKNOWN = 65535
NAN = math.nan
_NAN21 = [NAN] * 21
_NAN4 = [NAN] * 4

MAVLinkMessage = Any  # pymavlink's MAVLink_message (untyped for mypy)


@dataclass(frozen=True, slots=True)
class EarthField:
    """The geomagnetic field at the site in NED, gauss (PX4's mag unit)."""

    north_g: float
    east_g: float
    down_g: float

    @classmethod
    def dipole(cls, lat_deg: float, lon_deg: float, declination_deg: float | None = None) -> EarthField:
        """The IGRF-13 (2020) centred dipole's intensity and inclination at the site (within about 10 %
        and a few degrees of the full model at mid latitudes), turned to ``declination_deg`` when given
        (the world's declination, so PX4's heading matches the simulated compass)."""
        g10, g11, h11 = -29404.8, -1450.9, 4652.5  # nT, as sim_core.environment.magnetic
        b0 = math.sqrt(g10 * g10 + g11 * g11 + h11 * h11)
        plat = math.asin(-g10 / b0)
        plon = math.atan2(-h11, -g11)
        la, lo = math.radians(lat_deg), math.radians(lon_deg)
        # geomagnetic latitude: angular distance to the dipole's north pole
        cos_c = math.sin(la) * math.sin(plat) + math.cos(la) * math.cos(plat) * math.cos(lo - plon)
        mlat = math.asin(max(-1.0, min(1.0, cos_c)))
        horiz = b0 * math.cos(mlat)
        down = 2 * b0 * math.sin(mlat)
        if declination_deg is None:
            dlon = plon - lo
            declination_deg = math.degrees(math.atan2(math.sin(dlon) * math.cos(plat), math.cos(la) * math.sin(plat)
                                                      - math.sin(la) * math.cos(plat) * math.cos(dlon)))
        d = math.radians(declination_deg)
        return cls(horiz * math.cos(d) * 1e-5, horiz * math.sin(d) * 1e-5, down * 1e-5)

    def body(self, k: Kinematics) -> tuple[float, float, float]:
        """The field in the body frame at the attitude of ``k`` (R_nb^T B_ned)."""
        roll, pitch, yaw = k.attitude_rad
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        n, e, dn = self.north_g, self.east_g, self.down_g
        x = cy * cp * n + sy * cp * e - sp * dn
        y = (cy * sp * sr - sy * cr) * n + (sy * sp * sr + cy * cr) * e + cp * sr * dn
        z = (cy * sp * cr + sy * sr) * n + (sy * sp * cr - cy * sr) * e + cp * cr * dn
        return x, y, z

    def body_many(self, k: KinematicsBatch) -> npt.NDArray[np.float64]:
        """:meth:`body` at every frame of ``k``: (n, 3), the same formulas (compiled)."""
        return _mag_body_kernel(k.rows, self.north_g, self.east_g, self.down_g)


@numba.njit(cache=True)
def _mag_body_kernel(rows: npt.NDArray[np.float64], n: float, e: float,  # pragma: no cover (compiled)
                     dn: float) -> npt.NDArray[np.float64]:
    """R_nb^T B_ned per row of a :class:`KinematicsBatch` (roll, pitch, yaw in columns 9:12)."""
    out = np.empty((rows.shape[0], 3))
    for i in range(rows.shape[0]):
        roll, pitch, yaw = rows[i, 9], rows[i, 10], rows[i, 11]
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        out[i, 0] = cy * cp * n + sy * cp * e - sp * dn
        out[i, 1] = (cy * sp * sr - sy * cr) * n + (sy * sp * sr + cy * cr) * e + cp * sr * dn
        out[i, 2] = (cy * sp * cr + sy * sr) * n + (sy * sp * cr - cy * sr) * e + cp * cr * dn
    return out


# ---------------------------------------------------------------------------------------------- encoders
def heartbeat() -> MAVLinkMessage:
    """The simulator's HEARTBEAT (MAV_TYPE_GENERIC, MAV_AUTOPILOT_INVALID), as PX4's simulators send."""
    return mavlink2.MAVLink_heartbeat_message(0, 8, 0, 0, 0, 3)


def hil_sensor(time_usec: int, k: Kinematics, mag_body: tuple[float, float, float], *,
               abs_pressure_hpa: float | None, temperature_c: float, depth_m: float,
               sensor_id: int = 0) -> MAVLinkMessage:
    """HIL_SENSOR with accel, gyro and mag, and the baro group when ``abs_pressure_hpa`` is given."""
    fields = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG
    f, w = k.specific_force_body_m_s2, k.rates_body_rad_s
    if abs_pressure_hpa is None:
        abs_p, alt, temp = 0.0, 0.0, temperature_c
    else:
        abs_p, alt, temp = abs_pressure_hpa, -depth_m, temperature_c
        fields |= FIELDS_BARO
    return mavlink2.MAVLink_hil_sensor_message(
        time_usec, f[0], f[1], f[2], w[0], w[1], w[2], mag_body[0], mag_body[1], mag_body[2],
        abs_p, 0.0, alt, temp, fields, sensor_id)


def pack_hil_sensor(codec: MavlinkCodec, time_usec: int, k: Kinematics, mag_body: tuple[float, float, float], *,
                    abs_pressure_hpa: float | None, temperature_c: float, depth_m: float, sensor_id: int = 0) -> bytes:
    """:func:`hil_sensor` packed directly (the per-step hot path; the same bytes, see the tests)."""
    fields = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG
    f, w = k.specific_force_body_m_s2, k.rates_body_rad_s
    if abs_pressure_hpa is None:
        abs_p, alt = 0.0, 0.0
    else:
        abs_p, alt = abs_pressure_hpa, -depth_m
        fields |= FIELDS_BARO
    return codec.pack_fields(mavlink2.MAVLink_hil_sensor_message, time_usec, f[0], f[1], f[2], w[0], w[1], w[2],
                             mag_body[0], mag_body[1], mag_body[2], abs_p, 0.0, alt, temperature_c, fields, sensor_id)


def _cdeg(deg: float) -> int:
    return UINT16_UNKNOWN if not math.isfinite(deg) else round(deg % 360.0 * 100) % 36000


def _clip_u16(x: float) -> int:
    return UINT16_UNKNOWN if not math.isfinite(x) else max(0, min(UINT16_UNKNOWN - 1, round(x)))


def _clip_i16(x: float) -> int:
    if not math.isfinite(x):
        return 0
    r = round(x)
    return r if -32768 <= r <= 32767 else (-32768 if r < 0 else 32767)


_FIX_TYPE = {1: 3, 2: 4, 4: 6, 5: 5}
_MG = 1000 / 9.80665
HIL_GPS = mavlink2.MAVLink_hil_gps_message
HIL_SENSOR = mavlink2.MAVLink_hil_sensor_message
HIL_STATE_QUATERNION = mavlink2.MAVLink_hil_state_quaternion_message


def hil_gps_args(time_usec: int, gps: GpsSample | None,
                 velocity_ned_m_s: tuple[float, float, float]) -> tuple[Any, ...]:
    """The fields of :func:`hil_gps` in constructor order (for :meth:`MavlinkCodec.pack_args`)."""
    if gps is None or not gps.valid or not (math.isfinite(gps.lat_deg) and math.isfinite(gps.lon_deg)):
        return (time_usec, 0, 0, 0, 0, UINT16_UNKNOWN, UINT16_UNKNOWN, UINT16_UNKNOWN, 0, 0, 0, UINT16_UNKNOWN, 0, 0, 0)
    fix = _FIX_TYPE.get(gps.fix_quality, 3)
    sog = gps.sog_m_s if math.isfinite(gps.sog_m_s) else 0.0
    cog = gps.cog_deg
    if math.isfinite(cog):
        vn, ve = sog * math.cos(math.radians(cog)), sog * math.sin(math.radians(cog))
    else:
        vn, ve = velocity_ned_m_s[0], velocity_ned_m_s[1]
    eph = gps.hdop * 100 if math.isfinite(gps.hdop) else NAN
    epv = gps.vdop * 100 if math.isfinite(gps.vdop) else NAN
    return (time_usec, fix, round(gps.lat_deg * 1e7), round(gps.lon_deg * 1e7), round(gps.alt_msl_m * 1000),
            _clip_u16(eph), _clip_u16(epv), _clip_u16(sog * 100), _clip_i16(vn * 100), _clip_i16(ve * 100),
            _clip_i16(velocity_ned_m_s[2] * 100), _cdeg(cog), max(0, min(254, gps.num_sats)), 0, 0)


def hil_gps(time_usec: int, gps: GpsSample | None, velocity_ned_m_s: tuple[float, float, float]) -> MAVLinkMessage:
    """HIL_GPS from a receiver epoch: 3D fix while the antenna is out, ``fix_type`` 0 otherwise.

    ``fix_quality`` (GGA) 1 -> 3 (3D), 2 -> 4 (DGPS), 4/5 -> 6/5 (RTK fixed/float). The velocity is
    the receiver's own (course and speed over ground) with the vertical from the simulation.
    """
    return HIL_GPS(*hil_gps_args(time_usec, gps, velocity_ned_m_s))


def distance_sensor(time_boot_ms: int, alt: AltimeterSample, *, min_m: float, max_m: float,
                    sensor_id: int = 0) -> MAVLinkMessage:
    """DISTANCE_SENSOR, facing down; no return: current_distance = max + 1 cm (MAVLink's "no object")."""
    cur = alt.range_m * 100 if alt.valid and math.isfinite(alt.range_m) else max_m * 100 + 1
    return mavlink2.MAVLink_distance_sensor_message(
        time_boot_ms & 0xFFFFFFFF, round(min_m * 100), round(max_m * 100), max(0, min(65535, round(cur))),
        MAV_DISTANCE_SENSOR_ULTRASOUND, sensor_id, ORIENTATION_DOWN, 255, 0.0, 0.0, _NAN4, 0)


def hil_state_quaternion_args(time_usec: int, k: Kinematics, lat_deg: float, lon_deg: float) -> tuple[Any, ...]:
    """The fields of :func:`hil_state_quaternion` in constructor order."""
    v, a, w = k.velocity_ned_m_s, k.accel_ned_m_s2, k.rates_body_rad_s
    # xacc..zacc: PX4 reads them as mm/s^2 / 1000 (lpos.ax = xacc / 1000); MAVLink says mG
    return (time_usec, k.quaternion, w[0], w[1], w[2], round(lat_deg * 1e7), round(lon_deg * 1e7),
            round(-k.position_ned_m[2] * 1000), _clip_i16(v[0] * 100), _clip_i16(v[1] * 100), _clip_i16(v[2] * 100),
            0, 0, _clip_i16(a[0] * _MG), _clip_i16(a[1] * _MG), _clip_i16(a[2] * _MG))


# ----------------------------------------------------------------------------------- per-cycle tables
_NP_CODE = {"Q": "<u8", "q": "<i8", "I": "<u4", "i": "<i4", "H": "<u2", "h": "<i2", "B": "u1", "b": "i1",
            "f": "<f4", "d": "<f8"}


def wire_dtype(cls: type) -> np.dtype[Any]:
    """A message's MAVLink payload (wire order, untruncated) as a numpy structured dtype, read from
    pymavlink's own layout of the message (``unpacker.format``, ``ordered_fieldnames``, ``array_lengths``):
    one table, shared with pymavlink's encoder and decoder. Numeric fields only."""
    c: Any = cls
    tokens = re.findall(r"(\d*)([a-zA-Z])", c.unpacker.format.lstrip("<"))
    fields: list[Any] = []
    for name, n, (count, code) in zip(c.ordered_fieldnames, c.array_lengths, tokens, strict=True):
        if code not in _NP_CODE or int(count or 1) != max(1, n):
            raise TypeError(f"{c.__name__}.{name}: {count}{code} is not a numeric field")
        fields.append((name, _NP_CODE[code], (n,)) if n else (name, _NP_CODE[code]))
    dt = np.dtype(fields)
    if dt.itemsize != c.unpacker.size:
        raise TypeError(f"{c.__name__}: the wire layout is {c.unpacker.size} bytes, not {dt.itemsize}")
    return dt


_HIL_SENSOR_DT = wire_dtype(mavlink2.MAVLink_hil_sensor_message)
_STATE_DT = wire_dtype(mavlink2.MAVLink_hil_state_quaternion_message)


def _clip_i16_many(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """:func:`_clip_i16` elementwise (round half to even as ``round``; non-finite to 0)."""
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(x), np.clip(np.rint(x), -32768, 32767), 0.0)


# the same layouts seen as blocks of one type (checked against pymavlink's at import: same offsets)
_SENSOR_BLOCKS = np.dtype([("time_usec", "<u8"), ("f", "<f4", (13,)), ("fields_updated", "<u4"), ("id", "u1")])
_STATE_BLOCKS = np.dtype([("time_usec", "<u8"), ("f", "<f4", (7,)), ("i", "<i4", (3,)), ("v", "<i2", (3,)),
                          ("airspeed", "<u2", (2,)), ("acc", "<i2", (3,))])
assert _SENSOR_BLOCKS.itemsize == _HIL_SENSOR_DT.itemsize and _STATE_BLOCKS.itemsize == _STATE_DT.itemsize
assert _HIL_SENSOR_DT.fields["fields_updated"][1] == _SENSOR_BLOCKS.fields["fields_updated"][1]  # type: ignore[index]
assert _STATE_DT.fields["lat"][1] == _STATE_BLOCKS.fields["i"][1]  # type: ignore[index]
assert _STATE_DT.fields["vx"][1] == _STATE_BLOCKS.fields["v"][1]  # type: ignore[index]
assert _STATE_DT.fields["xacc"][1] == _STATE_BLOCKS.fields["acc"][1]  # type: ignore[index]
_FORCE_RATES = [19, 20, 21, 16, 17, 18]
"""KinematicsBatch columns of xacc..zacc, xgyro..zgyro in HIL_SENSOR's order."""


def hil_sensor_rows(usec: Sequence[int], k: KinematicsBatch, mag_body: npt.NDArray[np.float64], *,
                    abs_pressure_hpa: npt.NDArray[np.float64], temperature_c: float,
                    sensor_id: int = 0, noise: npt.NDArray[np.float64] | None = None,
                    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """HIL_SENSOR payloads (untruncated wire layout, one row of bytes per frame of ``k``) without and with
    the baro group: the fields :func:`hil_sensor` gives, vectorised (float32 by the IEEE cast, as
    ``struct``); ``abs_pressure_hpa`` per frame, pressure_alt = -depth. ``noise`` (frames x 9, from
    :func:`sensor_noise`) is added to accel, gyro and mag, in that order."""
    n = len(usec)
    a = np.zeros(n, _SENSOR_BLOCKS)
    a["time_usec"] = usec
    f = a["f"]
    if noise is None:
        f[:, 0:6] = k.rows[:, _FORCE_RATES]
        f[:, 6:9] = mag_body
    else:  # the sums in float64, then one cast to float32, as if the noisy values had been measured
        f[:, 0:6] = k.rows[:, _FORCE_RATES] + noise[:, 0:6]
        f[:, 6:9] = mag_body + noise[:, 6:9]
    f[:, 12] = temperature_c
    a["fields_updated"] = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG
    a["id"] = sensor_id
    b = a.copy()
    b["f"][:, 9] = abs_pressure_hpa
    b["f"][:, 11] = -k.rows[:, 2]
    b["fields_updated"] = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO
    return a.view(np.uint8).reshape(n, -1), b.view(np.uint8).reshape(n, -1)


_T0_K, _LAPSE_K_M, _R_AIR, _G = 288.15, -0.0065, 287.1, 9.80665
"""PX4's standard atmosphere (``src/lib/atmosphere/atmosphere.h``: 15 degC, -6.5 K/km, R 287.1 J/(kg K))."""


def air_pressure_hpa(altitude_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The standard-atmosphere pressure (hPa) at ``altitude_m``: PX4's ``getPressureFromAltitude``, the
    exact inverse of the ``getAltitudeFromPressure`` its sensors module applies to every barometer
    (sea-level reference 1013.25 hPa, PX4's default ``SENS_BARO_QNH``)."""
    out: npt.NDArray[np.float64] = 1013.25 * ((altitude_m * _LAPSE_K_M + _T0_K) / _T0_K) ** (
        -_G / (_LAPSE_K_M * _R_AIR))
    return out


def altitude_from_air_hpa(p_hpa: float) -> float:
    """:func:`air_pressure_hpa`'s inverse (PX4's ``getAltitudeFromPressure``)."""
    return float(((p_hpa / 1013.25) ** (-(_LAPSE_K_M * _R_AIR) / _G) * _T0_K - _T0_K) / _LAPSE_K_M)


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _splitmix64(x: npt.NDArray[np.uint64]) -> npt.NDArray[np.uint64]:
    """SplitMix64's output function (Steele, Lea and Flood 2014), elementwise: a counter to 64 random bits."""
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def sensor_noise(seed: int, first_step: int, n: int, sigma: Sequence[float]) -> npt.NDArray[np.float64]:
    """Gaussian noise for steps ``first_step .. first_step + n - 1``, one column per entry of ``sigma``.

    A pure function of (seed, step, column): the noise of a step does not depend on how the steps were
    grouped into calls, so a rebuilt step table and a second run with the same seed send the same
    bytes. Counter-based (SplitMix64 of a per-(step, column) counter, then Box-Muller)."""
    m = len(sigma)
    steps = np.arange(first_step, first_step + n, dtype=np.uint64)[:, None]
    cols = np.arange(m, dtype=np.uint64)[None, :]
    with np.errstate(over="ignore"):
        base = (np.uint64(seed & 0xFFFFFFFFFFFFFFFF) * _GOLDEN) ^ ((steps * np.uint64(m) + cols) * np.uint64(2))
    u1 = ((_splitmix64(base) >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0 ** -53  # (0, 1)
    u2 = (_splitmix64(base + np.uint64(1)) >> np.uint64(11)).astype(np.float64) * 2.0 ** -53
    out: npt.NDArray[np.float64] = np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
    return out * np.asarray(sigma, dtype=np.float64)[None, :]


def hil_state_quaternion_rows(usec: Sequence[int], k: KinematicsBatch, lat_deg: npt.NDArray[np.float64],
                              lon_deg: npt.NDArray[np.float64]) -> npt.NDArray[np.uint8]:
    """HIL_STATE_QUATERNION payloads (untruncated wire layout, one row of bytes per frame of ``k``): the
    fields of :func:`hil_state_quaternion_args`, vectorised (the same rounding: half to even; int16 clipped)."""
    n = len(usec)
    a = np.zeros(n, _STATE_BLOCKS)
    a["time_usec"] = usec
    a["f"] = k.rows[:, 12:19]  # quaternion, then roll/pitch/yaw speed
    i = a["i"]
    i[:, 0] = np.rint(lat_deg * 1e7)
    i[:, 1] = np.rint(lon_deg * 1e7)
    i[:, 2] = np.rint(-k.rows[:, 2] * 1000)
    a["v"] = _clip_i16_many(k.rows[:, 3:6] * 100)
    a["acc"] = _clip_i16_many(k.rows[:, 22:25] * _MG)
    return a.view(np.uint8).reshape(n, -1)


def frame_px4_steps(codec: MavlinkCodec, i0: int, us: npt.NDArray[np.int64], tlog_us: npt.NDArray[np.int64],  # noqa: PLR0917
                    state_rows: npt.NDArray[np.uint8], plain_rows: npt.NDArray[np.uint8],
                    baro_rows: npt.NDArray[np.uint8], schedules: tuple[int, int, int, int],
                    wire: npt.NDArray[np.uint8], tlog: npt.NDArray[np.uint8], out: npt.NDArray[np.int64]) -> None:
    """Frame PX4 steps ``i0..`` (HIL_STATE_QUATERNION when its schedule is due, then HIL_SENSOR with the
    baro group when due) with ``codec``'s next sequence numbers, by one compiled call
    (:func:`_px4_steps_kernel`: the bytes of :meth:`MavlinkCodec.frame`, see the tests). ``schedules``:
    next state tick, state interval (0: none), next baro tick, baro interval (us). ``codec``'s own
    sequence number is not moved: the caller sets it from ``out`` as it plays the steps."""
    se, sids = codec.frame_spec(HIL_STATE_QUATERNION)
    xe, xids = codec.frame_spec(HIL_SENSOR)
    sched = np.array((codec.mav.seq, *schedules), dtype=np.int64)
    _px4_steps_kernel(i0, us, tlog_us, state_rows, plain_rows, baro_rows, sids, xids, np.array((se, xe), np.int64),
                      sched, wire, tlog, out)


@numba.njit(cache=True)
def _x25(buf: npt.NDArray[np.uint8], start: int, end: int, extra: int) -> int:  # pragma: no cover (compiled)
    """CRC-16/MCRF4XX (MAVLink's X.25) of ``buf[start:end]`` then the CRC extra byte (pymavlink's
    ``x25crc.accumulate``)."""
    crc = 0xFFFF
    for k in range(start, end + 1):
        b = buf[k] if k < end else extra
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@numba.njit(cache=True)
def _frame_into(out: npt.NDArray[np.uint8], pos: int, payload: npt.NDArray[np.uint8], seq: int,  # noqa: PLR0917
                ids: npt.NDArray[np.uint8], extra: int) -> int:  # pragma: no cover (compiled)
    """One MAVLink 2 frame written at ``out[pos:]`` (as :meth:`MavlinkCodec.frame`); returns the end."""
    n = payload.shape[0]
    while n > 1 and payload[n - 1] == 0:
        n -= 1
    out[pos] = 0xFD
    out[pos + 1] = n
    out[pos + 2] = 0
    out[pos + 3] = 0
    out[pos + 4] = seq
    for c in range(5):
        out[pos + 5 + c] = ids[c]
    for c in range(n):
        out[pos + 10 + c] = payload[c]
    crc = _x25(out, pos + 1, pos + 10 + n, extra)
    out[pos + 10 + n] = crc & 0xFF
    out[pos + 11 + n] = crc >> 8
    return pos + 12 + n


@numba.njit(cache=True)
def _next_tick_c(tick: int, interval: int, now: int) -> int:  # pragma: no cover (compiled)
    tick += interval
    return tick if tick > now else now - now % interval + interval


@numba.njit(cache=True)
def _px4_steps_kernel(i0: int, us: npt.NDArray[np.int64], tlog_us: npt.NDArray[np.int64],  # noqa: PLR0917
                      state_rows: npt.NDArray[np.uint8], plain_rows: npt.NDArray[np.uint8],
                      baro_rows: npt.NDArray[np.uint8], state_ids: npt.NDArray[np.uint8],
                      sensor_ids: npt.NDArray[np.uint8], extras: npt.NDArray[np.int64], sched: npt.NDArray[np.int64],
                      wire: npt.NDArray[np.uint8], tlog: npt.NDArray[np.uint8],
                      out: npt.NDArray[np.int64]) -> None:  # pragma: no cover (compiled)
    """Frames steps ``i0..n-1``: per step HIL_STATE_QUATERNION when its schedule is due, then HIL_SENSOR
    (with the baro group when due), into ``wire``, and each frame as a tlog record (big-endian usec
    stamp, then the frame) into ``tlog``.

    ``sched`` = seq, next state tick, state interval (0: none), next baro tick, baro interval (us);
    ``extras`` = CRC extras of the two messages. Row i of ``out``: wire end, tlog end, records, seq,
    next state tick, next baro tick after step i (the starts are the previous row's ends).
    """
    seq, next_state, state_int, next_baro, baro_int = sched[0], sched[1], sched[2], sched[3], sched[4]
    wpos = 0 if i0 == 0 else out[i0 - 1, 0]
    tpos = 0 if i0 == 0 else out[i0 - 1, 1]
    for i in range(i0, us.shape[0]):
        u = us[i]
        recs = 0
        for m in range(2):
            if m == 0:
                if state_int <= 0 or u < next_state:
                    continue
                start = wpos
                wpos = _frame_into(wire, wpos, state_rows[i], seq, state_ids, extras[0])
                next_state = _next_tick_c(next_state, state_int, u)
            else:
                start = wpos
                if u >= next_baro:
                    wpos = _frame_into(wire, wpos, baro_rows[i], seq, sensor_ids, extras[1])
                    next_baro = _next_tick_c(next_baro, baro_int, u)
                else:
                    wpos = _frame_into(wire, wpos, plain_rows[i], seq, sensor_ids, extras[1])
            seq = (seq + 1) & 0xFF
            stamp = tlog_us[i]
            for c in range(8):
                tlog[tpos + c] = (stamp >> (56 - 8 * c)) & 0xFF
            tpos += 8
            for c in range(start, wpos):
                tlog[tpos] = wire[c]
                tpos += 1
            recs += 1
        out[i, 0], out[i, 1], out[i, 2] = wpos, tpos, recs
        out[i, 3], out[i, 4], out[i, 5] = seq, next_state, next_baro


def hil_state_quaternion(time_usec: int, k: Kinematics, lat_deg: float, lon_deg: float) -> MAVLinkMessage:
    """Ground truth: attitude, rates, position (alt = -depth, mm), NED velocity cm/s, accel mG."""
    args = hil_state_quaternion_args(time_usec, k, lat_deg, lon_deg)
    return HIL_STATE_QUATERNION(args[0], list(args[1]), *args[2:])


def odometry_from_dvl(time_usec: int, dvl: DvlSample, *, std_m_s: float = 0.01) -> MAVLinkMessage | None:
    """ODOMETRY carrying the DVL's bottom-track velocity in the body frame (FRD); None without bottom lock.

    Position and attitude are NaN (PX4 ignores non-finite parts); the velocity covariance diagonal is
    ``std_m_s**2`` (or the DVL's figure of merit squared).
    """
    if not dvl.bottom_valid:
        return None
    stbd, fwd, up = dvl.bt_vel_ship[0], dvl.bt_vel_ship[1], dvl.bt_vel_ship[2]
    if not (math.isfinite(stbd) and math.isfinite(fwd) and math.isfinite(up)):
        return None
    s = dvl.fom_m_s if math.isfinite(dvl.fom_m_s) else std_m_s
    cov = [NAN] * 21
    cov[0] = cov[6] = cov[11] = s * s
    return mavlink2.MAVLink_odometry_message(
        time_usec, MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_FRD, NAN, NAN, NAN, [NAN, NAN, NAN, NAN],
        fwd, stbd, -up, NAN, NAN, NAN, _NAN21, cov, 0, MAV_ESTIMATOR_TYPE_VISION, 100)


# ---------------------------------------------------------------------------------------------- decoding
@dataclass(frozen=True, slots=True)
class ActuatorDecode:
    """One HIL_ACTUATOR_CONTROLS turned into setpoints (None when rejected)."""

    time_usec: int
    armed: bool
    lockstep: bool
    setpoints: ActuatorSetpoints | None
    clamped: tuple[str, ...] = ()
    rejected: str = ""


class ChannelMap:
    """A profile's mapping of link fields (``control0..15``, ``servo1..32`` or named axes) to setpoints:
    ``setpoint = value * scale + offset``, limited to ``[min, max]`` (clamped or rejected)."""

    def __init__(self, profile: FlightComputerProfile, index: Mapping[str, int] | None = None) -> None:
        self.profile = profile
        self.reject = profile.out_of_range is OutOfRange.REJECT
        maps: list[tuple[FieldMap, int]] = []
        for m in profile.mapping:
            if index is not None:
                maps.append((m, index[m.field]))
            else:
                maps.append((m, int(m.field.removeprefix("control"))))
        self._maps = tuple(maps)
        self._last: tuple[tuple[float, ...], tuple[ActuatorSetpoints | None, tuple[str, ...], str]] | None = None

    def apply_cached(self, values: tuple[float, ...]) -> tuple[ActuatorSetpoints | None, tuple[str, ...], str]:
        """:meth:`apply`, reusing the last result when the values are the same (an autopilot's outputs
        often hold still for many steps: saturated, disarmed, at rest)."""
        last = self._last
        if last is not None and last[0] == values:
            return last[1]
        out = self.apply(values)
        self._last = (values, out)
        return out

    def table(self) -> npt.NDArray[np.float64]:
        """The map as rows of (channel, scale, offset, min, max), for a compiled reader."""
        return np.array([(i, m.scale, m.offset, m.min, m.max) for m, i in self._maps], dtype=np.float64).reshape(-1, 5)

    def apply(self, values: Sequence[float]) -> tuple[ActuatorSetpoints | None, tuple[str, ...], str]:
        """Setpoints from the channel values; (setpoints or None, names clamped, why rejected)."""
        out: dict[str, float] = {}
        clamped: list[str] = []
        for m, i in self._maps:
            v = values[i] if i < len(values) else NAN
            if not math.isfinite(v):
                return None, (), f"{m.field} not finite"
            sp = v * m.scale + m.offset
            if sp < m.min or sp > m.max:
                if self.reject:
                    return None, (), f"{m.setpoint} {sp:g} outside [{m.min:g}, {m.max:g}]"
                sp = m.min if sp < m.min else m.max
                clamped.append(m.setpoint)
            out[m.setpoint] = sp
        return ActuatorSetpoints(**out), tuple(clamped), ""


# ---------------------------------------------------------------------------------------------- the codec
_FAST_IN = {mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS}
_HAC: struct.Struct = mavlink2.MAVLink_hil_actuator_controls_message.unpacker
_HAC_FRAME = 12 + _HAC.size
_HAC_LEN_FLAGS = bytes((_HAC.size, 0))
_HAC_ID = mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS.to_bytes(3, "little")
_HAC_EXTRA = bytes([mavlink2.MAVLink_hil_actuator_controls_message.crc_extra])


def _crc16(data: bytes) -> int:
    """CRC-16/MCRF4XX, the MAVLink checksum (fastcrc's C function, a dependency; it is what pymavlink's
    own ``x25crc`` calls, without building an object per frame)."""
    return int(_mcrf4xx(data))


class FastMessage:
    """A decoded message of the hot path (HIL_ACTUATOR_CONTROLS): the fields, its bytes, its type."""

    __slots__ = ("_buf", "_type", "controls", "flags", "mode", "time_usec")

    def __init__(self, kind: str, buf: bytes, time_usec: int, flags: int, controls: tuple[float, ...],  # noqa: PLR0917
                 mode: int) -> None:
        self._type, self._buf = kind, buf
        self.time_usec, self.flags, self.controls, self.mode = time_usec, flags, controls, mode

    def get_type(self) -> str:
        return self._type

    def get_msgbuf(self) -> bytes:
        return self._buf


class MavlinkCodec:
    """One MAVLink 2 endpoint: packs our messages (own sequence numbers), parses theirs and counts.

    The parser frames and checks every MAVLink 2 frame itself (STX 0xFD, length, CRC-16/MCRF4XX with
    the message's CRC extra); HIL_ACTUATOR_CONTROLS, every step's answer, is unpacked directly and
    anything else is decoded by pymavlink from its checked bytes (MAVLink 1 frames go to pymavlink
    whole). On a bad CRC or an unknown id it drops the start byte and resynchronises.

    Counters (``counts``): ``frames_in``, ``crc_errors``, ``bad_frames`` (bytes that start no frame,
    a run counted once), ``unknown_ids``, and per-type ``in_<TYPE>``.
    """

    def __init__(self, system_id: int = 1, component_id: int = 51) -> None:
        self.mav = mavlink2.MAVLink(None, system_id, component_id)
        self.mav.robust_parsing = True
        self.counts: Counter[str] = Counter()
        self._buf = bytearray()
        self._in_garbage = False
        self._specs: dict[type, tuple[bytes, bytes]] = {}
        self._spec_arrays: dict[type, tuple[int, npt.NDArray[np.uint8]]] = {}
        self._plans: dict[type, tuple[tuple[int, int], ...]] = {}

    def pack(self, msg: MAVLinkMessage) -> bytes:
        """``msg`` as a MAVLink 2 frame with the next sequence number (numeric fields packed by
        :meth:`pack_fields`; a message with text fields through pymavlink)."""
        vals: list[Any] = []
        for name, n in zip(msg.ordered_fieldnames, msg.array_lengths, strict=True):
            v = getattr(msg, name)
            if isinstance(v, str | bytes):
                out = bytes(msg.pack(self.mav))
                self.mav.seq = (self.mav.seq + 1) % 256
                return out
            if n:
                vals.extend(v)
            else:
                vals.append(v)
        return self.pack_fields(type(msg), *vals)

    def pack_args(self, cls: type, *args: Any) -> bytes:
        """A frame of ``cls`` from its constructor arguments (arrays as sequences): the bytes of
        ``pack(cls(*args))`` without building the pymavlink object (numeric messages only)."""
        plan = self._plans.get(cls)
        if plan is None:
            c: Any = cls
            names = list(c.fieldnames)
            plan = tuple((names.index(n), ln) for n, ln in zip(c.ordered_fieldnames, c.array_lengths, strict=True))
            self._plans[cls] = plan
        wire: list[Any] = []
        for i, n in plan:
            if n:
                wire.extend(args[i])
            else:
                wire.append(args[i])
        return self.pack_fields(cls, *wire)

    def pack_fields(self, cls: type, *wire_values: Any) -> bytes:
        """A frame of message class ``cls`` from its fields in WIRE order (``cls.ordered_fieldnames``,
        arrays flattened): the same bytes as ``pack(cls(...))`` in a few microseconds."""
        c: Any = cls
        return self.frame(cls, c.unpacker.pack(*wire_values))

    def frame_spec(self, cls: type) -> tuple[int, npt.NDArray[np.uint8]]:
        """``cls``'s CRC extra and the five header bytes after the sequence number (system, component,
        message id) as an array: what the compiled framer (:class:`Px4Steps`) needs."""
        got = self._spec_arrays.get(cls)
        if got is None:
            c: Any = cls
            got = (int(c.crc_extra), np.frombuffer(self._spec(cls)[1], dtype=np.uint8).copy())
            self._spec_arrays[cls] = got
        return got

    def _spec(self, cls: type) -> tuple[bytes, bytes]:
        spec = self._specs.get(cls)
        if spec is None:
            c: Any = cls
            spec = (bytes([c.crc_extra]), bytes([self.mav.srcSystem, self.mav.srcComponent, c.id & 0xFF,
                                                 (c.id >> 8) & 0xFF, c.id >> 16]))
            self._specs[cls] = spec
        return spec

    def frame(self, cls: type, payload: bytes) -> bytes:
        """A MAVLink 2 frame of ``cls`` around its untruncated wire ``payload`` (pymavlink's framing:
        trailing zero bytes cut, at least one kept; header; CRC-16/MCRF4XX over header, payload and
        the message's CRC extra), with the next sequence number."""
        spec = self._specs.get(cls) or self._spec(cls)
        p = payload.rstrip(b"\0") or b"\0"
        mav = self.mav
        seq = mav.seq
        mav.seq = (seq + 1) % 256
        body = bytes((len(p), 0, 0, seq)) + spec[1] + p
        return b"\xfd" + body + _mcrf4xx(body + spec[0]).to_bytes(2, "little")

    def actuator_controls(self, data: bytes) -> tuple[Any, ...] | None:
        """When ``data`` is exactly one whole HIL_ACTUATOR_CONTROLS frame (PX4's every-step answer, read
        on its own) and nothing is buffered: its wire fields (time_usec, flags, controls x16, mode),
        counted as :meth:`parse` counts it; None otherwise (then :meth:`parse` it)."""
        if (self._buf or len(data) != _HAC_FRAME or data[0] != 0xFD or data[1:3] != _HAC_LEN_FLAGS
                or data[7:10] != _HAC_ID or _crc16(data[1:-2] + _HAC_EXTRA) != data[-2] | data[-1] << 8):
            return None
        counts = self.counts
        counts["frames_in"] += 1
        counts["in_HIL_ACTUATOR_CONTROLS"] += 1
        return _HAC.unpack_from(data, 10)

    def parse(self, data: bytes) -> Iterator[Any]:
        """The good messages in ``data`` (any chunking); bad input is counted and skipped."""
        buf = self._buf
        counts = self.counts
        v = self.actuator_controls(data)
        if v is not None:
            yield FastMessage("HIL_ACTUATOR_CONTROLS", bytes(data), v[0], v[1], v[2:18], v[18])
            return
        buf += data
        while buf:
            if buf[0] not in (0xFD, 0xFE):
                i1, i2 = buf.find(0xFD), buf.find(0xFE)
                cut = min(i for i in (i1, i2, len(buf)) if i >= 0)
                if not self._in_garbage:  # a run of garbage counts once, however it was chunked
                    counts["bad_frames"] += 1
                    self._in_garbage = True
                del buf[:cut]
                continue
            self._in_garbage = False
            if buf[0] == 0xFE:  # MAVLink 1: pymavlink frames and checks it
                if len(buf) < 2 or len(buf) < buf[1] + 8:
                    return
                frame = bytes(buf[:buf[1] + 8])
                del buf[:len(frame)]
                yield from self._pymavlink(frame)
                continue
            if len(buf) < 10:
                return
            plen, flags = buf[1], buf[2]
            total = 12 + plen + (13 if flags & 1 else 0)
            if len(buf) < total:
                return
            msgid = buf[7] | buf[8] << 8 | buf[9] << 16
            cls = mavlink2.mavlink_map.get(msgid)
            if cls is None:
                counts["unknown_ids"] += 1
                del buf[:1]
                continue
            crc = buf[10 + plen] | buf[11 + plen] << 8
            if _crc16(bytes(buf[1:10 + plen]) + bytes([cls.crc_extra])) != crc:
                counts["crc_errors"] += 1
                del buf[:1]
                continue
            frame = bytes(buf[:total])
            del buf[:total]
            if msgid in _FAST_IN:
                payload = frame[10:10 + plen].ljust(cls.unpacker.size, b"\0")
                v = cls.unpacker.unpack(payload)
                counts["frames_in"] += 1
                counts["in_HIL_ACTUATOR_CONTROLS"] += 1
                yield FastMessage("HIL_ACTUATOR_CONTROLS", frame, v[0], v[1], v[2:18], v[18])
                continue
            yield from self._pymavlink(frame)

    def _pymavlink(self, frame: bytes) -> Iterator[Any]:
        try:
            msgs = self.mav.parse_buffer(frame) or []
        except Exception:
            self.counts["bad_frames"] += 1
            return
        for m in msgs:
            t = m.get_type()
            if t == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                self.counts["crc_errors" if "CRC" in reason else "bad_frames"] += 1
                continue
            if t.startswith("UNKNOWN"):
                self.counts["unknown_ids"] += 1
                continue
            self.counts["frames_in"] += 1
            self.counts["in_" + t] += 1
            yield m


def decode_actuators(msg: Any, channels: ChannelMap) -> ActuatorDecode:
    """HIL_ACTUATOR_CONTROLS through the channel map."""
    sp, clamped, why = channels.apply_cached(tuple(msg.controls))
    return ActuatorDecode(int(msg.time_usec), bool(msg.mode & MODE_ARMED), bool(msg.flags & FLAG_LOCKSTEP),
                          sp, clamped, why)


# ---------------------------------------------------------------------------------------------- tlog
class TlogWriter:
    """A ``.tlog``: each record ``struct.pack('>Q', usec) + msgbuf`` (what mavutil replays).

    ``usec`` is the simulation time (UTC of the run's start plus simulation time): two runs with one
    seed write the same bytes. Records are gathered in memory and written ``flush_bytes`` at a time
    (one write per few hundred autopilot steps, not one per message); :meth:`flush` and
    :meth:`close` write the rest.
    """

    def __init__(self, path: Path, flush_bytes: int = 1 << 16) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f: BinaryIO | None = path.open("wb")
        self._buf = bytearray()
        self._flush_bytes = flush_bytes
        self.records = 0

    def write(self, usec: int, msgbuf: bytes) -> None:
        if self._f is None:
            return
        buf = self._buf
        buf += _TLOG_STAMP.pack(usec)
        buf += msgbuf
        self.records += 1
        if len(buf) >= self._flush_bytes:
            self.flush()

    def write_records(self, records: bytes, n: int) -> None:
        """``n`` whole records already in the tlog layout (stamp + frame each), back to back."""
        if self._f is None:
            return
        self._buf += records
        self.records += n
        if len(self._buf) >= self._flush_bytes:
            self.flush()

    def flush(self) -> None:
        """Write what is gathered."""
        if self._f is not None and self._buf:
            self._f.write(self._buf)
            self._buf.clear()

    def close(self) -> None:
        if self._f is not None:
            self.flush()
            self._f.close()
            self._f = None


_TLOG_STAMP = struct.Struct(">Q")


def read_tlog(path: Path) -> list[Any]:
    """Every message of a tlog through pymavlink's own reader (tests, tools)."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path))
    out = []
    try:
        while True:
            m = conn.recv_match(blocking=False)
            if m is None:
                break
            out.append(m)
    finally:
        conn.close()
    return out
