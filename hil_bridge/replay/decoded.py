"""Decoded replay: the sensor topics of any ROS 1 or ROS 2 bag, as samples the rig's instruments re-encode.

A field bag's ``sensor_msgs/NavSatFix`` becomes a :class:`~sim_core.samples.GpsSample` that the rig's
GPS profile turns into u-blox NMEA on ``ttyGPS``. Which topic feeds which instrument is a map
(``--map /fix=gps``, or the rig's; our own recordings map themselves: ``/<vehicle>/<sensor>/<kind>``
goes to the instrument named ``<sensor>``). Conversions (message type to the sample class the
instrument's codec needs; the inverse of :mod:`hil_bridge.record.msgs`):

=============================================  ==============================================
``sensor_msgs/NavSatFix``                      GpsSample (altitude taken as MSL, geoid 0)
``sensor_msgs/FluidPressure`` (absolute Pa)    PressureSample (depth by TEOS-10 at the rig's
                                               latitude), CtdSample (with the last Temperature)
``sensor_msgs/Range``                          AltimeterSample (inf/nan: no return)
``sensor_msgs/Imu`` (REP 103)                  ImuSample, HeadingSample
``marine_acoustic_msgs/Dvl``                   DvlSample (ship and earth frames from the last
                                               Imu heading, 0 without one)
``hil_bridge_msgs/UsblFix``                    UsblSample
``hil_bridge_msgs/Heading``                    HeadingSample
=============================================  ==============================================

:class:`BagSampleSource` is the :class:`~hil_bridge.run.source.SampleSource` the run loop advances
in place of the world: samples at their bag time since the bag's first message; the state it
reports is the bag's ``/<vehicle>/truth/odom`` where there is one (our recordings), else the last
depth. Unknown types are skipped and counted; a topic mapped to an instrument the rig lacks, or whose
type cannot feed it, is one :class:`~hil_bridge.errors.ConfigError` line.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.errors import ConfigError
from hil_bridge.replay.bagread import open_bag
from hil_bridge.run.peer import CycleState
from hil_bridge.run.source import SampleSource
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
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["CONVERTIBLE", "BagSampleSource", "Route", "auto_map", "parse_map"]

ATM_DBAR = 10.1325

CONVERTIBLE: Mapping[str, tuple[type, ...]] = {
    "sensor_msgs/msg/NavSatFix": (GpsSample,),
    "sensor_msgs/msg/FluidPressure": (PressureSample, CtdSample),
    "sensor_msgs/msg/Range": (AltimeterSample,),
    "sensor_msgs/msg/Imu": (ImuSample, HeadingSample),
    "marine_acoustic_msgs/msg/Dvl": (DvlSample,),
    "hil_bridge_msgs/msg/UsblFix": (UsblSample,),
    "hil_bridge_msgs/msg/Heading": (HeadingSample,),
}
"""Message type to the sample classes it can become."""


@dataclass(frozen=True)
class Route:
    """One mapped topic: to which vehicle's which instrument, as which sample class."""

    topic: str
    vehicle: str
    instrument: str
    sample_type: type


def parse_map(items: list[str]) -> dict[str, str]:
    """``TOPIC=INSTRUMENT`` pairs of the command line."""
    out: dict[str, str] = {}
    for it in items:
        topic, sep, inst = it.partition("=")
        if not sep or not topic or not inst:
            raise ConfigError(f"--map {it!r}: expected TOPIC=INSTRUMENT, e.g. /fix=gps")
        out[topic] = inst
    return out


def auto_map(topics: Mapping[str, tuple[str, int]], instruments: Mapping[str, type]) -> dict[str, str]:
    """Our recordings' topics ``/<vehicle>/<sensor>/<kind>`` to the instrument ``<sensor>`` where the rig has it."""
    out: dict[str, str] = {}
    for topic, (msgtype, _) in topics.items():
        parts = topic.strip("/").split("/")
        if len(parts) == 3 and parts[1] in instruments and instruments[parts[1]] in CONVERTIBLE.get(msgtype, ()):
            out[topic] = parts[1]
    return out


