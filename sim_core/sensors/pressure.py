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
import numpy.typing as npt

from sim_core.samples import PressureSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times, noisy
from sim_core.sensors.batch import SampleBatch, slot_builder
from sim_core.sensors.config import SensorConfig, check_positive

__all__ = ["PressureConfig", "PressureSensor"]

_new_pressure = slot_builder(PressureSample)

# gsw's public p_from_z first checks its input through numpy.ma (tens of microseconds a call, more
# than the conversion); the ufunc behind it is the same TEOS-10 code. Public functions if it moves.
_ufuncs = getattr(gsw, "_gsw_ufuncs", None)
_P_FROM_Z = getattr(_ufuncs, "p_from_z", None)
_Z_FROM_P = getattr(_ufuncs, "z_from_p", None)


def p_from_z(z: npt.NDArray[np.float64], lat: float) -> npt.NDArray[np.float64]:
    """TEOS-10 sea pressure (dbar) at height ``z`` (m, negative below the surface)."""
    f = _P_FROM_Z if _P_FROM_Z is not None else gsw.p_from_z
    return np.asarray(f(z, lat, 0.0, 0.0), dtype=float)


def z_from_p(p: npt.NDArray[np.float64], lat: float) -> npt.NDArray[np.float64]:
    """TEOS-10 height (m, negative below the surface) of sea pressure ``p`` (dbar)."""
    f = _Z_FROM_P if _Z_FROM_P is not None else gsw.z_from_p
    return np.asarray(f(p, lat, 0.0, 0.0), dtype=float)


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
        p_true = p_from_z(-depth, lat)
        p = noisy(p_true, c.std_dbar, c.bias_dbar, c.resolution_dbar, g)
        depth_meas = -z_from_p(p, lat)
        temp = c.temperature_c + c.temperature_std_c * g.standard_normal(m)
        cols = [t_ns, p, depth_meas, temp, np.full(m, c.atmosphere_dbar)]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, _new_pressure)
