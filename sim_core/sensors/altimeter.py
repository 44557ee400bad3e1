"""Altimeter: slant range along its tilted beam to the seabed, only between its min and max range.

The beam points down the body z axis, tilted forward by ``tilt_deg`` (towards the nose; a glider's
altimeter is often tilted so it looks straight down at the dive pitch). Range is the ray-cast
distance from the transducer (vehicle origin plus ``offset_body_m``) to the seabed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.samples import AltimeterSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times, noisy
from sim_core.sensors.batch import SampleBatch, slot_builder
from sim_core.sensors.config import SensorConfig, check_positive
from sim_core.sensors.raycast import raycast_many

__all__ = ["AltimeterConfig", "AltimeterSensor"]


@dataclass(frozen=True, slots=True)
class AltimeterConfig(SensorConfig):
    """A single-beam echo sounder."""

    rate_hz: float = 1.0
    min_range_m: float = 0.5
    max_range_m: float = 30.0
    tilt_deg: float = 0.0
    range_std_m: float = 0.05
    range_bias_m: float = 0.0
    resolution_m: float = 0.01
    offset_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        check_positive(source, "sensor.max_range_m", self.max_range_m)
        check_positive(source, "sensor.min_range_m", self.min_range_m, allow_zero=True)
        check_positive(source, "sensor.range_std_m", self.range_std_m, allow_zero=True)
        check_positive(source, "sensor.resolution_m", self.resolution_m, allow_zero=True)

    @property
    def beam_body(self) -> npt.NDArray[np.float64]:
        """Unit beam direction in the body frame."""
        t = np.radians(self.tilt_deg)
        return np.array([np.sin(t), 0.0, np.cos(t)])


_new_alt = slot_builder(AltimeterSample)


def _alt(t: int, r: float, valid: bool, depth: float) -> AltimeterSample:
    return _new_alt(t, r, valid, depth)


class AltimeterSensor(Sensor[AltimeterConfig, AltimeterSample]):
    """Slant range from a batched ray-cast of every due instant's beam."""

    kind: ClassVar[str] = "altimeter"

    def __init__(self, name: str, config: AltimeterConfig, rng: np.random.Generator) -> None:
        super().__init__(name, config, rng)
        self._offset = np.asarray(config.offset_body_m, dtype=float)  # per block otherwise
        self._beam = config.beam_body

    def true_ranges(self, view: BlockView, rows: npt.NDArray[np.intp]) -> npt.NDArray[np.float64]:
        """Noise-free slant range at each row (nan with no seabed within max range)."""
        c = self.config
        r_nb = view.rotation(rows)
        origin = view.eta[rows, 0:3] + r_nb @ self._offset
        beam = r_nb @ self._beam
        return raycast_many(view.seabed, origin, beam, c.max_range_m, view.seabed_grid)

    def measure(
        self, view: BlockView, t_ns: Times, rows: Rows
    ) -> SampleBatch[AltimeterSample]:
        c = self.config
        if not t_ns.shape[0]:
            return SampleBatch.empty(view.vehicle, self.name, _alt, 4)
        r = noisy(self.true_ranges(view, rows), c.range_std_m, c.range_bias_m, c.resolution_m, self.rng)
        valid = (r >= c.min_range_m) & (r <= c.max_range_m)  # false for nan and infinities too
        if not valid.all():
            r[~valid] = np.nan  # r is noisy()'s own new array
        cols = [t_ns, r, valid, view.eta[rows, 2]]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, _alt)
