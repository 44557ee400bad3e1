"""Flight-software regression: did the flight computer answer the recorded dive as it did when it was recorded?

The recording holds what the flight computer sent (``$HBACT`` commands, received on its port) in
answer to what the bridge sent it. A lockstep raw replay sends the same bytes again and collects the
new answers; :func:`compare` matches the commands by the control cycle they answer (``t_ms``) and
reports the first divergence beyond the tolerance, the worst difference of each field, and the
commands that are missing or extra. :attr:`Report.passed` decides the exit status of ``hil-bridge
replay --lockstep``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from hil_bridge.errors import ConfigError
from hil_bridge.links.line_protocol import ActuatorCommand, LineProtocolParser

__all__ = ["FIELDS", "Report", "commands", "compare", "parse_tolerances"]

FIELDS = ("pump_cc", "battery_mm", "rudder_deg", "thruster_pct")
DEFAULT_TOLERANCE = 1e-6
"""Commands are decimals with a fixed number of places: identical software gives identical text."""


def commands(data: bytes) -> dict[int, ActuatorCommand]:
    """The ``$HBACT`` commands in a flight computer's byte stream, by the tick (``t_ms``) they answer."""
    p = LineProtocolParser()
    out: dict[int, ActuatorCommand] = {}
    for m in p.feed(data):
        if isinstance(m, ActuatorCommand) and m.t_ms is not None:
            out[m.t_ms] = m
    return out


def parse_tolerances(items: Iterable[str]) -> dict[str, float]:
    """``FIELD=VALUE`` (or a bare VALUE for every field)."""
    tol = dict.fromkeys(FIELDS, DEFAULT_TOLERANCE)
    for it in items:
        name, sep, value = it.rpartition("=")
        try:
            v = float(value)
        except ValueError:
            raise ConfigError(f"--tolerance {it!r}: expected FIELD=NUMBER or NUMBER") from None
        if not math.isfinite(v) or v < 0:
            raise ConfigError(f"--tolerance {it!r}: expected a number >= 0")
        if not sep:
            tol = dict.fromkeys(FIELDS, v)
        elif name in tol:
            tol[name] = v
        else:
            raise ConfigError(f"--tolerance {it!r}: no field {name!r} (fields: {', '.join(FIELDS)})")
    return tol


@dataclass
class Worst:
    diff: float = 0.0
    t_ms: int | None = None
    recorded: float | None = None
    replayed: float | None = None


@dataclass
class Report:
    compared: int = 0
    missing: list[int] = field(default_factory=list)
    """Ticks answered in the recording but not in the replay."""
    extra: list[int] = field(default_factory=list)
    first: tuple[int, str, float | None, float | None] | None = None
    """(t_ms, field, recorded, replayed) of the first command beyond the tolerance."""
    worst: dict[str, Worst] = field(default_factory=dict)
    tolerance: Mapping[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.compared > 0 and self.first is None and not self.missing

    def lines(self) -> list[str]:
        out = [f"regression: {self.compared} commands compared, {len(self.missing)} missing, {len(self.extra)} extra: "
               + ("PASS" if self.passed else "FAIL")]
        if self.first is not None:
            t, f, a, b = self.first
            out.append(f"first divergence at t={t / 1000:.3f} s: {f} recorded {a} replayed {b} "
                       f"(tolerance {self.tolerance.get(f, 0):g})")
        if self.missing:
            out.append(f"first missing answer: tick t={self.missing[0] / 1000:.3f} s")
        for f in FIELDS:
            w = self.worst.get(f)
            if w is not None and w.t_ms is not None:
                out.append(f"worst {f}: {w.diff:g} at t={w.t_ms / 1000:.3f} s (recorded {w.recorded}, "
                           f"replayed {w.replayed})")
        return out


def _diff(a: float | None, b: float | None) -> float:
    if a is None and b is None:
        return 0.0
    if a is None or b is None:
        return math.inf
    return abs(a - b)


def compare(recorded: Mapping[int, ActuatorCommand], replayed: Mapping[int, ActuatorCommand],
            tolerance: Mapping[str, float] | None = None) -> Report:
    """Field-by-field comparison of the commands answering the same ticks."""
    tol = dict(tolerance) if tolerance is not None else dict.fromkeys(FIELDS, DEFAULT_TOLERANCE)
    rep = Report(tolerance=tol, worst={f: Worst() for f in FIELDS})
    for t in sorted(recorded):
        new = replayed.get(t)
        if new is None:
            rep.missing.append(t)
            continue
        old = recorded[t]
        rep.compared += 1
        for f in FIELDS:
            a, b = getattr(old, f), getattr(new, f)
            d = _diff(a, b)
            w = rep.worst[f]
            if d > w.diff or (w.t_ms is None and d > 0):
                rep.worst[f] = Worst(d, t, a, b)
            if d > tol[f] and rep.first is None:
                rep.first = (t, f, a, b)
    rep.extra = sorted(set(replayed) - set(recorded))
    return rep
