"""Compiled per-block sensor arithmetic (numba), for the sensors whose numpy form costs the most.

With numpy each sensor call is tens of small array operations at a few microseconds each, whatever
the block's length: that fixed cost, not the arithmetic, capped a glider with a full suite near
13,000x real time. These kernels take the block's state rows and the noise already drawn from the
sensor's Generator (so the random streams stay numpy's, seeded as before) and write every output
column in one pass. The maths is the one documented in each sensor's module; the tests check the
results against analytic geometry and the truth.

Imported on a sensor's first block; numba caches the machine code on disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["dead_reckon", "dvl_beams", "dvl_solve", "imu_columns", "rotation", "rotations"]

F = npt.NDArray[np.float64]
GRAVITY_M_S2 = 9.80665  # as sim_core.sensors.base


@numba.njit(cache=True)
def rotation(phi: float, th: float, psi: float, r: F) -> None:
    """R_nb (zyx Euler, Fossen eq. 2.18) into ``r`` [3, 3]."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(th), math.sin(th)
    cp, sp = math.cos(psi), math.sin(psi)
    r[0, 0] = cp * ct
    r[0, 1] = -sp * cf + cp * st * sf
    r[0, 2] = sp * sf + cp * cf * st
    r[1, 0] = sp * ct
    r[1, 1] = cp * cf + sf * st * sp
    r[1, 2] = -cp * sf + st * sp * cf
    r[2, 0] = -st
    r[2, 1] = ct * sf
    r[2, 2] = ct * cf


@numba.njit(cache=True)
def rotations(att: F) -> F:
    """R_nb [m, 3, 3] for attitudes [m, 3]: ``sensors.base.rotation_body_to_ned`` in one pass.

    The same products in the same order and the same libm cos/sin as numpy's, so bit-identical
    (tested); a tenth of the cost of numpy's twenty small-array operations for a short block.
    """
    m = att.shape[0]
    r = np.empty((m, 3, 3))
    for k in range(m):
        rotation(att[k, 0], att[k, 1], att[k, 2], r[k])
    return r


