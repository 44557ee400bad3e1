"""Sensor configuration: one frozen dataclass per sensor, read from a profile's ``[sensor]`` table.

Every config shares the timing and error fields of :class:`SensorConfig` (rate, phase, latency,
dropout) and adds its own noise, bias and quantisation fields. ``from_dict(d, source)`` checks the
table strictly: an unknown key or a value of the wrong type raises a one-line
:class:`~sim_core.errors.ProfileError` naming the file and the field, so a typo in a rig never
silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Self, TypeVar

from sim_core.errors import ProfileError, known_key_hint

__all__ = ["SensorConfig", "check_positive", "check_probability", "strict_from_dict"]


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(source: str, key: str, tp: Any, value: Any) -> Any:
    """``value`` as the field type ``tp``, or a ProfileError naming what was expected."""
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        last: ProfileError | None = None
        for option in typing.get_args(tp):
            if option is type(None):
                if value is None:
                    return None
                continue
            try:
                return _convert(source, key, option, value)
            except ProfileError as exc:
                last = exc
        assert last is not None
        raise last
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ProfileError(source, key, "an array", value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(source, key, args[0], v) for v in value)
        if len(value) != len(args):
            raise ProfileError(source, key, f"an array of {len(args)} values", value)
        return tuple(_convert(source, key, a, v) for a, v in zip(args, value, strict=True))
    if tp is bool:
        if not isinstance(value, bool):
            raise ProfileError(source, key, "true or false", value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ProfileError(source, key, "an integer", value)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ProfileError(source, key, "a finite number", value)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ProfileError(source, key, "a string", value)
        return value
    raise ProfileError(source, key, f"a {_type_name(tp)}", value)


D = TypeVar("D")


def strict_from_dict(cls: type[D], d: Mapping[str, Any], source: str, table: str) -> D:
    """A dataclass ``cls`` from a profile table: unknown keys and wrong types raise a one-line ProfileError.

    Field names in errors are ``<table>.<key>``; the result's ``validate(source)`` runs if it has one.
    """
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, value in d.items():
        if key not in known:
            raise ProfileError(source, f"{table}.{key}", known_key_hint(key, known), key)
        kwargs[key] = _convert(source, f"{table}.{key}", hints[key], value)
    cfg = cls(**kwargs)
    validate = getattr(cfg, "validate", None)
    if validate is not None:
        validate(source)
    return cfg


def check_positive(source: str, key: str, value: float, allow_zero: bool = False) -> None:
    """Raise a ProfileError unless ``value`` > 0 (or >= 0)."""
    if value < 0 or (value == 0 and not allow_zero):
        raise ProfileError(source, key, "a number >= 0" if allow_zero else "a number > 0", value)


def check_probability(source: str, key: str, value: float) -> None:
    """Raise a ProfileError unless 0 <= ``value`` < 1."""
    if not 0.0 <= value < 1.0:
        raise ProfileError(source, key, "a probability in [0, 1)", value)


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Timing and availability shared by every sensor.

    * ``rate_hz``: sample rate; sample instants are ``t0 + phase_s + k / rate_hz`` on the sim clock.
    * ``latency_s``: delay between the measurement instant (the sample's ``t_ns``) and the moment the
      world delivers it.
    * ``dropout_prob``: probability that one sample is lost (never delivered), independently per sample.
    """

    rate_hz: float = 1.0
    phase_s: float = 0.0
    latency_s: float = 0.0
    dropout_prob: float = 0.0

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "<sensor>") -> Self:
        """Build from a profile's ``[sensor]`` table, rejecting unknown keys and wrong types."""
        return strict_from_dict(cls, d, source, "sensor")

    def validate(self, source: str = "<sensor>") -> None:
        """Range checks; subclasses extend. Raises ProfileError."""
        check_positive(source, "sensor.rate_hz", self.rate_hz)
        check_positive(source, "sensor.phase_s", self.phase_s, allow_zero=True)
        check_positive(source, "sensor.latency_s", self.latency_s, allow_zero=True)
        check_probability(source, "sensor.dropout_prob", self.dropout_prob)

    @property
    def period_ns(self) -> int:
        """Sample period in integer nanoseconds."""
        return round(1e9 / self.rate_hz)
