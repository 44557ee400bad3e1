"""Flight-computer profiles (``device_profiles/flight_computers/*.toml``), validated into typed objects.

A profile says how the flight computer talks (``link``: ``line`` or ``can``), how each actuator
setpoint is made from a link field (``setpoint = value * scale + offset``, then limited to
``[min, max]`` in setpoint units), what happens to out-of-range values (``clamp`` or ``reject``),
how often it commands (``control_period_s``, the lockstep cycle) and the watchdog (``timeout_s`` of
simulation time without a valid command, then the ``failsafe``: ``hold`` keeps the last setpoints,
``surface`` pumps full up and stops the thruster). Every error is one line naming the file and
the field.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from dataclasses import field as dc_field
from enum import StrEnum
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.links.line_protocol import ACT_FIELDS
from hil_bridge.paths import resolve_profile

__all__ = [
    "SETPOINT_FIELDS",
    "CanSettings",
    "Failsafe",
    "FieldMap",
    "FlightComputerProfile",
    "LinkKind",
    "OutOfRange",
    "load_flight_computer",
]

SETPOINT_FIELDS = ("pump_cc", "battery_m", "rudder_rad", "thruster")
"""The fields of :class:`sim_core.vehicles.base.ActuatorSetpoints` a profile maps."""
LINK_FIELDS = tuple(f.name for f in ACT_FIELDS)


class LinkKind(StrEnum):
    LINE = "line"
    CAN = "can"
    PX4 = "px4"                       # MAVLink HIL (hil_bridge/links/px4.py): fields control0..control15
    ARDUPILOT_JSON = "ardupilot_json"  # ArduPilot's JSON physics (hil_bridge/links/ardupilot_json.py)
    ZENOH = "zenoh"  # commands over zenoh (hil_bridge/telemetry/zenoh_link.py)
    SLOCUM = "slocum"  # the in-process Slocum flight computer (hil_bridge/slocum/peer.py), its [slocum] table
    LOOPBACK_INPROCESS = "loopback-inprocess"  # the loopback controller in-process (hil_bridge/loopback/inprocess.py)


LINK_SETTINGS = {LinkKind.PX4: "px4", LinkKind.ARDUPILOT_JSON: "ardupilot", LinkKind.SLOCUM: "slocum"}
"""The table of link-specific settings a kind reads (validated by its link module, kept raw here)."""


def link_fields(link: LinkKind, settings: dict[str, Any]) -> tuple[str, ...]:
    """The link fields a profile of kind ``link`` may map (the autopilot links name channels or axes)."""
    if link is LinkKind.PX4:
        return tuple(f"control{i}" for i in range(16))
    if link is LinkKind.ARDUPILOT_JSON:
        axes = settings.get("axes", {})
        return (*(f"servo{i}" for i in range(1, 33)), *(axes if isinstance(axes, dict) else ()))
    return LINK_FIELDS


class Failsafe(StrEnum):
    HOLD = "hold"
    SURFACE = "surface"


class OutOfRange(StrEnum):
    CLAMP = "clamp"
    REJECT = "reject"


@dataclass(frozen=True, slots=True)
class FieldMap:
    """How one setpoint is made from one link field; ``min``/``max`` in setpoint units."""

    setpoint: str
    field: str
    scale: float
    offset: float
    min: float
    max: float

    def to_setpoint(self, value: float) -> float:
        return value * self.scale + self.offset

    def to_link(self, setpoint: float) -> float:
        """The inverse (for the loopback flight computer's encoder)."""
        return (setpoint - self.offset) / self.scale


@dataclass(frozen=True, slots=True)
class CanSettings:
    """The CAN link: the DBC file and the names of its command and time messages."""

    dbc: Path
    command: str
    time: str


@dataclass(frozen=True, slots=True)
class FlightComputerProfile:
    name: str
    source: str
    link: LinkKind
    control_period_s: float
    lockstep: bool
    out_of_range: OutOfRange
    watchdog_timeout_s: float
    failsafe: Failsafe
    mapping: tuple[FieldMap, ...]
    can: CanSettings | None
    settings: Mapping[str, Any] = dc_field(default_factory=dict)
    """The link kind's own table (``[px4]``, ``[ardupilot]``, ``[slocum]``), checked by its link module."""

    def field_map(self, setpoint: str) -> FieldMap:
        for m in self.mapping:
            if m.setpoint == setpoint:
                return m
        raise KeyError(setpoint)

    @property
    def control_period_ns(self) -> int:
        return round(self.control_period_s * 1e9)

    @property
    def watchdog_timeout_ns(self) -> int:
        return round(self.watchdog_timeout_s * 1e9)


def _err(src: str, field: str, expected: str, got: object = None) -> ConfigError:
    msg = f"{src}: {field}: expected {expected}"
    if got is not None:
        msg += f", got {got!r}"
    return ConfigError(msg)


def _table(d: dict[str, Any], key: str, src: str, prefix: str = "") -> dict[str, Any]:
    v = d.get(key)
    if not isinstance(v, dict):
        raise _err(src, prefix + key, "a table", v)
    return v


def _number(d: dict[str, Any], key: str, src: str, prefix: str, *, default: float | None = None,
            positive: bool = False) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(src, prefix + key, "a finite number", v)
    if positive and not v > 0:
        raise _err(src, prefix + key, "a positive number", v)
    return float(v)


def _choice(d: dict[str, Any], key: str, src: str, prefix: str, enum: type[StrEnum], *,
            default: str | None = None) -> Any:
    v = d.get(key, default)
    try:
        if not isinstance(v, str):
            raise ValueError(v)
        return enum(v)
    except ValueError:
        raise _err(src, prefix + key, " or ".join(repr(e.value) for e in enum), v) from None


def _check_keys(d: dict[str, Any], allowed: set[str], src: str, prefix: str) -> None:
    for k in d:
        if k not in allowed:
            raise _err(src, prefix + k, "no such field (one of " + ", ".join(sorted(allowed)) + ")", None)


def load_flight_computer(name_or_path: str | Path) -> FlightComputerProfile:
    """Load and validate a flight-computer profile by name or path. Raises :class:`ConfigError` (one line)."""
    path = resolve_profile(name_or_path, "flight_computers")
    src = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{src}: no such flight-computer profile") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{src}: {exc}".replace("\n", " ")) from exc
    return parse_flight_computer(raw, src, path.parent)


