"""Campaigns: deterministic whatever runs them, and whole when a worker dies (a real dask cluster).

The cluster test starts ``dask scheduler`` and two ``dask worker`` processes as separate programs on
127.0.0.1 (skipped only when the ``dask`` program is absent), submits the campaign with
``hil-bridge campaign --scheduler``, and kills one worker (SIGKILL, no nanny to restart it) while it
is in the middle of a batch of runs (``--batch 2``): the batch is redone on the other worker, and the
table has every run once, with the numbers of the serial run.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.campaign.execute import run_campaign, run_serial
from hil_bridge.campaign.outputs import DETERMINISTIC_EXCLUDE, write_outputs
from hil_bridge.campaign.spec import load_spec, spec_from_dict
from hil_bridge.errors import ConfigError

SPEC = """
name = "t"
rig = "loopback"
runs = 4
seed = 7
duration = "12m"
[vary]
tide_phase_deg = [0, 360]
start_sigma_m = 20
[vary.vehicle]
"hull.cd0" = 0.02
[vary.mission]
dive_depth_m = [30, 40]
yos_per_surfacing = {choices = [1, 2]}
"""


def _same(a: dict[int, dict[str, Any]], b: dict[int, dict[str, Any]]) -> None:
    assert sorted(a) == sorted(b)
    for i, ai in a.items():
        ra = {k: v for k, v in ai["row"].items() if k not in DETERMINISTIC_EXCLUDE}
        rb = {k: v for k, v in b[i]["row"].items() if k not in DETERMINISTIC_EXCLUDE}
        assert ra.keys() == rb.keys()
        for k, va in ra.items():
            vb = rb[k]
            if isinstance(va, float) and math.isnan(va):
                assert isinstance(vb, float) and math.isnan(vb), (i, k)
            else:
                assert va == vb, (i, k, va, vb)
        assert ai["track"] == b[i]["track"]


def test_results_depend_only_on_spec_and_index(tmp_path: Path) -> None:
    spec = spec_from_dict(__import__("tomllib").loads(SPEC), "t.toml")
    serial = run_serial(spec)
    assert all(r["row"]["error"] is None for r in serial.values()), [r["row"]["error"] for r in serial.values()]
    rows = [serial[i]["row"] for i in range(4)]
    assert len({r["seed"] for r in rows}) == 4  # each run its own draws
    assert len({r["mission_draws"] for r in rows}) == 4
    assert all(r["energy_pump_wh"] > 0 and r["dist_water_m"] > 100 for r in rows)
    one, _ = run_campaign(spec, workers=1)
    two, s2 = run_campaign(spec, workers=2)
    _same(serial, one)
    _same(serial, two)
    assert s2["completed"] == 4 and s2["counted_twice"] == 0 and not s2["missing"]
    # batches of 3 on the cluster (tasks [0, 1, 2] and [3], their gliders through one fleet call)
    bat, sb = run_campaign(dataclasses.replace(spec, batch=3), workers=2)
    _same(serial, bat)
    assert sb["tasks"] == 2 and sb["completed"] == 4 and sb["counted_twice"] == 0 and not sb["missing"]
    # reversed submission order changes nothing either (run 3 first)
    rev = run_serial(spec, indices=[3, 2, 1, 0])
    _same(serial, rev)
    files = write_outputs(tmp_path / "out", spec, two, s2)
    assert {p.name for p in files} >= {"results.parquet", "results.csv", "seeds.csv", "spec.toml", "tracks.png",
                                       "mission_time_energy.png", "waypoint_probability.png"}
    import pyarrow.parquet as pq

    t = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [r["index"] for r in t] == [0, 1, 2, 3]
    assert t[2]["energy_total_wh"] == serial[2]["row"]["energy_total_wh"]


def test_bad_spec_is_one_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text('rig = "loopback"\nruns = 0\n')
    with pytest.raises(ConfigError, match="runs: expected an integer"):
        load_spec(p)
    p.write_text('rig = "loopback"\nruns = 2\n[vary.mission]\nwaypoints = [1, 2]\n')
    with pytest.raises(ConfigError, match="not a numeric mission field"):
        load_spec(p)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.skipif(shutil.which("dask") is None, reason="the dask program (dask[distributed]) is not installed")
def test_real_cluster_survives_a_killed_worker(tmp_path: Path) -> None:
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    procs: list[subprocess.Popen[bytes]] = []

    def start(args: list[str], tmp: Path | None = None, log: str = "x") -> subprocess.Popen[bytes]:
        e = dict(env)
        if tmp is not None:
            tmp.mkdir()
            e["TMPDIR"] = str(tmp)
        p = subprocess.Popen(args, env=e, stdout=open(tmp_path / f"{log}.log", "wb"), stderr=subprocess.STDOUT)  # noqa: SIM115
        procs.append(p)
        return p

    try:
        start(["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], log="sched")
        wa = start(["dask", "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", "a"],
                   tmp_path / "wa", "wa")
        start(["dask", "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", "b"],
              tmp_path / "wb", "wb")
        spec_path = tmp_path / "spec.toml"
        spec_path.write_text(SPEC.replace("runs = 4", "runs = 6"))
        out = tmp_path / "out"
        camp = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "campaign", str(spec_path), "--scheduler",
                                 addr, "--out", str(out), "--no-plots", "--batch", "2"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        # batches of 2 (3 tasks): kill worker a once it has started two runs (each run makes its directory
        # as it starts), in the middle of a batch: the whole batch is rerun on b
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and len(list((tmp_path / "wa").glob("campaign-run-*"))) < 2:
            assert camp.poll() is None, camp.communicate()
            time.sleep(0.05)
        assert len(list((tmp_path / "wa").glob("campaign-run-*"))) >= 2, "worker a never started a second run"
        wa.send_signal(signal.SIGKILL)
        _, stderr = camp.communicate(timeout=400)
        assert camp.returncode == 0, stderr.decode()[-2000:]
        doc = json.loads((out / "campaign.json").read_text())
        ex = doc["execution"]
        assert ex["completed"] == 6 and ex["missing"] == [] and ex["counted_twice"] == 0 and ex["failed"] == 0
        assert ex["rerun_after_worker_loss"] >= 2 and ex["batch"] == 2 and ex["tasks"] == 3  # a whole batch
        assert len(ex["workers_lost"]) == 1
        import pyarrow.parquet as pq

        rows = pq.read_table(out / "results.parquet").to_pylist()
        assert [r["index"] for r in rows] == list(range(6))
        # the rerun run has the numbers it would have had anywhere: the serial run's
        spec = load_spec(spec_path)
        for i in ex["rerun_indices"]:
            ref = run_serial(spec, indices=[i])[i]["row"]
            assert rows[i]["energy_total_wh"] == ref["energy_total_wh"]
            assert rows[i]["mission_time_s"] == ref["mission_time_s"]
            assert rows[i]["dist_water_m"] == ref["dist_water_m"]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
