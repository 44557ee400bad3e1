"""Running a campaign's runs: serially in this process, or as dask.distributed tasks.

:func:`run_campaign` submits the runs in batches of ``spec.batch`` (default 1: one run per task), the
batch starting at run ``i`` as the task ``<campaign key>-<i>`` (explicit keys: one task per batch, so a
result can never be counted twice; a batch steps its runs' gliders together,
:mod:`hil_bridge.campaign.batch`) on a dask ``Client``: a ``LocalCluster`` on 127.0.0.1
with ``workers`` single-threaded worker processes by default, or the scheduler at ``scheduler``
(``tcp://HOST:8786``). A worker that dies mid-campaign loses its running tasks; the scheduler reruns
them on the others (dask's ``allowed-failures``, default 3). Results are collected by index as they
complete; the summary says how many runs completed, how many were rerun after a worker was lost
(the scheduler's ``suspicious`` count of each task: times it was running on a worker that died; every
run of a lost batch is rerun), which
workers took part and which were lost, and checks that every index came back exactly once.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from collections.abc import Callable
from typing import Any

from hil_bridge.campaign.batch import run_batch
from hil_bridge.campaign.spec import CampaignSpec
from hil_bridge.errors import HilBridgeError

__all__ = ["Progress", "batches", "campaign_key", "preload", "run_campaign", "run_serial"]


def campaign_key(spec: CampaignSpec) -> str:
    """A task-key prefix from the spec's content (the same spec resubmitted names the same tasks)."""
    h = hashlib.sha1(json.dumps(spec.as_dict(), sort_keys=True, default=str).encode()).hexdigest()[:10]
    return f"campaign-{spec.name}-{h}"


class Progress:
    """``runs done/total, per second, ETA`` on stderr, at most twice a second (and at the end)."""

    def __init__(self, total: int, enabled: bool = True, stream: Any = None) -> None:
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self._last = 0.0
        self.done = 0

    def __call__(self, done: int, final: bool = False) -> None:
        self.done = done
        now = time.monotonic()
        if not self.enabled or (not final and now - self._last < 0.5):
            return
        self._last = now
        el = now - self.t0
        rate = done / el if el > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        eta_s = f"{int(eta) // 60}:{int(eta) % 60:02d}" if math.isfinite(eta) else "?"
        end = "\n" if final else "\r"
        print(f"runs {done}/{self.total}  {rate:.2f}/s  ETA {eta_s}   ", end=end, file=self.stream, flush=True)


def preload() -> None:
    """What every run needs loaded: the run loop, the in-process flight computer, the glider and fleet
    kernels."""
    import hil_bridge.campaign.runone
    import hil_bridge.loopback.inprocess
    import hil_bridge.run.build  # noqa: F401
    import sim_core.vehicles._kernels  # noqa: F401  (numba: loads the compiled cache)
    from sim_core.vehicles import build_vehicle

    build_vehicle("slocum-g2").advance(1)
    from sim_core.vehicles.base import Trajectory
    from sim_core.vehicles.fleet import Fleet

    Fleet([build_vehicle("slocum-g2")], parallel=False).advance(1, [Trajectory(2)])  # a batch's fleet loop


def _worker_cpu(client: Any) -> dict[str, float]:
    """CPU seconds (user + system, all threads) of every worker process so far, by worker address."""

    def cpu() -> float:
        import psutil

        t = psutil.Process().cpu_times()
        return float(t.user + t.system)

    try:
        return {str(k): float(v) for k, v in client.run(cpu).items()}
    except Exception:  # a worker going away while asked: its figure is simply missing
        return {}


def batches(indices: list[int], size: int) -> list[list[int]]:
    """The runs in groups of ``size`` (the last one shorter), in order."""
    return [indices[k:k + size] for k in range(0, len(indices), max(1, size))]


def run_serial(spec: CampaignSpec, indices: list[int] | None = None,
               progress: Callable[[int], None] | None = None) -> dict[int, dict[str, Any]]:
    """Every run (batch after batch, ``spec.batch``) in this process (the reference for determinism and
    overhead). Ctrl-C stops it after the runs already complete (returned; the one it interrupted is not)."""
    out: dict[int, dict[str, Any]] = {}
    d = spec.as_dict()
    try:
        for group in batches(list(indices if indices is not None else range(spec.runs)), spec.batch):
            got = run_batch(d, group)  # a batch's runs are on a helper thread: Ctrl-C raises here
            stopped = [r for r in got if r["row"].get("ended_by") in STOP_REASONS]
            for i, r in zip(group, got, strict=True):
                if r not in stopped:
                    out[i] = r
            if progress is not None:
                progress(len(out))
            if stopped:  # a run alone takes Ctrl-C in its own loop and ends "SIGINT": the campaign stops there
                break
    except KeyboardInterrupt:
        pass
    return out


