"""The one duration syntax of every command and file: ``90s``, ``10m``, ``2h``, ``1d``, ``1h30m``, ``1.5s``,
or a plain number of seconds (``600``; a TOML number in a rig or fault script is seconds too)."""

from __future__ import annotations

import math
import re

from hil_bridge.errors import ConfigError

__all__ = ["format_duration", "parse_duration"]

_PART = r"(?:(\d+(?:\.\d*)?|\.\d+){u})?"
_DURATION = re.compile("^" + "".join(_PART.format(u=u) for u in "dhms") + "$")
_UNIT_S = (86400.0, 3600.0, 60.0, 1.0)
_EXAMPLES = "like 90s, 10m, 2h or 1h30m"


def parse_duration(text: str | float, what: str = "duration", *, allow_zero: bool = False) -> float:
    """Seconds from ``text`` (units in the order d h m s, each at most once); one-line :class:`ConfigError`
    naming ``what`` otherwise. Negative, zero (unless ``allow_zero``) and infinite durations are refused."""
    if isinstance(text, bool):
        raise ConfigError(f"{what}: expected a duration {_EXAMPLES}, got {text!r}")
    if isinstance(text, int | float):
        seconds = float(text)
    else:
        t = str(text).strip().lower()
        sign = -1.0 if t.startswith("-") else 1.0
        body = t[1:] if t[:1] in "+-" else t
        m = _DURATION.match(body) if body else None
        if m is not None and any(m.groups()):
            seconds = sign * sum(float(g) * u for g, u in zip(m.groups(), _UNIT_S, strict=True) if g)
        else:
            try:
                seconds = float(body) * sign  # a plain number of seconds
            except ValueError:
                raise ConfigError(f"{what}: expected a duration {_EXAMPLES}, got {text!r}") from None
    if not math.isfinite(seconds):
        raise ConfigError(f"{what}: expected a duration {_EXAMPLES} (finite), got {text!r}")
    if seconds < 0 or (seconds == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{what}: expected a duration {bound} ({_EXAMPLES.removeprefix('like ')}), got {text!r}")
    return seconds


def format_duration(seconds: float) -> str:
    """``5400`` -> ``1h30m`` (the inverse of :func:`parse_duration` for whole seconds)."""
    s = round(seconds)
    if s != seconds:
        return f"{seconds:g}s"
    out = ""
    for unit, size in zip("dhms", (86400, 3600, 60, 1), strict=True):
        n, s = divmod(s, size)
        if n:
            out += f"{n}{unit}"
    return out or "0s"