@numba.njit(cache=True)
def _mm3(a: F, b: F, out: F) -> None:
    """out = a @ b for 3x3 (explicit loops: no BLAS call for tiny matrices)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@numba.njit(cache=True)
def _mtv3(a: F, v: F, out: F) -> None:
    """out = a^T @ v for 3x3."""
    for j in range(3):
        out[j] = a[0, j] * v[0] + a[1, j] * v[1] + a[2, j] * v[2]


@numba.njit(cache=True)
def imu_columns(  # noqa: PLR0917 (numba kernels take plain positional arrays)
    eta: F, nu: F, nu_dot: F, rows: npt.NDArray[np.intp], noise: F, std: F, bias: F, declination_deg: float,
    resolution_deg: float,
) -> F:
    """[10, m]: roll, pitch, heading true, heading mag (deg), p, q, r, fx, fy, fz (see sensors.inertial).

    ``noise`` [m, 9] standard normals for roll, pitch, heading, 3 gyro, 3 accel; ``std``/``bias`` [4]:
    attitude, heading, gyro, accel.
    """
    m = rows.shape[0]
    out = np.empty((10, m))
    for k in range(m):
        i = rows[k]
        phi, th, psi = eta[i, 3], eta[i, 4], eta[i, 5]
        u, v, w, p, q, r = nu[i, 0], nu[i, 1], nu[i, 2], nu[i, 3], nu[i, 4], nu[i, 5]
        # f = nu_dot + omega x v - R^T (0, 0, g)
        ct = math.cos(th)
        fx = nu_dot[i, 0] + (q * w - r * v) + GRAVITY_M_S2 * math.sin(th)
        fy = nu_dot[i, 1] + (r * u - p * w) - GRAVITY_M_S2 * ct * math.sin(phi)
        fz = nu_dot[i, 2] + (p * v - q * u) - GRAVITY_M_S2 * ct * math.cos(phi)
        roll = math.degrees(phi) + bias[0] + std[0] * noise[k, 0]
        pitch = math.degrees(th) + bias[0] + std[0] * noise[k, 1]
        head = math.degrees(psi) + bias[1] + std[1] * noise[k, 2]
        if resolution_deg > 0:
            roll = round(roll / resolution_deg) * resolution_deg
            pitch = round(pitch / resolution_deg) * resolution_deg
            head = round(head / resolution_deg) * resolution_deg
        head = head % 360.0
        out[0, k] = roll
        out[1, k] = pitch
        out[2, k] = head
        out[3, k] = (head - declination_deg) % 360.0
        out[4, k] = p + bias[2] + std[2] * noise[k, 3]
        out[5, k] = q + bias[2] + std[2] * noise[k, 4]
        out[6, k] = r + bias[2] + std[2] * noise[k, 5]
        out[7, k] = fx + bias[3] + std[3] * noise[k, 6]
        out[8, k] = fy + bias[3] + std[3] * noise[k, 7]
        out[9, k] = fz + bias[3] + std[3] * noise[k, 8]
    return out


@numba.njit(cache=True)
def dvl_beams(eta: F, rows: npt.NDArray[np.intp], body_inst: F, b_inst: F, lever: F) -> tuple[F, F]:
    """Transducer origins and unit beam directions in NED, [4m, 3] each (beam-major within a ping)."""
    m = rows.shape[0]
    origins = np.empty((4 * m, 3))
    dirs = np.empty((4 * m, 3))
    r = np.empty((3, 3))
    rni = np.empty((3, 3))
    o = np.empty(3)
    for k in range(m):
        i = rows[k]
        rotation(eta[i, 3], eta[i, 4], eta[i, 5], r)
        _mm3(r, body_inst, rni)
        for a in range(3):
            o[a] = r[a, 0] * lever[0] + r[a, 1] * lever[1] + r[a, 2] * lever[2]
        for b in range(4):
            for a in range(3):
                origins[4 * k + b, a] = eta[i, a] + o[a]
                dirs[4 * k + b, a] = rni[a, 0] * b_inst[b, 0] + rni[a, 1] * b_inst[b, 1] + rni[a, 2] * b_inst[b, 2]
    return origins, dirs


@numba.njit(cache=True)
def _quantise(x: float, res: float) -> float:
    return round(x / res) * res if res > 0 else x


@numba.njit(cache=True)
def _frames(  # noqa: PLR0917 (numba kernels take plain positional arrays)
    v_inst: F, b_inst: F, b2i: F, ship_inst: F, rni: F, noise: F, k: int, std: float, bias: float, res: float,
    out: F, col: int, with_beam: bool,
) -> None:
    """Beam (optional), instrument, ship and earth 4-vectors of one ping into ``out[col:, k]``."""
    beam = np.empty(4)
    for b in range(4):
        x = -(v_inst[0] * b_inst[b, 0] + v_inst[1] * b_inst[b, 1] + v_inst[2] * b_inst[b, 2])
        beam[b] = _quantise(x + std * noise[k, b] + bias, res)
    inst = np.empty(4)
    for a in range(4):
        inst[a] = b2i[a, 0] * beam[0] + b2i[a, 1] * beam[1] + b2i[a, 2] * beam[2] + b2i[a, 3] * beam[3]
    c = col
    if with_beam:
        for b in range(4):
            out[c + b, k] = beam[b]
        c += 4
    for b in range(4):
        out[c + b, k] = inst[b]
    for a in range(3):
        out[c + 4 + a, k] = ship_inst[a, 0] * inst[0] + ship_inst[a, 1] * inst[1] + ship_inst[a, 2] * inst[2]
    out[c + 7, k] = inst[3]
    out[c + 8, k] = rni[1, 0] * inst[0] + rni[1, 1] * inst[1] + rni[1, 2] * inst[2]  # east
    out[c + 9, k] = rni[0, 0] * inst[0] + rni[0, 1] * inst[1] + rni[0, 2] * inst[2]  # north
    out[c + 10, k] = -(rni[2, 0] * inst[0] + rni[2, 1] * inst[1] + rni[2, 2] * inst[2])  # up
    out[c + 11, k] = inst[3]


@numba.njit(cache=True)
def dvl_solve(  # noqa: PLR0917 (numba kernels take plain positional arrays)
    eta: F, nu: F, cur: F, rows: npt.NDArray[np.intp], ranges: F, dirs: F, bt_noise: F, wt_noise: F,
    body_inst: F, b_inst: F, b2i: F, ship_inst: F, lever: F, cfg: F, water_mode: int,
) -> tuple[F, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Everything but the bookkeeping across pings: [4 + 16 + 12 + 1, m] columns, bottom and water flags.

    Rows of the result: beam ranges (4); bottom track beam, instrument, ship, earth (16); water track
    instrument, ship, earth (12); altitude. ``ranges`` [m, 4] are noisy and quantised already.
    ``cfg`` = [min range, max range, bt std, bt bias, bt resolution, wt std]; ``water_mode`` 0 off,
    1 fallback, 2 always.
    """
    m = rows.shape[0]
    out = np.full((33, m), np.nan)
    bottom = np.zeros(m, dtype=np.bool_)
    water = np.zeros(m, dtype=np.bool_)
    r = np.empty((3, 3))
    rni = np.empty((3, 3))
    v = np.empty(3)
    vi = np.empty(3)
    for k in range(m):
        i = rows[k]
        ok = True
        alt = 0.0
        for b in range(4):
            x = ranges[k, b]
            if not (x >= cfg[0] and x <= cfg[1]):  # nan fails too
                ok = False
            else:
                out[b, k] = x
                alt += x * dirs[4 * k + b, 2]
        bottom[k] = ok
        rotation(eta[i, 3], eta[i, 4], eta[i, 5], r)
        _mm3(r, body_inst, rni)
        # transducer velocity over ground, body frame, then instrument frame (body_inst^T v)
        v[0] = nu[i, 0] + nu[i, 4] * lever[2] - nu[i, 5] * lever[1]
        v[1] = nu[i, 1] + nu[i, 5] * lever[0] - nu[i, 3] * lever[2]
        v[2] = nu[i, 2] + nu[i, 3] * lever[1] - nu[i, 4] * lever[0]
        if ok:
            out[32, k] = alt / 4.0
            _mtv3(body_inst, v, vi)
            _frames(vi, b_inst, b2i, ship_inst, rni, bt_noise, k, cfg[2], cfg[3], cfg[4], out, 4, True)
        wv = (water_mode == 2 or (water_mode == 1 and not ok)) and eta[i, 2] > 0.5
        water[k] = wv
        if wv:
            for a in range(3):  # minus the current in the body frame (R^T c)
                v[a] -= r[0, a] * cur[i, 0] + r[1, a] * cur[i, 1] + r[2, a] * cur[i, 2]
            _mtv3(body_inst, v, vi)
            _frames(vi, b_inst, b2i, ship_inst, rni, wt_noise, k, cfg[5], cfg[3], cfg[4], out, 20, False)
    return out, bottom, water


