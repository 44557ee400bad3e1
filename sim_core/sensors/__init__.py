"""Instrument models: typed samples at configured rates from a vehicle's states, batched per block.

Every sensor is a :class:`~sim_core.sensors.base.Sensor` with a frozen config (``from_dict`` reads a
profile's ``[sensor]`` table strictly) and a seeded ``numpy.random.Generator``. The world
(:mod:`sim_core.world`) hands each sensor a :class:`~sim_core.sensors.base.BlockView` of a block of
states and gets back a :class:`~sim_core.sensors.batch.SampleBatch` (columns, objects on demand).

Kinds (``SENSOR_KINDS``): ``gps``, ``imu``, ``compass``, ``pressure``, ``ctd``, ``altimeter``, ``dvl``,
``multibeam``, ``usbl`` (on the vessel, with targets), ``truth``. Dead reckoning (:mod:`.dead_reckoning`) is fed
by the GPS and runs beside them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim_core.errors import ProfileError
from sim_core.sensors.altimeter import AltimeterConfig, AltimeterSensor
from sim_core.sensors.base import BlockView, Sensor
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig
from sim_core.sensors.ctd import CtdConfig, CtdSensor
from sim_core.sensors.dead_reckoning import DeadReckoner, DeadReckoningConfig, DeadReckoningSample
from sim_core.sensors.dvl import DvlConfig, DvlSensor
from sim_core.sensors.gps import GpsConfig, GpsSensor
from sim_core.sensors.inertial import CompassConfig, CompassSensor, ImuConfig, ImuSensor
from sim_core.sensors.multibeam import MultibeamConfig, MultibeamSensor
from sim_core.sensors.pressure import PressureConfig, PressureSensor
from sim_core.sensors.truth import TruthConfig, TruthSensor
from sim_core.sensors.usbl import UsblConfig, UsblSensor

__all__ = [
    "SENSOR_KINDS",
    "AltimeterConfig",
    "AltimeterSensor",
    "BlockView",
    "CompassConfig",
    "CompassSensor",
    "CtdConfig",
    "CtdSensor",
    "DeadReckoner",
    "DeadReckoningConfig",
    "DeadReckoningSample",
    "DvlConfig",
    "DvlSensor",
    "GpsConfig",
    "GpsSensor",
    "ImuConfig",
    "ImuSensor",
    "MultibeamConfig",
    "MultibeamSensor",
    "PressureConfig",
    "PressureSensor",
    "SampleBatch",
    "Sensor",
    "SensorConfig",
    "TruthConfig",
    "TruthSensor",
    "UsblConfig",
    "UsblSensor",
    "build_sensor",
]

SENSOR_KINDS: dict[str, tuple[type[SensorConfig], type[Sensor[Any, Any]]]] = {
    "gps": (GpsConfig, GpsSensor),
    "imu": (ImuConfig, ImuSensor),
    "compass": (CompassConfig, CompassSensor),
    "pressure": (PressureConfig, PressureSensor),
    "ctd": (CtdConfig, CtdSensor),
    "altimeter": (AltimeterConfig, AltimeterSensor),
    "dvl": (DvlConfig, DvlSensor),
    "multibeam": (MultibeamConfig, MultibeamSensor),  # issue 13: swath sonar (sim_core/sensors/multibeam.py)
    "truth": (TruthConfig, TruthSensor),
}
"""Sensor kinds built from a config alone (the USBL also needs its targets: build it directly)."""


def build_sensor(
    kind: str, name: str, config: SensorConfig | dict[str, Any], rng: np.random.Generator, source: str = "<sensor>"
) -> Sensor[Any, Any]:
    """A sensor of a registered kind from a config object or a profile's ``[sensor]`` table."""
    try:
        cfg_cls, sensor_cls = SENSOR_KINDS[kind]
    except KeyError:
        raise ProfileError(source, "kind", "one of " + ", ".join(sorted(SENSOR_KINDS)), kind) from None
    cfg = config if isinstance(config, SensorConfig) else cfg_cls.from_dict(config, source)
    if not isinstance(cfg, cfg_cls):
        raise ProfileError(source, "sensor", f"a {cfg_cls.__name__}", type(cfg).__name__)
    return sensor_cls(name, cfg, rng)
