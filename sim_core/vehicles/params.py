"""Derived model parameters: from a :class:`VehicleProfile` to the flat vector the kernels read.

Pure NumPy (no numba), so tools and tests can inspect the numbers without compiling anything.
Every derived quantity cites where it comes from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim_core.vehicles import _layout as lay
from sim_core.vehicles.profile import VehicleProfile

__all__ = [
    "ModelOptions",
    "actuator_limits",
    "float_depth_m",
    "lamb_added_mass",
    "pack",
    "trim_hull_x_m",
    "wing_added_mass",
    "wing_lift_slope",
    "wing_roll_damping",
]


@dataclass(frozen=True)
class ModelOptions:
    """Switches for verification and invariant tests; the defaults are the full model.

    ``fins``: wings and rudder present (the published verification cases remove them).
    ``hydro``: hull/foil lift, drag and moment; ``damping``: linear damping; ``surface``: free surface.
    """

    fins: bool = True
    hydro: bool = True
    damping: bool = True
    surface: bool = True


def lamb_added_mass(a_m: float, b_m: float, fluid_mass_kg: float) -> tuple[float, float, float]:
    """Lamb's prolate-spheroid added mass (Lamb 1932, Hydrodynamics, sec. 373; Fossen 2011 sec. 6.3.3).

    Returns positive magnitudes (-X_udot kg, -Z_wdot = -Y_vdot kg, -M_qdot = -N_rdot kg m^2), with
    e = sqrt(1 - (b/a)^2) (Choi et al. 2022 print 1 - (b/a)^2, a typo), m_f the displaced fluid mass:
    alpha0 = 2 (1 - e^2)/e^3 (0.5 ln((1+e)/(1-e)) - e), beta0 = 1/e^2 - (1 - e^2)/(2 e^3) ln((1+e)/(1-e)),
    X = alpha0/(2 - alpha0) m_f, Z = beta0/(2 - beta0) m_f,
    M = 1/5 (b^2 - a^2)^2 (alpha0 - beta0) / (2 (b^2 - a^2) + (b^2 + a^2)(beta0 - alpha0)) m_f.
    Check: a = 1, b = 0.105, m_f = 47.3 kg gives about 1.06 kg, 45.3 kg and 8.4 kg m^2 (spec).
    """
    e = math.sqrt(1.0 - (b_m / a_m) ** 2)
    ln = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e * e) / e**3 * (0.5 * ln - e)
    beta0 = 1.0 / e**2 - (1.0 - e * e) / (2.0 * e**3) * ln
    xu = alpha0 / (2.0 - alpha0) * fluid_mass_kg
    zw = beta0 / (2.0 - beta0) * fluid_mass_kg
    d = b_m * b_m - a_m * a_m
    mq = -0.2 * d * d * (alpha0 - beta0) / (2.0 * d + (b_m * b_m + a_m * a_m) * (beta0 - alpha0)) * fluid_mass_kg
    return xu, zw, abs(mq)


def wing_lift_slope(aspect_ratio: float, sweep_deg: float) -> float:
    """3-D lift slope of a swept wing (per rad), as in Merckelbach et al. 2019 (after Whitcomb 1956):
    a_w = 2 pi AR / (2 + sqrt(AR^2 (1 + tan^2 Omega) + 4)). AR 7, 43 deg gives about 3.73."""
    t = math.tan(math.radians(sweep_deg))
    return 2.0 * math.pi * aspect_ratio / (2.0 + math.sqrt(aspect_ratio**2 * (1.0 + t * t) + 4.0))


def wing_added_mass(profile: VehicleProfile) -> tuple[float, float]:
    """Heave added mass (kg) and roll added inertia (kg m^2) of the wing pair, by strip theory.

    Each span strip of chord c is a flat plate with added mass rho pi c^2 / 4 per metre (Newman 1977,
    Marine Hydrodynamics, sec. 4.13); span s = sqrt(AR S), chord c = S / s, panels from the hull radius
    b out to b + s/2 on each side. The roll term is what keeps the roll mode from being stiff: a hull
    of revolution has no roll added mass, so roll damping over the small roll inertia alone gives a
    fast (about -21 /s) mode; with the wings' ~1 kg m^2 the fastest mode is about -5 /s.
    """
    w = profile.wings
    rho = profile.environment.rho_kg_m3
    b = profile.geometry.radius_m
    span = math.sqrt(w.aspect_ratio * w.area_m2)
    chord = w.area_m2 / span
    per_m = rho * math.pi * chord * chord / 4.0
    y1 = b + 0.5 * span
    heave = per_m * span
    roll = 2.0 * per_m * (y1**3 - b**3) / 3.0
    return heave, roll


def wing_roll_damping(profile: VehicleProfile) -> float:
    """Roll damping of the wing pair per unit forward speed (N m s/rad per m/s, negative), strip theory.

    A strip at span position y sees an extra attack angle p y / u, so dK = -1/2 rho c a_w u p y^2 dy;
    summed over both panels (b to b + s/2): K_p = -rho c a_w u (y1^3 - b^3) / 3. For a Slocum-size wing
    (S 0.1 m^2, AR 7) at 0.3 m/s this is about -6.6 N m s/rad, the stiff figure of the issue's probe,
    which is why the wings' roll added inertia (:func:`wing_added_mass`) has to come with it.
    """
    w = profile.wings
    rho = profile.environment.rho_kg_m3
    b = profile.geometry.radius_m
    span = math.sqrt(w.aspect_ratio * w.area_m2)
    chord = w.area_m2 / span
    y1 = b + 0.5 * span
    return -rho * chord * wing_lift_slope(w.aspect_ratio, w.sweep_deg) * (y1**3 - b**3) / 3.0


def trim_hull_x_m(profile: VehicleProfile) -> float:
    """Hull mass position that puts the CG at x_cb + trim_offset at zero battery offset and zero pump.

    Includes the ballast water's moment (Choi et al.'s x_h = -(m_s/m_h) x_s0 cancels only the battery's,
    which with 0.4 kg of water at 0.75 m settles the glider about 36 deg nose-down with zero inputs).
    """
    m = profile.mass
    g = profile.geometry
    total = m.hull_kg + m.battery_kg + m.ballast_water_kg
    target = g.x_cb_m + g.trim_offset_m
    return (target * total - g.battery_x0_m * m.battery_kg - g.ballast_x0_m * m.ballast_water_kg) / m.hull_kg


def float_depth_m(profile: VehicleProfile, pump_cc: float) -> float:
    """Depth (m, of the CB) at which the glider floats with ``pump_cc`` pumped (level hull, free surface).

    Solves submerged_fraction(z) = W / B0 by bisection; the same hull cylinder as the 6-DOF kernel.
    """
    m = profile.mass
    rho = profile.environment.rho_kg_m3
    w = m.hull_kg + m.battery_kg + m.ballast_water_kg - rho * pump_cc * 1e-6
    frac = w / (rho * profile.displaced_volume_m3)
    b = profile.geometry.radius_m
    if frac >= 1.0:
        return b
    lo, hi = -b, b
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        s = 2.0 * math.acos(max(-1.0, min(1.0, -mid / b)))
        f = (s - math.sin(s)) / (2.0 * math.pi)
        if f < frac:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def actuator_limits(profile: VehicleProfile) -> npt.NDArray[np.float64]:
    """The kernels' ``lim`` array (see :mod:`sim_core.vehicles._kernels`)."""
    a = profile.actuators
    return np.array(
        [
            a.pump_min_cc,
            a.pump_max_cc,
            a.pump_rate_cc_s,
            a.battery_min_m,
            a.battery_max_m,
            a.battery_rate_m_s,
            a.rudder_max_rad,
            a.rudder_rate_rad_s,
        ]
    )


