"""Compiled whole-loop kernels of the 6-DOF and kinematic glider models (numba, imported lazily).

Nothing outside :mod:`sim_core.vehicles` should import this module: it pulls in numba (about 0.3 s
from its cache, a few seconds to compile on first use), so :mod:`sim_core.vehicles.glider` imports it
only when a vehicle is built, and ``hil-bridge --help`` never does.

Every kernel is ``@njit(cache=True, error_model="numpy")`` with fastmath OFF: no reassociation of
floating-point sums, so a run is bit-for-bit repeatable on one machine and build, and the compiled
code computes exactly what this source says. ``error_model="numpy"`` makes a float division by zero
give IEEE inf/nan instead of raising: the same numbers, without a zero test and an exception path
at every division (about 30 % of a step's cost); divisions that can meet a zero are guarded.

The helpers of a 6-DOF step that neither allocate nor return an array (``_deriv``, ``_thrust``,
``_contact``, ``_step_actuators``, ``_actuators_for_step``, ``_mass_props_into``, ``_invert6``) are
compiled with ``_nrt=False``: no reference counting of their array arguments, which the caller keeps
alive. Numba otherwise increments and decrements the counts of several arguments at every call (five
pairs per derivative), each a locked atomic instruction that also stalls the pipeline; in a fleet
every glider's rows are views of one array, so both threads would hit the same counts. Numba does the
same in its own hot helpers (``numba/cpython/unicode.py``, "Disable RefCt for performance"). The
arithmetic is untouched: 11 % fewer instructions per step, 12-20 % faster (issue 15's note).

Units: SI throughout (m, s, kg, N, rad), except the pump, which the actuator arrays carry in cc as the
flight computer reads it (``pump_cc``); the kernels convert to m^3 where they use it.

Layout of the arrays shared with :mod:`sim_core.vehicles.glider`:

* ``x`` float64[12]: eta (north, east, down m; roll, pitch, yaw rad) then nu over ground
  (u, v, w m/s; p, q, r rad/s).
* ``act`` float64[6]: achieved pump_cc, battery_m, rudder_rad, thrust_n, thruster_w, thruster command.
* ``sp`` float64[4]: setpoints pump_cc, battery_m, rudder_rad, thruster command in [-1, 1]
  (in direct mode the 4th is the thrust FORCE in N, imposed as such).
* ``lim`` float64[8]: pump_min_cc, pump_max_cc, pump_rate_cc_s, battery_min_m, battery_max_m,
  battery_rate_m_s, rudder_max_rad, rudder_rate_rad_s.
* ``st`` float64[4]: in_contact (0/1), contact events so far, cached kinematic pitch, its glide angle.
* ``wc`` float64[k, 3]: the water column the dynamics see, rows (depth m, in-situ density kg/m^3,
  temperature deg C) by ascending depth, linear between rows and constant beyond the ends. k = 0
  means the profile's constant ``rho`` at the reference temperature: the numbers are then exactly
  those of a model without a water column (the same operations in the same order).
* ``sched`` float64[ns, 4]: a per-step actuator schedule (pump_cc, battery_m, rudder_rad, pitch_rad):
  with ns > 0, step k takes row k as its setpoints before the actuators move (imposed as they are in
  direct mode, through the ranges and rates otherwise); the pitch column, when not NaN, imposes the
  pitch of the kinematic model (the 6-DOF pitch is a state and ignores it). ns = 0: no schedule.
"""

# ruff: noqa: PLR0917  (numba kernels take flat arrays positionally: no keyword or object passing in nopython)
from __future__ import annotations

import math
from types import FunctionType

import numpy as np
from numba import njit, prange

from sim_core.vehicles._layout import (
    P_A,
    P_A_P,
    P_A_Q,
    P_A_R,
    P_A_U,
    P_A_V,
    P_A_W,
    P_B,
    P_BALLAST_AREA,
    P_BALLAST_CENTROID_FACTOR,
    P_BATTERY_ZERO,
    P_CD0,
    P_CD2,
    P_CL1,
    P_CL2,
    P_CM1,
    P_COMPRESSIBILITY,
    P_D_P,
    P_D_Q,
    P_D_R,
    P_D_U,
    P_D_V,
    P_D_W,
    P_DAMPING_ON,
    P_G,
    P_HULL_AREA,
    P_HYDRO_ON,
    P_K_IXX,
    P_K_IYY,
    P_KIN_CD0,
    P_KIN_CD1,
    P_KIN_FLOAT_Z,
    P_KIN_LIFT,
    P_KIN_PITCH0,
    P_KIN_PITCH_B,
    P_KIN_PITCH_P,
    P_KIN_PITCH_TAU,
    P_KIN_S,
    P_KIN_TURN,
    P_L_REF,
    P_M_H,
    P_M_S,
    P_M_W0,
    P_RHO,
    P_RUD_AREA,
    P_RUD_CD0,
    P_RUD_SLOPE,
    P_RUD_X,
    P_RUD_Z,
    P_SURFACE_ON,
    P_T_REF,
    P_THERMAL_EXPANSION,
    P_THR_A,
    P_THR_B,
    P_THR_C,
    P_THR_DISK_AREA,
    P_THR_ETA,
    P_V_HULL,
    P_WING_AREA,
    P_WING_CD0,
    P_WING_CD2,
    P_WING_ROLL,
    P_WING_SLOPE,
    P_WING_X,
    P_X_CB,
    P_X_H,
    P_X_S0,
    P_X_W0,
    P_Y_CB,
    P_Y_CG,
    P_Z_CB,
    P_Z_CG,
)

__all__ = [
    "LAYOUT_VERSION", "fleet_parallel", "fleet_serial", "mass_props", "rhs_6dof", "run_6dof", "run_kinematic",
    "steady_glide", "steady_glide_in",
]

LAYOUT_VERSION = 3  # bump with any change to _layout.py: numba's cache is keyed on THIS file

_CC = 1e-6  # m^3 per cc

# the step's helpers that neither allocate nor return an array: no reference counting (module docstring)
_njit_no_refcount = njit(cache=True, error_model="numpy", _nrt=False)  # type: ignore[call-overload]


