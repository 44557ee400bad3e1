"""Rigs (``device_profiles/rigs/*.toml``): what one ``hil-bridge run`` connects to what.

A rig names the environment, the glider (vehicle profile, model, start), the instruments (each an
instrument profile on a transport URL, with optional sensor overrides), the surface vessel that
carries the USBL, and the flight computer (a flight-computer profile on a transport, and whether
the loopback flight computer is started for it, with its mission). Example (the default)::

    name = "loopback"
    mode = "max"                        # default time mode: realtime | speed | max | lockstep
    environment = "conception_bay"      # device_profiles/environments/<name>.toml, or a path
    seed = 1
    seabed_depth_m = 1000.0             # optional: a flat seabed where the environment names none

A flight computer whose link places the run itself (``link = "slocum"``: at its mission's position)
may go without ``environment`` (still water about the start, over ``seabed_depth_m`` or no seabed)
and without ``[vehicle].start``.

    [vehicle]
    profile = "slocum-hybrid"           # device_profiles/vehicles/<name>.toml
    model = "6dof"                      # or "kinematic"
    dt_s = 0.2                          # optional: the model's step (default the model's; divides the control period)
    start = { lat_deg = 47.5, lon_deg = -53.0, depth_m = 0.3, heading_deg = 45.0 }

    [[instrument]]
    name = "gps"                        # the stream's name in the summary
    profile = "ublox-m8n"               # device_profiles/instruments/<name>.toml
    port = "pty://ttyGPS"
    rate_hz = 1.0                       # optional: the instrument's output rate (default: the profile's)
    sensor = { acquisition_s = 30.0 }   # optional overrides of the profile's [sensor] table

    [vessel]                            # optional: the surface vessel (needed by a USBL instrument)
    start = { lat_deg = 47.502, lon_deg = -53.0 }
    station = true                      # hold station (or track = [[lat, lon], ...])

    [flight_computer]
    profile = "generic-line"            # device_profiles/flight_computers/<name>.toml
    port = "pty://ttyFC"
    loopback = true                     # start the loopback flight computer on these ports

    [mission]                           # the loopback flight computer's mission
    waypoints = [[47.505, -52.995], [47.505, -52.985]]
    dive_depth_m = 40.0

    [telemetry]                         # optional: what --zenoh / --foxglove say (the command line wins)
    zenoh = true                        # publish on zenoh without --zenoh (--no-zenoh turns it off)
    name = "glider1"                    # the <rig> of the keys hil/<rig>/... (default: name)
    state_rate_hz = 1.0                 # vehicle states per simulated second
    listen = "tcp/127.0.0.1:17447"      # connect = [...], mode = "peer" | "client", scout = false, cdr = true
    track = ["glider2/glider=2"]        # other bridges' vehicles the vessel's USBL tracks
    ros2_domain = 0                     # also as ROS 2 rmw_zenoh publishes (keys, attachment, liveliness)
    foxglove = 8765                     # the Foxglove live view's port (true: 8765); foxglove_host

    [replay]                            # optional: hil-bridge replay's topic-to-instrument map of a field bag
    map = { "/fix" = "gps", "/depth" = "pressure" }   # (a --map on the command line replaces it)

device_profiles/rigs/loopback-live.toml uses and comments both tables.

Every error is one line naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hil_bridge.durations import parse_duration as _parse_duration
from hil_bridge.errors import ConfigError, unknown_key_message
from hil_bridge.faults.script import FaultScript, parse_fault_tables
from hil_bridge.instruments import InstrumentProfile, load_instrument, sensor_config_class
from hil_bridge.links.profile import FlightComputerProfile, load_flight_computer
from hil_bridge.mission import Mission
from hil_bridge.paths import PROFILES_DIR, resolve_profile
from hil_bridge.timing import Mode

__all__ = ["FlightComputerSpec", "InstrumentSpec", "Rig", "Start", "TelemetrySpec", "VesselSpec", "load_rig",
           "places_itself", "shipped_rigs"]

_TOP = {"name", "description", "mode", "environment", "seed", "start_time", "duration", "vehicle", "instrument",
        "vessel", "flight_computer", "mission", "fault", "seabed_depth_m", "replay", "telemetry"}
_TELEMETRY = {"zenoh", "name", "state_rate_hz", "listen", "connect", "mode", "scout", "cdr", "track", "foxglove",
              "foxglove_host", "ros2_domain"}


@dataclass(frozen=True)
class Start:
    """Where a vehicle starts: geodetic position, depth (m, down), heading (deg true)."""

    lat_deg: float
    lon_deg: float
    depth_m: float = 0.0
    heading_deg: float = 0.0


@dataclass(frozen=True)
class InstrumentSpec:
    name: str
    profile: InstrumentProfile
    port: str
    sensor_overrides: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class VesselSpec:
    start: Start
    station: bool = True
    track: tuple[tuple[float, float], ...] = ()
    loop: bool = False


@dataclass(frozen=True)
class FlightComputerSpec:
    profile: FlightComputerProfile
    port: str
    loopback: bool


@dataclass(frozen=True)
class TelemetrySpec:
    """A rig's ``[telemetry]`` table: what ``--zenoh`` and ``--foxglove`` say on the command line, kept with
    the rig (the command line wins where it says something)."""

    zenoh: bool = False
    """Publish the run on zenoh (as ``--zenoh``)."""
    name: str | None = None
    """The ``<rig>`` of the keys ``hil/<rig>/...`` (default the rig's name; one per bridge process of a fleet)."""
    state_rate_hz: float = 1.0
    """Vehicle states per simulated second (Hz)."""
    listen: str | None = None
    """The endpoint the zenoh session listens on (None: ``tcp/127.0.0.1:17447``)."""
    connect: tuple[str, ...] = ()
    """Zenoh peers or routers to connect to."""
    mode: str = "peer"
    """The zenoh session's mode: ``peer`` or ``client`` (a client needs ``connect``: its router)."""
    scout: bool = False
    """Multicast scouting (off unless asked)."""
    cdr: bool = True
    """CDR copies of the JSON (ROS message types) beside it."""
    track: tuple[str, ...] = ()
    """Other bridges' vehicles this world holds (``RIG/VEHICLE[=ID]``, as ``--zenoh-track``)."""
    ros2_domain: int | None = None
    """Also publish as ROS 2 rmw_zenoh does, in this ROS domain (None: not; as ``--zenoh-ros2 DOMAIN``)."""
    foxglove_port: int | None = None
    """Serve the Foxglove live view on this TCP port (None: not served; as ``--foxglove PORT``)."""
    foxglove_host: str = "127.0.0.1"


@dataclass(frozen=True)
class Rig:
    """A validated rig."""

    source: str
    name: str
    description: str
    mode: Mode
    environment: Path | None
    """None only for a flight computer whose link places the run (:func:`places_itself`): still water
    about the start, over ``seabed_depth_m``."""
    seed: int
    start_time: datetime | None
    duration_s: float | None
    vehicle_profile: str
    vehicle_model: str
    vehicle_dt_s: float | None
    start: Start | None
    """None only for a flight computer whose link places the run (the mission's position); the run's
    builder fills it in (hil_bridge.run.build.placed)."""
    instruments: tuple[InstrumentSpec, ...]
    vessel: VesselSpec | None
    flight_computer: FlightComputerSpec | None
    mission: Mission | None
    faults: FaultScript = field(default_factory=FaultScript)
    """The rig's ``[[fault]]`` tables (hil_bridge/faults/script.py), checked against its ports."""
    seabed_depth_m: float | None = None
    """A flat seabed at this depth (m) where the environment names no seabed (or there is none)."""
    replay_map: Mapping[str, str] = field(default_factory=dict)
    """The ``[replay] map``: a bag's topic to the instrument that re-encodes it in a decoded replay
    (``hil-bridge replay --map`` replaces it)."""
    telemetry: TelemetrySpec = field(default_factory=TelemetrySpec)
    """The ``[telemetry]`` table (defaults: no zenoh, no Foxglove)."""

    def require_start(self, what: str) -> Start:
        """The start, or a one-line error for ``what`` needs one (a rig placed by its flight computer)."""
        if self.start is None:
            raise ConfigError(f"{self.source}: vehicle.start: {what} needs a start position in the rig")
        return self.start

    @property
    def has_external_hardware(self) -> bool:
        """Whether something outside this process tree is on the other end (real flight software)."""
        return self.flight_computer is None or not self.flight_computer.loopback


def places_itself(fc: FlightComputerSpec | None) -> bool:
    """Whether the flight computer's link module knows where the run is (it defines ``place(spec) -> Start``,
    e.g. the slocum link: its mission's position), so the rig may name no environment and no start."""
    if fc is None:
        return False
    from hil_bridge.run.registry import link_module

    try:
        return callable(getattr(link_module(fc.profile.link.value), "place", None))
    except ConfigError:
        return False


def shipped_rigs() -> list[Path]:
    return sorted((PROFILES_DIR / "rigs").glob("*.toml"))


def parse_duration(text: str | float, what: str = "duration") -> float:
    """``90``, ``90s``, ``10m``, ``2h``, ``1d``, ``1h30m`` as seconds; one-line error (:mod:`hil_bridge.durations`)."""
    return _parse_duration(text, what)


def parse_utc(text: str, what: str = "start time") -> datetime:
    """An ISO 8601 time with a UTC offset (``2024-06-01T12:00:00Z``)."""
    try:
        when = datetime.fromisoformat(str(text).replace("Z", "+00:00"))
    except ValueError:
        raise ConfigError(f"{what}: expected an ISO 8601 UTC time like 2024-06-01T12:00:00Z, got {text!r}") from None
    if when.tzinfo is None:
        raise ConfigError(f"{what}: expected a time with a UTC offset (end it with Z), got {text!r}")
    return when.astimezone(UTC)


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, fld: str, expected: str, got: object = None) -> ConfigError:
        msg = f"{self.source}: {fld}: expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        return ConfigError(msg)

    def unknown(self, d: Mapping[str, Any], allowed: set[str], prefix: str = "") -> None:
        """Refuse the first key of ``d`` not in ``allowed``, naming the nearest allowed one."""
        unknown = set(d) - allowed
        if unknown:
            key = sorted(unknown)[0]
            raise ConfigError(f"{self.source}: {prefix}{key}: {unknown_key_message(key, allowed)}")

    def table(self, d: Mapping[str, Any], key: str, allowed: set[str], *, required: bool = False,
              fld: str | None = None) -> dict[str, Any]:
        fld = fld or key
        v = d.get(key)
        if v is None:
            if required:
                raise self.fail(fld, "a table")
            return {}
        if not isinstance(v, dict):
            raise self.fail(fld, "a table", v)
        self.unknown(v, allowed, f"{fld}.")
        return v

    def flag(self, d: Mapping[str, Any], key: str, fld: str, default: bool) -> bool:
        v = d.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(fld, "true or false", v)
        return v

    def text(self, d: Mapping[str, Any], key: str, fld: str, default: str | None = None) -> str:
        v = d.get(key, default)
        if not isinstance(v, str) or not v:
            raise self.fail(fld, "a non-empty string", v)
        return v

    def number(self, d: Mapping[str, Any], key: str, fld: str, default: float | None = None, *,
               lo: float, hi: float, unit: str = "") -> float:
        """A number in [lo, hi] (``unit`` for the message); a missing one without a default is an error."""
        v = d.get(key, default)
        u = f" {unit}" if unit else ""
        if v is None:
            raise self.fail(fld, f"a number in [{lo:g}, {hi:g}]{u}", "missing")
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(fld, f"a number ({unit})" if unit else "a number", v)
        if not lo <= float(v) <= hi:
            raise self.fail(fld, f"a number in [{lo:g}, {hi:g}]{u}", v)
        return float(v)

    def latlon_list(self, v: object, fld: str) -> tuple[tuple[float, float], ...]:
        if not isinstance(v, list) or not v:
            raise self.fail(fld, "a list of [lat_deg, lon_deg] pairs", v)
        out = []
        for i, p in enumerate(v):
            ok = isinstance(p, list) and len(p) == 2 and all(isinstance(x, int | float) for x in p)
            if not ok or not (-90 <= p[0] <= 90 and -180 <= p[1] <= 360):
                raise self.fail(f"{fld}[{i}]", "[lat_deg, lon_deg]", p)
            out.append((float(p[0]), float(p[1])))
        return tuple(out)

    def start(self, d: Mapping[str, Any], fld: str) -> Start:
        s = self.table(d, "start", {"lat_deg", "lon_deg", "depth_m", "heading_deg"}, required=True,
                       fld=f"{fld}.start")
        return Start(
            self.number(s, "lat_deg", f"{fld}.start.lat_deg", lo=-90, hi=90, unit="deg"),
            self.number(s, "lon_deg", f"{fld}.start.lon_deg", lo=-180, hi=360, unit="deg"),
            self.number(s, "depth_m", f"{fld}.start.depth_m", 0.0, lo=0, hi=11000, unit="m"),
            self.number(s, "heading_deg", f"{fld}.start.heading_deg", 0.0, lo=-360, hi=360, unit="deg"),
        )


