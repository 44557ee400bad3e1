"""Benchmarks of issue 15: the fleet kernel and Monte-Carlo campaigns on dask.distributed.

Figures (``hil-bridge bench --only campaign``):

* ``fleet_glider_s_per_s``: simulated glider-seconds per wall second, 10,000 gliders (slocum-g2,
  6-DOF, the default 0.2 s step) diving and climbing with rate-limited actuators, each in its own
  current, stepped by :class:`sim_core.vehicles.fleet.Fleet` (one compiled ``prange`` call over all
  gliders, as many threads as numba has: the machine's cores). ``fleet_glider_s_per_s_dt01`` the same
  at 0.1 s. ``fleet_glider_s_per_cpu_s`` per second of process CPU (the machine is shared).
* ``single_glider_s_per_s``: the same gliders stepped one by one through ``Glider6DOF.advance``
  (one core, the speed of the existing kernel) for comparison.
* ``campaign_batched_runs_per_min`` / ``campaign_unbatched_runs_per_min`` (and ``_cpu_s_per_run``):
  the same missions in this process in batches of 8 (their gliders stepped together by the fleet
  kernel, :mod:`hil_bridge.campaign.batch`) and one by one; ``batch_cpu_saving_pct`` what the batch
  saves in CPU; ``glider_share_of_run_pct``: the CPU of a run's glider advance calls against the
  whole run's (the most any batching of the glider could save); ``block_us_per_glider_alone`` /
  ``_fleet``: CPU per glider and 20-step block one by one and in one fleet call (:func:`block_cost`).
* ``campaign_runs_per_min``: whole missions (``campaign_mission_h`` hours each, the loopback flight
  computer in-process, every sensor of the rig) on a LocalCluster of 2 workers.
* ``campaign_serial_runs_per_min`` the same runs one after the other in this process, and
  ``dask_overhead_pct`` = serial wall time per run against the cluster's wall time x workers
  (100 (t_cluster * workers / t_serial - 1)): what dask costs on top of the runs themselves, IF the
  machine is otherwise idle (on a shared one it measures the neighbours);
  ``dask_overhead_per_task_pct``: the cluster's wall time x workers against the tasks' own wall time;
  ``dask_overhead_cpu_pct``: the CPU of the worker processes (all threads) plus this process (client
  and LocalCluster scheduler) against the CPU of the same runs in one process: the figure a shared
  machine does not distort. ``campaign_cpu_s_per_run`` / ``campaign_serial_cpu_s_per_run``: per run.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

__all__ = ["fleet_throughput", "run"]


def fleet_throughput(n_gliders: int, sim_s: float, dt_s: float = 0.2, mode: str = "6dof") -> dict[str, float]:
    """glider-s per wall s and per CPU s of ``n_gliders`` stepped as a fleet for ``sim_s`` seconds."""
    from sim_core.fields import CurrentProfile
    from sim_core.vehicles import build_vehicle
    from sim_core.vehicles.base import ActuatorSetpoints
    from sim_core.vehicles.fleet import Fleet
    from sim_core.vehicles.glider import InitialState

    rng = np.random.default_rng(15)
    vehicles = []
    for i in range(n_gliders):
        v = build_vehicle("slocum-g2", mode, dt_s=dt_s, initial=InitialState(depth_m=float(rng.uniform(5, 90))))  # type: ignore[arg-type]
        v.set_environment(CurrentProfile.uniform(float(rng.normal(0, 0.1)), float(rng.normal(0, 0.1))))
        v.set_setpoints(ActuatorSetpoints(pump_cc=-250.0 if i % 2 else 250.0, battery_m=0.01 if i % 2 else -0.01))
        vehicles.append(v)
    fleet = Fleet(vehicles)
    fleet.advance(2)  # compile / load the cache outside the timing
    block = round(60.0 / dt_s)
    blocks = max(1, round(sim_s / 60.0))
    w0, c0 = time.perf_counter(), time.process_time()
    for b in range(blocks):
        fleet.SP[:, 0] = np.where(np.arange(n_gliders) % 2 == b % 2, 250.0, -250.0)  # dive / climb flips
        fleet.advance(block)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    gs = n_gliders * blocks * block * dt_s
    return {"glider_s_per_s": gs / wall, "glider_s_per_cpu_s": gs / cpu}


def _single_throughput(n_gliders: int, sim_s: float) -> float:
    from sim_core.vehicles import build_vehicle
    from sim_core.vehicles.base import ActuatorSetpoints

    vs = [build_vehicle("slocum-g2") for _ in range(n_gliders)]
    for v in vs:
        v.set_setpoints(ActuatorSetpoints(pump_cc=-250.0, battery_m=0.01))
        v.advance(2)
    n = round(sim_s / vs[0].dt_s)
    w0 = time.perf_counter()
    for v in vs:
        v.advance(n)
    return n_gliders * n * vs[0].dt_s / (time.perf_counter() - w0)


def run(quick: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {}
    n = 2000 if quick else 10_000
    sim = 120.0 if quick else 600.0
    f = fleet_throughput(n, sim)
    out["fleet_gliders"] = n
    out["fleet_glider_s_per_s"] = round(f["glider_s_per_s"])
    out["fleet_glider_s_per_cpu_s"] = round(f["glider_s_per_cpu_s"])
    f01 = fleet_throughput(n, sim / 2, dt_s=0.1)
    out["fleet_glider_s_per_s_dt01"] = round(f01["glider_s_per_s"])
    out["single_glider_s_per_s"] = round(_single_throughput(20, sim))
    out.update(campaign_figures(quick))
    out.update(block_cost())
    out.update(batch_figures(runs=4 if quick else 8, batch=4 if quick else 8, duration="30m" if quick else "2h"))
    return out


def campaign_figures(quick: bool = False, runs: int | None = None, workers: int = 2) -> dict[str, Any]:
    """Whole 2-hour missions of the loopback rig (every sensor, 6-DOF) on a LocalCluster and serially."""
    from hil_bridge.campaign.execute import preload, run_campaign, run_serial
    from hil_bridge.campaign.spec import spec_from_dict

    n = runs or (2 * workers if quick else 4 * workers)
    spec = spec_from_dict({"name": "bench", "rig": "loopback", "runs": n, "seed": 15, "duration": "2h",
                           "vary": {"tide_phase_deg": [0, 360], "start_sigma_m": 30.0}}, "<bench>")
    w0, c0 = time.perf_counter(), time.process_time()
    res, summ = run_campaign(spec, workers=workers)
    # from the workers' preload to the last result (starting the cluster is in campaign_startup_s)
    t_cluster = time.perf_counter() - w0 - summ["startup_s"]
    c_client = time.process_time() - c0  # this process: the client and the LocalCluster's scheduler
    preload()
    w0, c0 = time.perf_counter(), time.process_time()
    ser = run_serial(spec)
    t_serial = time.perf_counter() - w0
    c_serial = time.process_time() - c0
    sim_h = sum(r["row"].get("mission_time_s", 0.0) for r in res.values()) / 3600.0
    task_s = sum(r["row"]["wall_s"] for r in res.values())
    return {
        "campaign_runs": n, "campaign_workers": workers, "campaign_mission_h": round(sim_h / n, 3),
        "campaign_runs_per_min": round(n / t_cluster * 60.0, 2),
        "campaign_serial_runs_per_min": round(len(ser) / t_serial * 60.0, 2),
        "campaign_wall_s": round(t_cluster, 2), "campaign_serial_wall_s": round(t_serial, 2),
        "campaign_task_s_mean": round(task_s / n, 2),
        "dask_overhead_pct": round(100.0 * (t_cluster * workers / t_serial - 1.0), 1),
        "dask_overhead_per_task_pct": round(100.0 * ((t_cluster * workers - task_s) / task_s), 1),
        "campaign_startup_s": summ["startup_s"],
        "campaign_cpu_s_per_run": round(summ["task_cpu_s"] / n, 2),
        "campaign_serial_cpu_s_per_run": round(c_serial / n, 2),
        # what dask costs in CPU beyond the same runs in one process: workers (all their threads) and
        # the client with the scheduler, against the serial runs' CPU
        "dask_overhead_cpu_pct": round(100.0 * ((summ["worker_cpu_s"] + c_client) / c_serial - 1.0), 1),
        "campaign_complete": summ["completed"] == n and not summ["missing"],
    }


def batch_figures(runs: int = 8, batch: int = 8, duration: str = "2h", repeats: int = 1) -> dict[str, Any]:
    """The same runs in this process unbatched and in batches (their gliders through one fleet call):
    runs per minute of wall and CPU per run of each, and the glider kernel's share of a run."""
    import dataclasses

    from hil_bridge.campaign.execute import preload, run_serial
    from hil_bridge.campaign.spec import spec_from_dict

    spec = spec_from_dict({"name": "bench", "rig": "loopback", "runs": runs, "seed": 15, "duration": duration,
                           "vary": {"tide_phase_deg": [0, 360], "start_sigma_m": 30.0}}, "<bench>")
    preload()
    run_serial(dataclasses.replace(spec, runs=min(2, runs), batch=2, duration_s=60.0))  # fleet kernel cache
    out: dict[str, Any] = {"batch_runs": runs, "batch_size": batch}
    best: dict[int, tuple[float, float]] = {}
    for _ in range(repeats):
        for b in (1, batch):  # interleaved: a neighbour's load falls on both alike
            w0, c0 = time.perf_counter(), time.process_time()
            res = run_serial(dataclasses.replace(spec, batch=b))
            w, c = time.perf_counter() - w0, time.process_time() - c0
            assert all(r["row"]["error"] is None for r in res.values())
            if b not in best or c < best[b][1]:
                best[b] = (w, c)
            if b == batch:
                st = res[0].get("batch", {})
                out["batch_fleet_calls"] = st.get("fleet_calls")
                out["batch_glider_blocks"] = st.get("glider_blocks")
    sim_h = sum(r["row"]["mission_time_s"] for r in res.values()) / 3600.0 / runs
    (w1, c1), (wb, cb) = best[1], best[batch]
    out.update({
        "batch_mission_h": round(sim_h, 3),
        "campaign_unbatched_runs_per_min": round(runs / w1 * 60.0, 2),
        "campaign_batched_runs_per_min": round(runs / wb * 60.0, 2),
        "campaign_unbatched_cpu_s_per_run": round(c1 / runs, 3),
        "campaign_batched_cpu_s_per_run": round(cb / runs, 3),
        "batch_cpu_saving_pct": round(100.0 * (1.0 - cb / c1), 1),
    })
    out.update(glider_share(duration))
    return out


