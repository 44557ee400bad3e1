"""The soak: ``hil-bridge bench --only soak`` flies the loopback mission for a simulated week at max speed
with a fault cycle repeating (``device_profiles/faults/soak.toml``), as a separate ``hil-bridge run soak``
process (the way an operator runs it; rig ``soak`` is the loopback rig with its mission repeating), and
reports (Ctrl-C: the figures so far, ``soak_complete`` false):

* ``soak_sim_days``, ``soak_wall_s``, ``soak_rtf``: how far it got and how fast;
* ``soak_rss``: resident memory (``/proc/PID/status`` VmRSS) of the bridge process and of the loopback flight
  computer process, each on its own and added up, at simulated 1 h, 6 h, 1 d, 3 d (those inside the run) and at
  the ``end``. The simulated time of a sample is the flight computer's (``t_s`` in its status file, written at
  every phase change: a few simulated minutes apart), so a point is the first sample at or after that simulated
  time, whatever the start-up cost in wall time. ``end`` is the last sample taken while the flight computer was
  still running (never one taken while the run closes, after it exited); for the week it is the 7 d point.
* ``soak_rss_mb_first_hour``, ``soak_rss_mb_end``, ``soak_rss_growth_pct``: the two processes' sum at 1 h and at
  the end, and its growth (goal: under 10 %); ``soak_rss_growth_pct_bridge``, ``soak_rss_growth_pct_fc`` each
  process's own; ``soak_rss_growth_pct_after_6h``: the sum's growth from 6 h to the end (after the warm-up:
  the fault cycle's first pass uses each fault's code path once in its first six hours);
* ``soak_faults_injected`` (and per fault): what the fault peer reported;
* ``soak_conservation``: per port, bytes written = bytes the flight computer read + bytes counted as
  dropped (``balance`` 0), from the summary's ``streams``;
* ``soak_decode_errors_unexplained``: decode errors on ports where no byte-level fault was injected
  (must be 0).

``--quick`` soaks one simulated day. What the run must report for the conservation figures (see
:func:`conservation`): ``streams.<port>.bytes`` (written), ``.dropped_bytes`` and ``.bytes_read`` (what
the flight computer read), ``.flushed_bytes``; a missing key is reported, not guessed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bridge.paths import PROFILES_DIR

__all__ = ["POINTS_H", "SOAK_FAULTS", "RssSample", "conservation", "rss_kb", "rss_points", "run", "soak", "tree_rss_kb",
           "unexplained_decode_errors"]

SOAK_FAULTS = PROFILES_DIR / "faults" / "soak.toml"
SOAK_RIG = "soak"
"""device_profiles/rigs/soak.toml: the loopback rig with its mission repeating (``repeat = true``)."""
DAY_S = 86400.0
POINTS_H = (1.0, 6.0, 24.0, 72.0)
"""The simulated hours at which ``soak_rss`` reports memory (those inside the run), besides the end."""


@dataclass(frozen=True)
class RssSample:
    """One memory sample of the soak's processes."""

    wall_s: float
    """Wall seconds since the run started."""
    sim_s: float | None
    """The flight computer's simulated time (s) at that moment; None before its first status."""
    bridge_kb: int
    """VmRSS of the bridge (``hil-bridge run``) process, kB."""
    fc_kb: int
    """VmRSS of the loopback flight computer process, kB; 0 when it is not (or no longer) running."""
    other_kb: int = 0
    """Any other descendant of the bridge, kB."""


def _children(pid: int) -> list[int]:
    out: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            text = Path(f"/proc/{pid}/task/{task}/children").read_text()
            out.extend(int(c) for c in text.split())
    except OSError:
        pass
    return out