@numba.njit(cache=True)
def dead_reckon(  # noqa: PLR0917 (numba kernels take plain positional arrays)
    t_ns: npt.NDArray[np.int64], depth: F, pitch: F, psi: F, fix_t: npt.NDArray[np.int64], fix_n: F, fix_e: F,
    state: F, prev_t_ns: int, cfg: F,
) -> tuple[F, F, F]:
    """Dead-reckoned north, east and speed at each update (see sensors.dead_reckoning).

    ``state`` = [north, east, previous depth], updated in place; ``cfg`` = [attack rad, min glide
    rad, max speed, heading bias rad]. A fix inside an update's interval resets the position to the
    fix, and only the part of the interval after the fix is dead-reckoned on top.
    """
    m = t_ns.shape[0]
    north = np.empty(m)
    east = np.empty(m)
    speed = np.empty(m)
    n, e, z_prev = state[0], state[1], state[2]
    t_prev = prev_t_ns
    j = 0
    nf = fix_t.shape[0]
    for k in range(m):
        dt = max((t_ns[k] - t_prev) * 1e-9, 1e-9)
        tail = dt
        while j < nf and fix_t[j] <= t_ns[k]:
            n, e = fix_n[j], fix_e[j]
            tail = (t_ns[k] - fix_t[j]) * 1e-9
            j += 1
        zdot = (depth[k] - z_prev) / dt
        s = 1.0 if zdot > 0 else (-1.0 if zdot < 0 else 0.0)
        gamma = pitch[k] - cfg[0] * s
        sg = 1.0 if gamma > 0 else (-1.0 if gamma < 0 else 0.0)
        u = 0.0
        if sg == -s and s != 0.0 and abs(gamma) >= cfg[1]:
            u = min(abs(zdot) / math.tan(abs(gamma)), cfg[2])
        h = psi[k] + cfg[3]
        n += u * math.cos(h) * tail
        e += u * math.sin(h) * tail
        north[k] = n
        east[k] = e
        speed[k] = u
        t_prev = t_ns[k]
        z_prev = depth[k]
    state[0], state[1], state[2] = n, e, z_prev
    return north, east, speed