_MISSION_RANGES: dict[str, tuple[float, float, str]] = {
    # field: (lo, hi, unit) -- what a glider can do: depths within a deep glider's 1000 m rating,
    # actuator setpoints within any shipped vehicle's travel (the vehicle profile clamps further)
    "dive_depth_m": (1.0, 1000.0, "m"),
    "climb_depth_m": (0.0, 999.0, "m"),
    "min_altitude_m": (0.0, 500.0, "m"),
    "surface_depth_m": (0.0, 50.0, "m"),
    "waypoint_radius_m": (1.0, 100_000.0, "m"),
    "dive_pump_cc": (-2000.0, 0.0, "cc (negative: less buoyant)"),
    "climb_pump_cc": (0.0, 2000.0, "cc (positive: more buoyant)"),
    "surface_pump_cc": (0.0, 2000.0, "cc (positive: more buoyant)"),
    "dive_battery_m": (-0.5, 0.5, "m (+ forward)"),
    "climb_battery_m": (-0.5, 0.5, "m (+ forward)"),
    "thruster": (-1.0, 1.0, "(fraction of full scale)"),
    "assumed_attack_deg": (-20.0, 20.0, "deg"),
    "heading_gain": (0.0, 10.0, ""),
    "heading_rate_gain": (0.0, 10.0, ""),
    "rudder_limit_rad": (0.0, 1.5708, "rad"),
    "line_gain_per_m": (0.0, 1.0, "per m"),
    "gps_timeout_s": (10.0, 86400.0, "s"),
}
"""Physical ranges of the numeric [mission] fields (hil_bridge.loopback.controller.Mission)."""
_MISSION_COUNTS: dict[str, tuple[int, int]] = {"yos_per_surfacing": (1, 1000), "gps_fixes_per_surfacing": (1, 600)}