def pack(profile: VehicleProfile, options: ModelOptions | None = None) -> npt.NDArray[np.float64]:
    """The flat parameter vector of :mod:`sim_core.vehicles._layout` for one profile and option set."""
    o = options or ModelOptions()
    pr = profile
    g = pr.geometry
    P = np.zeros(lay.N_PARAMS)
    rho = pr.environment.rho_kg_m3
    P[lay.P_G] = pr.environment.g_m_s2
    P[lay.P_RHO] = rho
    P[lay.P_M_H] = pr.mass.hull_kg
    P[lay.P_M_S] = pr.mass.battery_kg
    P[lay.P_M_W0] = pr.mass.ballast_water_kg
    P[lay.P_X_H] = trim_hull_x_m(pr)
    P[lay.P_X_S0] = g.battery_x0_m
    P[lay.P_X_W0] = g.ballast_x0_m
    P[lay.P_BALLAST_AREA] = math.pi * g.ballast_radius_m**2
    P[lay.P_BALLAST_CENTROID_FACTOR] = g.ballast_centroid_factor
    P[lay.P_Z_CG] = g.z_cg_m
    P[lay.P_X_CB] = g.x_cb_m
    P[lay.P_Y_CB] = g.y_cb_m
    P[lay.P_Z_CB] = g.z_cb_m
    vol = pr.displaced_volume_m3
    P[lay.P_V_HULL] = vol
    P[lay.P_COMPRESSIBILITY] = g.compressibility_per_pa
    kx, ky = (8.0 / 15.0, 4.0 / 15.0) if g.inertia_model == "paper" else (2.0 / 5.0, 1.0 / 5.0)
    P[lay.P_K_IXX] = kx
    P[lay.P_K_IYY] = ky
    P[lay.P_A] = g.half_length_m
    P[lay.P_B] = g.radius_m

    am = pr.added_mass
    if am.model == "lamb":
        # the hull's displaced mass, not the spheroid's: a = 1, b = 0.105 displaces only 47.3 kg
        xu, zw, mq = lamb_added_mass(g.half_length_m, g.radius_m, rho * vol)
        added = [xu, zw, zw, 0.0, mq, mq]
    else:
        added = [am.X_udot_kg, am.Y_vdot_kg, am.Z_wdot_kg, am.K_pdot_kg_m2, am.M_qdot_kg_m2, am.N_rdot_kg_m2]
    fins = o.fins and pr.wings.enabled
    if fins:
        heave, roll = wing_added_mass(pr)
        added[2] += heave
        added[3] += roll
    for idx, val in zip((lay.P_A_U, lay.P_A_V, lay.P_A_W, lay.P_A_P, lay.P_A_Q, lay.P_A_R), added, strict=True):
        P[idx] = val
    d = pr.damping
    for idx, val in zip(
        (lay.P_D_U, lay.P_D_V, lay.P_D_W, lay.P_D_P, lay.P_D_Q, lay.P_D_R),
        (d.X_u, d.Y_v, d.Z_w, d.K_p, d.M_q, d.N_r),
        strict=True,
    ):
        P[idx] = val

    h = pr.hull
    P[lay.P_HULL_AREA] = math.pi * g.radius_m**2
    P[lay.P_CD0] = h.cd0
    P[lay.P_CD2] = h.cd2
    P[lay.P_CL1] = h.cl1
    P[lay.P_CL2] = h.cl2
    P[lay.P_CM1] = h.cm1
    P[lay.P_L_REF] = h.moment_ref_length_m
    if fins:
        w = pr.wings
        slope = wing_lift_slope(w.aspect_ratio, w.sweep_deg)
        P[lay.P_WING_AREA] = w.area_m2
        P[lay.P_WING_SLOPE] = slope
        P[lay.P_WING_CD0] = w.cd0
        # induced drag a_w^2 / (pi e AR) alpha^2 (Merckelbach et al. 2019)
        P[lay.P_WING_CD2] = slope * slope / (math.pi * w.oswald * w.aspect_ratio)
        P[lay.P_WING_X] = w.x_m
        P[lay.P_WING_ROLL] = wing_roll_damping(pr)
    if o.fins and pr.rudder.enabled:
        r = pr.rudder
        P[lay.P_RUD_AREA] = r.area_m2
        P[lay.P_RUD_SLOPE] = r.lift_slope
        P[lay.P_RUD_CD0] = r.cd0
        P[lay.P_RUD_X] = r.x_m
        P[lay.P_RUD_Z] = r.z_m
    t = pr.thruster
    P[lay.P_THR_A] = t.power_a_w
    P[lay.P_THR_B] = t.power_b_w
    P[lay.P_THR_C] = t.power_c_w
    P[lay.P_THR_ETA] = t.efficiency
    P[lay.P_THR_DISK_AREA] = math.pi * (0.5 * t.disk_diameter_m) ** 2
    P[lay.P_HYDRO_ON] = 1.0 if o.hydro else 0.0
    P[lay.P_DAMPING_ON] = 1.0 if o.damping else 0.0
    P[lay.P_SURFACE_ON] = 1.0 if o.surface else 0.0

    k = pr.kinematic
    P[lay.P_KIN_PITCH_B] = k.pitch_per_battery_rad_m
    P[lay.P_KIN_PITCH_P] = k.pitch_per_pump_rad_cc
    P[lay.P_KIN_PITCH0] = k.pitch_offset_rad
    P[lay.P_KIN_PITCH_TAU] = k.pitch_time_constant_s
    P[lay.P_KIN_S] = k.area_m2
    P[lay.P_KIN_LIFT] = k.lift_slope
    P[lay.P_KIN_CD0] = k.cd0
    P[lay.P_KIN_CD1] = k.cd1
    P[lay.P_KIN_TURN] = k.turn_per_rad_m
    # a surfaced kinematic glider holds the 6-DOF float depth at the pump's full buoyant range
    P[lay.P_KIN_FLOAT_Z] = float_depth_m(pr, pr.actuators.pump_max_cc)
    P[lay.P_Y_CG] = g.y_cg_m
    P[lay.P_BATTERY_ZERO] = g.battery_zero_m
    P[lay.P_THERMAL_EXPANSION] = g.thermal_expansion_per_k
    P[lay.P_T_REF] = g.reference_temperature_c
    return P
