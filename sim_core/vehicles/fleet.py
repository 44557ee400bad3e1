"""Many gliders stepped in one compiled call: the fleet kernel of Monte-Carlo campaigns.

::

    from sim_core.vehicles import build_vehicle
    from sim_core.vehicles.fleet import Fleet

    fleet = Fleet([build_vehicle("slocum-g2", initial=ini_k) for ini_k in inits])
    fleet.set_setpoints(k, ActuatorSetpoints(pump_cc=-200.0))    # or fleet.SP[:, 0] = ... for all
    fleet.set_environment(k, current_k)                           # per glider (each run's own current)
    fleet.advance(600)                                            # every glider 600 steps, one call
    fleet.vehicles[k].eta                                         # glider k, as a Glider6DOF

The fleet holds every glider's state, actuators, setpoints, parameters and current in arrays
(``X`` [N, 12], ``ACT`` [N, 6], ``SP`` [N, 4], ``P`` [N, n_params], ...) and the
:class:`~sim_core.vehicles.glider.GliderBase` objects it was built from keep working on VIEWS of
those rows: everything a single glider does in Python around its kernel (the current's impulse on a
change, the start in the water's frame, setpoints, direct mode) is the same code on the same
numbers. :meth:`Fleet.advance` then steps all of them with :func:`~sim_core.vehicles._fleet_kernel.fleet_6dof`
(a numba ``prange`` over gliders calling the single-glider kernel), so glider k of a fleet is
bit-for-bit glider k stepped alone (tests/sim_core/test_fleet.py). The gliders may differ in their
parameters (``VehicleProfile.with_params``: a campaign's vehicle uncertainty), initial state,
setpoints and current; they share the mode, the step, the time, the seabed and the water table.
No recording: a fleet is for many runs' end states and cycle-by-cycle states, not per-step rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

import numpy as np
import numpy.typing as npt

from sim_core.errors import SimCoreError
from sim_core.fields import CurrentProfile, SeabedGrid
from sim_core.vehicles.base import ActuatorSetpoints
from sim_core.vehicles.glider import GliderBase

__all__ = ["Fleet"]

FloatArray = npt.NDArray[np.float64]


def _fleet_kernels() -> ModuleType:
    from sim_core.vehicles import _fleet_kernel as k  # numba, parallel: imported on first use only

    return k


class Fleet:
    """N gliders of one mode and step, stepped together (see the module docstring)."""

    def __init__(self, vehicles: Sequence[GliderBase]) -> None:
        if not vehicles:
            raise SimCoreError("a fleet needs at least one glider")
        v0 = vehicles[0]
        for v in vehicles:
            if v.mode != v0.mode or v.dt_ns != v0.dt_ns or v.t_ns != v0.t_ns:
                raise SimCoreError("a fleet's gliders must share the mode, the step and the time")
            if v._P.shape != v0._P.shape:
                raise SimCoreError("a fleet's gliders must have parameter vectors of one layout")
        self.vehicles = list(vehicles)
        self.mode = v0.mode
        self.dt_ns = v0.dt_ns
        self._dt = v0.dt_s
        self._t_ns = v0.t_ns
        n = len(vehicles)
        self.X = np.stack([v._x for v in vehicles])
        self.ACT = np.stack([v._act for v in vehicles])
        self.SP = np.stack([v._sp for v in vehicles])
        self.ST = np.stack([v._st for v in vehicles])
        self.P = np.stack([v._P for v in vehicles])
        self.LIM = np.stack([v._lim for v in vehicles])
        for i, v in enumerate(vehicles):  # the gliders now live in the fleet's rows
            v._x = self.X[i]
            v._act = self.ACT[i]
            v._sp = self.SP[i]
            v._st = self.ST[i]
            v._P = self.P[i]
            v._lim = self.LIM[i]
        self._wc = v0._wc
        self._sb_geo = v0._sb_geo
        self._sb_z = v0._sb_z
        self._cur_dirty = True
        self._cur: tuple[FloatArray, ...] = ()
        self._k = _fleet_kernels()
        self.n = n

    @property
    def t_ns(self) -> int:
        return self._t_ns

    def __len__(self) -> int:
        return self.n

    # ---- inputs
    def set_setpoints(self, i: int, setpoints: ActuatorSetpoints) -> None:
        """Setpoints of glider i (rate-limited actuators), as :meth:`GliderBase.set_setpoints`."""
        self.vehicles[i].set_setpoints(setpoints)

    def set_environment(self, i: int, current: CurrentProfile) -> None:
        """The current of glider i from the next step on (with the 6-DOF impulse of a change)."""
        v = self.vehicles[i]
        v.set_environment(current, None)
        v._sb_geo, v._sb_z = self._sb_geo, self._sb_z
        self._cur_dirty = True

    def set_seabed(self, seabed: SeabedGrid | None) -> None:
        """The seabed every glider of the fleet flies over."""
        if seabed is None:
            self._sb_geo = np.zeros(5)
            self._sb_z = np.full((2, 2), np.nan)
        else:
            self._sb_geo = np.array([seabed.north0_m, seabed.east0_m, seabed.dn_m, seabed.de_m, 1.0])
            self._sb_z = seabed.depth_m
        for v in self.vehicles:
            v._sb_geo, v._sb_z = self._sb_geo, self._sb_z

    def set_water(self, water: object | None) -> None:
        """The water table every glider flies in (see :meth:`GliderBase.set_water`)."""
        for v in self.vehicles:
            v.set_water(water)
        self._wc = self.vehicles[0]._wc

    # ---- stepping
    def _currents(self) -> tuple[FloatArray, ...]:
        if self._cur_dirty:
            k = {v._cur[0].shape[0] for v in self.vehicles}
            if len(k) != 1:
                raise SimCoreError(f"a fleet's current profiles must have one number of depth rows, got {sorted(k)}")
            self._cur = tuple(np.stack([v._cur[j] for v in self.vehicles]) for j in range(5))
            self._cur_dirty = False
        return self._cur

    def advance(self, n_steps: int) -> None:
        """Every glider ``n_steps`` steps in one compiled call (threads over gliders)."""
        if n_steps < 0:
            raise SimCoreError(f"n_steps must be >= 0, got {n_steps}")
        if n_steps == 0:
            return
        for v in self.vehicles:
            if v._nu_in_water:
                v._carry_with_the_water()
            v._fresh = False
        cd, cn, ce, cv, off = self._currents()
        direct = np.array([v._direct for v in self.vehicles], dtype=np.bool_)
        run = self._k.fleet_6dof if self.mode == "6dof" else self._k.fleet_kinematic
        t = int(
            run(
                n_steps, self.X, self.ACT, self.SP, self.LIM, direct, self.P, cd, cn, ce, cv, off,
                self._wc, self._sb_geo, self._sb_z, self._dt, self._t_ns, self.dt_ns, self.ST,
            )
        )
        self._t_ns = t
        for v in self.vehicles:
            v._t_ns = t
