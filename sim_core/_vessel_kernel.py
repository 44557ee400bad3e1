"""The surface vessel's guidance and kinematics loop, compiled (see :mod:`sim_core.vessel` for the model).

A Python loop costs about 10 us per step, more than the glider's whole 6-DOF step; compiled it is
well under a microsecond. Imported on the vessel's first block, cached on disk by numba.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["run_vessel"]


@numba.njit(cache=True)
def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def run_vessel(  # noqa: PLR0917 (a numba kernel takes plain positional arrays)
    state: npt.NDArray[np.float64],
    limits: npt.NDArray[np.float64],
    tn: float,
    te: float,
    station: bool,
    dt: float,
    t0_ns: int,
    dt_ns: int,
    n_steps: int,
    row0: int,
    t_out: npt.NDArray[np.int64],
    eta_out: npt.NDArray[np.float64],
    nu_out: npt.NDArray[np.float64],
    nu_dot_out: npt.NDArray[np.float64],
    cur_out: npt.NDArray[np.float64],
) -> int:
    """Steps towards (tn, te); returns how many ran (fewer than ``n_steps`` when a waypoint is reached).

    ``state`` = [north, east, psi, speed through water, nu(6)], updated in place; ``limits`` =
    [cruise, max speed, max turn rate rad/s, max accel, waypoint radius, station radius, approach
    time, current north, current east].
    """
    cruise, vmax, rmax, amax = limits[0], limits[1], limits[2], limits[3]
    wp_r, st_r, t_app, cn, ce = limits[4], limits[5], limits[6], limits[7], limits[8]
    n, e, psi, speed = state[0], state[1], state[2], state[3]
    nu_prev = state[4:10].copy()
    max_turn = rmax * dt
    max_dv = amax * dt
    k = 0
    while k < n_steps:
        dn = tn - n
        de = te - e
        dist = math.hypot(dn, de)
        if not station and dist <= wp_r:
            break  # the caller advances to the next waypoint
        if station:
            want = 0.0 if dist <= st_r else min(cruise, dist / t_app)
        else:
            want = cruise
        gn = want * dn / dist if dist > 1e-9 else 0.0
        ge = want * de / dist if dist > 1e-9 else 0.0
        wn = gn - cn
        we = ge - ce
        wspeed = math.hypot(wn, we)
        psi_d = math.atan2(we, wn) if wspeed > 0.05 else psi
        err = _wrap_pi(psi_d - psi)
        turn = max(-max_turn, min(max_turn, err))
        psi = _wrap_pi(psi + turn)
        # throttle back while the bow is far off the wanted course
        u_d = min(wspeed, vmax) * max(0.0, math.cos(err))
        speed += max(-max_dv, min(max_dv, u_d - speed))
        vn = speed * math.cos(psi) + cn
        ve = speed * math.sin(psi) + ce
        n += vn * dt
        e += ve * dt
        cp = math.cos(psi)
        sp = math.sin(psi)
        row = row0 + k
        t_out[row] = t0_ns + (k + 1) * dt_ns
        eta_out[row, 0] = n
        eta_out[row, 1] = e
        eta_out[row, 2] = 0.0
        eta_out[row, 3] = 0.0
        eta_out[row, 4] = 0.0
        eta_out[row, 5] = psi
        nu = np.zeros(6)
        nu[0] = vn * cp + ve * sp
        nu[1] = -vn * sp + ve * cp
        nu[5] = turn / dt
        for j in range(6):
            nu_out[row, j] = nu[j]
            nu_dot_out[row, j] = (nu[j] - nu_prev[j]) / dt
            nu_prev[j] = nu[j]
        cur_out[row, 0] = cn
        cur_out[row, 1] = ce
        cur_out[row, 2] = 0.0
        k += 1
    state[0] = n
    state[1] = e
    state[2] = psi
    state[3] = speed
    state[4:10] = nu_prev
    return k