def _stamp(msg: Any, fallback: int) -> int:
    h = getattr(msg, "header", None)
    if h is None:
        return fallback
    ns = int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)
    return ns if ns > 0 else fallback


def _rpy_ned(q: Any) -> tuple[float, float, float]:
    """NED roll, pitch (nose-up), yaw (true) from a FLU-in-ENU quaternion (REP 103)."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch_enu = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw_enu = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, -pitch_enu, (math.pi / 2 - yaw_enu) % (2 * math.pi)


@dataclass
class _Conv:
    lat_deg: float
    heading_deg: float = 0.0
    temperature_c: float = math.nan
    ensemble: int = 0

    def depth(self, p_dbar: float) -> float:
        import gsw

        return float(-gsw.z_from_p(p_dbar, self.lat_deg))

    def convert(self, msgtype: str, m: Any, want: type, t: int, utc: int) -> Any:
        if msgtype == "sensor_msgs/msg/Temperature":
            self.temperature_c = float(m.temperature)
            return None
        if msgtype == "sensor_msgs/msg/NavSatFix":
            valid = int(m.status.status) >= 0
            sig = [math.sqrt(v) if v > 0 else math.nan for v in (m.position_covariance[4], m.position_covariance[0],
                                                                  m.position_covariance[8])]
            if valid:
                self.lat_deg = float(m.latitude)
            return GpsSample(t, utc, float(m.latitude), float(m.longitude), alt_msl_m=float(m.altitude),
                             fix_quality=(2 if int(m.status.status) == 2 else 1) if valid else 0,
                             sigma_lat_m=sig[0], sigma_lon_m=sig[1], sigma_alt_m=sig[2])
        if msgtype == "sensor_msgs/msg/FluidPressure":
            p = float(m.fluid_pressure) / 1e4 - ATM_DBAR
            if want is CtdSample:
                return CtdSample(t, math.nan, self.temperature_c, p)
            return PressureSample(t, p, self.depth(p), temperature_c=self.temperature_c)
        if msgtype == "sensor_msgs/msg/Range":
            r = float(m.range)
            ok = math.isfinite(r) and float(m.min_range) <= r <= float(m.max_range)
            return AltimeterSample(t, r if ok else math.nan, ok)
        if msgtype == "sensor_msgs/msg/Imu":
            roll, pitch, yaw = _rpy_ned(m.orientation)
            hdg = math.degrees(yaw)
            self.heading_deg = hdg
            if want is HeadingSample:
                return HeadingSample(t, hdg, hdg)
            av, la = m.angular_velocity, m.linear_acceleration
            return ImuSample(t, math.degrees(roll), math.degrees(pitch), hdg, hdg,
                             (float(av.x), -float(av.y), -float(av.z)), (float(la.x), -float(la.y), -float(la.z)))
        if msgtype == "hil_bridge_msgs/msg/Heading":
            self.heading_deg = float(m.heading_true_deg)
            return HeadingSample(t, float(m.heading_true_deg), float(m.heading_mag_deg), float(m.deviation_deg),
                                 float(m.variation_deg))
        if msgtype == "marine_acoustic_msgs/msg/Dvl":
            return self._dvl(m, t, utc)
        if msgtype == "hil_bridge_msgs/msg/UsblFix":
            rn, rx = m.relative_ned, m.relative_xyz
            return UsblSample(t, utc, int(m.target_id), bool(m.valid), float(m.slant_range_m), float(m.bearing_deg),
                              float(m.elevation_deg), (float(rn.x), float(rn.y), float(rn.z)),
                              (float(rx.x), float(rx.y), float(rx.z)), float(m.latitude), float(m.longitude),
                              float(m.depth_m), float(m.accuracy_m), float(m.vessel_latitude),
                              float(m.vessel_longitude), float(m.vessel_heading_deg), float(m.propagation_time_s),
                              float(m.rssi_db))
        return None

    def _dvl(self, m: Any, t: int, utc: int) -> DvlSample:
        fwd, stbd, down = float(m.velocity.x), float(m.velocity.y), float(m.velocity.z)
        ship = (stbd, fwd, -down, 0.0)
        h = math.radians(self.heading_deg)
        east = fwd * math.sin(h) + stbd * math.cos(h)
        north = fwd * math.cos(h) - stbd * math.sin(h)
        earth = (east, north, -down, 0.0)
        ranges = tuple(float(r) if r > 0 else math.nan for r in m.range)
        bottom = int(m.velocity_mode) == 1
        self.ensemble += 1
        cov = tuple(float(c) for c in m.velocity_covar) if float(m.velocity_covar[0]) >= 0 else ()
        base: dict[str, Any] = {
            "beam_ranges_m": ranges if len(ranges) == 4 else (math.nan,) * 4, "heading_deg": self.heading_deg,
            "sound_speed_m_s": float(m.sound_speed) or 1500.0, "altitude_m": float(m.altitude), "covariance": cov,
            "temperature_c": self.temperature_c}
        if bottom:
            beam = tuple(float(v) for v in m.beam_velocity) if m.beam_velocities_valid else (math.nan,) * 4
            return DvlSample(t, utc, self.ensemble, True, bt_vel_beam=beam,  # type: ignore[arg-type]
                             bt_vel_instrument=ship, bt_vel_ship=ship, bt_vel_earth=earth, **base)
        return DvlSample(t, utc, self.ensemble, False, water_valid=True, wt_vel_instrument=ship, wt_vel_ship=ship,
                         wt_vel_earth=earth, **base)


@dataclass
class _Step:
    t_start_ns: int
    t_end_ns: int
    items: list[tuple[int, str, str, Any]]

    def samples(self) -> Iterator[tuple[int, str, str, Any]]:
        return iter(self.items)


@dataclass
class BagSampleSource:
    """A bag as the run's :class:`~hil_bridge.run.source.SampleSource` (see the module docstring).

    ``instruments``: the rig's instrument name to (vehicle, the sample class its codec needs);
    ``mapping``: topic to instrument (empty: :func:`auto_map`); ``labels``: where a topic's mapping comes from,
    for the error messages (default ``--map``; a rig's ``[replay]`` map says its file).
    """

    path: Path
    instruments: Mapping[str, tuple[str, type]]
    mapping: Mapping[str, str] = field(default_factory=dict)
    lat_deg: float = 45.0
    controlled: str = "glider"
    t0_ns: int = 0
    routes: list[Route] = field(default_factory=list)
    unknown: Counter[str] = field(default_factory=Counter)
    stopped: str | None = None
    labels: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._t = self.t0_ns
        self._i = 0
        self._items: list[tuple[int, str, str, Any]] = []
        self._truth: list[tuple[int, Any]] = []
        self._depth = 0.0
        self._load()

    def _load(self) -> None:
        with open_bag(self.path) as bag:
            topics = bag.topics()
            want = {k: v[1] for k, v in self.instruments.items()}
            mapping = dict(self.mapping) or auto_map(topics, want)
            for topic, inst in mapping.items():
                where = f"{self.labels.get(topic, '--map')} {topic}={inst}"
                if inst not in self.instruments:
                    raise ConfigError(f"{where}: the rig has no instrument {inst!r} "
                                      f"(it has: {', '.join(sorted(self.instruments)) or 'none'})")
                if topic not in topics:
                    raise ConfigError(f"{where}: the bag has no topic {topic!r}")
                msgtype = topics[topic][0]
                vehicle, st = self.instruments[inst]
                if st not in CONVERTIBLE.get(msgtype, ()):
                    raise ConfigError(f"{where}: a {msgtype} cannot feed {inst} (it needs {st.__name__})")
                self.routes.append(Route(topic, vehicle, inst, st))
            if not self.routes:
                raise ConfigError(f"{self.path}: no topic maps to an instrument of the rig (give --map TOPIC=NAME)")
            by_topic = {r.topic: r for r in self.routes}
            temps = {t for t, (mt, _) in topics.items() if mt == "sensor_msgs/msg/Temperature"}
            truth = f"/{self.controlled}/truth/odom"
            for topic, (mt, n) in topics.items():
                if topic not in by_topic and topic not in temps and topic != truth:
                    self.unknown[mt] += n
            conv = _Conv(self.lat_deg)
            first: int | None = None
            for m in bag.messages({*by_topic, *temps, truth}):
                if first is None:
                    first = m.t_ns
                t = self.t0_ns + m.t_ns - first
                if m.topic == truth:
                    self._truth.append((t, m.msg))
                    continue
                r = by_topic.get(m.topic)
                s = conv.convert(m.msgtype, m.msg, r.sample_type if r else type(None), t, _stamp(m.msg, m.t_ns))
                if s is not None and r is not None:
                    self._items.append((t, r.vehicle, r.instrument, s))
            self.stopped = bag.stopped
            for mt, n in bag.undecodable.items():
                self.unknown[mt] += n

    # ------------------------------------------------------------------ SampleSource
    @property
    def t_ns(self) -> int:
        return self._t

    @property
    def end_ns(self) -> int:
        return self._items[-1][0] if self._items else self.t0_ns

    @property
    def finished(self) -> bool:
        return self._i >= len(self._items)

    def advance(self, duration_ns: int) -> _Step:
        start, end = self._t, self._t + duration_ns
        out = []
        items = self._items
        while self._i < len(items) and items[self._i][0] < end:
            out.append(items[self._i])
            s = items[self._i][3]
            if isinstance(s, PressureSample):
                self._depth = s.depth_m
            self._i += 1
        self._t = end
        return _Step(start, end, out)

    def apply(self, setpoints: ActuatorSetpoints) -> None:
        """A recording cannot follow setpoints: ignored."""

    def state(self, setpoints: ActuatorSetpoints) -> CycleState:
        eta = np.zeros(6)
        nu = np.zeros(6)
        eta[2] = self._depth
        k = None
        for j in range(len(self._truth) - 1, -1, -1):
            if self._truth[j][0] <= self._t:
                k = j
                break
        if k is not None:
            o = self._truth[k][1]
            p, q = o.pose.pose.position, o.pose.pose.orientation
            roll, pitch, yaw = _rpy_ned(q)
            eta[:] = (p.y, p.x, -p.z, roll, pitch, yaw)
            tw = o.twist.twist
            nu[:] = (tw.linear.x, -tw.linear.y, -tw.linear.z, tw.angular.x, -tw.angular.y, -tw.angular.z)
        return CycleState(self._t, self.controlled, eta, nu, np.zeros(5), setpoints)

    def summary(self) -> dict[str, Any]:
        return {"replay": {"source": str(self.path), "samples": len(self._items), "delivered": self._i,
                           "routes": {r.topic: r.instrument for r in self.routes},
                           "unknown_types": dict(self.unknown), "stopped": self.stopped}}


def rig_instruments(rig: Any) -> dict[str, tuple[str, type]]:
    """A rig's instruments as :class:`BagSampleSource` wants them: name to (vehicle, sample class).
    The USBL is on the vessel (``ship``); every other instrument on the glider."""
    from hil_bridge.instruments.stream import InstrumentStream

    out: dict[str, tuple[str, type]] = {}
    for spec in rig.instruments:
        types = sorted(InstrumentStream(spec.profile).sample_types, key=lambda t: t.__name__)
        if types:
            out[spec.name] = ("ship" if spec.profile.sensor_kind == "usbl" else "glider", types[0])
    return out


def _is_a_sample_source(s: BagSampleSource) -> SampleSource:
    """mypy checks here that a bag is a :class:`~hil_bridge.run.source.SampleSource` the loop can advance."""
    return s
