"""Compiled fleet loops: many gliders of one profile stepped in one call (numba ``prange``, lazy import).

Each glider is stepped by the SAME compiled single-glider kernel
(:func:`sim_core.vehicles._kernels.run_6dof` / :func:`~sim_core.vehicles._kernels.run_kinematic`) on its
own rows of the fleet's arrays, so every glider's numbers are bit-for-bit those of a
:class:`~sim_core.vehicles.glider.Glider6DOF` stepped alone (fastmath off in both; the parallel loop
only distributes whole gliders over the threads, it never splits or reorders one glider's arithmetic).
Only this module is compiled with ``parallel=True``; the single-glider kernels are unchanged.

Arrays (N gliders): ``X`` [N, 12], ``ACT`` [N, 6], ``SP`` [N, 4], ``ST`` [N, 4], ``P`` [N, n_params],
``LIM`` [N, 8], the current ``CD``/``CN``/``CE``/``CV`` [N, k] and ``OFF`` [N, 3] (per glider: each
run of a campaign has its own current), ``DIRECT`` bool[N]; the water table ``wc``, the seabed
(``sb_geo``, ``sb_z``) and the step are shared.
"""

# ruff: noqa: PLR0917  (numba kernels take flat arrays positionally)
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sim_core.vehicles._kernels import run_6dof, run_kinematic

__all__ = ["fleet_6dof", "fleet_kinematic"]

@njit(cache=True, parallel=True, error_model="numpy")
def fleet_6dof(  # type: ignore[no-untyped-def]
    n, X, ACT, SP, LIM, DIRECT, P, CD, CN, CE, CV, OFF, wc, sb_geo, sb_z, dt, t0_ns, dt_ns, ST
):
    """Advance every glider of the fleet n steps of the 6-DOF model; returns the new t_ns."""
    N = X.shape[0]
    no_sched = np.zeros((0, 4))
    t_end = t0_ns + n * dt_ns
    # the record arrays are never written (rec False): one set shared by all threads
    o_t = np.zeros(1, dtype=np.int64)
    d6 = np.zeros((1, 6))
    d3 = np.zeros((1, 3))
    d5 = np.zeros((1, 5))
    dc = np.zeros(1, dtype=np.bool_)
    for i in prange(N):
        run_6dof(
            n, X[i], ACT[i], SP[i], LIM[i], DIRECT[i], P[i], CD[i], CN[i], CE[i], CV[i], OFF[i], wc, no_sched,
            sb_geo, sb_z, dt, t0_ns, dt_ns, ST[i], False, o_t, d6, d6, d6, d3, d5, dc,
        )
    return t_end


@njit(cache=True, parallel=True, error_model="numpy")
def fleet_kinematic(  # type: ignore[no-untyped-def]
    n, X, ACT, SP, LIM, DIRECT, P, CD, CN, CE, CV, OFF, wc, sb_geo, sb_z, dt, t0_ns, dt_ns, ST
):
    """Advance every glider of the fleet n steps of the kinematic model; returns the new t_ns."""
    N = X.shape[0]
    no_sched = np.zeros((0, 4))
    t_end = t0_ns + n * dt_ns
    # the record arrays are never written (rec False): one set shared by all threads
    o_t = np.zeros(1, dtype=np.int64)
    d6 = np.zeros((1, 6))
    d3 = np.zeros((1, 3))
    d5 = np.zeros((1, 5))
    dc = np.zeros(1, dtype=np.bool_)
    for i in prange(N):
        run_kinematic(
            n, X[i], ACT[i], SP[i], LIM[i], DIRECT[i], P[i], CD[i], CN[i], CE[i], CV[i], OFF[i], wc, no_sched,
            sb_geo, sb_z, dt, t0_ns, dt_ns, ST[i], False, o_t, d6, d6, d6, d3, d5, dc,
        )
    return t_end
