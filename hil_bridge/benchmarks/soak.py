"""The soak: ``hil-bridge bench --only soak`` flies the loopback mission for a simulated week at max speed
with a fault cycle repeating (``device_profiles/faults/soak.toml``), as a separate ``hil-bridge run soak``
process (the way an operator runs it; rig ``soak`` is the loopback rig with its mission repeating), and
reports (Ctrl-C: the figures so far, ``soak_complete`` false):

* ``soak_sim_days``, ``soak_wall_s``, ``soak_rtf``: how far it got and how fast;
* ``soak_rss_mb_first_hour``, ``soak_rss_mb_end``, ``soak_rss_growth_pct``: resident memory of the run's
  process tree (the bridge and the loopback flight computer) after the first simulated hour against the
  end (goal: growth under 10 %). The first hour's sample is the one taken when the run had spent
  1/168 of its wall time (its rate is steady at max speed), the end's the last before the final simulated
  hour (not one taken while the run closes), read from ``/proc``;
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
from pathlib import Path
from typing import Any

from hil_bridge.paths import PROFILES_DIR

__all__ = ["SOAK_FAULTS", "conservation", "run", "soak", "tree_rss_kb", "unexplained_decode_errors"]

SOAK_FAULTS = PROFILES_DIR / "faults" / "soak.toml"
SOAK_RIG = "soak"
"""device_profiles/rigs/soak.toml: the loopback rig with its mission repeating (``repeat = true``)."""
DAY_S = 86400.0


def _children(pid: int) -> list[int]:
    out: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            text = Path(f"/proc/{pid}/task/{task}/children").read_text()
            out.extend(int(c) for c in text.split())
    except OSError:
        pass
    return out


def tree_rss_kb(pid: int) -> int:
    """Resident memory (kB) of ``pid`` and all its descendants, from ``/proc``; 0 once it is gone."""
    total = 0
    todo = [pid]
    seen: set[int] = set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
                    break
        except OSError:
            continue
        todo.extend(_children(p))
    return total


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
        samples: list[tuple[float, int]] = []
        with err_path.open("w") as err:
            t0 = time.monotonic()
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL)
            while proc.poll() is None:
                rss = tree_rss_kb(proc.pid)
                if rss:
                    samples.append((time.monotonic() - t0, rss))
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
    if samples and sim_s > 3600.0:
        first_hour_wall = wall * 3600.0 / sim_s
        first = next((r for t, r in samples if t >= first_hour_wall), samples[0][1])
        # the end: the last sample before the final simulated hour (the very last ones may be taken while the run
        # closes, after the flight computer exited, which would understate the end)
        end = next((r for t, r in reversed(samples) if t <= wall - first_hour_wall), samples[-1][1])
        out.update(soak_rss_mb_first_hour=round(first / 1024, 1), soak_rss_mb_end=round(end / 1024, 1),
                   soak_rss_growth_pct=round(100.0 * (end - first) / first, 2))
    f = summary.get("faults") or {}
    out["soak_faults_injected"] = f.get("injected")
    out["soak_faults_by_kind"] = f.get("by_fault")
    out["soak_conservation"] = conservation(summary)
    out["soak_decode_errors_unexplained"] = unexplained_decode_errors(summary)
    out["soak_conservation_ok"] = all(r["balance"] == 0 for r in out["soak_conservation"].values())
    m = summary.get("mission") or {}
    out["soak_mission"] = {k: m.get(k) for k in ("laps", "waypoints_reached", "surfacings", "gps_fixes",
                                                 "gps_timeouts", "early_climbs")}
    out["soak_fc_hangups"] = {p: st.get("fc_hangups") for p, st in (summary.get("streams") or {}).items()
                              if st.get("fc_hangups")}
    out["soak_error"] = summary.get("error") or ("interrupted (SIGINT): the figures so far" if interrupted else None)
    return out


def run(quick: bool) -> dict[str, Any]:
    """The soak figures for ``hil-bridge bench --only soak`` (one simulated day with --quick, else seven)."""
    return soak(1.0 if quick else 7.0)
