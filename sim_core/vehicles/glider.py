"""The hybrid glider behind the :class:`~sim_core.vehicles.base.Vehicle` interface: 6-DOF and kinematic.

Public API (stable; the rest of the project builds on it)::

    from sim_core.vehicles import build_vehicle, load_vehicle_profile, ActuatorSetpoints, Trajectory

    veh = build_vehicle("slocum-hybrid", mode="6dof", initial=InitialState(depth_m=50.0))
    veh.set_environment(CurrentProfile.uniform(0.1, 0.0), seabed_grid_or_None)
    veh.set_setpoints(ActuatorSetpoints(pump_cc=-200.0, battery_m=0.01))   # rate-limited actuators
    out = Trajectory(600)
    veh.advance(600, out)            # 60 s; rows: t_ns, eta, nu (over ground), nu_dot, current, actuators
    veh.impose(battery_m=0.0, pump_cc=-157.6, thrust_n=1.0)  # direct mode: values as given, no rates
    veh.set_water(WaterTable.from_water_column(column))       # density and temperature at the model's depth
    veh.advance(n, out, schedule=sched)   # per-step setpoints [n, 4]: pump_cc, battery_m, rudder_rad, pitch

* :class:`Glider6DOF`: the full 6-DOF model (equations in :mod:`sim_core.vehicles._kernels`), RK4 at
  a fixed step (default :data:`DEFAULT_DT_S`).
* :class:`KinematicGlider`: the flight model (steady glide from the pumped volume, pitch from the
  battery, speed from the thruster power), coefficients from the profile's ``[kinematic]`` section.

Both evaluate the :class:`~sim_core.fields.CurrentProfile` in depth and the
:class:`~sim_core.fields.SeabedGrid` (bilinear) themselves, inside the compiled loop: the glider never
passes through the bottom; touching it is recorded in ``Trajectory.contact`` and counted in
:attr:`contact_events`. The numba kernels are imported on the first build, not at import time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Literal

import numpy as np
import numpy.typing as npt

from sim_core.clock import s_to_ns
from sim_core.errors import SimCoreError
from sim_core.fields import CurrentProfile, SeabedGrid
from sim_core.rotations import rotation_matrix
from sim_core.vehicles import _layout
from sim_core.vehicles.base import ACTUATOR_FIELDS, ActuatorSetpoints, Trajectory, Vehicle
from sim_core.vehicles.params import ModelOptions, actuator_limits, pack
from sim_core.vehicles.profile import VehicleProfile, load_vehicle_profile
from sim_core.vehicles.water import WaterTable

__all__ = [
    "DEFAULT_DT_S",
    "Glider6DOF",
    "GliderBase",
    "InitialState",
    "KinematicGlider",
    "Mode",
    "NuFrame",
    "build_vehicle",
]

DEFAULT_DT_S = 0.2
"""Default step (s): 5 Hz. RK4 is stable up to about 0.45 s here (the fastest mode, roll with the wings'
roll inertia in, is about -5 /s). At 0.2 s the position error after an hour of dives, climbs and turns
is about 0.1 mm against DOP853 at 1e-11 (6 um at 0.1 s): the step is set by the real-time factor and
the sensors' rate, not by accuracy. Pass ``dt_s=0.1`` for 10 Hz rows."""

Mode = Literal["6dof", "kinematic"]
FloatArray = npt.NDArray[np.float64]


NuFrame = Literal["water", "ground"]


@dataclass(frozen=True)
class InitialState:
    """Where a run starts: position (NED m), attitude (rad), body velocity (m/s, rad/s), actuators.

    ``nu`` is the body velocity THROUGH THE WATER by default (``nu_frame="water"``): a glider in the
    sea moves with the water around it, so at rest means at rest in the water, drifting with the
    current at its start depth, and a run in a uniform steady current is then exactly the still-water
    run carried along by current x time (Galilean invariance, Fossen 2011 Property 8.1). The current
    is the one in force at the first :meth:`GliderBase.advance`, so ``set_environment`` may come after
    the build. ``nu_frame="ground"`` takes ``nu`` over ground instead (e.g. a restart from a recorded
    state); at rest over ground in a current is an impulsive start: the water then streams past the
    hull at the current's speed and the fin weathervanes it into the current (in a 0.1 m/s cross
    current, about 3 deg of heading and 100 m of through-water track after 2 h).
    """

    north_m: float = 0.0
    east_m: float = 0.0
    depth_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    heading_rad: float = 0.0
    nu: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    pump_cc: float = 0.0
    battery_m: float = 0.0
    rudder_rad: float = 0.0
    nu_frame: NuFrame = "water"