def _mission(c: _Checker, raw: Mapping[str, Any]) -> Mission | None:
    m = raw.get("mission")
    if m is None:
        return None
    if not isinstance(m, dict):
        raise c.fail("mission", "a table", m)
    names = {f.name: f for f in dataclasses.fields(Mission)}
    c.unknown(m, set(names), "mission.")
    kwargs: dict[str, Any] = {}
    for key, value in m.items():
        if key == "waypoints":
            kwargs[key] = c.latlon_list(value, "mission.waypoints")
        elif names[key].type in ("int",):
            lo_i, hi_i = _MISSION_COUNTS.get(key, (1, 1000))
            if isinstance(value, bool) or not isinstance(value, int):
                raise c.fail(f"mission.{key}", "a whole number", value)
            if not lo_i <= value <= hi_i:
                raise c.fail(f"mission.{key}", f"a whole number in [{lo_i}, {hi_i}]", value)
            kwargs[key] = value
        elif names[key].type in ("bool",):
            if not isinstance(value, bool):
                raise c.fail(f"mission.{key}", "true or false", value)
            kwargs[key] = value
        else:
            lo, hi, unit = _MISSION_RANGES[key]
            kwargs[key] = c.number(m, key, f"mission.{key}", lo=lo, hi=hi, unit=unit)
    if "waypoints" not in kwargs:
        raise c.fail("mission.waypoints", "a list of [lat_deg, lon_deg] pairs")
    mission = Mission(**kwargs)
    # the yo: surface < climb turn < dive turn (a dive turn above the climb turn never dives)
    if not mission.surface_depth_m < mission.climb_depth_m < mission.dive_depth_m:
        raise c.fail("mission.dive_depth_m", f"surface_depth_m ({mission.surface_depth_m:g} m) < climb_depth_m "
                     f"({mission.climb_depth_m:g} m) < dive_depth_m", mission.dive_depth_m)
    return mission


