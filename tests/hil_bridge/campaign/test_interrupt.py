"""Ctrl-C in the middle of a campaign keeps what is done: `hil-bridge campaign --serial` as its own process,
SIGINT once a run is complete: exit 130, one line saying how many runs are complete, and the results
table, the tracks and campaign.json written with those runs only (the interrupted run is not a result).
Unbatched (the run's own loop takes the signal) and batched (the runs are on a helper thread)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SPEC = """
name = "ctrlc"
rig = "loopback"
runs = 12
seed = 3
duration = "20m"
[vary]
start_sigma_m = 20
"""


@pytest.mark.parametrize("batch", [1, 3])
def test_ctrl_c_keeps_the_runs_already_complete(tmp_path: Path, batch: int) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    err = tmp_path / "stderr.txt"
    with err.open("w") as ef:
        p = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "campaign", str(spec), "--serial", "--no-plots",
                              "--batch", str(batch), "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=ef, text=True, env=os.environ | {"PYTHONUNBUFFERED": "1"})
        try:
            deadline = time.monotonic() + 600
            while time.monotonic() < deadline and p.poll() is None:
                text = err.read_text()
                if any(f"runs {n}/12" in text for n in range(1, 12)):  # the progress line: a run is complete
                    break
                time.sleep(0.2)
            assert p.poll() is None, f"the campaign ended before it could be interrupted: {err.read_text()[-500:]}"
            p.send_signal(signal.SIGINT)
            stdout, _ = p.communicate(timeout=300)
        finally:
            if p.poll() is None:
                p.kill()
    text = err.read_text()
    assert p.returncode == 130, text[-800:]
    assert "Traceback" not in text
    line = next(ln for ln in text.splitlines() if ln.startswith("campaign interrupted:"))
    done = int(line.split(":")[1].split()[0])
    assert 1 <= done < 12
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == done
    assert all(r["ended_by"] not in ("SIGINT", "SIGTERM") for r in rows)
    meta = json.loads((out / "campaign.json").read_text())
    assert json.loads(stdout)["execution"]["interrupted"] is True
    assert meta["execution"]["completed"] == done and len(meta["execution"]["missing"]) == 12 - done
