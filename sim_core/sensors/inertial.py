"""IMU (attitude, body rates, specific force) and compass (true and magnetic heading).

Specific force is what an accelerometer measures: the inertial acceleration minus gravity, in the
body frame (z down). With ``nu`` over ground in the body frame and the local NED frame taken as
inertial (flat Earth, Fossen ch. 2),

    f_b = nu_dot[0:3] + omega_b x v_b - R_nb^T (0, 0, g).

So a vehicle at rest and level reads f_b = (0, 0, -g): MINUS g on body z (the accelerometer's proof
mass is pushed "up", against the z-down axis).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.samples import HeadingSample, ImuSample
from sim_core.sensors.base import GRAVITY_M_S2, BlockView, Rows, Sensor, Times, noisy, wrap_deg
from sim_core.sensors.batch import SampleBatch, slot_builder
from sim_core.sensors.config import SensorConfig, check_positive

__all__ = ["CompassConfig", "CompassSensor", "ImuConfig", "ImuSensor", "specific_force_body"]

FloatArray = npt.NDArray[np.float64]


def specific_force_body(eta: FloatArray, nu: FloatArray, nu_dot: FloatArray) -> FloatArray:
    """Accelerometer specific force [m, 3] (m/s^2, body frame) from rows of eta, nu and nu_dot."""
    v = nu[:, 0:3]
    w = nu[:, 3:6]
    a = nu_dot[:, 0:3] + np.cross(w, v)
    phi, th = eta[:, 3], eta[:, 4]
    g_body = GRAVITY_M_S2 * np.stack([-np.sin(th), np.cos(th) * np.sin(phi), np.cos(th) * np.cos(phi)], axis=1)
    return a - g_body


@dataclass(frozen=True, slots=True)
class ImuConfig(SensorConfig):
    """An AHRS. Noise is white Gaussian (1 sigma) plus a constant bias, per axis."""

    rate_hz: float = 10.0
    attitude_std_deg: float = 0.1
    attitude_bias_deg: float = 0.0
    heading_std_deg: float = 0.5
    heading_bias_deg: float = 0.0
    gyro_std_rad_s: float = 0.001
    gyro_bias_rad_s: float = 0.0
    accel_std_m_s2: float = 0.01
    accel_bias_m_s2: float = 0.0
    angle_resolution_deg: float = 0.0

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        for k in ("attitude_std_deg", "heading_std_deg", "gyro_std_rad_s", "accel_std_m_s2", "angle_resolution_deg"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)


_new_imu = slot_builder(ImuSample)


def _imu(  # noqa: PLR0917 (a SampleBatch factory takes one row's columns positionally)
    t: int, r: float, p: float, h: float, hm: float, gx: float, gy: float, gz: float, fx: float, fy: float, fz: float
) -> ImuSample:
    return _new_imu(t, r, p, h, hm, (gx, gy, gz), (fx, fy, fz))


class ImuSensor(Sensor[ImuConfig, ImuSample]):
    """Attitude, rates, specific force and heading from the vehicle's state rows."""

    kind: ClassVar[str] = "imu"

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[ImuSample]:
        from sim_core.sensors._kernels import imu_columns

        c = self.config
        noise = self.rng.standard_normal((rows.shape[0], 9))
        out = imu_columns(view.eta, view.nu, view.nu_dot, rows, noise, self._std, self._bias,
                          float(view.declination_deg), c.angle_resolution_deg)
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), [t_ns, *out], _imu)

    def __init__(self, name: str, config: ImuConfig, rng: np.random.Generator) -> None:
        super().__init__(name, config, rng)
        c = config
        self._std = np.array([c.attitude_std_deg, c.heading_std_deg, c.gyro_std_rad_s, c.accel_std_m_s2])
        self._bias = np.array([c.attitude_bias_deg, c.heading_bias_deg, c.gyro_bias_rad_s, c.accel_bias_m_s2])


@dataclass(frozen=True, slots=True)
class CompassConfig(SensorConfig):
    """A magnetic compass reporting true and magnetic heading (true = magnetic + declination).

    ``deviation_deg`` is only reported (HDG: magnetic = sensor + deviation); the headings are exact
    apart from noise and bias.
    """

    rate_hz: float = 1.0
    heading_std_deg: float = 0.5
    heading_bias_deg: float = 0.0
    deviation_deg: float = 0.0
    resolution_deg: float = 0.1

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        check_positive(source, "sensor.heading_std_deg", self.heading_std_deg, allow_zero=True)
        check_positive(source, "sensor.resolution_deg", self.resolution_deg, allow_zero=True)


class CompassSensor(Sensor[CompassConfig, HeadingSample]):
    """Heading from the vehicle's yaw; magnetic heading through the block's declination."""

    kind: ClassVar[str] = "compass"

    def measure(
        self, view: BlockView, t_ns: Times, rows: Rows
    ) -> SampleBatch[HeadingSample]:
        c = self.config
        true = wrap_deg(noisy(np.degrees(view.eta[rows, 5]), c.heading_std_deg, c.heading_bias_deg, 0.0, self.rng))
        mag = wrap_deg(true - view.declination_deg)
        if c.resolution_deg > 0:
            true = wrap_deg(np.round(true / c.resolution_deg) * c.resolution_deg)
            mag = wrap_deg(np.round(mag / c.resolution_deg) * c.resolution_deg)
        m = t_ns.shape[0]
        cols = [t_ns, true, mag, np.full(m, c.deviation_deg), np.full(m, view.declination_deg)]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, HeadingSample)