def _check_sensor_overrides(c: _Checker, prof: InstrumentProfile, overrides: Mapping[str, Any], fld: str) -> None:
    """The profile's [sensor] table with the rig's overrides, through the sensor model's own validation."""
    if not overrides:
        return
    from sim_core.errors import SimCoreError

    cls = sensor_config_class(prof.sensor_kind)
    if cls is None:
        return
    if dataclasses.is_dataclass(cls):
        c.unknown(overrides, {f.name for f in dataclasses.fields(cls)} - {"rate_hz"}, f"{fld}.")
    body = {k: v for k, v in {**prof.sensor, **overrides}.items() if k != "kind"}
    body["rate_hz"] = prof.rate_hz
    try:
        cls.from_dict(body, c.source)
    except (SimCoreError, ConfigError, ValueError, TypeError) as exc:
        raise ConfigError(str(exc).splitlines()[0].replace(f"{c.source}: sensor.", f"{c.source}: {fld}.", 1)) from None


def load_rig(name_or_path: str | Path) -> Rig:
    """Read and validate a rig by name (``device_profiles/rigs/<name>.toml``) or path."""
    path = resolve_profile(name_or_path, "rigs")
    source = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        known = ", ".join(p.stem for p in shipped_rigs())
        raise ConfigError(f"{source}: no such rig (shipped rigs: {known})") from None
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    c = _Checker(source)
    c.unknown(raw, _TOP)
    try:
        mode = Mode(raw.get("mode", "realtime"))
    except ValueError:
        raise c.fail("mode", f"one of {[m.value for m in Mode]}", raw.get("mode")) from None
    env: Path | None = None
    if "environment" in raw:
        env_name = c.text(raw, "environment", "environment")
        env = Path(env_name) if env_name.endswith(".toml") else PROFILES_DIR / "environments" / f"{env_name}.toml"
        if not env.is_absolute() and env_name.endswith(".toml"):
            env = path.parent / env
        if not env.is_file():
            raise c.fail("environment", "an environment profile name or .toml path that exists", env_name)
    seabed_depth = (c.number(raw, "seabed_depth_m", "seabed_depth_m", lo=1.0, hi=11000.0, unit="m")
                    if "seabed_depth_m" in raw else None)
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise c.fail("seed", "a non-negative integer", seed)
    start_time = parse_utc(raw["start_time"], f"{source}: start_time") if "start_time" in raw else None
    duration = parse_duration(raw["duration"], f"{source}: duration") if "duration" in raw else None

    veh = c.table(raw, "vehicle", {"profile", "model", "start", "dt_s"}, required=True)
    model = c.text(veh, "model", "vehicle.model", "6dof")
    if model not in ("6dof", "kinematic"):
        raise c.fail("vehicle.model", "6dof or kinematic", model)

    instruments: list[InstrumentSpec] = []
    rows = raw.get("instrument", [])
    if not isinstance(rows, list):
        raise c.fail("instrument", "a list of [[instrument]] tables", rows)
    for i, row in enumerate(rows):
        fld = f"instrument[{i}]"
        if not isinstance(row, dict):
            raise c.fail(fld, "a table", row)
        c.unknown(row, {"name", "profile", "port", "sensor", "rate_hz"}, f"{fld}.")
        name = c.text(row, "name", f"{fld}.name")
        if any(s.name == name for s in instruments):
            raise c.fail(f"{fld}.name", "a name no other instrument has", name)
        try:
            prof = load_instrument(c.text(row, "profile", f"{fld}.profile"))
        except ConfigError as exc:
            raise ConfigError(f"{source}: {fld}.profile: {exc}") from None
        if "rate_hz" in row:  # the rig configures the instrument's output rate, as on a real bench
            prof = dataclasses.replace(prof, rate_hz=c.number(row, "rate_hz", f"{fld}.rate_hz", lo=1e-3, hi=100.0,
                                                              unit="Hz"))
        overrides = row.get("sensor", {})
        if not isinstance(overrides, dict):
            raise c.fail(f"{fld}.sensor", "a table of sensor overrides", overrides)
        _check_sensor_overrides(c, prof, overrides, f"{fld}.sensor")
        instruments.append(InstrumentSpec(name, prof, c.text(row, "port", f"{fld}.port"), overrides))

    vessel = None
    if "vessel" in raw:
        v = c.table(raw, "vessel", {"start", "station", "track", "loop"})
        track = c.latlon_list(v["track"], "vessel.track") if "track" in v else ()
        vessel = VesselSpec(c.start(v, "vessel"), c.flag(v, "station", "vessel.station", not track), track,
                            c.flag(v, "loop", "vessel.loop", False))
    if any(s.profile.sensor_kind == "usbl" for s in instruments) and vessel is None:
        raise c.fail("vessel", "a [vessel] table: a USBL instrument needs the surface vessel that carries it")

    fc = None
    if "flight_computer" in raw:
        f = c.table(raw, "flight_computer", {"profile", "port", "loopback"})
        try:
            fc_prof = load_flight_computer(c.text(f, "profile", "flight_computer.profile"))
        except ConfigError as exc:
            raise ConfigError(f"{source}: flight_computer.profile: {exc}") from None
        loop = f.get("loopback", False)
        if not isinstance(loop, bool):
            raise c.fail("flight_computer.loopback", "true or false", loop)
        fc = FlightComputerSpec(fc_prof, c.text(f, "port", "flight_computer.port"), loop)
    mission = _mission(c, raw)
    placed = places_itself(fc)
    if env is None and not placed:
        raise c.fail("environment", "an environment profile name or .toml path (only a flight computer that "
                     "places the run, link = \"slocum\", may go without)")
    if "start" not in veh and not placed:
        raise c.fail("vehicle.start", "a table")
    if fc is not None and fc.loopback and mission is None:
        raise c.fail("mission", "a [mission] table for the loopback flight computer")
    if fc is not None and "dt_s" in veh:
        dt_ns = round(float(veh["dt_s"]) * 1e9)
        if fc.profile.control_period_ns % dt_ns:
            raise c.fail("vehicle.dt_s", f"a step that divides the control period of {fc.profile.control_period_s:g} s",
                         veh["dt_s"])

    return Rig(
        source=source,
        name=c.text(raw, "name", "name", path.stem),
        description=str(raw.get("description", "")),
        mode=mode,
        environment=env,
        seed=seed,
        start_time=start_time,
        duration_s=duration,
        vehicle_profile=c.text(veh, "profile", "vehicle.profile"),
        vehicle_model=model,
        vehicle_dt_s=c.number(veh, "dt_s", "vehicle.dt_s", lo=1e-4, hi=10.0) if "dt_s" in veh else None,
        start=c.start(veh, "vehicle") if "start" in veh else None,
        instruments=tuple(instruments),
        vessel=vessel,
        flight_computer=fc,
        mission=mission,
        faults=_faults(raw, source, instruments, fc),
        seabed_depth_m=seabed_depth,
        replay_map=_replay(c, raw, instruments),
        telemetry=_telemetry(c, raw),
    )