@numba.njit(cache=True)
def dvl_bookkeeping(
    t_ns: npt.NDArray[np.int64], bottom: npt.NDArray[np.bool_], earth: F, state: F
) -> tuple[F, F]:
    """Distance made good E, N, U [3, m] and time since the last bottom track [m] (nan: never).

    ``earth`` [3, m] bottom-track E, N, U; ``state`` = [dmg E, N, U, last ping ns, last bottom ns,
    has bottom (0/1), has ping (0/1)], updated in place (ns as float64 keeps 2**53 ns = 104 days
    exact to the ns).
    """
    m = t_ns.shape[0]
    dmg = np.empty((3, m))
    tsb = np.empty(m)
    prev = state[3] if state[6] > 0 else float(t_ns[0])
    for k in range(m):
        t = float(t_ns[k])
        dt = (t - prev) * 1e-9
        if bottom[k]:
            for a in range(3):
                state[a] += earth[a, k] * dt
            state[4] = t
            state[5] = 1.0
        for a in range(3):
            dmg[a, k] = state[a]
        tsb[k] = (t - state[4]) * 1e-9 if state[5] > 0 else np.nan
        prev = t
    state[3] = prev
    state[6] = 1.0
    return dmg, tsb


@numba.njit(cache=True)
def _grid_depth(gz: F, n0: float, e0: float, dn: float, de: float, n: float, e: float) -> float:  # noqa: PLR0917
    """Bilinear depth on a SeabedGrid's arrays; nan outside (as raycast.grid_depth_many)."""
    fi = (n - n0) / dn
    fj = (e - e0) / de
    ni, nj = gz.shape
    if not (fi >= 0.0 and fi <= ni - 1 and fj >= 0.0 and fj <= nj - 1):
        return np.nan
    i = min(int(fi), ni - 2)
    j = min(int(fj), nj - 2)
    ti = fi - i
    tj = fj - j
    return (1 - ti) * ((1 - tj) * gz[i, j] + tj * gz[i, j + 1]) + ti * ((1 - tj) * gz[i + 1, j] + tj * gz[i + 1, j + 1])


@numba.njit(cache=True)
def usbl_fixes(  # noqa: PLR0917 (numba kernels take plain positional arrays)
    xdcr: F, pos: F, noise: F, psi: F, cfg: F, gz: F, grid: F, n_points: int
) -> tuple[F, npt.NDArray[np.int8]]:
    """USBL fixes of one target (see sensors.usbl): [11, m] columns and a path code per ping.

    Columns: slant, bearing, elevation (deg), relative N, E, D, vessel-frame x, y, target depth,
    sigma, one-way travel time. Codes: 1 path open, 0 no path (range, target in air, seabed in the
    way), 2 the path leaves the grid (the caller checks it against the full seabed). ``cfg`` =
    [max range, min target depth, sigma base, sigma range fraction, sound speed]; ``grid`` =
    [north0, east0, dn, de, has grid (0/1)].
    """
    m = xdcr.shape[0]
    out = np.empty((11, m))
    code = np.zeros(m, dtype=np.int8)
    for k in range(m):
        rn = pos[k, 0] - xdcr[k, 0]
        re = pos[k, 1] - xdcr[k, 1]
        rd = pos[k, 2] - xdcr[k, 2]
        slant_true = math.sqrt(rn * rn + re * re + rd * rd)
        c = 1
        if slant_true > cfg[0] or pos[k, 2] < cfg[1]:
            c = 0
        elif grid[4] > 0:
            for p in range(n_points):
                f = (p + 1.0) / (n_points + 1.0)
                z = _grid_depth(gz, grid[0], grid[1], grid[2], grid[3], xdcr[k, 0] + f * rn, xdcr[k, 1] + f * re)
                if math.isnan(z):
                    c = 2
                    break
                if z - (xdcr[k, 2] + f * rd) < 0.0:
                    c = 0
                    break
        code[k] = c
        sigma = cfg[2] + cfg[3] * slant_true
        mn = rn + sigma * noise[k, 0]
        me = re + sigma * noise[k, 1]
        md = rd + sigma * noise[k, 2]
        h = math.hypot(mn, me)
        slant = math.sqrt(h * h + md * md)
        out[0, k] = slant
        out[1, k] = math.degrees(math.atan2(me, mn)) % 360.0
        out[2, k] = math.degrees(math.atan2(md, h))
        out[3, k] = mn
        out[4, k] = me
        out[5, k] = md
        cp, sp = math.cos(psi[k]), math.sin(psi[k])
        out[6, k] = mn * cp + me * sp
        out[7, k] = -mn * sp + me * cp
        out[8, k] = xdcr[k, 2] + md
        out[9, k] = sigma
        out[10, k] = slant / cfg[4]
    return out, code