def parse_flight_computer(raw: dict[str, Any], src: str, base_dir: Path) -> FlightComputerProfile:
    """Validate an already-parsed profile table (``src`` names it in errors; ``base_dir`` resolves the DBC)."""
    _check_keys(raw, {"name", "description", "link", "control_period_s", "lockstep", "out_of_range",
                      "watchdog", "mapping", "can", *LINK_SETTINGS.values()}, src, "")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise _err(src, "name", "a non-empty string", name)
    link = _choice(raw, "link", src, "", LinkKind)
    period = _number(raw, "control_period_s", src, "", positive=True)
    lockstep = raw.get("lockstep", False)
    if not isinstance(lockstep, bool):
        raise _err(src, "lockstep", "true or false", lockstep)
    oor = _choice(raw, "out_of_range", src, "", OutOfRange, default="clamp")

    wd = _table(raw, "watchdog", src)
    _check_keys(wd, {"timeout_s", "failsafe"}, src, "watchdog.")
    timeout = _number(wd, "timeout_s", src, "watchdog.", positive=True)
    failsafe = _choice(wd, "failsafe", src, "watchdog.", Failsafe)

    settings_key = LINK_SETTINGS.get(link)
    for key in LINK_SETTINGS.values():
        if key in raw and key != settings_key:
            raise _err(src, key, f"no [{key}] table for a {link.value!r} link", None)
    settings = raw.get(settings_key, {}) if settings_key else {}
    if not isinstance(settings, dict):
        raise _err(src, str(settings_key), "a table", settings)
    fields = link_fields(link, settings)

    mp = _table(raw, "mapping", src)
    maps: list[FieldMap] = []
    for sp in SETPOINT_FIELDS:
        pre = f"mapping.{sp}."
        m = mp.get(sp)
        if not isinstance(m, dict):
            raise _err(src, f"mapping.{sp}", "a table (every actuator setpoint must be mapped)", m)
        _check_keys(m, {"field", "scale", "offset", "min", "max"}, src, pre)
        fld = m.get("field")
        if fld not in fields:
            raise _err(src, pre + "field", "one of " + ", ".join(fields), fld)
        scale = _number(m, "scale", src, pre)
        if scale == 0:
            raise _err(src, pre + "scale", "a non-zero number", scale)
        lo, hi = _number(m, "min", src, pre), _number(m, "max", src, pre)
        if not lo < hi:
            raise _err(src, pre + "max", f"more than min ({lo})", hi)
        maps.append(FieldMap(sp, str(fld), scale, _number(m, "offset", src, pre, default=0.0), lo, hi))
    for k in mp:
        if k not in SETPOINT_FIELDS:
            raise _err(src, f"mapping.{k}", "one of " + ", ".join(SETPOINT_FIELDS), None)
    if len({m.field for m in maps}) != len(maps):
        raise _err(src, "mapping", "each link field used by one setpoint only", None)
    fs_pump = next(m for m in maps if m.setpoint == "pump_cc")
    if failsafe is Failsafe.SURFACE and not fs_pump.max > 0:
        raise _err(src, "mapping.pump_cc.max", "a positive volume for the surface failsafe", fs_pump.max)

    can: CanSettings | None = None
    if link is LinkKind.CAN or "can" in raw:
        c = _table(raw, "can", src)
        _check_keys(c, {"dbc", "command", "time"}, src, "can.")
        vals: dict[str, str] = {}
        for k in ("dbc", "command", "time"):
            v = c.get(k)
            if not isinstance(v, str) or not v:
                raise _err(src, "can." + k, "a non-empty string", v)
            vals[k] = v
        dbc = Path(vals["dbc"])
        dbc = dbc if dbc.is_absolute() else base_dir / dbc
        if not dbc.is_file():
            raise _err(src, "can.dbc", "an existing DBC file", str(dbc))
        can = CanSettings(dbc, vals["command"], vals["time"])
    return FlightComputerProfile(name, src, link, period, lockstep, oor, timeout, failsafe, tuple(maps), can,
                                 settings)
