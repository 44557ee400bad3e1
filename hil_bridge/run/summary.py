"""The run summary: the loop's own figures, then every peer's part and the source's, merged key by key."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_bridge.timing import Mode

if TYPE_CHECKING:
    from hil_bridge.run.loop import RunLoop

__all__ = ["merge_summary", "run_summary", "save_summary"]

NS = 1_000_000_000


def merge_summary(into: dict[str, Any], part: dict[str, Any]) -> dict[str, Any]:
    """Merge ``part`` into ``into`` key by key (dicts recursively; other values: the first one stays)."""
    for k, v in part.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            merge_summary(into[k], v)
        elif k not in into or into[k] is None:
            into[k] = v
    return into


def run_summary(loop: RunLoop, t0: int, wall: float, reason: str, error: str | None) -> dict[str, Any]:
    """The summary of a finished run (the peers' parts merged into the loop's)."""
    ctx = loop.ctx
    sim_s = (loop.source.t_ns - t0) / NS
    peer_error = next((p.error for p in loop.peers if p.error), None)
    summary: dict[str, Any] = {
        "rig": ctx.rig_name, "sim_seconds": round(sim_s, 3), "wall_seconds": round(wall, 3),
        "rtf": round(sim_s / wall, 1) if wall > 0 else None, "mode": ctx.mode.value,
        "speed": ctx.speed if ctx.mode is Mode.SPEED else None, "seed": ctx.seed,
        "start_time": ctx.start_utc.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "ports": {name: t.address for name, t in ctx.ports.items()},
        "overruns": loop.pacer.stats.overruns, "flow_control_waits": loop.hold_waits.get("flow", 0),
        "ended_by": reason, "error": error or peer_error,
    }
    for p in loop.peers:
        try:
            merge_summary(summary, p.summary())
        except Exception as exc:  # one peer's broken summary must not lose the others'
            summary.setdefault("summary_errors", []).append(f"{p.name}: {exc}")
    merge_summary(summary, loop.source.summary())
    summary.setdefault("watchdog_events", [])
    summary.setdefault("actuator_commands", {"received": 0, "accepted": 0, "rejected": 0, "clamped": 0})
    summary.setdefault("lag_waits", loop.hold_waits.get("lag", 0))
    return summary


def save_summary(summary: dict[str, Any], path: Path | None, log: Callable[[str], None]) -> None:
    """Write the summary JSON to ``path`` (one line logged, nothing raised, if that fails)."""
    if path is None:
        return
    try:
        path.write_text(json.dumps(summary, indent=2) + "\n")
    except OSError as exc:
        log(f"cannot write the summary to {path}: {exc.strerror}")