def rss_kb(pid: int) -> int:
    """Resident memory (kB) of one process, from ``/proc``; 0 once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def tree_rss_kb(pid: int) -> int:
    """Resident memory (kB) of ``pid`` and all its descendants, from ``/proc``; 0 once it is gone."""
    return sum(rss_kb(p) for p in _tree(pid))


def _tree(pid: int) -> list[int]:
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        if p in out:
            continue
        out.append(p)
        todo.extend(_children(p))
    return out


def _fc_status(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return {}


def sample(pid: int, status_path: Path, wall_s: float) -> RssSample:
    """One :class:`RssSample` of the bridge ``pid`` and its flight computer (whose status file names its pid)."""
    st = _fc_status(status_path)
    fc_pid = st.get("pid")
    t = st.get("t_s")
    sim_s = float(t) if isinstance(t, (int, float)) and t == t else None  # noqa: PLR0124 (NaN)
    bridge = rss_kb(pid)
    fc = 0
    other = 0
    for p in _tree(pid)[1:]:
        if p == fc_pid:
            fc = rss_kb(p)
        else:
            other += rss_kb(p)
    return RssSample(wall_s, sim_s, bridge, fc, other)


def _mb(kb: int) -> float:
    return round(kb / 1024, 1)


def _row(s: RssSample) -> dict[str, Any]:
    return {"sim_h": round((s.sim_s or 0.0) / 3600, 2), "wall_s": round(s.wall_s, 1), "bridge_mb": _mb(s.bridge_kb),
            "fc_mb": _mb(s.fc_kb), "total_mb": _mb(_total(s))}


def _total(s: RssSample) -> int:
    return s.bridge_kb + s.fc_kb + s.other_kb


def _pct(a: int, b: int) -> float | None:
    return round(100.0 * (b - a) / a, 2) if a > 0 else None


def rss_points(samples: list[RssSample], duration_s: float) -> dict[str, Any]:
    """The memory figures of the module docstring from the samples: ``soak_rss`` (a row per point: 1h, 6h, 1d, 3d
    inside the run, and ``end``) and the growth figures. Only samples with both processes running count (before
    the flight computer started, the sum would lack it; after it exited, likewise)."""
    live = [s for s in samples if s.sim_s is not None and s.fc_kb > 0 and s.bridge_kb > 0]
    if not live:
        return {"soak_rss": None}
    rows: dict[str, RssSample] = {}
    for h in POINTS_H:
        if h * 3600.0 >= duration_s - 1.0:
            break
        hit = next((s for s in live if s.sim_s is not None and s.sim_s >= h * 3600.0), None)
        if hit is not None:
            rows[f"{h / 24:g}d" if h >= 24 else f"{h:g}h"] = hit
    rows["end"] = live[-1]
    out: dict[str, Any] = {"soak_rss": {k: _row(v) for k, v in rows.items()}}
    first = rows.get("1h")
    end = rows["end"]
    if first is not None and first is not end:
        out.update(soak_rss_mb_first_hour=_mb(_total(first)), soak_rss_mb_end=_mb(_total(end)),
                   soak_rss_growth_pct=_pct(_total(first), _total(end)),
                   soak_rss_growth_pct_bridge=_pct(first.bridge_kb, end.bridge_kb),
                   soak_rss_growth_pct_fc=_pct(first.fc_kb, end.fc_kb))
        if "6h" in rows and rows["6h"] is not end:
            out["soak_rss_growth_pct_after_6h"] = _pct(_total(rows["6h"]), _total(end))
    return out


def conservation(summary: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per port: ``written`` (what the bridge put on the port: accepted + dropped at the port), ``read`` (by the
    flight computer), ``dropped`` (refused by the port + sent and then flushed unread when a reader opened or
    closed it) and ``balance`` = written - read - dropped: 0 when every byte is accounted for; None with the
    missing keys named when the run did not report them. Bytes a fault added (garbage) count as written, bytes
    it took away (a truncation) never were; a port a fault closed drops what is sent to it."""
    out: dict[str, dict[str, Any]] = {}
    for port, s in (summary.get("streams") or {}).items():
        missing = [k for k in ("bytes", "dropped_bytes", "bytes_read") if s.get(k) is None]
        flushed = int(s.get("flushed_bytes") or 0)
        row: dict[str, Any] = {"written": None, "read": s.get("bytes_read"), "dropped": None}
        if missing:
            row["balance"] = None
            row["missing"] = missing
        else:
            dropped = int(s["dropped_bytes"])
            row["written"] = int(s["bytes"]) + dropped
            row["dropped"] = dropped + flushed
            row["balance"] = row["written"] - int(s["bytes_read"]) - row["dropped"]
        out[port] = row
    return out


