"""A vehicle simulated somewhere else: its state is given, not computed (a "ghost" in this world).

A fleet run is several bridge processes, one per glider; each process's world holds the vehicles of
the others as :class:`RemoteVehicle` so that its sensors that look at other vehicles (the vessel's
USBL) see them. Whoever hears the other process's state (the zenoh peer of :mod:`hil_bridge`) calls
:meth:`RemoteVehicle.set_state` with the state and the simulation time it is for; between states the
vehicle moves on at the last state's velocity over ground (dead reckoning) for at most
``max_extrapolation_s``, then stays where it was last heard of. Before its first state it floats at
the surface (a USBL gets no reply from a transponder in air).

Pure and deterministic given the states it is handed (no clock, no I/O); the states themselves come
from another process, so a run with remote vehicles is repeatable only as far as they are.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sim_core.fields import CurrentProfile, SeabedGrid
from sim_core.vehicles.base import ACTUATOR_FIELDS, ActuatorSetpoints, Trajectory, Vehicle

__all__ = ["RemoteVehicle"]

FloatArray = npt.NDArray[np.float64]


def _ned_velocity(eta: FloatArray, nu: FloatArray) -> FloatArray:
    """Over-ground NED velocity of body velocity ``nu[0:3]`` at attitude ``eta[3:6]`` (ZYX Euler)."""
    phi, th, psi = (float(x) for x in eta[3:6])
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    r = np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])
    return np.asarray(r @ np.asarray(nu[0:3], dtype=float), dtype=float)


class RemoteVehicle(Vehicle):
    """A vehicle whose state another simulation supplies (see the module docstring).

    ``dt_s`` is its row spacing in the world (a divisor of the world's block, like any vehicle's step).
    """

    def __init__(self, name: str, *, dt_s: float = 1.0, t0_ns: int = 0, max_extrapolation_s: float = 30.0) -> None:
        self.name = name
        self.dt_ns = round(dt_s * 1e9)
        if self.dt_ns <= 0:
            raise ValueError("RemoteVehicle: dt_s must be positive")
        if not max_extrapolation_s >= 0:
            raise ValueError("RemoteVehicle: max_extrapolation_s must be >= 0")
        self.max_extrapolation_ns = round(max_extrapolation_s * 1e9)
        self._t_ns = int(t0_ns)
        self._state_t_ns: int | None = None
        self._eta0 = np.zeros(6)
        self._nu0 = np.zeros(6)
        self._v_ned = np.zeros(3)
        self.states = 0
        """How many states it has been given."""

    def set_state(self, t_ns: int, eta: FloatArray, nu: FloatArray) -> None:
        """The vehicle was at ``eta`` (north, east, down m; roll, pitch, yaw rad) moving at body ``nu``
        (u, v, w m/s; p, q, r rad/s) at simulation time ``t_ns`` of this world. Older states than the
        one it has are ignored (they may arrive out of order)."""
        if self._state_t_ns is not None and t_ns < self._state_t_ns:
            return
        e = np.asarray(eta, dtype=float)
        n = np.asarray(nu, dtype=float)
        if e.shape != (6,) or n.shape != (6,) or not (np.isfinite(e).all() and np.isfinite(n).all()):
            raise ValueError("RemoteVehicle.set_state: eta and nu must be 6 finite numbers each")
        self._state_t_ns = int(t_ns)
        self._eta0 = e.copy()
        self._nu0 = n.copy()
        self._v_ned = _ned_velocity(e, n)
        self.states += 1

    @property
    def known(self) -> bool:
        """Whether a state has been given."""
        return self._state_t_ns is not None

    def _eta_at(self, t_ns: int) -> FloatArray:
        if self._state_t_ns is None:
            return self._eta0.copy()
        dt = min(max(t_ns - self._state_t_ns, 0), self.max_extrapolation_ns) * 1e-9
        eta = self._eta0.copy()
        eta[0:3] += self._v_ned * dt
        eta[2] = max(eta[2], 0.0)  # not above the surface
        return eta

    # ---------------------------------------------------------------- Vehicle interface
    @property
    def t_ns(self) -> int:
        return self._t_ns

    @property
    def eta(self) -> FloatArray:
        return self._eta_at(self._t_ns)

    @property
    def nu(self) -> FloatArray:
        return self._nu0.copy()

    @property
    def actuators(self) -> FloatArray:
        return np.zeros(len(ACTUATOR_FIELDS))

    def set_setpoints(self, setpoints: ActuatorSetpoints) -> None:
        """Ignored: another simulation flies it."""

    def set_environment(self, current: CurrentProfile, seabed: SeabedGrid | None = None) -> None:
        """Ignored: the other simulation has its own ocean."""

    def advance(self, n_steps: int, out: Trajectory | None = None) -> None:
        k0 = out.length if out is not None else 0
        if out is not None and out.capacity < k0 + n_steps:
            raise ValueError("RemoteVehicle.advance: the Trajectory is too small for the block")
        for k in range(n_steps):
            self._t_ns += self.dt_ns
            if out is not None:
                i = k0 + k
                out.t_ns[i] = self._t_ns
                out.eta[i] = self._eta_at(self._t_ns)
                out.nu[i] = self._nu0
                out.nu_dot[i] = 0.0
                out.actuators[i] = 0.0
                out.contact[i] = False
        if out is not None:
            out.length = k0 + n_steps