# ----------------------------------------------------------------------------------------------- helpers
@njit(cache=True, error_model="numpy")
def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True, error_model="numpy")
def _current(z, cd, cn, ce, cv, off):  # type: ignore[no-untyped-def]
    """Water velocity (NED) at depth z and its depth gradient, from the CurrentProfile table.

    Linear between rows, constant beyond the ends (gradient zero there), plus the uniform offset.
    Returns (vn, ve, vd, dvn/dz, dve/dz, dvd/dz): a tuple, so the hot loop allocates nothing.
    """
    n = cd.shape[0]
    if n == 1 or z <= cd[0]:
        return cn[0] + off[0], ce[0] + off[1], cv[0] + off[2], 0.0, 0.0, 0.0
    if z >= cd[n - 1]:
        return cn[n - 1] + off[0], ce[n - 1] + off[1], cv[n - 1] + off[2], 0.0, 0.0, 0.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:  # bisection: cd[lo] <= z < cd[hi]
        mid = (lo + hi) // 2
        if cd[mid] <= z:
            lo = mid
        else:
            hi = mid
    i = lo
    h = cd[i + 1] - cd[i]
    t = (z - cd[i]) / h
    gn = (cn[i + 1] - cn[i]) / h
    ge = (ce[i + 1] - ce[i]) / h
    gd = (cv[i + 1] - cv[i]) / h
    return (
        cn[i] + t * (cn[i + 1] - cn[i]) + off[0],
        ce[i] + t * (ce[i + 1] - ce[i]) + off[1],
        cv[i] + t * (cv[i + 1] - cv[i]) + off[2],
        gn,
        ge,
        gd,
    )


@njit(cache=True, error_model="numpy")
def _water(z, wc):  # type: ignore[no-untyped-def]
    """In-situ density (kg/m^3) and temperature (deg C) at depth z from the ``wc`` table (k >= 1 rows)."""
    n = wc.shape[0]
    if n == 1 or z <= wc[0, 0]:
        return wc[0, 1], wc[0, 2]
    if z >= wc[n - 1, 0]:
        return wc[n - 1, 1], wc[n - 1, 2]
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if wc[mid, 0] <= z:
            lo = mid
        else:
            hi = mid
    t = (z - wc[lo, 0]) / (wc[hi, 0] - wc[lo, 0])
    return wc[lo, 1] + t * (wc[hi, 1] - wc[lo, 1]), wc[lo, 2] + t * (wc[hi, 2] - wc[lo, 2])


@njit(cache=True, error_model="numpy")
def _hull_volume(P, z, depth_p, wc):  # type: ignore[no-untyped-def]
    """(water density, hull volume) at depth z: the volume shrinks with the pressure (compressibility,
    1/Pa, on the nominal hydrostatic pressure) and grows with the water temperature over the reference
    (volumetric thermal expansion, 1/K), as in Merckelbach et al. (2019, eq. 2) with a thermal term."""
    if wc.shape[0] == 0:
        return P[P_RHO], P[P_V_HULL] * (1.0 - P[P_COMPRESSIBILITY] * depth_p)
    rho_w, t_w = _water(z, wc)
    vol = P[P_V_HULL] * (1.0 - P[P_COMPRESSIBILITY] * depth_p) * (1.0 + P[P_THERMAL_EXPANSION] * (t_w - P[P_T_REF]))
    return rho_w, vol


@njit(cache=True, error_model="numpy")
def _seabed(north, east, sb_geo, sb_z):  # type: ignore[no-untyped-def]
    """Bilinear seabed depth (m) from the SeabedGrid, nan outside it or when there is none."""
    if sb_geo[4] == 0.0:
        return math.nan
    fi = (north - sb_geo[0]) / sb_geo[2]
    fj = (east - sb_geo[1]) / sb_geo[3]
    ni = sb_z.shape[0]
    nj = sb_z.shape[1]
    if not (fi >= 0.0 and fi <= ni - 1 and fj >= 0.0 and fj <= nj - 1):
        return math.nan
    i = min(int(fi), ni - 2)
    j = min(int(fj), nj - 2)
    ti = fi - i
    tj = fj - j
    return (1.0 - ti) * ((1.0 - tj) * sb_z[i, j] + tj * sb_z[i, j + 1]) + ti * (
        (1.0 - tj) * sb_z[i + 1, j] + tj * sb_z[i + 1, j + 1]
    )


@njit(cache=True, error_model="numpy")
def submerged_fraction(z, b):  # type: ignore[no-untyped-def]
    """Fraction of the hull volume below the free surface, the hull taken as a level cylinder of radius b.

    Circular-segment area (h = z + b of the section under water): (s - sin s) / (2 pi), s = 2 acos(-z/b).
    C1-smooth, 1 for z >= b, 0 for z <= -b. Pitch is ignored at the surface (a surfaced glider lies
    nearly level), which is what lets a buoyant glider float with its antenna out instead of rising
    out of the water with a constant buoyancy.
    """
    if z >= b:
        return 1.0
    if z <= -b:
        return 0.0
    s = 2.0 * math.acos(-z / b)
    return (s - math.sin(s)) / (2.0 * math.pi)


@_njit_no_refcount
def _step_actuators(act, sp, lim, direct, dt):  # type: ignore[no-untyped-def]
    """Move the achieved actuators towards their setpoints within range and rate; True if any moved.

    Direct mode (the published verification cases): the setpoints are imposed as they are, no range
    and no rate, and the 4th setpoint is the thrust force in N.
    """
    old0 = act[0]
    old1 = act[1]
    old2 = act[2]
    old5 = act[5]
    if direct:
        act[0] = sp[0]
        act[1] = sp[1]
        act[2] = sp[2]
        act[5] = sp[3]
    else:
        target = _clamp(sp[0], lim[0], lim[1])
        act[0] += _clamp(target - act[0], -lim[2] * dt, lim[2] * dt)
        target = _clamp(sp[1], lim[3], lim[4])
        act[1] += _clamp(target - act[1], -lim[5] * dt, lim[5] * dt)
        target = _clamp(sp[2], -lim[6], lim[6])
        act[2] += _clamp(target - act[2], -lim[7] * dt, lim[7] * dt)
        act[5] = _clamp(sp[3], -1.0, 1.0)  # thruster: electronic, no rate limit worth modelling
    return act[0] != old0 or act[1] != old1 or act[2] != old2 or act[5] != old5


@_njit_no_refcount
def _actuators_for_step(k, act, sp, lim, direct, dt, sched):  # type: ignore[no-untyped-def]
    """Step k's actuators: its schedule row as the setpoints (when there is a schedule), then
    :func:`_step_actuators`; True if any actuator moved."""
    if sched.shape[0] > 0:
        sp[0] = sched[k, 0]
        sp[1] = sched[k, 1]
        sp[2] = sched[k, 2]
    return _step_actuators(act, sp, lim, direct, dt)


