"""Sample-level faults: the instrument's reading goes wrong before it is encoded.

:class:`SampleFaults` is a :data:`~hil_bridge.run.peer.SampleHook`: the run loop passes every delivered
sample through it; it changes (or drops) the samples of the instruments the script names while their
faults are active. Random choices come from one seeded generator per scripted fault (the run's seed and
the fault's place in the script), so two runs with one seed inject identically.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hil_bridge.errors import ConfigError
from hil_bridge.faults.log import FaultLog
from hil_bridge.faults.script import FaultScript, FaultSpec
from hil_bridge.run.peer import Delivered
from sim_core.samples import (
    AltimeterSample,
    CtdSample,
    DvlSample,
    GpsSample,
    HeadingSample,
    ImuSample,
    PressureSample,
    UsblSample,
)

__all__ = ["MAIN_FIELD", "SAMPLE_CLASS", "SampleFaults", "fault_rng"]

NS = 1_000_000_000
_NAN4 = (math.nan,) * 4

SAMPLE_CLASS: Mapping[str, type] = {
    "gps": GpsSample, "compass": HeadingSample, "imu": ImuSample, "pressure": PressureSample, "ctd": CtdSample,
    "altimeter": AltimeterSample, "dvl": DvlSample, "usbl": UsblSample,
}
"""The sample class of each sensor kind (what ``bias`` and ``noise`` may change)."""

MAIN_FIELD: Mapping[type, str] = {
    GpsSample: "lat_deg", HeadingSample: "heading_true_deg", ImuSample: "heading_true_deg",
    PressureSample: "pressure_dbar", CtdSample: "temperature_c", AltimeterSample: "range_m",
    DvlSample: "altitude_m", UsblSample: "slant_range_m",
}
"""The field ``bias`` and ``noise`` change when the script names none."""


def fault_rng(seed: int, spec: FaultSpec) -> np.random.Generator:
    """The generator of one scripted fault: independent of every other fault and of the simulation's."""
    return np.random.default_rng([seed, 0xFA017, spec.index])


def float_fields(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls) if f.type in ("float", float)}


def check_field(spec: FaultSpec, sensor_kind: str, source: str) -> None:
    """A ``field`` parameter names a float field of the sensor's sample (one-line error otherwise)."""
    if "field" not in spec.params or not spec.text("field"):
        return
    cls = SAMPLE_CLASS.get(sensor_kind)
    if cls is None:
        return
    names = float_fields(cls)
    if spec.text("field") not in names:
        raise ConfigError(f"{source}: fault[{spec.index}].field: expected a number field of a {sensor_kind} sample "
                          f"({', '.join(sorted(names))}), got {spec.text('field')!r}")


