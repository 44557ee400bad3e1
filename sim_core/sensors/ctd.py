"""CTD: conductivity, temperature and pressure of the water at the vehicle (TEOS-10 through gsw).

Temperature and salinity come from the block's water column when the world has one, else from the
config's constants; conductivity follows from them (``gsw.C_from_SP``, mS/cm converted to S/m) and
sound speed from ``gsw.sound_speed``. Noise is white Gaussian per channel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import gsw
import numpy as np

from sim_core.samples import CtdSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times, noisy
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig, check_positive

__all__ = ["CtdConfig", "CtdSensor"]


@dataclass(frozen=True, slots=True)
class CtdConfig(SensorConfig):
    """A pumped CTD (Sea-Bird GPCTD-like)."""

    rate_hz: float = 0.5
    temperature_c: float = 10.0
    salinity_psu: float = 35.0
    temperature_std_c: float = 0.002
    conductivity_std_s_m: float = 0.0003
    pressure_std_dbar: float = 0.02

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        for k in ("temperature_std_c", "conductivity_std_s_m", "pressure_std_dbar"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)


class CtdSensor(Sensor[CtdConfig, CtdSample]):
    """Conductivity, temperature, pressure, salinity and sound speed at each due instant."""

    kind: ClassVar[str] = "ctd"

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[CtdSample]:
        c, g = self.config, self.rng
        m = t_ns.shape[0]
        if m == 0:
            return SampleBatch.empty(view.vehicle, self.name, CtdSample, 6)
        depth = view.eta[rows, 2]
        lat, lon = view.origin_geodetic()
        if view.water is not None:
            temp, sal = (np.asarray(a, dtype=float) for a in view.water.at(depth))
        else:
            temp, sal = np.full(m, c.temperature_c), np.full(m, c.salinity_psu)
        p = np.asarray(gsw.p_from_z(-depth, lat), dtype=float)
        cond = np.asarray(gsw.C_from_SP(sal, temp, p), dtype=float) / 10.0  # mS/cm to S/m
        sa = gsw.SA_from_SP(sal, p, lon, lat)
        ss = np.asarray(gsw.sound_speed(sa, gsw.CT_from_t(sa, temp, p), p), dtype=float)
        cols = [
            t_ns,
            noisy(cond, c.conductivity_std_s_m, 0.0, 0.0, g),
            noisy(temp, c.temperature_std_c, 0.0, 0.0, g),
            noisy(p, c.pressure_std_dbar, 0.0, 0.0, g),
            sal,
            ss,
        ]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, CtdSample)
