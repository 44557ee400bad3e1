"""Benchmark of the glider models: speed (real-time factor) and integrator accuracy.

Figures (``hil-bridge bench --only model``):

* ``rtf_6dof``, ``rtf_kinematic``: simulated seconds per wall second, one glider on one core, dives and
  climbs with rate-limited actuators, recording every step into a Trajectory (what a run does).
* ``rtf_6dof_cpu``, ``rtf_kinematic_cpu``: the same per second of process CPU time: on a machine
  shared with other work the wall-clock figure measures the neighbours too.
* ``dt_s``: the default step.
* ``ref_error_m_1h``: position error after one simulated hour of dives, climbs and a turn at the
  default step, against scipy's DOP853 (rtol = atol = 1e-11) integrating the SAME compiled derivative,
  restarted at every input change, so that the comparison measures the integrator only.
* ``ref_error_m_1h_2dt``: the same at twice the default step (how much margin the default has).
* ``compile_s`` / ``cache_load_s``: first import-and-call time of the numba kernels in a fresh
  process with an empty cache, and with the cache warm.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

__all__ = ["reference_error_m", "run"]

PROFILE = "slocum-hybrid"

# one dive/climb cycle: (duration s, pump cc, battery m, rudder rad), imposed directly
_SCHEDULE = [
    (600.0, -200.0, 0.010, 0.0),
    (600.0, 200.0, -0.010, 0.10),
    (600.0, -200.0, 0.010, 0.0),
    (600.0, 200.0, -0.010, -0.10),
    (600.0, -200.0, 0.012, 0.0),
    (600.0, 200.0, -0.012, 0.0),
]


def reference_error_m(dt_s: float) -> float:
    """Position error (m) after the one-hour schedule at step ``dt_s`` against DOP853 at 1e-11."""
    from scipy.integrate import solve_ivp

    from sim_core.vehicles import Glider6DOF, InitialState, build_vehicle

    veh = build_vehicle(PROFILE, dt_s=dt_s, initial=InitialState(depth_m=400.0, nu=(0.3, 0, 0, 0, 0, 0)))
    assert isinstance(veh, Glider6DOF)
    x = np.concatenate([veh.eta, veh.nu])
    for dur, pump, bat, rud in _SCHEDULE:
        veh.impose(pump_cc=pump, battery_m=bat, rudder_rad=rud)
        veh.advance(round(dur / veh.dt_s))

        def f(_t: float, y: np.ndarray, pump: float = pump, bat: float = bat, rud: float = rud) -> np.ndarray:
            return veh.derivative_at(y, pump_cc=pump, battery_m=bat, rudder_rad=rud)

        sol = solve_ivp(f, (0.0, dur), x, method="DOP853", rtol=1e-11, atol=1e-11)
        x = sol.y[:, -1].copy()
    return float(np.linalg.norm(veh.eta[:3] - x[:3]))


def _rtf(mode: str, sim_s: float) -> tuple[float, float]:
    """(wall-clock, process-CPU) real-time factors, best of 3."""
    from sim_core.vehicles import ActuatorSetpoints, InitialState, Trajectory, build_vehicle

    veh = build_vehicle(PROFILE, mode=mode, initial=InitialState(depth_m=500.0))  # type: ignore[arg-type]
    n = round(sim_s / veh.dt_s)
    block = 6000  # 10 min per block at 0.1 s: setpoints change between blocks, as a flight computer's
    out = Trajectory(block)
    veh.advance(10)  # compile/load outside the timing
    best = float("inf")
    best_cpu = float("inf")
    for _rep in range(3):
        t0 = time.perf_counter()
        c0 = time.process_time()
        done = 0
        k = 0
        while done < n:
            dive = k % 2 == 0
            veh.set_setpoints(ActuatorSetpoints(pump_cc=-200.0 if dive else 200.0, battery_m=0.01 if dive else -0.01))
            m = min(block, n - done)
            out.length = 0
            veh.advance(m, out)
            done += m
            k += 1
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return n * veh.dt_s / best, n * veh.dt_s / best_cpu


def _compile_times() -> tuple[float, float]:
    code = (
        "import time; t=time.perf_counter();"
        "from sim_core.vehicles import build_vehicle;"
        f"v=build_vehicle('{PROFILE}'); v.advance(2);"
        f"k=build_vehicle('{PROFILE}', mode='kinematic'); k.advance(2);"
        "print(time.perf_counter()-t)"
    )
    times = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for _ in range(2):  # first: compile into the empty cache; second: load from it
            res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
            times.append(float(res.stdout.strip().splitlines()[-1]))
    return times[0], times[1]


def run(quick: bool) -> dict[str, Any]:
    from sim_core.vehicles import DEFAULT_DT_S

    sim_s = 3600.0 if quick else 6 * 3600.0
    compile_s, cache_load_s = _compile_times()
    rtf6, rtf6_cpu = _rtf("6dof", sim_s)
    rtfk, rtfk_cpu = _rtf("kinematic", sim_s)
    return {
        "dt_s": DEFAULT_DT_S,
        "rtf_6dof": round(rtf6),
        "rtf_6dof_cpu": round(rtf6_cpu),
        "rtf_kinematic": round(rtfk),
        "rtf_kinematic_cpu": round(rtfk_cpu),
        "ref_error_m_1h": reference_error_m(DEFAULT_DT_S),
        "ref_error_m_1h_2dt": reference_error_m(2 * DEFAULT_DT_S),
        "compile_s": round(compile_s, 2),
        "cache_load_s": round(cache_load_s, 2),
    }