def _replay(c: _Checker, raw: Mapping[str, Any], instruments: list[InstrumentSpec]) -> dict[str, str]:
    """``[replay] map = { "/fix" = "gps", ... }``: every instrument named must be one of the rig's."""
    t = c.table(raw, "replay", {"map"})
    m = t.get("map", {})
    if not isinstance(m, dict):
        raise c.fail("replay.map", 'a table of topic = "instrument" (e.g. { "/fix" = "gps" })', m)
    names = [s.name for s in instruments]
    out: dict[str, str] = {}
    for topic, inst in m.items():
        if not isinstance(inst, str) or not inst:
            raise c.fail(f"replay.map.{topic}", "an instrument name", inst)
        if not topic.startswith("/"):
            raise c.fail(f"replay.map.{topic}", "a topic starting with /", topic)
        if inst not in names:
            raise ConfigError(f"{c.source}: replay.map.{topic}: the rig has no instrument {inst!r} "
                              f"(it has: {', '.join(names) or 'none'})")
        out[topic] = inst
    return out


def _domain(c: _Checker, t: Mapping[str, Any]) -> int | None:
    v = t.get("ros2_domain")
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 232:
        raise c.fail("telemetry.ros2_domain", "a ROS domain id, a whole number in [0, 232]", v)
    return v