def glider_share(duration: str = "2h") -> dict[str, Any]:
    """CPU of one run and of its glider's kernel calls alone (the advance calls timed inside the run):
    how much any batching of the glider can save at most."""
    from hil_bridge.campaign.runone import run_one
    from hil_bridge.campaign.spec import spec_from_dict

    spec = spec_from_dict({"name": "bench", "rig": "loopback", "runs": 1, "seed": 15, "duration": duration},
                          "<bench>")
    spent = [0.0, 0]

    def timed(v: Any, n: int, tr: Any) -> None:
        c = time.thread_time()
        v.advance(n, tr)
        spent[0] += time.thread_time() - c
        spent[1] += 1

    c0 = time.thread_time()
    r = run_one(spec.as_dict(), 0, stepper=timed)
    run_cpu = time.thread_time() - c0
    assert r["row"]["error"] is None
    return {"run_cpu_s": round(run_cpu, 3), "run_glider_advance_cpu_s": round(spent[0], 4),
            "run_glider_advance_calls": spent[1], "glider_share_of_run_pct": round(100.0 * spent[0] / run_cpu, 2)}


def block_cost(gliders: int = 8, steps: int = 20, blocks: int = 200, repeats: int = 5) -> dict[str, float]:
    """CPU microseconds per glider and block, recorded, each glider in its own 30-row current (new every
    block) over its own 81 x 81 grid: through ``GliderBase.advance`` one by one, and through one
    ``Fleet.advance`` (serial loop) for all: what a campaign batch's fleet call saves per glider-block
    (20 steps = one 4 s control cycle at 0.2 s). Best of ``repeats``."""
    from sim_core.fields import CurrentProfile, SeabedGrid
    from sim_core.vehicles import build_vehicle
    from sim_core.vehicles.base import ActuatorSetpoints, Trajectory
    from sim_core.vehicles.fleet import Fleet
    from sim_core.vehicles.glider import InitialState

    grids = [SeabedGrid(-2000.0, -2000.0, 50.0, 50.0, np.full((81, 81), 80.0 + i)) for i in range(gliders)]
    z = np.linspace(0.0, 100.0, 30)
    profs = [CurrentProfile(z, np.full(30, 0.1 + 1e-5 * b), np.zeros(30), np.zeros(30), np.zeros(3)) for b in range(50)]

    def build() -> list[Any]:
        vs = [build_vehicle("slocum-g2", initial=InitialState(depth_m=5.0 + i)) for i in range(gliders)]
        for v, g in zip(vs, grids, strict=True):
            v.set_setpoints(ActuatorSetpoints(pump_cc=-200.0, battery_m=0.01))
            v.set_environment(profs[0], g)
        return vs

    alone, members = build(), build()
    fleet = Fleet(members, parallel=False)
    ta = [Trajectory(steps + 1) for _ in range(gliders)]
    tf = [Trajectory(steps + 1) for _ in range(gliders)]

    def env(vs: list[Any], b: int) -> None:  # a World's per-block environment, outside the timing
        p = profs[b % 50]
        for v, g in zip(vs, grids, strict=True):
            v._cur = (p.depth_m, p.north_m_s, p.east_m_s, p.down_m_s, p.offset_ned_m_s)
            v._sb_geo, v._sb_z = np.array([g.north0_m, g.east0_m, g.dn_m, g.de_m, 1.0]), g.depth_m

    def one_by_one(b: int) -> float:
        env(alone, b)
        c = time.thread_time()
        for v, t in zip(alone, ta, strict=True):
            t.length = 1
            v.advance(steps, t)
        return time.thread_time() - c

    def together(b: int) -> float:
        env(members, b)
        c = time.thread_time()
        for t in tf:
            t.length = 1
        fleet.advance(steps, tf)
        return time.thread_time() - c

    best = {"alone": math.inf, "fleet": math.inf}
    for _ in range(repeats):
        for name, fn in (("alone", one_by_one), ("fleet", together)):
            best[name] = min(best[name], sum(fn(b) for b in range(blocks)) / blocks / gliders * 1e6)
    return {"block_us_per_glider_alone": round(best["alone"], 1), "block_us_per_glider_fleet": round(best["fleet"], 1),
            "block_steps": steps, "block_gliders": gliders}
