"""``hil-bridge campaign SPEC.toml``: Monte-Carlo campaigns of whole missions on dask.distributed.

Each run flies the spec's rig with the in-process loopback flight computer under its own draws
(hil_bridge/campaign/spec.py); the runs go to a dask LocalCluster on 127.0.0.1 (``--workers N``), to
an existing scheduler (``--scheduler tcp://HOST:8786``), or one after another here (``--serial``).
Results, spec, seeds and plots go to ``--out`` (hil_bridge/campaign/outputs.py). ``--batch B`` runs B runs
per task with their gliders stepped together by the fleet kernel (hil_bridge/campaign/batch.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "Monte-Carlo campaign of whole missions (dask.distributed): mission time, energy, waypoints, DR error"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", metavar="SPEC.toml", help="the campaign spec (see hil_bridge/campaign/spec.py)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes of the local cluster on 127.0.0.1 (default 2)")
    g.add_argument("--scheduler", metavar="tcp://HOST:8786", help="submit to this dask scheduler instead")
    g.add_argument("--serial", action="store_true", help="no dask: every run in this process, one after another")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: campaign-<name>)")
    p.add_argument("--runs", type=int, default=None, help="override the spec's number of runs")
    p.add_argument("--batch", type=int, default=None, metavar="B",
                   help="runs per task whose gliders step together in one fleet call (override the spec's "
                        "batch, default 1; changes no result)")
    p.add_argument("--dashboard", action="store_true",
                   help="serve the dask dashboard (127.0.0.1:8787) and print its link")
    p.add_argument("--no-plots", action="store_true", help="the table only")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from hil_bridge.campaign.execute import Progress, run_campaign, run_serial
    from hil_bridge.campaign.outputs import statistics, write_outputs
    from hil_bridge.campaign.spec import load_spec
    from hil_bridge.errors import ConfigError

    spec = load_spec(args.spec)
    if args.runs is not None:
        if args.runs < 1:
            raise ConfigError(f"--runs: expected at least 1, got {args.runs}")
        spec = dataclasses.replace(spec, runs=args.runs)
    if args.batch is not None:
        if not 1 <= args.batch <= 1024:
            raise ConfigError(f"--batch: expected an integer 1..1024, got {args.batch}")
        spec = dataclasses.replace(spec, batch=args.batch)
    if args.workers < 1:
        raise ConfigError(f"--workers: expected at least 1, got {args.workers}")
    out = args.out or Path(f"campaign-{spec.name}")
    prog = Progress(spec.runs, enabled=not args.no_progress)
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if args.serial:
        import time

        t0 = time.perf_counter()
        results = run_serial(spec, progress=prog)
        prog(len(results), final=True)
        missing = sorted(set(range(spec.runs)) - set(results))
        summary = {"runs": spec.runs, "batch": spec.batch, "completed": len(results), "interrupted": bool(missing),
                   "failed": 0, "missing": missing, "counted_twice": 0,
                   "rerun_after_worker_loss": 0, "scheduler": "serial (this process)",
                   "wall_s": round(time.perf_counter() - t0, 3)}
    else:
        results, summary = run_campaign(spec, workers=args.workers, scheduler=args.scheduler,
                                        dashboard=args.dashboard, progress=prog, log=log)
    write_outputs(out, spec, results, summary, plots=not args.no_plots)
    st = statistics(results)
    print(json.dumps({"out": str(out), "execution": summary, "statistics": st}, indent=1, default=str))
    if summary.get("interrupted"):
        log(f"campaign interrupted: {len(results)} of {spec.runs} runs complete, their results are in {out}")
        return 130
    lost = summary.get("missing") or summary.get("failed")
    return 1 if lost else 0