@_njit_no_refcount
def _thrust(P, cmd, u_rel, direct):  # type: ignore[no-untyped-def]
    """Thrust along body x (N) and electrical power (W) for a thruster command at relative speed u_rel.

    Power from the profile's quadratic curve P = a x^2 + b x + c in |x| (zero when off); thrust from
    Rankine-Froude actuator-disk momentum theory: shaft power eta*P = T (V + v_i), T = 2 rho A v_i (V + v_i),
    i.e. 2 rho A s^2 (s - V) = eta P for s = V + v_i, solved by Newton from above (monotone, 8 steps).
    Reverse thrust is taken as symmetric.
    """
    if direct:
        return cmd, 0.0
    x = abs(cmd)
    if x == 0.0:
        return 0.0, 0.0
    p_el = P[P_THR_A] * x * x + P[P_THR_B] * x + P[P_THR_C]
    if p_el <= 0.0:
        return 0.0, 0.0
    ps = P[P_THR_ETA] * p_el
    k = 2.0 * P[P_RHO] * P[P_THR_DISK_AREA]
    v = u_rel if u_rel > 0.0 else 0.0
    s = v + (ps / k) ** (1.0 / 3.0)
    for _ in range(8):
        gs = k * s * s * (s - v) - ps
        dg = k * (3.0 * s * s - 2.0 * s * v)
        s -= gs / dg
    t = ps / s
    return (t if cmd > 0.0 else -t), p_el


@_njit_no_refcount
def _invert6(M, out):  # type: ignore[no-untyped-def]
    """Gauss-Jordan inverse with partial pivoting of a 6x6 (M is overwritten)."""
    for i in range(6):
        for j in range(6):
            out[i, j] = 1.0 if i == j else 0.0
    for c in range(6):
        piv = c
        best = abs(M[c, c])
        for r in range(c + 1, 6):
            if abs(M[r, c]) > best:
                best = abs(M[r, c])
                piv = r
        if piv != c:
            for j in range(6):
                tmp = M[c, j]
                M[c, j] = M[piv, j]
                M[piv, j] = tmp
                tmp = out[c, j]
                out[c, j] = out[piv, j]
                out[piv, j] = tmp
        d = 1.0 / M[c, c]
        for j in range(6):
            M[c, j] *= d
            out[c, j] *= d
        for r in range(6):
            if r != c:
                f = M[r, c]
                if f != 0.0:
                    for j in range(6):
                        M[r, j] -= f * M[c, j]
                        out[r, j] -= f * out[c, j]


@njit(cache=True, error_model="numpy")
def mass_props(P, pump_cc, battery_m, rudder_rad, Minv, mp):  # type: ignore[no-untyped-def]
    """Mass, centre of gravity and the inverse of M = M_RB + M_A for the current actuator positions.

    ``mp`` receives [m, x_cg, y_cg, z_cg, Ixx, Iyy, Izz, cos(rudder), sin(rudder)]. Allocates M; the
    integrator calls :func:`_mass_props_into` with a scratch M of its own instead.
    """
    _mass_props_into(P, pump_cc, battery_m, rudder_rad, np.empty((6, 6)), Minv, mp)


@_njit_no_refcount
def _mass_props_into(P, pump_cc, battery_m, rudder_rad, M, Minv, mp):  # type: ignore[no-untyped-def]
    """:func:`mass_props` with M = M_RB + M_A built in the caller's scratch ``M`` [6, 6] (overwritten):
    a step whose actuators move then allocates nothing.

    * Variable mass (spec; Choi et al. 2022): m = m_h + m_s + m_w, m_w = m_w0 - rho V_p.
    * CG moves with battery and ballast water; the water column, filled from its fixed forward end,
      moves its centroid by HALF the added length: x_w = x_w0 + f V_p / (pi r_w^2), f = 0.5 (the paper
      used the full length, f = 1; a profile parameter).
    * Inertia of a prolate spheroid about the body origin, diagonal: Ixx = kx m b^2, Iyy = Izz =
      ky m (a^2 + b^2); (kx, ky) = (8/15, 4/15) as printed by Choi et al. or (2/5, 1/5) for a solid spheroid.
    * M_RB: Fossen (2011) eq. 3.44, [[m I, -m S(r_g)], [m S(r_g), I_o]]; M_A diagonal at the CB (the
      body origin: the centroid of the displaced volume), Lamb (1932) / Fossen (2011) sec. 6.3.
    """
    rho = P[P_RHO]
    vp = pump_cc * _CC
    m_w = P[P_M_W0] - rho * vp
    m_w = max(m_w, 0.0)
    m_h = P[P_M_H]
    m_s = P[P_M_S]
    m = m_h + m_s + m_w
    # the flight computer's battery zero need not be the trim point (a Slocum's is not): battery_zero
    x_s = P[P_X_S0] + battery_m + P[P_BATTERY_ZERO]
    x_w = P[P_X_W0] + P[P_BALLAST_CENTROID_FACTOR] * vp / P[P_BALLAST_AREA]
    xg = (P[P_X_H] * m_h + x_s * m_s + x_w * m_w) / m
    yg = P[P_Y_CG]  # lateral CG offset (a glider with a list); 0 in a symmetric hull
    zg = P[P_Z_CG]
    a = P[P_A]
    b = P[P_B]
    ixx = P[P_K_IXX] * m * b * b
    iyy = P[P_K_IYY] * m * (a * a + b * b)
    for i in range(6):
        for j in range(6):
            M[i, j] = 0.0
    M[0, 0] = m + P[P_A_U]
    M[1, 1] = m + P[P_A_V]
    M[2, 2] = m + P[P_A_W]
    M[3, 3] = ixx + P[P_A_P]
    M[4, 4] = iyy + P[P_A_Q]
    M[5, 5] = iyy + P[P_A_R]
    # -m S(r_g) upper right, m S(r_g) lower left (symmetric)
    M[0, 4] = m * zg
    M[0, 5] = -m * yg
    M[1, 3] = -m * zg
    M[1, 5] = m * xg
    M[2, 3] = m * yg
    M[2, 4] = -m * xg
    for i in range(3):
        for j in range(3, 6):
            M[j, i] = M[i, j]
    _invert6(M, Minv)
    mp[0] = m
    mp[1] = xg
    mp[2] = yg
    mp[3] = zg
    mp[4] = ixx
    mp[5] = iyy
    mp[6] = iyy
    mp[7] = math.cos(rudder_rad)
    mp[8] = math.sin(rudder_rad)


