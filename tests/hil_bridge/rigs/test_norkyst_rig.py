"""The norkyst rig from outside: the loopback mission flown in the real NorKyst-800m currents.

``hil-bridge run norkyst --capture DIR`` runs as a real process (the loopback flight computer its
own process on ptys) over the real model subset in ``../shared``. The mission must finish (all four
waypoints, the flight computer's ``$HBEND``), and the glider must drift with the model's water: at
every surfacing, once it has floated for ``SETTLED_S`` (the climb's own way off, drag time constant
of tens of seconds), its mean velocity over ground in ``truth.csv`` is the model's surface current at
its position and time, as ``hil-bridge env sample`` (a second process, reading the file afresh)
reports it, within ``TOL_M_S``: the glider floats with pump full, rudder centred and no thruster,
so its only motion over ground is the water's (3 cm/s: it still heaves a few cm/s as it
settles, and the water under it changes along its drift). The model current there is 10-20 cm/s, so a
glider flying in still water, or in the wrong current, fails.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
FLOAT_M = 0.2
SETTLED_S = 16.0
TRIM_S = 8.0
TOL_M_S = 0.03
START = datetime(2016, 1, 14, tzinfo=UTC)  # the environment profile's start_utc


def _rows(path: Path) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _floating(truth: list[dict[str, float]]) -> list[tuple[dict[str, float], float, float]]:
    """Every stay afloat (depth under FLOAT_M) of at least SETTLED_S + TRIM_S: its middle row and the
    mean velocity over ground from SETTLED_S after it began to TRIM_S before it ended (the flight
    computer moves the battery forward a cycle or two before the dive)."""
    out: list[tuple[dict[str, float], float, float]] = []
    stay: list[dict[str, float]] = []
    for row in [*truth, {"depth_m": math.inf, "t_s": math.inf}]:
        if row["depth_m"] < FLOAT_M:
            stay.append(row)
            continue
        if stay and stay[-1]["t_s"] - stay[0]["t_s"] >= SETTLED_S + TRIM_S:
            w = [r for r in stay if stay[0]["t_s"] + SETTLED_S <= r["t_s"] <= stay[-1]["t_s"] - TRIM_S]
            out.append((w[len(w) // 2], sum(r["vn_m_s"] for r in w) / len(w), sum(r["ve_m_s"] for r in w) / len(w)))
        stay = []
    return out


@pytest.mark.slow
def test_norkyst_rig_flies_the_mission_and_drifts_with_the_model_current(tmp_path: Path, real_data: Path) -> None:
    env = {**os.environ, "HIL_BRIDGE_SHARED": str(real_data.parent.parent), "PYTHONPATH": str(REPO)}
    cap, summary_path = tmp_path / "cap", tmp_path / "summary.json"
    cmd = [sys.executable, "-m", "hil_bridge.cli", "run", "norkyst", "--capture", str(cap), "--summary",
           str(summary_path), "--no-progress", "--duration", "6h"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads(summary_path.read_text())
    assert s["error"] is None and "done" in s["ended_by"], (s["ended_by"], s["error"])
    assert s["mission"]["done"] and s["mission"]["waypoints_reached"] == 4
    assert s["seabed_contacts"] == 0

    ends = _floating(_rows(cap / "truth.csv"))
    assert len(ends) >= 4  # a surfacing every three yos
    points = tmp_path / "points.csv"
    with points.open("w") as f:
        f.write("lat_deg,lon_deg,depth_m,time\n")
        for r, _, _ in ends:
            when = (START + timedelta(seconds=r["t_s"])).strftime("%Y-%m-%dT%H:%M:%SZ")
            f.write(f"{r['lat_deg']!r},{r['lon_deg']!r},{max(r['depth_m'], 0.0)!r},{when}\n")
    sample = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "env", "sample", "norkyst_western_norway",
                             "--points", str(points)], capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
    assert sample.returncode == 0, sample.stderr
    model = list(csv.DictReader(io.StringIO(sample.stdout)))
    assert len(model) == len(ends)
    for (r, vn, ve), m in zip(ends, model, strict=True):
        mn, me = float(m["north_m_s"]), float(m["east_m_s"])
        assert math.hypot(mn, me) > 0.05, m  # there is a current to drift in
        assert math.hypot(vn - mn, ve - me) < TOL_M_S, (r["t_s"], (vn, ve), (mn, me))
