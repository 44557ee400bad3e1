"""Fault scripts: a timeline of "at t, for d, on instrument X: fault F with parameters".

The same tables come from a fault script file (``hil-bridge run --faults FILE.toml``) and from a rig's
``[[fault]]`` tables::

    repeat = "6h"              # optional (script file only): the whole timeline starts again every 6 h

    [[fault]]
    at = "10m"                 # simulation time after the run's start (a duration, or seconds)
    for = "2m"                 # how long it lasts
    on = "gps"                 # the instrument (or port) name in the rig
    fault = "gps_denial"       # see `hil-bridge faults list`

    [[fault]]
    at = "20m"
    for = "30s"
    on = "dvl"
    fault = "bit_flips"
    rate = 1e-3                # the fault's parameters, by name

Every error is one line naming the file, the table and the field (the nearest valid name for a
misspelling).
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.durations import parse_duration
from hil_bridge.errors import ConfigError, unknown_key_message
from hil_bridge.faults.catalog import FAULTS, FaultKind

__all__ = ["FaultScript", "FaultSpec", "load_fault_script", "parse_fault_tables"]

NS = 1_000_000_000
_KEYS = {"at", "for", "on", "fault"}


@dataclass(frozen=True)
class FaultSpec:
    """One scripted fault: active on ``on`` from ``at_s`` for ``for_s`` seconds of simulation time
    (counted from the run's start), with its parameters (defaults filled in)."""

    at_s: float
    for_s: float
    on: str
    fault: str
    params: Mapping[str, float | str] = field(default_factory=dict)
    index: int = 0
    """Its place in the script: with the run's seed, it seeds the fault's random numbers."""

    @property
    def kind(self) -> FaultKind:
        return FAULTS[self.fault]

    @property
    def level(self) -> str:
        return self.kind.level

    def number(self, name: str) -> float:
        v = self.params[name]
        assert isinstance(v, int | float)
        return float(v)

    def text(self, name: str) -> str:
        return str(self.params[name])

    @property
    def label(self) -> str:
        return f"{self.fault}@{self.on}"


@dataclass(frozen=True)
class FaultScript:
    """A validated timeline; ``repeat_s`` > 0 repeats it (a soak's fault cycle)."""

    faults: tuple[FaultSpec, ...] = ()
    repeat_s: float = 0.0
    source: str = ""

    def __bool__(self) -> bool:
        return bool(self.faults)

    def windows(self, spec: FaultSpec, t0_s: float, t1_s: float) -> list[tuple[float, float]]:
        """The times (s) ``spec`` is active that overlap [t0_s, t1_s): one window, or one per repetition."""
        out: list[tuple[float, float]] = []
        if self.repeat_s <= 0:
            a, b = spec.at_s, spec.at_s + spec.for_s
            if a < t1_s and b > t0_s:
                out.append((a, b))
            return out
        k = max(0, int((t0_s - spec.at_s - spec.for_s) // self.repeat_s))
        while True:
            a = spec.at_s + k * self.repeat_s
            if a >= t1_s:
                return out
            if a + spec.for_s > t0_s:
                out.append((a, a + spec.for_s))
            k += 1

    def active(self, spec: FaultSpec, t_s: float) -> tuple[int, float] | None:
        """(repetition number, seconds since it started) when ``spec`` is active at ``t_s``, else None."""
        if t_s < spec.at_s:
            return None
        if self.repeat_s > 0:
            k, into = divmod(t_s - spec.at_s, self.repeat_s)
            return (int(k), into) if into < spec.for_s else None
        into = t_s - spec.at_s
        return (0, into) if into < spec.for_s else None

    def on(self, name: str, levels: Iterable[str]) -> tuple[FaultSpec, ...]:
        lv = set(levels)
        return tuple(f for f in self.faults if f.on == name and f.level in lv)

    def merged(self, other: FaultScript) -> FaultScript:
        """This timeline and ``other``'s (a rig's faults and a --faults file): indices renumbered in order."""
        if not other:
            return self
        if not self:
            return other
        if self.repeat_s and other.repeat_s and self.repeat_s != other.repeat_s:
            raise ConfigError(f"{other.source}: repeat: {other.repeat_s:g} s differs from {self.source}'s "
                              f"{self.repeat_s:g} s (one timeline has one period)")
        allf = [*self.faults, *other.faults]
        faults = tuple(FaultSpec(f.at_s, f.for_s, f.on, f.fault, f.params, i) for i, f in enumerate(allf))
        return FaultScript(faults, self.repeat_s or other.repeat_s, f"{self.source} + {other.source}")

    def check_targets(self, ports: Mapping[str, tuple[str, str]]) -> None:
        """Every fault names a known port with a matching kind: ``ports`` maps a name to (sensor kind or
        ``flight_computer``, ``bytes`` or ``can``)."""
        for f in self.faults:
            where = f"{self.source}: fault[{f.index}]"
            if f.on not in ports:
                raise ConfigError(f"{where}.on: {f.on!r}: {unknown_key_message(f.on, ports).replace('key', 'port')}")
            sensor, items = ports[f.on]
            k = f.kind
            if k.level == "link" and sensor != "flight_computer":
                raise ConfigError(f"{where}.fault: {f.fault} is a link fault: on the flight computer's port, "
                                  f"not {f.on!r}")
            if k.level == "sample" and sensor == "flight_computer":
                raise ConfigError(f"{where}.fault: {f.fault} is a sensor fault: on an instrument, not the "
                                  "flight computer's port")
            if k.sensors and sensor not in k.sensors:
                raise ConfigError(f"{where}.fault: {f.fault} applies to a {' or '.join(k.sensors)} instrument; "
                                  f"{f.on!r} is a {sensor}")
            if k.level != "sample" and items not in k.transport:
                raise ConfigError(f"{where}.fault: {f.fault} needs a {' or '.join(k.transport)} port; "
                                  f"{f.on!r} carries {items}")


def _param(source: str, fld: str, kind: FaultKind, name: str, value: object) -> float | str:
    p = kind.params[name]
    if p.is_text:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {fld}: expected a string, got {value!r}")
        if p.choices and value not in p.choices:
            raise ConfigError(f"{source}: {fld}: expected one of {', '.join(p.choices)}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{source}: {fld}: expected a number{f' ({p.unit})' if p.unit else ''}, got {value!r}")
    lo = -float("inf") if p.lo is None else p.lo
    hi = float("inf") if p.hi is None else p.hi
    if not lo <= float(value) <= hi:
        raise ConfigError(f"{source}: {fld}: expected a number in [{lo:g}, {hi:g}]"
                          f"{f' {p.unit}' if p.unit else ''}, got {value!r}")
    return float(value)


def parse_fault_tables(rows: object, source: str, *, start_index: int = 0) -> tuple[FaultSpec, ...]:
    """Validate ``[[fault]]`` tables (from a rig or a script file) into :class:`FaultSpec`s."""
    if not isinstance(rows, list):
        raise ConfigError(f"{source}: fault: expected a list of [[fault]] tables, got {rows!r}")
    out: list[FaultSpec] = []
    for i, row in enumerate(rows):
        where = f"fault[{i}]"
        if not isinstance(row, dict):
            raise ConfigError(f"{source}: {where}: expected a table, got {row!r}")
        name = row.get("fault")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{source}: {where}.fault: expected a fault name (hil-bridge faults list), "
                              f"got {name if name is not None else 'missing'!r}")
        if name not in FAULTS:
            raise ConfigError(f"{source}: {where}.fault: {name!r}: "
                              + unknown_key_message(name, FAULTS).replace("key", "fault"))
        kind = FAULTS[name]
        allowed = _KEYS | set(kind.params)
        unknown = sorted(set(row) - allowed)
        if unknown:
            raise ConfigError(f"{source}: {where}.{unknown[0]}: {unknown_key_message(unknown[0], allowed)} "
                              f"({name} takes {', '.join(sorted(kind.params)) or 'no parameters'})")
        for key in ("at", "for", "on"):
            if key not in row:
                raise ConfigError(f"{source}: {where}.{key}: missing (every fault has at, for, on and fault)")
        at = parse_duration(row["at"], f"{source}: {where}.at", allow_zero=True)
        dur = parse_duration(row["for"], f"{source}: {where}.for")
        on = row["on"]
        if not isinstance(on, str) or not on:
            raise ConfigError(f"{source}: {where}.on: expected an instrument name, got {on!r}")
        params: dict[str, float | str] = {}
        for pname, p in kind.params.items():
            if pname in row:
                params[pname] = _param(source, f"{where}.{pname}", kind, pname, row[pname])
            elif p.default is not None:
                params[pname] = p.default
        out.append(FaultSpec(at, dur, on, name, params, start_index + i))
    return tuple(out)


def load_fault_script(path: str | Path) -> FaultScript:
    """Read and validate a fault script file (see the module docstring)."""
    p = Path(path)
    source = str(p)
    try:
        raw: dict[str, Any] = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{source}: no such fault script") from None
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    top = {"fault", "repeat", "description"}
    unknown = sorted(set(raw) - top)
    if unknown:
        raise ConfigError(f"{source}: {unknown[0]}: {unknown_key_message(unknown[0], top)}")
    repeat = parse_duration(raw["repeat"], f"{source}: repeat") if "repeat" in raw else 0.0
    faults = parse_fault_tables(raw.get("fault", []), source)
    if repeat:
        for f in faults:
            if f.at_s + f.for_s > repeat:
                raise ConfigError(f"{source}: fault[{f.index}]: ends at {f.at_s + f.for_s:g} s, after the repeat "
                                  f"period ({repeat:g} s)")
    return FaultScript(faults, repeat, source)


def script_from_rows(rows: Sequence[Mapping[str, Any]], source: str) -> FaultScript:
    """A rig's ``[[fault]]`` tables as a script (rigs do not repeat)."""
    return FaultScript(parse_fault_tables(list(rows), source), 0.0, source)