# ----------------------------------------------------------------------------------------- 6-DOF model
@_njit_no_refcount
def _deriv(x, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, dx, aux):  # type: ignore[no-untyped-def]
    """dx/dt of the 6-DOF state for fixed actuators; aux <- [thrust_n, thruster_w, current n, e, d].

    Equations of motion in Fossen's form with an ocean current (Fossen 2011, sec. 10.3, eq. 10.1 form):
        M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D nu_r + g(eta) = tau,
    nu over ground, nu_r = nu - nu_c, nu_c = [R^T v_c(z), 0]. The current varies with depth, so
    nu_c_dot = -omega x nu_c + R^T (dv_c/dz) z_dot, and (M_RB + M_A) nu_dot = ... + M_A nu_c_dot.
    """
    g0 = P[P_G]
    rho = P[P_RHO]
    phi = x[3]
    th = x[4]
    psi = x[5]
    cph = math.cos(phi)
    sph = math.sin(phi)
    cth = math.cos(th)
    sth = math.sin(th)
    cps = math.cos(psi)
    sps = math.sin(psi)
    # J1: zyx rotation body -> NED (Fossen 2011 eq. 2.18)
    r00 = cps * cth
    r01 = -sps * cph + cps * sth * sph
    r02 = sps * sph + cps * cph * sth
    r10 = sps * cth
    r11 = cps * cph + sph * sth * sps
    r12 = -cps * sph + sth * sps * cph
    r20 = -sth
    r21 = cth * sph
    r22 = cth * cph
    u = x[6]
    v = x[7]
    w = x[8]
    p = x[9]
    q = x[10]
    r = x[11]
    xn = r00 * u + r01 * v + r02 * w
    xe = r10 * u + r11 * v + r12 * w
    xd = r20 * u + r21 * v + r22 * w
    z = x[2]

    vcn, vce, vcd, dvn, dve, dvd = _current(z, cd, cn, ce, cv, off)
    # current in body axes and its rate of change seen from the body
    c0 = r00 * vcn + r10 * vce + r20 * vcd
    c1 = r01 * vcn + r11 * vce + r21 * vcd
    c2 = r02 * vcn + r12 * vce + r22 * vcd
    g0n = dvn * xd
    g1n = dve * xd
    g2n = dvd * xd
    cd0_ = -(q * c2 - r * c1) + r00 * g0n + r10 * g1n + r20 * g2n
    cd1_ = -(r * c0 - p * c2) + r01 * g0n + r11 * g1n + r21 * g2n
    cd2_ = -(p * c1 - q * c0) + r02 * g0n + r12 * g1n + r22 * g2n
    ur = u - c0
    vr = v - c1
    wr = w - c2

    m = mp[0]
    xg = mp[1]
    yg = mp[2]
    zg = mp[3]
    # C_RB(nu) nu, linear-velocity-independent form of Fossen (2011) Thm 3.2 / eq. 3.46:
    # a = m (nu1 + omega x r_g), b = m r_g x nu1 + I_o omega; C nu = [omega x a, nu1 x a + omega x b]
    a0 = m * (u + q * zg - r * yg)
    a1 = m * (v + r * xg - p * zg)
    a2 = m * (w + p * yg - q * xg)
    b0 = m * (yg * w - zg * v) + mp[4] * p
    b1 = m * (zg * u - xg * w) + mp[5] * q
    b2 = m * (xg * v - yg * u) + mp[6] * r
    f0 = -(q * a2 - r * a1)
    f1 = -(r * a0 - p * a2)
    f2 = -(p * a1 - q * a0)
    f3 = -(v * a2 - w * a1) - (q * b2 - r * b1)
    f4 = -(w * a0 - u * a2) - (r * b0 - p * b2)
    f5 = -(u * a1 - v * a0) - (p * b1 - q * b0)
    # C_A(nu_r) nu_r, same structure with the diagonal M_A (Fossen 2011 eq. 6.43); gives the Munk moment
    aa0 = P[P_A_U] * ur
    aa1 = P[P_A_V] * vr
    aa2 = P[P_A_W] * wr
    ba0 = P[P_A_P] * p
    ba1 = P[P_A_Q] * q
    ba2 = P[P_A_R] * r
    f0 -= q * aa2 - r * aa1
    f1 -= r * aa0 - p * aa2
    f2 -= p * aa1 - q * aa0
    f3 -= (vr * aa2 - wr * aa1) + (q * ba2 - r * ba1)
    f4 -= (wr * aa0 - ur * aa2) + (r * ba0 - p * ba2)
    f5 -= (ur * aa1 - vr * aa0) + (p * ba1 - q * ba0)
    # M_A nu_c_dot: the added mass follows the water, not the ground
    f0 += P[P_A_U] * cd0_
    f1 += P[P_A_V] * cd1_
    f2 += P[P_A_W] * cd2_

    # hydrostatics with a free surface and hull compressibility; Fossen (2011) eq. 4.6 (g(eta); tau = -g)
    W = m * g0
    # (the water column's in-situ density at the hull's own depth when one is set: wc)
    depth_p = rho * g0 * (z if z > 0.0 else 0.0)
    rho_w, vol = _hull_volume(P, z, depth_p, wc)
    frac = submerged_fraction(z, P[P_B]) if P[P_SURFACE_ON] != 0.0 else 1.0
    B = rho_w * g0 * vol * frac
    xb = P[P_X_CB]
    yb = P[P_Y_CB]
    zb = P[P_Z_CB]
    f0 -= (W - B) * sth
    f1 -= -(W - B) * cth * sph
    f2 -= -(W - B) * cth * cph
    f3 -= -(yg * W - yb * B) * cth * cph + (zg * W - zb * B) * cth * sph
    f4 -= (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cph
    f5 -= -(xg * W - xb * B) * cth * sph - (yg * W - yb * B) * sth

    # linear damping, negative coefficients: tau_D = diag(X_u..N_r) nu_r opposes motion (the paper's
    # -diag{} of negative values would feed energy in)
    if P[P_DAMPING_ON] != 0.0:
        f0 += P[P_D_U] * ur
        f1 += P[P_D_V] * vr
        f2 += P[P_D_W] * wr
        f3 += P[P_D_P] * p
        f4 += P[P_D_Q] * q
        f5 += P[P_D_R] * r

    if act[5] == 0.0 and not direct:
        # thruster off: what _thrust returns, without a call (its ABI spills every live register)
        thrust = 0.0
        p_el = 0.0
    else:
        thrust, p_el = _thrust(P, act[5], ur, direct)
    f0 += thrust

    if P[P_HYDRO_ON] != 0.0:
        half_rho = 0.5 * rho_w
        # hull (Graver 2005 fits, alpha in rad), written in slender-body forms that equal the fits to
        # second order in alpha but stay bounded at large angles (from rest a heavy glider first sinks
        # broadside): C_L = cl1 s c + cl2 s|s| c, C_D = cd0 + cd2 (s_a^2 + s_b^2), C_M = cm1 s c,
        # s = sin(alpha), c = cos(alpha). The pitch-plane lift/moment (spec's tau_H) has a yaw-plane
        # twin from the sideslip, the hull being a body of revolution.
        vxz2 = ur * ur + wr * wr
        vxy2 = ur * ur + vr * vr
        v2 = vxz2 + vr * vr
        if v2 > 1e-18:
            vv = math.sqrt(v2)
            qa = half_rho * v2 * P[P_HULL_AREA]
            sa = 0.0
            ca = 1.0
            if vxz2 > 1e-18:
                vxz = math.sqrt(vxz2)
                sa = wr / vxz
                ca = ur / vxz
            sb = 0.0
            cb = 1.0
            if vxy2 > 1e-18:
                vxy = math.sqrt(vxy2)
                sb = vr / vxy
                cb = ur / vxy
            cdh = P[P_CD0] + P[P_CD2] * (sa * sa + sb * sb)
            dr = qa * cdh / vv
            f0 -= dr * ur
            f1 -= dr * vr
            f2 -= dr * wr
            fl = qa * (P[P_CL1] * sa * ca + P[P_CL2] * sa * abs(sa) * ca)
            f0 += fl * sa
            f2 -= fl * ca
            fs = qa * (P[P_CL1] * sb * cb + P[P_CL2] * sb * abs(sb) * cb)
            f0 += fs * sb
            f1 -= fs * cb
            f4 += qa * P[P_L_REF] * P[P_CM1] * sa * ca
            f5 -= qa * P[P_L_REF] * P[P_CM1] * sb * cb
        # wings: a foil at (x_w, 0, 0); local flow includes the pitch rate (gives pitch damping)
        if P[P_WING_AREA] > 0.0:
            wl = wr - q * P[P_WING_X]
            vw2 = ur * ur + wl * wl
            if vw2 > 1e-18:
                vw = math.sqrt(vw2)
                sa = wl / vw
                ca = ur / vw
                qw = half_rho * vw2 * P[P_WING_AREA]
                fl = qw * P[P_WING_SLOPE] * sa * ca
                fd = qw * (P[P_WING_CD0] + P[P_WING_CD2] * sa * sa)
                fx = fl * sa - fd * ca
                fz = -fl * ca - fd * sa
                f0 += fx
                f2 += fz
                f4 -= P[P_WING_X] * fz
            # roll damping of the wing strips, -1/2 rho c a_w |u| sum(y^2 dy) p (strip theory, params.py);
            # |u|: it damps whichever way the water flows over the wing
            f3 += P[P_WING_ROLL] * abs(ur) * p
        # rudder: a foil at (x_r, 0, z_r); positive deflection pushes the tail to port, nose to starboard
        if P[P_RUD_AREA] > 0.0:
            xr_ = P[P_RUD_X]
            zr_ = P[P_RUD_Z]
            ul = ur + q * zr_
            vl = vr + r * xr_ - p * zr_
            vr2 = ul * ul + vl * vl
            if vr2 > 1e-18:
                # fin attack angle beta_l + delta, sin/cos by angle addition (cos/sin delta per step in mp)
                vmag = math.sqrt(vr2)
                sbl = vl / vmag
                cbl = ul / vmag
                s_aoa = sbl * mp[7] + cbl * mp[8]
                c_aoa = cbl * mp[7] - sbl * mp[8]
                qr = half_rho * vr2 * P[P_RUD_AREA]
                # side force across the fin, opposing the cross flow whichever way the water comes
                # (|cos|: sin*cos would flip sign with the flow from astern and pump energy into roll)
                fy = -qr * P[P_RUD_SLOPE] * s_aoa * abs(c_aoa)
                fx = -qr * P[P_RUD_CD0]
                f0 += fx
                f1 += fy
                f3 -= zr_ * fy
                f4 += zr_ * fx
                f5 += xr_ * fy

    for i in range(6):
        dx[6 + i] = (
            Minv[i, 0] * f0
            + Minv[i, 1] * f1
            + Minv[i, 2] * f2
            + Minv[i, 3] * f3
            + Minv[i, 4] * f4
            + Minv[i, 5] * f5
        )
    dx[0] = xn
    dx[1] = xe
    dx[2] = xd
    # J2: Euler-rate transform (Fossen 2011 eq. 2.28), guarded away from theta = +-90 deg
    if abs(cth) < 1e-6:
        cth = 1e-6 if cth >= 0.0 else -1e-6
    tth = sth / cth
    dx[3] = p + sph * tth * q + cph * tth * r
    dx[4] = cph * q - sph * r
    dx[5] = (sph * q + cph * r) / cth
    aux[0] = thrust
    aux[1] = p_el
    aux[2] = vcn
    aux[3] = vce
    aux[4] = vcd


@njit(cache=True, error_model="numpy")
def rhs_6dof(x, P, act, direct, cd, cn, ce, cv, off):  # type: ignore[no-untyped-def]
    """dx/dt for a given state and fixed actuators: the SAME derivative the integrator uses.

    For an external reference integrator (scipy DOP853 in the benchmark and the tests), so that a
    comparison measures the integrator only. Allocates; not for the hot loop.
    """
    Minv = np.empty((6, 6))
    mp = np.empty(9)
    mass_props(P, act[0], act[1], act[2], Minv, mp)
    dx = np.empty(12)
    aux = np.empty(5)
    _deriv(x, P, act, direct, mp, Minv, cd, cn, ce, cv, off, np.empty((0, 3)), dx, aux)
    return dx


@_njit_no_refcount
def _contact(x, P, sb_geo, sb_z):  # type: ignore[no-untyped-def]
    """Keep the hull above the seabed: project the position and remove the velocity into the bottom.

    The hull's lowest point is taken as the CB plus the hull radius b. Inelastic contact, no friction
    model: the glider stays on the bottom until its own forces lift it off. True when in contact.
    """
    zb = _seabed(x[0], x[1], sb_geo, sb_z)
    if math.isnan(zb) or x[2] + P[P_B] < zb:
        return False
    x[2] = zb - P[P_B]
    phi = x[3]
    th = x[4]
    cph = math.cos(phi)
    sph = math.sin(phi)
    cth = math.cos(th)
    sth = math.sin(th)
    r20 = -sth
    r21 = cth * sph
    r22 = cth * cph
    vd = r20 * x[6] + r21 * x[7] + r22 * x[8]
    if vd > 0.0:
        # remove the downward NED component: nu1 -= vd * R^T e_down
        x[6] -= vd * r20
        x[7] -= vd * r21
        x[8] -= vd * r22
    return True


@njit(cache=True, error_model="numpy")
def run_6dof(  # type: ignore[no-untyped-def]
    n, x, act, sp, lim, direct, P, cd, cn, ce, cv, off, wc, sched, sb_geo, sb_z, dt, t0_ns, dt_ns, st,
    rec, o_t, o_eta, o_nu, o_nud, o_cur, o_act, o_con,
):
    """Advance the 6-DOF model n fixed steps of dt with classical RK4; returns the new t_ns.

    Integrator: classical 4th-order Runge-Kutta, fixed step (Hairer, Norsett & Wanner, Solving ODEs I,
    sec. II.1). Why RK4: the model is smooth and NOT stiff once the wings' roll added inertia comes
    with their roll damping (strip theory, see params.py). The Jacobian's fastest eigenvalue at a
    steady glide is about -5 /s with wings (slocum-hybrid -4.8, choi2022-field -5.9, real:
    a damped mode), and a roll oscillation of |lambda| ~ 3 /s with the fins removed; RK4's stability boundary
    (|lambda dt| < 2.8 on the real axis) then allows about 0.45 s, and the default 0.2 s sits at
    |lambda dt| ~ 1.2. Without the wing roll inertia, the issue's probe had -21 /s and RK4 diverged
    at 0.2 s: that was missing physics, not a need for an implicit method. An explicit 4-stage method
    gives 4th-order accuracy for 4 derivative evaluations, cheaper per unit accuracy than an implicit
    one (a Jacobian and a 12x12 solve per step) and simpler than an embedded pair whose step control
    would have to be switched off for the fixed simulation clock; at 0.2 s the position error after an
    hour of dives and climbs is ~0.1 mm against DOP853 (``hil-bridge bench``). The first stage reuses
    the previous step's end derivative when the actuators did not move (FSAL-style caching: the same
    numbers, one evaluation fewer), and an unrecorded end derivative that a moving actuator would
discard is not computed. Actuators are held constant across a step (zero-order hold at the step start).
    """
    M = np.empty((6, 6))  # scratch of _mass_props_into
    Minv = np.empty((6, 6))
    mp = np.empty(9)
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    xt = np.empty(12)
    aux = np.empty(5)
    _mass_props_into(P, act[0], act[1], act[2], M, Minv, mp)
    t_ns = t0_ns
    h2 = 0.5 * dt
    h6 = dt / 6.0
    moved = False
    if n > 0:
        moved = _actuators_for_step(0, act, sp, lim, direct, dt, sched)
    for k in range(n):
        if moved:
            _mass_props_into(P, act[0], act[1], act[2], M, Minv, mp)
        if moved or k == 0:
            _deriv(x, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, k1, aux)
        for i in range(12):
            xt[i] = x[i] + h2 * k1[i]
        _deriv(xt, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, k2, aux)
        for i in range(12):
            xt[i] = x[i] + h2 * k2[i]
        _deriv(xt, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, k3, aux)
        for i in range(12):
            xt[i] = x[i] + dt * k3[i]
        _deriv(xt, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, k4, aux)
        for i in range(12):
            x[i] += h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if x[5] > math.pi:
            x[5] -= 2.0 * math.pi
        elif x[5] < -math.pi:
            x[5] += 2.0 * math.pi
        touching = _contact(x, P, sb_geo, sb_z)
        if touching and st[0] == 0.0:
            st[1] += 1.0
        st[0] = 1.0 if touching else 0.0
        t_ns += dt_ns
        # The end-of-step derivative is the recorded nu_dot, the thruster's act[3:5] and the next step's
        # first stage when the next step's actuators hold still. Unrecorded and followed by a step whose
        # actuators move, it would be thrown away, so it is skipped then (the next step's actuators are
        # moved first to know); a call's last step always computes it, for act[3:5] at return.
        last = k == n - 1
        if rec or last:
            _deriv(x, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, k1, aux)
            act[3] = aux[0]
            act[4] = aux[1]
        if rec:
            o_t[k] = t_ns
            for i in range(6):
                o_eta[k, i] = x[i]
                o_nu[k, i] = x[6 + i]
                o_nud[k, i] = k1[6 + i]
            o_cur[k, 0] = aux[2]
            o_cur[k, 1] = aux[3]
            o_cur[k, 2] = aux[4]
            for i in range(5):
                o_act[k, i] = act[i]
            o_con[k] = touching
        if not last:
            moved = _actuators_for_step(k + 1, act, sp, lim, direct, dt, sched)
            if not rec and not moved:
                # act[5] and the mass properties are those of this step: the same derivative as above
                _deriv(x, P, act, direct, mp, Minv, cd, cn, ce, cv, off, wc, k1, aux)
                act[3] = aux[0]
                act[4] = aux[1]
    return t_ns


# ------------------------------------------------------------------------------------- kinematic model
@njit(cache=True, error_model="numpy")
def _glide_angle(theta, lift, cd0, cd1, sign):  # type: ignore[no-untyped-def]
    """Flight-path angle gamma (nose-up positive) of the steady glide at pitch theta (Merckelbach et al. 2019).

    Solves alpha_M = (C_d0 + C_d1 alpha_M^2) / (lift tan(theta + alpha_M)) with alpha_M = gamma - theta
    (Merckelbach's attack angle; ours is alpha = -alpha_M) for gamma in (-pi/2, 0) when heavy
    (sign -1) and (0, pi/2) when light (+1). F(gamma) = alpha_M lift tan(gamma) - C_D(alpha_M) is
    negative at gamma -> 0 and tends to +inf at gamma -> +-pi/2, so a root always exists; the
    shallowest one is taken (scan, then bisection: deterministic, no tolerance loop).
    """
    lo = 0.0
    hi = 0.0
    fprev = -1.0
    n_scan = 90
    found = False
    for i in range(1, n_scan):
        g = sign * (0.5 * math.pi) * i / n_scan
        am = g - theta
        f = am * lift * math.tan(g) - (cd0 + cd1 * am * am)
        if f >= 0.0 and fprev < 0.0:
            lo = sign * (0.5 * math.pi) * (i - 1) / n_scan
            hi = g
            found = True
            break
        fprev = f
    if not found:
        return sign * (0.5 * math.pi - 1e-6)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        am = mid - theta
        f = am * lift * math.tan(mid) - (cd0 + cd1 * am * am)
        if f < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True, error_model="numpy")