def _kernels() -> ModuleType:
    from sim_core.vehicles import _kernels as k  # numba: imported on first use only

    return k


class GliderBase(Vehicle):
    """State, actuators and environment shared by both glider models; subclasses pick the kernel."""

    mode: Mode

    def __init__(
        self,
        profile: VehicleProfile,
        dt_s: float = DEFAULT_DT_S,
        initial: InitialState | None = None,
        options: ModelOptions | None = None,
    ) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise SimCoreError(f"dt_s must be a positive number of seconds, got {dt_s!r}")
        self.profile = profile
        self.name = profile.name
        self.options = options or ModelOptions()
        self.dt_ns = s_to_ns(dt_s)
        self._dt = self.dt_ns / 1e9
        self._P = pack(profile, self.options)
        self._lim = actuator_limits(profile)
        ini = initial or InitialState()
        self._x = np.array(
            [ini.north_m, ini.east_m, ini.depth_m, ini.roll_rad, ini.pitch_rad, ini.heading_rad, *ini.nu],
            dtype=np.float64,
        )
        self._act = np.array([ini.pump_cc, ini.battery_m, ini.rudder_rad, 0.0, 0.0, 0.0])
        self._sp = np.array([ini.pump_cc, ini.battery_m, ini.rudder_rad, 0.0])
        if ini.nu_frame not in ("water", "ground"):
            raise SimCoreError(f"InitialState.nu_frame must be 'water' or 'ground', got {ini.nu_frame!r}")
        self._nu_in_water = ini.nu_frame == "water"  # add the current's body velocity at the first advance
        self._fresh = True  # no step since the build or set_state: set_environment sets up, it does not kick
        self._direct = False
        self._st = np.zeros(4)
        self._wc = _NO_WATER
        self._t_ns = 0
        self._k = _kernels()
        still = CurrentProfile.still()
        self._cur = (still.depth_m, still.north_m_s, still.east_m_s, still.down_m_s, still.offset_ned_m_s)
        self.set_environment(still, None)

    # ---- state
    @property
    def t_ns(self) -> int:
        return self._t_ns

    @property
    def eta(self) -> FloatArray:
        return self._x[:6].copy()

    @property
    def nu(self) -> FloatArray:
        return self._x[6:].copy()

    @property
    def actuators(self) -> FloatArray:
        return self._act[: len(ACTUATOR_FIELDS)].copy()

    @property
    def contact_events(self) -> int:
        """How many times the hull has come into contact with the seabed so far."""
        return int(self._st[1])

    @property
    def dt_s(self) -> float:
        """The fixed step in seconds (exactly ``dt_ns`` / 1e9)."""
        return self._dt

    @property
    def params(self) -> FloatArray:
        """The packed parameter vector (see :mod:`sim_core.vehicles._layout`), a copy."""
        return self._P.copy()

    # ---- inputs
    def set_setpoints(self, setpoints: ActuatorSetpoints) -> None:
        """Setpoints for the rate-limited actuators (leaves direct mode)."""
        self._direct = False
        self._sp[:] = (setpoints.pump_cc, setpoints.battery_m, setpoints.rudder_rad, setpoints.thruster)

    def impose(
        self, *, pump_cc: float = 0.0, battery_m: float = 0.0, rudder_rad: float = 0.0, thrust_n: float = 0.0
    ) -> None:
        """Direct mode, as in the published verification: the values hold from the next step exactly,
        no range or rate limits, and the thruster gives ``thrust_n`` newtons along body x whatever the
        speed. :meth:`set_setpoints` returns to the rate-limited actuators."""
        self._direct = True
        self._sp[:] = (pump_cc, battery_m, rudder_rad, thrust_n)

    def set_environment(self, current: CurrentProfile, seabed: SeabedGrid | None = None) -> None:
        """The current and seabed from the next step on.

        A current that changes between blocks (tide, Gauss-Markov noise) is a water that accelerated
        in between. In 6-DOF the change acts on the hull as the impulse of the force the accelerating
        water exerts, (m_f + M_A) dv_c, pressure gradient (Froude-Krylov) on the displaced mass m_f
        plus added mass, both through the CB (Auton, Hunt & Prud'homme 1988, J. Fluid Mech. 197;
        Fossen 2011 eq. 10.1 for the M_A part): a neutral glider is carried with the water instead of
        being left behind and weathervaned by it at every block. An unchanged current changes nothing,
        and neither does any current set before the first step (or after :meth:`set_state`): that sets
        up the water the initial state is given in.
        """
        c = current
        old = self._current_at(float(self._x[2]))
        self._cur = (c.depth_m, c.north_m_s, c.east_m_s, c.down_m_s, c.offset_ned_m_s)
        if self._water_impulse and not self._fresh:
            dv = self._current_at(float(self._x[2])) - old
            if dv.any():
                self._water_kick(dv)
        if seabed is None:
            self._sb_geo = np.zeros(5)
            self._sb_z = np.full((2, 2), np.nan)
        else:
            self._sb_geo = np.array([seabed.north0_m, seabed.east0_m, seabed.dn_m, seabed.de_m, 1.0])
            self._sb_z = seabed.depth_m

    def set_water(self, water: WaterTable | object | None) -> None:
        """The water column the dynamics see from the next step on: buoyancy (with the hull's
        compressibility and thermal expansion) and dynamic pressure use the in-situ density at the
        model's own depth, in both modes. ``water`` is a :class:`WaterTable`, a
        :class:`~sim_core.environment.seawater.WaterColumn` (sampled every metre), or ``None`` for the
        profile's constant ``environment.rho_kg_m3`` (the default; bit-for-bit the model without one)."""
        if water is None:
            self._wc = _NO_WATER
            return
        if not isinstance(water, WaterTable):
            water = WaterTable.from_water_column(water)
        self._wc = water.table()

    def set_state(self, eta: npt.ArrayLike, nu: npt.ArrayLike) -> None:
        """Overwrite position/attitude and body velocity OVER GROUND (m, rad, m/s, rad/s), e.g. to
        restart a run from a recorded row (``Trajectory.nu`` is over ground)."""
        self._x[:6] = np.asarray(eta, dtype=np.float64)
        self._x[6:] = np.asarray(nu, dtype=np.float64)
        self._nu_in_water = False
        self._fresh = True

    _k_layout = _layout
    _water_impulse = False  # the 6-DOF model feels a change of the current as an impulse; see set_environment

    def _current_at(self, z: float) -> FloatArray:
        """Water velocity (NED m/s) at depth z, as the kernels interpolate it."""
        cd, cn, ce, cv, off = self._cur
        return np.array([np.interp(z, cd, cn), np.interp(z, cd, ce), np.interp(z, cd, cv)]) + off

    def _rotation(self) -> FloatArray:
        """J1(eta2): zyx rotation body -> NED (Fossen 2011 eq. 2.18)."""
        phi, th, psi = (float(a) for a in self._x[3:6])
        return rotation_matrix(phi, th, psi)

    def _carry_with_the_water(self) -> None:
        """nu over ground = nu through the water + [R^T v_c(z), 0] (Fossen 2011 eq. 10.1: nu_r = nu - nu_c)."""
        self._x[6:9] += self._rotation().T @ self._current_at(float(self._x[2]))
        self._nu_in_water = False

    def _water_kick(self, dv_ned: FloatArray) -> None:
        """Velocity change from the impulse (m_f I + A11) R^T dv_c through the CB: M dnu = [J, 0]."""
        P = self._P
        lay = self._k_layout
        z = float(self._x[2])
        depth_p = P[lay.P_RHO] * P[lay.P_G] * max(z, 0.0)
        frac = float(self._k.submerged_fraction(z, P[lay.P_B])) if P[lay.P_SURFACE_ON] != 0.0 else 1.0
        m_f = P[lay.P_RHO] * P[lay.P_V_HULL] * (1.0 - P[lay.P_COMPRESSIBILITY] * depth_p) * frac
        minv = np.empty((6, 6))
        mp = np.empty(9)
        self._k.mass_props(P, self._act[0], self._act[1], self._act[2], minv, mp)
        dnu_c = self._rotation().T @ dv_ned
        impulse = np.zeros(6)
        impulse[:3] = (m_f + P[[lay.P_A_U, lay.P_A_V, lay.P_A_W]]) * dnu_c
        self._x[6:] += minv @ impulse

    # ---- stepping
    def _run(self) -> object:
        raise NotImplementedError

    def advance(self, n_steps: int, out: Trajectory | None = None, schedule: npt.ArrayLike | None = None) -> None:
        """Run ``n_steps`` steps (see :meth:`Vehicle.advance`). ``schedule``: per-step setpoints, an
        array [n_steps, 3 or 4] of (pump_cc, battery_m, rudder_rad[, pitch_rad]): step k takes row k
        (imposed as given in direct mode, through ranges and rates otherwise); a pitch that is not NaN
        imposes the kinematic model's pitch (the 6-DOF pitch is a state and ignores it). The last
        row stays the setpoint afterwards."""
        if n_steps < 0:
            raise SimCoreError(f"n_steps must be >= 0, got {n_steps}")
        if n_steps == 0:
            return
        sched = _NO_SCHEDULE
        if schedule is not None:
            a = np.asarray(schedule, dtype=np.float64)
            if a.ndim != 2 or a.shape[0] != n_steps or a.shape[1] not in (3, 4):
                raise SimCoreError(f"schedule must be an array [{n_steps}, 3 or 4], got shape {a.shape}")
            if not np.all(np.isfinite(a[:, :3])):
                raise SimCoreError("schedule: pump, battery and rudder must be finite")
            sched = np.full((n_steps, 4), np.nan)
            sched[:, : a.shape[1]] = a
        if self._nu_in_water:
            self._carry_with_the_water()
        self._fresh = False
        if out is not None:
            i0 = out.length
            if i0 + n_steps > out.capacity:
                raise SimCoreError(f"trajectory full: {n_steps} steps from row {i0} exceed its capacity {out.capacity}")
            sl = slice(i0, i0 + n_steps)
            rec = (
                out.t_ns[sl],
                out.eta[sl],
                out.nu[sl],
                out.nu_dot[sl],
                out.current_ned[sl],
                out.actuators[sl],
                out.contact[sl],
            )
        else:
            rec = (self._k_dummy_t, *self._dummy)
        run = self._run()
        cd, cn, ce, cv, off = self._cur
        self._t_ns = int(
            run(  # type: ignore[operator]
                n_steps,
                self._x,
                self._act,
                self._sp,
                self._lim,
                self._direct,
                self._P,
                cd,
                cn,
                ce,
                cv,
                off,
                self._wc,
                sched,
                self._sb_geo,
                self._sb_z,
                self._dt,
                self._t_ns,
                self.dt_ns,
                self._st,
                out is not None,
                *rec,
            )
        )
        if out is not None:
            out.length += n_steps

    _k_dummy_t = np.zeros(1, dtype=np.int64)
    _dummy = (
        np.zeros((1, 6)),
        np.zeros((1, 6)),
        np.zeros((1, 6)),
        np.zeros((1, 3)),
        np.zeros((1, 5)),
        np.zeros(1, dtype=np.bool_),
    )


