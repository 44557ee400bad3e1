"""Pressure (depth) sensor: sea pressure from depth through TEOS-10, in dbar.

``p = gsw.p_from_z(-depth, lat)`` (sea pressure, i.e. absolute minus one standard atmosphere); the
reported depth is the one the instrument would compute back from its noisy pressure
(``-gsw.z_from_p(p, lat)``), so depth and pressure stay consistent with each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import gsw
import numpy as np

from sim_core.samples import PressureSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times, noisy
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig, check_positive

__all__ = ["PressureConfig", "PressureSensor"]


@dataclass(frozen=True, slots=True)
class PressureConfig(SensorConfig):
    """A strain-gauge pressure sensor. ``temperature_c`` is the water temperature it reports (constant)."""

    rate_hz: float = 2.0
    std_dbar: float = 0.01
    bias_dbar: float = 0.0
    resolution_dbar: float = 0.001
    temperature_c: float = 10.0
    temperature_std_c: float = 0.01
    atmosphere_dbar: float = 10.1325

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        for k in ("std_dbar", "resolution_dbar", "temperature_std_c"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)


class PressureSensor(Sensor[PressureConfig, PressureSample]):
    """Sea pressure at the vehicle's depth (latitude of the block's first row for gravity)."""

    kind: ClassVar[str] = "pressure"

    def measure(
        self, view: BlockView, t_ns: Times, rows: Rows
    ) -> SampleBatch[PressureSample]:
        c, g = self.config, self.rng
        m = t_ns.shape[0]
        if m == 0:
            return SampleBatch.empty(view.vehicle, self.name, PressureSample, 5)
        lat, _ = view.origin_geodetic()
        depth = view.eta[rows, 2]
        p_true = np.asarray(gsw.p_from_z(-depth, lat), dtype=float)
        p = noisy(p_true, c.std_dbar, c.bias_dbar, c.resolution_dbar, g)
        depth_meas = -np.asarray(gsw.z_from_p(p, lat), dtype=float)
        temp = c.temperature_c + c.temperature_std_c * g.standard_normal(m)
        cols = [t_ns, p, depth_meas, temp, np.full(m, c.atmosphere_dbar)]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, PressureSample)