def steady_glide(P, theta, net_n, thrust_shaft_w, st):  # type: ignore[no-untyped-def]
    """:func:`steady_glide_in` in water of the profile's nominal density."""
    return steady_glide_in(P, P[P_RHO], theta, net_n, thrust_shaft_w, st)


@njit(cache=True, error_model="numpy")
def steady_glide_in(P, rho, theta, net_n, thrust_shaft_w, st):  # type: ignore[no-untyped-def]
    """Steady flight of the kinematic model: (speed through water m/s, our attack angle alpha rad).

    Glide (Merckelbach et al. 2019, JTECH 36(2), eqs. for L, D and the glide): the angle from
    :func:`_glide_angle`, then U^2 = 2 (F_B - F_g) sin(gamma) / (rho S (C_d0 + C_d1 alpha^2)).
    Thrust adds by power balance along the path: 1/2 rho S C_D U^3 = eta P + (F_B - F_g) U sin(gamma),
    i.e. U^3 - U_g^2 U - v_T^3 = 0 with v_T = (2 eta P / (rho S C_D))^(1/3) (a velocity, m/s); the
    lift needed stays (F_B - F_g) cos(gamma), so alpha scales as (U_g / U)^2. ``rho`` is the density
    of the water the glider flies in (the dynamic pressure's).
    """
    S = P[P_KIN_S]
    cd0 = P[P_KIN_CD0]
    cd1 = P[P_KIN_CD1]
    alpha = 0.0
    ug = 0.0
    if net_n != 0.0:
        sign = 1.0 if net_n > 0.0 else -1.0
        # the glide angle depends on pitch and the sign of the net buoyancy only: cache it in st[2:4]
        key = theta + 10.0 * sign
        if st[2] == key and st[3] != 0.0:
            gam = st[3]
        else:
            gam = _glide_angle(theta, P[P_KIN_LIFT], cd0, cd1, sign)
            st[2] = key
            st[3] = gam
        alpha = theta - gam
        cdt = cd0 + cd1 * alpha * alpha
        ug = math.sqrt(2.0 * net_n * math.sin(gam) / (rho * S * cdt))
    if thrust_shaft_w <= 0.0:
        return ug, alpha
    # the drag coefficient depends on alpha, which shrinks as thrust speeds the glider up: iterate
    alpha_g = alpha
    u = ug
    for _ in range(6):
        cdt = cd0 + cd1 * alpha * alpha
        vt3 = 2.0 * thrust_shaft_w / (rho * S * cdt)
        u = max(ug, vt3 ** (1.0 / 3.0))
        for _ in range(30):
            gu = u * u * u - ug * ug * u - vt3
            u -= gu / (3.0 * u * u - ug * ug)
        alpha = alpha_g * (ug / u) ** 2 if ug > 0.0 else 0.0
    return u, alpha