_NO_WATER = np.zeros((0, 3))
_NO_SCHEDULE = np.zeros((0, 4))


class Glider6DOF(GliderBase):
    """The full 6-DOF hybrid glider (see :func:`sim_core.vehicles._kernels.run_6dof`)."""

    mode: Mode = "6dof"
    _water_impulse = True

    def _run(self) -> object:
        return self._k.run_6dof

    def derivative_at(
        self,
        x: npt.ArrayLike,
        *,
        pump_cc: float = 0.0,
        battery_m: float = 0.0,
        rudder_rad: float = 0.0,
        thrust_n: float = 0.0,
    ) -> FloatArray:
        """dx/dt of the state x = [eta, nu] (12) for directly imposed actuators, in this vehicle's
        environment: the same compiled function the integrator steps, for an external reference
        integrator (the benchmark's and the tests' DOP853), so that comparisons measure the integrator."""
        act = np.array([pump_cc, battery_m, rudder_rad, 0.0, 0.0, thrust_n])
        cd, cn, ce, cv, off = self._cur
        xx = np.ascontiguousarray(x, dtype=np.float64)
        return np.asarray(self._k.rhs_6dof(xx, self._P, act, True, cd, cn, ce, cv, off))


class KinematicGlider(GliderBase):
    """The flight-model glider (see :func:`sim_core.vehicles._kernels.run_kinematic`)."""

    mode: Mode = "kinematic"

    def _run(self) -> object:
        return self._k.run_kinematic


def build_vehicle(
    profile: VehicleProfile | str | Path,
    mode: Mode = "6dof",
    dt_s: float = DEFAULT_DT_S,
    initial: InitialState | None = None,
    options: ModelOptions | None = None,
) -> GliderBase:
    """A glider from a profile (object, name in ``device_profiles/vehicles/`` or path) in either mode."""
    prof = load_vehicle_profile(profile)
    if mode == "6dof":
        return Glider6DOF(prof, dt_s, initial, options)
    if mode == "kinematic":
        return KinematicGlider(prof, dt_s, initial, options)
    raise SimCoreError(f"mode must be '6dof' or 'kinematic', got {mode!r}")
