"""Steady glides of the 6-DOF model, and the kinematic coefficients fitted to them.

:func:`steady_6dof` flies the 6-DOF model with imposed inputs until it settles and reports the glide;
:func:`fit_kinematic` fits the ``[kinematic]`` section of a profile to a grid of such glides, so that
the kinematic mode describes the same vehicle as the 6-DOF one. Run as a tool to print the fitted
section for a profile::

    python -m sim_core.vehicles.steady slocum-hybrid            # wings and rudder on
    python -m sim_core.vehicles.steady choi2022-verification --no-fins
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace

import numpy as np

from sim_core.vehicles.glider import Glider6DOF, InitialState
from sim_core.vehicles.params import ModelOptions
from sim_core.vehicles.profile import Kinematic, VehicleProfile, load_vehicle_profile

__all__ = ["Glide", "fit_kinematic", "glide_points", "steady_6dof", "with_params"]


@dataclass(frozen=True)
class Glide:
    """A settled flight: inputs, pitch, our attack angle (rad), speed through water (m/s), path angle
    (rad, nose-up positive), net buoyancy (N), turn rate (rad/s)."""

    battery_m: float
    pump_cc: float
    rudder_rad: float
    pitch_rad: float
    alpha_rad: float
    speed_m_s: float
    path_rad: float
    net_buoyancy_n: float
    turn_rate_rad_s: float


def steady_6dof(
    profile: VehicleProfile,
    battery_m: float,
    pump_cc: float,
    *,
    rudder_rad: float = 0.0,
    options: ModelOptions | None = None,
    settle_s: float = 600.0,
    dt_s: float = 0.2,
    depth_m: float = 1000.0,
) -> Glide:
    """Fly the 6-DOF model from rest, level, ``depth_m`` deep (no surface, no seabed, still water) with
    the inputs imposed directly for ``settle_s`` and return its final, settled glide. The depth matters
    for a compressible hull (``compressibility_per_pa``): at 1000 m a hull that is 7e-10 /Pa stiffer
    than the water is several hundred cc heavier than at 20 m."""
    veh = Glider6DOF(profile, dt_s, InitialState(depth_m=depth_m), options)
    veh.impose(pump_cc=pump_cc, battery_m=battery_m, rudder_rad=rudder_rad)
    veh.advance(round(settle_s / dt_s))
    eta, nu = veh.eta, veh.nu
    u, v, w = nu[0], nu[1], nu[2]
    speed = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    theta = float(eta[4])
    env = profile.environment
    m = profile.mass
    weight = (m.hull_kg + m.battery_kg + m.ballast_water_kg) * env.g_m_s2 - env.rho_kg_m3 * pump_cc * 1e-6 * env.g_m_s2
    net = env.rho_kg_m3 * env.g_m_s2 * profile.displaced_volume_m3 - weight
    return Glide(battery_m, pump_cc, rudder_rad, theta, alpha, speed, theta - alpha, net, float(nu[5]))


def glide_points(profile: VehicleProfile) -> list[tuple[float, float]]:
    """(battery_m, pump_cc) pairs of the fit: dives nose-down and heavy, climbs nose-up and light, at
    30 to 90 % of the actuator ranges."""
    a = profile.actuators
    pts = []
    for fb in (0.3, 0.6, 0.9):
        for fp in (0.4, 0.7, 1.0):
            pts.append((fb * a.battery_max_m, fp * a.pump_min_cc * 0.9))
            pts.append((fb * a.battery_min_m, fp * a.pump_max_cc * 0.9))
    return pts


def fit_kinematic(profile: VehicleProfile, options: ModelOptions | None = None) -> Kinematic:
    """Least-squares kinematic coefficients from the 6-DOF steady glides of :func:`glide_points`.

    * pitch: theta = k_b battery + k_p pump + theta_0 over all glides;
    * lift: L = |F_net| cos(gamma) = q S lift_slope |alpha| (through the origin);
    * drag: D = |F_net| |sin(gamma)| = q S (cd0 + cd1 alpha^2);
    * turn: r = k_turn U delta from a dive with 0.2 rad of rudder (zero when there is no rudder).
    The reference area S is the profile's ``kinematic.area_m2``.
    """
    opts = options or ModelOptions()
    rho = profile.environment.rho_kg_m3
    S = profile.kinematic.area_m2
    glides = [steady_6dof(profile, b, p, options=opts) for b, p in glide_points(profile)]
    A = np.array([[g.battery_m, g.pump_cc, 1.0] for g in glides])
    th = np.array([g.pitch_rad for g in glides])
    kb, kp, k0 = np.linalg.lstsq(A, th, rcond=None)[0]
    q = np.array([0.5 * rho * g.speed_m_s**2 * S for g in glides])
    al = np.array([abs(g.alpha_rad) for g in glides])
    lift = np.array([abs(g.net_buoyancy_n) * math.cos(g.path_rad) for g in glides]) / q
    drag = np.array([abs(g.net_buoyancy_n) * abs(math.sin(g.path_rad)) for g in glides]) / q
    slope = float(al @ lift / (al @ al))
    cd0, cd1 = np.linalg.lstsq(np.column_stack([np.ones_like(al), al * al]), drag, rcond=None)[0]
    turn = 0.0
    if opts.fins and profile.rudder.enabled:
        b, p = glide_points(profile)[2]
        g = steady_6dof(profile, b, p, rudder_rad=0.2, options=opts)
        turn = g.turn_rate_rad_s / (g.speed_m_s * 0.2)
    return replace(
        profile.kinematic,
        pitch_per_battery_rad_m=float(kb),
        pitch_per_pump_rad_cc=float(kp),
        pitch_offset_rad=float(k0),
        lift_slope=slope,
        cd0=float(max(cd0, 1e-4)),
        cd1=float(max(cd1, 0.0)),
        turn_per_rad_m=float(turn),
    )


def with_params(
    profile: VehicleProfile, changes: dict[str, object], *, refit_kinematic: bool = True
) -> VehicleProfile:
    """``profile.with_params(changes)`` (validated), then, if any 6-DOF parameter changed and
    ``refit_kinematic``, the ``[kinematic]`` section refitted to the new 6-DOF steady glides, so that
    the kinematic mode keeps describing the same vehicle (changes to ``kinematic.*`` keys are applied
    after the refit and win)."""
    six = {k: v for k, v in changes.items() if not k.startswith("kinematic.")}
    kin = {k: v for k, v in changes.items() if k.startswith("kinematic.")}
    out = profile.with_params(six) if six else profile
    if six and refit_kinematic:
        out = replace(out, kinematic=fit_kinematic(out))
    return out.with_params(kin) if kin else out


def _main() -> None:
    ap = argparse.ArgumentParser(description="fit a profile's [kinematic] section to its 6-DOF steady glides")
    ap.add_argument("profile", help="profile name or path")
    ap.add_argument("--no-fins", action="store_true", help="wings and rudder removed (the verification cases)")
    args = ap.parse_args()
    prof = load_vehicle_profile(args.profile)
    k = fit_kinematic(prof, ModelOptions(fins=not args.no_fins))
    print("[kinematic]")
    for name in (
        "pitch_per_battery_rad_m",
        "pitch_per_pump_rad_cc",
        "pitch_offset_rad",
        "area_m2",
        "lift_slope",
        "cd0",
        "cd1",
        "turn_per_rad_m",
    ):
        print(f"{name} = {getattr(k, name):.6g}")


if __name__ == "__main__":
    _main()