@njit(cache=True, error_model="numpy")
def run_kinematic(  # type: ignore[no-untyped-def]
    n, x, act, sp, lim, direct, P, cd, cn, ce, cv, off, wc, sched, sb_geo, sb_z, dt, t0_ns, dt_ns, st,
    rec, o_t, o_eta, o_nu, o_nud, o_cur, o_act, o_con,
):
    """Advance the kinematic (flight-model) glider n steps; same arrays as :func:`run_6dof`.

    Pitch follows the battery (and the ballast) through theta = k_b battery + k_p pump + theta_0 (with a
    first-order lag of time constant P_KIN_PITCH_TAU when that is positive, from the pitch state); speed
    and attack angle are the steady flight of :func:`steady_glide` for the net buoyancy at the current
    depth (hull compressibility included); heading turns at r = k_turn U delta. Position moves with the
    relative velocity plus the current at the vehicle (exact for a constant velocity over the step).
    At the surface a buoyant glider holds the float depth of the 6-DOF hull. ``st[2], st[3]`` cache the
    pitch (keyed with the sign of the net buoyancy) and its glide angle.
    """
    g0 = P[P_G]
    rho = P[P_RHO]
    t_ns = t0_ns
    m0 = P[P_M_H] + P[P_M_S] + P[P_M_W0]
    ns = sched.shape[0]
    for k in range(n):
        if ns > 0:
            sp[0] = sched[k, 0]
            sp[1] = sched[k, 1]
            sp[2] = sched[k, 2]
        _step_actuators(act, sp, lim, direct, dt)
        theta = P[P_KIN_PITCH_B] * act[1] + P[P_KIN_PITCH_P] * act[0] + P[P_KIN_PITCH0]
        if P[P_KIN_PITCH_TAU] > 0.0:
            # first-order lag towards the map (exact for a target held over the step)
            theta = x[4] + (theta - x[4]) * (1.0 - math.exp(-dt / P[P_KIN_PITCH_TAU]))
        if ns > 0 and not math.isnan(sched[k, 3]):
            theta = sched[k, 3]  # pitch imposed (e.g. a record's measured pitch)
        z = x[2]
        depth_p = rho * g0 * (z if z > 0.0 else 0.0)
        rho_w, vol = _hull_volume(P, z, depth_p, wc)
        net = rho_w * g0 * vol - (m0 - rho * act[0] * _CC) * g0
        vc0, vc1, vc2, _, _, _ = _current(z, cd, cn, ce, cv, off)
        thrust, p_el = _thrust(P, act[5], 0.0, direct)
        if direct:
            # an imposed force: the power it delivers in level flight, T U with T = 1/2 rho S C_d0 U^2
            shaft = thrust * math.sqrt(2.0 * thrust / (rho * P[P_KIN_S] * P[P_KIN_CD0])) if thrust > 0.0 else 0.0
        elif p_el > 0.0:
            # the useful power is T(U) U with the 6-DOF's actuator-disk thrust at the speed through the
            # water, so both modes lose the same to the propeller: a few fixed-point passes on U,
            # starting from the loss-free speed (converges in ~4: T(U) U varies slowly with U)
            shaft = P[P_THR_ETA] * p_el
            for _ in range(6):
                u_try, a_try = steady_glide_in(P, rho_w, theta, net, shaft, st)
                thrust, p_el = _thrust(P, act[5], u_try * math.cos(a_try), direct)
                shaft = abs(thrust) * u_try * math.cos(a_try)
        else:
            shaft = 0.0
        speed, alpha = steady_glide_in(P, rho_w, theta, net, shaft, st)
        surfaced = P[P_SURFACE_ON] != 0.0 and net >= 0.0 and z <= P[P_KIN_FLOAT_Z]
        if surfaced:
            theta = 0.0
            alpha = 0.0
            speed = (2.0 * shaft / (rho * P[P_KIN_S] * P[P_KIN_CD0])) ** (1.0 / 3.0) if shaft > 0.0 else 0.0
        r = P[P_KIN_TURN] * speed * act[2]
        psi = x[5] + r * dt
        if psi > math.pi:
            psi -= 2.0 * math.pi
        elif psi < -math.pi:
            psi += 2.0 * math.pi
        q = (theta - x[4]) / dt
        ur = speed * math.cos(alpha)
        wr = speed * math.sin(alpha)
        cth = math.cos(theta)
        sth = math.sin(theta)
        cps = math.cos(psi)
        sps = math.sin(psi)
        # NED velocity through the water: R(0, theta, psi) [ur, 0, wr]
        hn = cth * ur + sth * wr
        vn = cps * hn + vc0
        ve = sps * hn + vc1
        vd = -sth * ur + cth * wr + vc2
        if surfaced:
            vd = 0.0
        x_old6 = x[6]
        x_old7 = x[7]
        x_old8 = x[8]
        x_old10 = x[10]
        x_old11 = x[11]
        x[0] += vn * dt
        x[1] += ve * dt
        x[2] += vd * dt
        if surfaced or (P[P_SURFACE_ON] != 0.0 and net >= 0.0 and x[2] < P[P_KIN_FLOAT_Z]):
            x[2] = P[P_KIN_FLOAT_Z]
        x[3] = 0.0
        x[4] = theta
        x[5] = psi
        # body velocities over ground: nu_r + R^T v_c
        x[6] = ur + cps * cth * vc0 + sps * cth * vc1 - sth * vc2
        x[7] = -sps * vc0 + cps * vc1
        x[8] = wr + cps * sth * vc0 + sps * sth * vc1 + cth * vc2
        x[9] = 0.0
        x[10] = q
        x[11] = r
        touching = _contact(x, P, sb_geo, sb_z)
        if touching and st[0] == 0.0:
            st[1] += 1.0
        st[0] = 1.0 if touching else 0.0
        act[3] = thrust
        act[4] = p_el
        t_ns += dt_ns
        if rec:
            o_t[k] = t_ns
            for i in range(6):
                o_eta[k, i] = x[i]
                o_nu[k, i] = x[6 + i]
                o_nud[k, i] = 0.0
            o_nud[k, 0] = (x[6] - x_old6) / dt
            o_nud[k, 1] = (x[7] - x_old7) / dt
            o_nud[k, 2] = (x[8] - x_old8) / dt
            o_nud[k, 4] = (x[10] - x_old10) / dt
            o_nud[k, 5] = (x[11] - x_old11) / dt
            o_cur[k, 0] = vc0
            o_cur[k, 1] = vc1
            o_cur[k, 2] = vc2
            for i in range(5):
                o_act[k, i] = act[i]
            o_con[k] = touching
    return t_ns


