"""A batch of campaign runs whose gliders advance in lockstep through one fleet kernel.

:func:`run_batch` runs B runs of a campaign in one task: each run is the same :func:`run_one` as
alone (its own World, sensors, in-process flight computer and RunLoop), each in its own greenlet
(``greenlet``: coroutines that switch in about a microsecond, on one OS thread), and the runs'
worlds hand their glider's block to one :class:`FleetStepper` (``World.stepper``) instead of
stepping it themselves. The stepper parks the run and switches to the next; when every live run of
the batch has submitted its glider for the block (a run that has ended, or failed, has left the
group), it steps all of them in one compiled call (:class:`sim_core.vehicles.fleet.Fleet`, each
glider its own step count, current, seabed grid and water table, rows recorded into each world's
trajectory) and resumes them, in index order, every block.

The fleet kernel is bit-for-bit the single-glider kernel on each glider's own numbers, nothing else
is shared between the runs, and the order they are resumed in is fixed, so a run's row depends
only on the spec and its index, never on the batch it was in (tests/hil_bridge/campaign/
test_batch.py: batched rows equal unbatched rows in every numeric field).

Greenlets, not threads: the runs are Python and share one interpreter either way (no parallelism
is lost: dask's worker processes give that), and a thread per run cost a barrier and a GIL
hand-over per run and block (measured once: +6 % CPU per run against unbatched), and runs built in
threads read the DEM (netCDF4/HDF5, not thread-safe) at once, which crashed the process; greenlets
build the runs one after another and switch in about a microsecond. The batch's greenlets run on a
helper thread, as a dask task runs on a worker thread: the run loop then installs no signal handlers
(in the main thread every run would install and restore the process's SIGINT/SIGTERM handlers,
interleaved).

What it saves: one compiled call per block for B gliders instead of B calls through
``GliderBase.advance`` (numba's dispatch of 28 arguments and the Python around it). A run's cost is
mostly its sensors, its flight computer and the run loop, so that is a few per cent at most
(``hil-bridge bench --only campaign``: ``campaign_batched_*`` against ``campaign_unbatched_*``, and
``glider_share_of_run_pct``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

from sim_core.vehicles.base import Trajectory, Vehicle

__all__ = ["FleetStepper", "run_batch"]


class FleetStepper:
    """The lockstep group of a batch's runs: ``stepper(vehicle, n, trajectory)`` for each run's World.

    :meth:`run` runs the batch's tasks as greenlets under the calling one (the hub). Vehicles that
    are not gliders (the surface vessel) are advanced directly, and so is any vehicle stepped from
    outside the batch's greenlets. ``parallel``: the fleet's threads over gliders (numba); off by
    default: a dask worker is already one of several processes on the machine's cores, and for a
    handful of gliders the thread pool's start costs more than it gives (measured: 20x slower).
    """

    def __init__(self, *, parallel: bool = False) -> None:
        self.parallel = parallel
        self._hub: Any = None
        self._pending: list[tuple[Any, Any, int, Trajectory]] = []
        self._fleet: Any = None
        self._rows: dict[int, int] = {}
        self.calls = 0
        """Fleet calls made (one per block of the batch)."""
        self.glider_blocks = 0
        """Glider blocks stepped through the fleet (the calls a batch saved: glider_blocks - calls)."""
        self.fleet_cpu_s = 0.0

    def __call__(self, vehicle: Vehicle, n_steps: int, out: Trajectory) -> None:
        from greenlet import getcurrent

        from sim_core.vehicles.glider import GliderBase

        me = getcurrent()
        if not isinstance(vehicle, GliderBase) or self._hub is None or me is self._hub:
            vehicle.advance(n_steps, out)
            return
        self._pending.append((me, vehicle, n_steps, out))
        err = self._hub.switch()  # back here once the fleet has stepped the block (or failed to)
        if err is not None:
            raise err

    def run(self, tasks: Sequence[Callable[[], Any]]) -> list[tuple[Any, float, float]]:
        """Every task to its end, in lockstep; (result, own CPU s, own wall s) of each, in order. A
        task's CPU and wall are its own stretches between switches plus an equal share of each fleet
        call it was in."""
        from greenlet import getcurrent, greenlet

        self._hub = getcurrent()
        glets = [greenlet(t) for t in tasks]
        out: list[tuple[Any, float, float]] = [(None, 0.0, 0.0)] * len(tasks)
        cpu = [0.0] * len(tasks)
        wall = [0.0] * len(tasks)
        send: dict[int, BaseException | None] = {}
        live = list(range(len(tasks)))
        started: set[int] = set()
        try:
            while live:
                for k in list(live):
                    c0, w0 = time.thread_time(), time.perf_counter()
                    if k in started:
                        r = glets[k].switch(send.pop(k, None))
                    else:
                        started.add(k)
                        r = glets[k].switch()
                    cpu[k] += time.thread_time() - c0
                    wall[k] += time.perf_counter() - w0
                    if glets[k].dead:
                        out[k] = (r, cpu[k], wall[k])
                        live.remove(k)
                if self._pending:
                    c0, w0 = time.thread_time(), time.perf_counter()
                    err = self._step()
                    dc, dw = (time.thread_time() - c0) / len(self._pending), (time.perf_counter() - w0) / len(
                        self._pending)
                    index = {id(g): k for k, g in enumerate(glets)}
                    for g, _, _, _ in self._pending:
                        k = index[id(g)]
                        send[k] = err
                        cpu[k] += dc
                        wall[k] += dw
                    self.fleet_cpu_s += dc * len(self._pending)
                    self._pending.clear()
        finally:
            self._hub = None
        return out

    def _step(self) -> BaseException | None:
        """Every pending glider its block, in one fleet call; the error every run of the block hears."""
        import numpy as np

        from sim_core.vehicles.fleet import Fleet

        try:
            pend = self._pending
            if self._fleet is None or any(id(v) not in self._rows for _, v, _, _ in pend):
                # the first block (or a glider new to the group): the fleet adopts the gliders
                members = [v for _, v, _, _ in pend]
                if self._fleet is not None:
                    members += [v for v in self._fleet.vehicles if id(v) not in {id(m) for m in members}]
                self._fleet = Fleet(members, parallel=self.parallel)
                self._rows = {id(v): i for i, v in enumerate(members)}
            fleet = self._fleet
            nst = np.zeros(fleet.n, dtype=np.int64)
            outs: list[Trajectory | None] = [None] * fleet.n
            for _, v, n, tr in pend:
                r = self._rows[id(v)]
                nst[r] = n
                outs[r] = tr
            fleet.advance(nst, outs)
            self.calls += 1
            self.glider_blocks += len(pend)
        except Exception as exc:  # every run of the block ends with it as its error
            return exc
        return None


def run_batch(spec_d: Mapping[str, Any], indices: list[int], run_dir: str | None = None,
              parallel: bool = False) -> list[dict[str, Any]]:
    """Runs ``indices`` of the campaign, their gliders stepped together; their results, in that order
    (each :func:`run_one`'s, with ``batch``: the batch's fleet calls and glider blocks, beside the row;
    the row's ``cpu_s`` and ``wall_s`` are the run's own share of the batch's)."""
    from hil_bridge.campaign.runone import run_one

    if len(indices) == 1:
        return [run_one(spec_d, indices[0], run_dir)]
    stepper = FleetStepper(parallel=parallel)
    box: dict[str, Any] = {}

    def hub() -> None:
        try:
            box["out"] = stepper.run([partial(run_one, spec_d, i, run_dir, stepper=stepper) for i in indices])
        except BaseException as exc:  # handed to the caller's thread below
            box["error"] = exc

    t = threading.Thread(target=hub, name=f"campaign-batch-{indices[0]}", daemon=True)
    t.start()
    t.join()
    if "error" in box:
        raise box["error"]
    stats = {"runs": len(indices), "fleet_calls": stepper.calls, "glider_blocks": stepper.glider_blocks,
             "fleet_cpu_s": round(stepper.fleet_cpu_s, 4)}
    results = []
    for i, (r, cpu, wall) in zip(indices, box["out"], strict=True):
        if not isinstance(r, dict):  # run_one turns every error into its row: this is a bug, not a lost run
            raise RuntimeError(f"campaign batch: run {i} returned nothing")
        r["row"]["cpu_s"] = cpu
        r["row"]["wall_s"] = wall
        results.append(r | {"batch": stats})
    return results