def unexplained_decode_errors(summary: dict[str, Any]) -> int:
    """Decode errors on ports that no byte-level fault touched (a real bug, not an injected fault)."""
    from hil_bridge.faults.catalog import FAULTS

    windows = (summary.get("faults") or {}).get("windows", [])
    touched = {w["on"] for w in windows if w.get("injected") and FAULTS[w["fault"]].level == "byte"}
    return sum(int(s.get("decode_errors") or 0) for port, s in (summary.get("streams") or {}).items()
               if port not in touched)


def soak(days: float, *, rig: str = SOAK_RIG, faults: Path = SOAK_FAULTS, seed: int = 1,
         sample_s: float = 1.0) -> dict[str, Any]:
    """Run ``hil-bridge run RIG --max-speed --duration <days>d --faults FAULTS`` and measure it."""
    with tempfile.TemporaryDirectory(prefix="hil-soak-") as tmp:
        summary_path = Path(tmp) / "summary.json"
        cmd = [sys.executable, "-m", "hil_bridge", "run", rig, "--max-speed", "--duration", f"{days * DAY_S:.0f}s",
               "--seed", str(seed), "--faults", str(faults), "--summary", str(summary_path),
               "--run-dir", str(Path(tmp) / "run")]
        err_path = Path(tmp) / "stderr.txt"
        samples: list[RssSample] = []
        status_path = Path(tmp) / "run" / "fc_status.json"
        with err_path.open("w") as err:
            t0 = time.monotonic()
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL)
            while proc.poll() is None:
                smp = sample(proc.pid, status_path, time.monotonic() - t0)
                if smp.bridge_kb:
                    samples.append(smp)
                time.sleep(sample_s)
            wall = time.monotonic() - t0
        interrupted = proc.returncode == 130 and summary_path.exists()  # Ctrl-C: the figures so far
        if (proc.returncode != 0 and not interrupted) or not summary_path.exists():
            tail = err_path.read_text()[-400:].strip().splitlines()
            return {"soak_error": f"hil-bridge run exited {proc.returncode}: {tail[-1] if tail else ''}"}
        summary = json.loads(summary_path.read_text())
    sim_s = float(summary.get("sim_seconds") or 0.0)
    out: dict[str, Any] = {
        "soak_sim_days": round(sim_s / DAY_S, 3),
        "soak_complete": sim_s >= days * DAY_S - 1.0,
        "soak_ended_by": summary.get("ended_by"),
        "soak_wall_s": round(wall, 1),
        "soak_rtf": summary.get("rtf"),
    }
    out.update(rss_points(samples, days * DAY_S))
    f = summary.get("faults") or {}
    out["soak_faults_injected"] = f.get("injected")
    out["soak_faults_by_kind"] = f.get("by_fault")
    out["soak_conservation"] = conservation(summary)
    out["soak_decode_errors_unexplained"] = unexplained_decode_errors(summary)
    out["soak_conservation_ok"] = all(r["balance"] == 0 for r in out["soak_conservation"].values())
    m = summary.get("mission") or {}
    out["soak_mission"] = {k: m.get(k) for k in ("laps", "waypoints_reached", "surfacings", "gps_fixes",
                                                 "gps_timeouts", "early_climbs", "early_climbs_t_s")}
    out["soak_fc_hangups"] = {p: st.get("fc_hangups") for p, st in (summary.get("streams") or {}).items()
                              if st.get("fc_hangups")}
    out["soak_error"] = summary.get("error") or ("interrupted (SIGINT): the figures so far" if interrupted else None)
    return out


def run(quick: bool) -> dict[str, Any]:
    """The soak figures for ``hil-bridge bench --only soak`` (one simulated day with --quick, else seven)."""
    return soak(1.0 if quick else 7.0)