# ------------------------------------------------------------------------------------------ fleet loop
# Here and not in _fleet_kernel.py: numba's cache is keyed on the source file of the function it
# compiled, not on the files of the functions it calls, so a fleet loop cached from another file would
# keep an old run_6dof after this file changed (and no longer be bit-identical to a glider alone).
def _fleet(  # type: ignore[no-untyped-def]
    NST, KIN, X, ACT, SP, LIM, DIRECT, P, CD, CN, CE, CV, KC, OFF, WC, KW, WI, SBG, SBZ, SBN, GI, dt, dt_ns, T0, ST,
    RROW, L0, O_T, O_ETA, O_NU, O_NUD, O_CUR, O_ACT, O_CON, T1,
):
    """Advance glider i NST[i] steps of its model; new times into T1 (the arrays:
    :mod:`sim_core.vehicles._fleet_kernel`)."""
    N = X.shape[0]
    no_sched = np.zeros((0, 4))
    for i in prange(N):
        n = NST[i]
        if n <= 0:
            T1[i] = T0[i]
            continue
        k = KC[i]
        w = WI[i]
        g = GI[i]
        wc = WC[w, : KW[w]]
        sbz = SBZ[g, : SBN[g, 0] * SBN[g, 1]].reshape((SBN[g, 0], SBN[g, 1]))  # C-contiguous, as alone
        r = RROW[i]
        a = L0[i]
        rec = r >= 0
        if not rec:
            r = 0  # a row of the record arrays is passed but never written (rec False)
            a = 0
        if KIN[i]:
            T1[i] = run_kinematic(
                n, X[i], ACT[i], SP[i], LIM[i], DIRECT[i], P[i], CD[i, :k], CN[i, :k], CE[i, :k], CV[i, :k], OFF[i],
                wc, no_sched, SBG[g], sbz, dt, T0[i], dt_ns, ST[i], rec,
                O_T[r, a:], O_ETA[r, a:], O_NU[r, a:], O_NUD[r, a:], O_CUR[r, a:], O_ACT[r, a:], O_CON[r, a:],
            )
        else:
            T1[i] = run_6dof(
                n, X[i], ACT[i], SP[i], LIM[i], DIRECT[i], P[i], CD[i, :k], CN[i, :k], CE[i, :k], CV[i, :k], OFF[i],
                wc, no_sched, SBG[g], sbz, dt, T0[i], dt_ns, ST[i], rec,
                O_T[r, a:], O_ETA[r, a:], O_NU[r, a:], O_NUD[r, a:], O_CUR[r, a:], O_ACT[r, a:], O_CON[r, a:],
            )


def _named(name: str) -> FunctionType:
    """A copy of :func:`_fleet` under its own name: numba's cache files are named by the function's
    qualified name, and the two compilations must not share one."""
    f = FunctionType(_fleet.__code__, _fleet.__globals__, name)
    f.__qualname__ = name
    f.__doc__ = _fleet.__doc__
    return f


fleet_parallel = njit(cache=True, parallel=True, error_model="numpy")(_named("fleet_parallel"))
fleet_serial = njit(cache=True, error_model="numpy")(_named("fleet_serial"))