STOP_REASONS = frozenset({"SIGINT", "SIGTERM"})
"""A run's ``ended_by`` when the user stopped it: not a result, and the campaign stops."""


def run_campaign(spec: CampaignSpec, *, workers: int = 2, scheduler: str | None = None, dashboard: bool = False,
                 progress: Progress | None = None, log: Callable[[str], None] = lambda s: None,
                 on_result: Callable[[int, dict[str, Any]], None] | None = None,
                 ) -> tuple[dict[int, dict[str, Any]], dict[str, Any]]:
    """All runs on dask; (results by index, the execution summary)."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ModuleNotFoundError:
        raise HilBridgeError("hil-bridge campaign needs dask.distributed: pip install 'dask[distributed]'") from None
    cluster = None
    t0 = time.perf_counter()
    try:
        if scheduler:
            client = Client(scheduler, timeout=30)
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:8787" if dashboard else None)
            client = Client(cluster)
    except OSError as exc:
        raise HilBridgeError(f"cannot reach the dask scheduler {scheduler or '(local)'}: {exc}") from None
    try:
        if dashboard:
            log(f"dask dashboard: {client.dashboard_link}")
        workers_seen = set(client.scheduler_info()["workers"])
        client.run(preload)  # imports and the compiled kernels' cache, once per worker, before the clock
        startup_s = time.perf_counter() - t0
        cpu0 = _worker_cpu(client)
        key = campaign_key(spec)
        d = client.scatter(spec.as_dict(), broadcast=True)
        groups = batches(list(range(spec.runs)), spec.batch)
        # one task per batch, named by its first run (a batch of one: the run's own index)
        keys = [f"{key}-{g[0]}" for g in groups]
        futures = [client.submit(run_batch, d, g, key=k, pure=False, retries=0)
                   for g, k in zip(groups, keys, strict=True)]
        by_key = {f.key: g for g, f in zip(groups, futures, strict=True)}
        results: dict[int, dict[str, Any]] = {}
        duplicates = 0
        failed: dict[int, str] = {}
        ac = as_completed(futures, with_results=False)
        interrupted = False
        try:
            for fut in ac:
                group = by_key[fut.key]
                workers_seen |= set(client.scheduler_info()["workers"])
                if fut.status == "error":
                    for i in group:
                        failed[i] = repr(fut.exception())
                    continue
                for i, r in zip(group, fut.result(), strict=True):
                    if i in results:
                        duplicates += 1
                        continue
                    results[i] = r
                    if on_result is not None:
                        on_result(i, results[i])
                if progress is not None:
                    progress(len(results))
        except KeyboardInterrupt:  # Ctrl-C: keep what is done, cancel the rest
            interrupted = True
            client.cancel([f for f in futures if not f.done()])
        if progress is not None:
            progress(len(results), final=True)

        def _suspicious(dask_scheduler: Any, keys: list[str]) -> dict[str, int]:
            return {k: int(ts.suspicious) for k in keys if (ts := dask_scheduler.tasks.get(k)) is not None}

        susp = client.run_on_scheduler(_suspicious, keys=keys)
        cpu1 = _worker_cpu(client)
        workers_now = set(client.scheduler_info()["workers"])
        rerun = sorted(i for k, n in susp.items() if n > 0 for i in by_key[k])
        summary = {
            "runs": spec.runs, "batch": spec.batch, "tasks": len(groups), "completed": len(results),
            "interrupted": interrupted,
            "failed": len(failed), "failures": failed,
            "missing": sorted(set(range(spec.runs)) - set(results) - set(failed)),
            "counted_twice": duplicates, "rerun_after_worker_loss": len(rerun), "rerun_indices": rerun,
            "workers_seen": len(workers_seen), "workers_lost": sorted(workers_seen - workers_now),
            "scheduler": scheduler or "LocalCluster 127.0.0.1", "wall_s": round(time.perf_counter() - t0, 3),
            "startup_s": round(startup_s, 3),
            "dashboard": client.dashboard_link if dashboard else None,
            "worker_cpu_s": round(sum(cpu1.get(w, 0.0) - c for w, c in cpu0.items() if w in cpu1), 3),
            "task_cpu_s": round(sum(float(r["row"].get("cpu_s", 0.0)) for r in results.values()), 3),
        }
        for f in futures:
            f.release()
        return results, summary
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
