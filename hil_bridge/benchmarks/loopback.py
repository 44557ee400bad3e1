"""Benchmark of the closed loop on the wire: ``rtf_loopback_wire``.

The default loopback mission (``device_profiles/rigs/loopback.toml``) at max speed: the 6-DOF glider
with its sensors, every stream encoded and written to its pty, read and parsed by the loopback
flight computer in its own process, its commands parsed back into the glider. Figures:

* ``rtf_loopback_wire``: simulated seconds per wall second over the mission (2 h; 20 min with --quick),
  start-up (process spawn, port opening, numba cache loads) excluded;
* ``rtf_loopback_lockstep``: the same in lockstep (one command round trip per simulated second);
* ``loopback_decode_errors``: decode errors the flight computer counted (must be 0);
* ``loopback_bytes_per_sim_s``: bytes on the wire per simulated second.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

__all__ = ["run"]


def _one(mode: str, duration_s: float) -> dict[str, Any]:
    from hil_bridge.rig import load_rig
    from hil_bridge.run.build import run_rig
    from hil_bridge.run.options import RunOptions
    from hil_bridge.timing import Mode

    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        opts = RunOptions(mode=Mode(mode), duration_s=duration_s, run_dir=Path(tmp), progress=False,
                          log=lambda s: None)
        return run_rig(load_rig("loopback"), opts)


def run(quick: bool) -> dict[str, Any]:
    duration = 1200.0 if quick else 7200.0
    out: dict[str, Any] = {}
    s = _one("max", duration)
    out["rtf_loopback_wire"] = s["rtf"]
    out["loopback_sim_s"] = s["sim_seconds"]
    out["loopback_decode_errors"] = sum(int(v["decode_errors"] or 0) for v in s["streams"].values())
    out["loopback_bytes_per_sim_s"] = round(sum(v["bytes"] for v in s["streams"].values()) / s["sim_seconds"], 1)
    lock = _one("lockstep", min(duration, 1200.0))
    out["rtf_loopback_lockstep"] = lock["rtf"]
    return out
