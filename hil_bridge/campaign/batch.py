"""A batch of campaign runs whose gliders advance in lockstep through one fleet kernel.

:func:`run_batch` runs B runs of a campaign in one task: each run is the same :func:`run_one` as
alone (its own World, sensors, in-process flight computer and RunLoop) in its own thread, and the
runs' worlds hand their glider's block to one :class:`FleetStepper` (``World.stepper``) instead of
stepping it themselves. The stepper waits until every live run of the batch has submitted its
glider for the block (a run that has ended, or failed, leaves the group), then steps all of them in
one compiled call (:class:`sim_core.vehicles.fleet.Fleet`, each glider its own step count, current,
seabed grid and water table, rows recorded into each world's trajectory) and lets them go on.

The runs are built one at a time (the DEM and environment readers, netCDF4 and HDF5, are not
thread-safe: reading one file from several threads at once crashed the process); what a rig reads
while it flies goes through xarray, which holds its own HDF5 lock. The fleet kernel is bit-for-bit the single-glider kernel on each glider's own numbers, and nothing
else is shared between the threads, so a run's row depends only on the spec and its index, never
on the batch it was in or how the threads interleaved (tests/hil_bridge/campaign/test_batch.py:
batched rows equal unbatched rows in every numeric field).

What it saves: one compiled call per block for B gliders instead of B calls through
``GliderBase.advance`` (numba's dispatch of 28 arguments and the Python around it), against a
barrier and B thread switches per block. A run's cost is mostly its sensors, its flight computer and
the run loop, all Python, and the threads share one interpreter (the GIL): the batch does NOT run
the runs in parallel; dask's worker processes do that. ``hil-bridge bench --only campaign`` measures
the difference (``campaign_batch_*``).
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any

from sim_core.vehicles.base import Trajectory, Vehicle

__all__ = ["FleetStepper", "run_batch"]


class FleetStepper:
    """The lockstep group of a batch's runs: ``stepper(vehicle, n, trajectory)`` for each run's World.

    ``runs``: how many runs will submit (each calls :meth:`leave` once when it has ended, whatever
    happened). Vehicles that are not gliders (the surface vessel) are advanced directly.
    ``parallel``: the fleet's threads over gliders (numba); off by default, as a dask worker is
    already one of several processes on the machine's cores.
    """

    def __init__(self, runs: int, *, parallel: bool = False) -> None:
        self._cv = threading.Condition()
        self._live = runs
        self._pending: dict[int, tuple[Any, int, Trajectory]] = {}
        self._round = 0
        self._errors: dict[int, BaseException] = {}
        self._fleet: Any = None
        self._rows: dict[int, int] = {}
        self.parallel = parallel
        self.calls = 0
        """Fleet calls made (one per block of the batch, more when runs ask different step counts)."""
        self.glider_blocks = 0
        """Glider blocks stepped through the fleet (the calls a batch saved: glider_blocks - calls)."""

    def __call__(self, vehicle: Vehicle, n_steps: int, out: Trajectory) -> None:
        from sim_core.vehicles.glider import GliderBase

        if not isinstance(vehicle, GliderBase):
            vehicle.advance(n_steps, out)
            return
        with self._cv:
            gen = self._round
            if id(vehicle) in self._pending:
                raise RuntimeError("FleetStepper: one glider submitted twice in one block")
            self._pending[id(vehicle)] = (vehicle, n_steps, out)
            if len(self._pending) >= self._live:
                self._step_locked()
            else:
                while self._round == gen:
                    self._cv.wait()
            err = self._errors.get(gen)
        if err is not None:
            raise err

    def leave(self) -> None:
        """A run of the group has ended: the others no longer wait for it."""
        with self._cv:
            self._live -= 1
            if self._pending and len(self._pending) >= self._live:
                self._step_locked()

    def _step_locked(self) -> None:
        """Every pending glider its block, in one fleet call; called with the lock held."""
        import numpy as np

        from sim_core.vehicles.fleet import Fleet

        gen = self._round
        try:
            pend = list(self._pending.values())
            if self._fleet is None or any(id(v) not in self._rows for v, _, _ in pend):
                # the first block (or a glider new to the group): the fleet adopts the gliders
                members = [v for v, _, _ in pend]
                if self._fleet is not None:
                    members += [v for v in self._fleet.vehicles if id(v) not in {id(m) for m in members}]
                self._fleet = Fleet(members, parallel=self.parallel)
                self._rows = {id(v): i for i, v in enumerate(members)}
            fleet = self._fleet
            nst = np.zeros(fleet.n, dtype=np.int64)
            outs: list[Trajectory | None] = [None] * fleet.n
            for v, n, tr in pend:
                r = self._rows[id(v)]
                nst[r] = n
                outs[r] = tr
            fleet.advance(nst, outs)
            self.calls += 1
            self.glider_blocks += len(pend)
        except Exception as exc:  # every run of the block hears it (and ends with it as its error)
            self._errors[gen] = exc
        finally:
            self._pending.clear()
            self._round += 1
            self._cv.notify_all()


def run_batch(spec_d: Mapping[str, Any], indices: list[int], run_dir: str | None = None,
              parallel: bool = False) -> list[dict[str, Any]]:
    """Runs ``indices`` of the campaign, their gliders stepped together; their results, in that order
    (each :func:`run_one`'s, with ``batch``: the batch's fleet calls and glider blocks, beside the row)."""
    from hil_bridge.campaign.runone import run_one

    if len(indices) == 1:
        return [run_one(spec_d, indices[0], run_dir)]
    stepper = FleetStepper(len(indices), parallel=parallel)
    results: dict[int, dict[str, Any]] = {}
    build_lock = threading.Lock()  # one run built at a time: netCDF4/HDF5 readers are not thread-safe

    def one(i: int) -> None:
        try:
            results[i] = run_one(spec_d, i, run_dir, stepper=stepper, build_lock=build_lock)
        finally:
            stepper.leave()

    threads = [threading.Thread(target=one, args=(i,), name=f"campaign-run-{i}", daemon=True) for i in indices]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    missing = [i for i in indices if i not in results]
    if missing:  # run_one turns every error into its row: a missing result is a bug, never a lost run
        raise RuntimeError(f"campaign batch: runs {missing} returned nothing")
    stats = {"runs": len(indices), "fleet_calls": stepper.calls, "glider_blocks": stepper.glider_blocks}
    return [results[i] | {"batch": stats} for i in indices]