def _telemetry(c: _Checker, raw: Mapping[str, Any]) -> TelemetrySpec:
    t = c.table(raw, "telemetry", _TELEMETRY)
    if not t:
        return TelemetrySpec()

    def texts(key: str) -> tuple[str, ...]:
        v = t.get(key, [])
        if isinstance(v, str):
            v = [v]
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise c.fail(f"telemetry.{key}", "a list of non-empty strings", v)
        return tuple(v)

    name = c.text(t, "name", "telemetry.name") if "name" in t else None
    if name is not None and any(ch in name for ch in "/*$#?"):
        raise c.fail("telemetry.name", "one key chunk (no / * $ # ?)", name)
    mode = c.text(t, "mode", "telemetry.mode", "peer")
    if mode not in ("peer", "client"):
        raise c.fail("telemetry.mode", "peer or client", mode)
    connect = texts("connect")
    if mode == "client" and not connect:
        raise c.fail("telemetry.connect", "the router a client connects to (mode = \"client\")", [])
    fox = t.get("foxglove", False)
    if fox is True:
        port: int | None = 8765
    elif fox is False:
        port = None
    elif isinstance(fox, int) and 0 <= fox <= 65535:
        port = fox
    else:
        raise c.fail("telemetry.foxglove", "true, false or a TCP port", fox)
    return TelemetrySpec(
        zenoh=c.flag(t, "zenoh", "telemetry.zenoh", False), name=name,
        state_rate_hz=c.number(t, "state_rate_hz", "telemetry.state_rate_hz", 1.0, lo=1e-3, hi=1000.0, unit="Hz"),
        listen=c.text(t, "listen", "telemetry.listen") if "listen" in t else None, connect=connect, mode=mode,
        scout=c.flag(t, "scout", "telemetry.scout", False), cdr=c.flag(t, "cdr", "telemetry.cdr", True),
        track=texts("track"), foxglove_port=port, ros2_domain=_domain(c, t),
        foxglove_host=c.text(t, "foxglove_host", "telemetry.foxglove_host", "127.0.0.1"))


def _faults(raw: Mapping[str, Any], source: str, instruments: list[InstrumentSpec],
            fc: FlightComputerSpec | None) -> FaultScript:
    if "fault" not in raw:
        return FaultScript()
    script = FaultScript(parse_fault_tables(raw["fault"], source), 0.0, source)
    ports = {s.name: (s.profile.sensor_kind, "can" if s.profile.is_can else "bytes") for s in instruments}
    if fc is not None:
        ports["flight_computer"] = ("flight_computer", "can" if str(fc.profile.link) == "can" else "bytes")
    script.check_targets(ports)
    return script
