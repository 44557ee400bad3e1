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

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_core.errors import ProfileError
from sim_core.samples import (
    AltimeterSample,
    CtdSample,
    DvlSample,
    GpsSample,
    HeadingSample,
    ImuSample,
    MultibeamSample,
    PressureSample,
    UsblSample,
    VehicleTruth,
)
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
    "SensorKind",
    "TruthConfig",
    "TruthSensor",
    "UsblConfig",
    "UsblSensor",
    "build_sensor",
]

@dataclass(frozen=True)
class SensorKind:
    """One kind of sensor: its config dataclass, its model, the sample class it delivers."""

    config: type[SensorConfig]
    sensor: type[Sensor[Any, Any]]
    sample: type
    targets: bool = False
    """Whether it also needs its targets (the USBL, on the vessel): build it with those, not from a config alone."""


SENSOR_KINDS: dict[str, SensorKind] = {
    "gps": SensorKind(GpsConfig, GpsSensor, GpsSample),
    "compass": SensorKind(CompassConfig, CompassSensor, HeadingSample),
    "imu": SensorKind(ImuConfig, ImuSensor, ImuSample),
    "pressure": SensorKind(PressureConfig, PressureSensor, PressureSample),
    "ctd": SensorKind(CtdConfig, CtdSensor, CtdSample),
    "altimeter": SensorKind(AltimeterConfig, AltimeterSensor, AltimeterSample),
    "dvl": SensorKind(DvlConfig, DvlSensor, DvlSample),
    "usbl": SensorKind(UsblConfig, UsblSensor, UsblSample, targets=True),
    "multibeam": SensorKind(MultibeamConfig, MultibeamSensor, MultibeamSample),
    "truth": SensorKind(TruthConfig, TruthSensor, VehicleTruth),
}
"""The one registry of sensor kinds: instrument profiles (``[sensor] kind``), the world and the canned
dive all look kinds up here."""


def build_sensor(
    kind: str, name: str, config: SensorConfig | dict[str, Any], rng: np.random.Generator, source: str = "<sensor>"
) -> Sensor[Any, Any]:
    """A sensor of a registered kind from a config object or a profile's ``[sensor]`` table."""
    entry = SENSOR_KINDS.get(kind)
    if entry is None or entry.targets:
        kinds = sorted(k for k, v in SENSOR_KINDS.items() if not v.targets)
        raise ProfileError(source, "kind", "one of " + ", ".join(kinds), kind) from None
    cfg_cls, sensor_cls = entry.config, entry.sensor
    cfg = config if isinstance(config, SensorConfig) else cfg_cls.from_dict(config, source)
    if not isinstance(cfg, cfg_cls):
        raise ProfileError(source, "sensor", f"a {cfg_cls.__name__}", type(cfg).__name__)
    return sensor_cls(name, cfg, rng)