class SampleFaults:
    """The sample hook of a run's scripted sample-level faults."""

    def __init__(self, script: FaultScript, log: FaultLog, *, seed: int, t0_ns: int = 0) -> None:
        self.script = script
        self.log = log
        self.t0_ns = t0_ns
        self.by_sensor: dict[str, list[FaultSpec]] = {}
        for f in script.faults:
            if f.level == "sample":
                self.by_sensor.setdefault(f.on, []).append(f)
        self.rng = {f.index: fault_rng(seed, f) for fs in self.by_sensor.values() for f in fs}
        self._stuck: dict[tuple[int, int], Any] = {}

    def __bool__(self) -> bool:
        return bool(self.by_sensor)

    def __call__(self, d: Delivered) -> Delivered | None:
        specs = self.by_sensor.get(d.sensor)
        if not specs:
            return d
        t_rel = d.t_ns - self.t0_ns
        t_s = t_rel / NS
        sample = d.sample
        for spec in specs:
            act = self.script.active(spec, t_s)
            if act is None:
                continue
            window, into_s = act
            new = self._apply(spec, window, into_s, sample)
            if new is sample:
                continue
            if new is None:
                self.log.record(t_rel, spec, window, "dropped")
                return None
            self.log.record(t_rel, spec, window, _describe(spec, sample, new))
            sample = new
        return d if sample is d.sample else d._replace(sample=sample)

    # ------------------------------------------------------------------ the faults
    def _apply(self, spec: FaultSpec, window: int, into_s: float, s: Any) -> Any:
        rng = self.rng[spec.index]
        name = spec.fault
        replace = dataclasses.replace
        if name == "dropout":
            return None if rng.random() < spec.number("prob") else s
        if name == "stuck":
            first = self._stuck.setdefault((spec.index, window), s)
            if first is s:
                return s
            keep = {k: getattr(s, k) for k in ("t_ns", "utc_ns", "ensemble") if hasattr(s, k)}
            return replace(first, **keep)
        if name in ("bias", "noise"):
            fld = spec.text("field") or MAIN_FIELD.get(type(s), "")
            v = getattr(s, fld, None)
            if not isinstance(v, float) or math.isnan(v):
                return s
            if name == "bias":
                delta = spec.number("step") + spec.number("drift_per_s") * into_s
            else:
                delta = float(rng.normal(0.0, spec.number("sigma")))
            return replace(s, **{fld: v + delta})
        if name == "gps_denial" and isinstance(s, GpsSample):
            if s.fix_quality == 0:
                return s
            return replace(s, lat_deg=math.nan, lon_deg=math.nan, fix_quality=0, num_sats=0, hdop=99.99, pdop=99.99,
                           vdop=99.99, sog_m_s=math.nan, cog_deg=math.nan, sat_ids=())
        if name == "gps_clock_jump" and isinstance(s, GpsSample):
            return replace(s, utc_ns=s.utc_ns + round(spec.number("jump_s") * NS))
        if name == "dvl_bottom_loss" and isinstance(s, DvlSample):
            if not s.bottom_valid:
                return s
            return replace(s, bottom_valid=False, beam_ranges_m=_NAN4, bt_vel_beam=_NAN4, bt_vel_instrument=_NAN4,
                           bt_vel_ship=_NAN4, bt_vel_earth=_NAN4, altitude_m=math.nan)
        if name == "dvl_false_bottom" and isinstance(s, DvlSample):
            r = spec.number("range_m")
            zero = (0.0, 0.0, 0.0, 0.0)
            vel = {k: getattr(s, k) if s.bottom_valid else zero
                   for k in ("bt_vel_beam", "bt_vel_instrument", "bt_vel_ship", "bt_vel_earth")}
            return replace(s, bottom_valid=True, beam_ranges_m=(r, r, r, r), altitude_m=r, **vel)
        if name == "altimeter_false_bottom" and isinstance(s, AltimeterSample):
            return replace(s, range_m=spec.number("range_m"), valid=True)
        if name == "altimeter_multipath" and isinstance(s, AltimeterSample):
            if not s.valid or math.isnan(s.range_m) or rng.random() >= spec.number("prob"):
                return s
            return replace(s, range_m=s.range_m * spec.number("factor"))
        if name == "usbl_outage" and isinstance(s, UsblSample):
            return s if not s.valid else replace(s, valid=False)
        if name == "pressure_offset" and isinstance(s, PressureSample):
            off = spec.number("offset_dbar")
            m_per_dbar = s.depth_m / s.pressure_dbar if s.pressure_dbar > 0.5 else 0.9926
            return replace(s, pressure_dbar=s.pressure_dbar + off, depth_m=s.depth_m + off * m_per_dbar)
        return s


def _describe(spec: FaultSpec, old: Any, new: Any) -> str:
    changed = [f.name for f in dataclasses.fields(old) if f.name not in ("t_ns", "utc_ns", "ensemble")
               and not _same(getattr(old, f.name), getattr(new, f.name))]
    if spec.fault == "gps_clock_jump":
        return f"utc {spec.number('jump_s'):+g} s"
    parts = []
    for k in changed[:3]:
        v = getattr(new, k)
        parts.append(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}")
    return " ".join(parts)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)
