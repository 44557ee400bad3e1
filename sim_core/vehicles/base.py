"""The one vehicle interface the rest of the project talks to, whatever model runs behind it.

A vehicle is stepped in blocks of fixed steps (:meth:`Vehicle.advance`), recording every step into a
preallocated :class:`Trajectory`, so that sensor models and recorders work on arrays, not on one
Python object per step. Setpoints and the environment are held constant over a block; callers
split blocks where the flight computer's commands or the environment change.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim_core.fields import CurrentProfile, SeabedGrid

__all__ = ["ACTUATOR_FIELDS", "ActuatorSetpoints", "Trajectory", "Vehicle"]

ACTUATOR_FIELDS = ("pump_cc", "battery_m", "rudder_rad", "thrust_n", "thruster_w")
"""Columns of :attr:`Trajectory.actuators`: the ACHIEVED actuator values the flight computer reads back."""


@dataclass(frozen=True, slots=True)
class ActuatorSetpoints:
    """What the flight computer asks for. The actuators move towards these within their limits and rates.

    * ``pump_cc``: pumped volume, positive = more buoyant.
    * ``battery_m``: battery offset from its trim position, positive forward (nose down).
    * ``rudder_rad``: positive turns the nose to starboard.
    * ``thruster``: command as a fraction of full scale in [-1, 1] (mapped to power through the
      profile's quadratic curve).
    """

    pump_cc: float = 0.0
    battery_m: float = 0.0
    rudder_rad: float = 0.0
    thruster: float = 0.0


class Trajectory:
    """Preallocated per-step record of one vehicle: row k is the state at the END of step k.

    Arrays (n = capacity): ``t_ns`` int64[n]; ``eta`` [n, 6] (north, east, down m; roll, pitch, yaw rad);
    ``nu`` [n, 6] (u, v, w m/s over ground; p, q, r rad/s), ``nu_dot`` [n, 6] (its time derivative),
    ``current_ned`` [n, 3] (water velocity at the vehicle, m/s), ``actuators`` [n, 5] (see
    :data:`ACTUATOR_FIELDS`), ``contact`` bool[n] (touching the seabed). ``length`` says how many rows
    are filled.
    """

    __slots__ = ("actuators", "contact", "current_ned", "eta", "length", "nu", "nu_dot", "t_ns")

    def __init__(self, capacity: int) -> None:
        self.t_ns: npt.NDArray[np.int64] = np.zeros(capacity, dtype=np.int64)
        self.eta = np.zeros((capacity, 6))
        self.nu = np.zeros((capacity, 6))
        self.nu_dot = np.zeros((capacity, 6))
        self.current_ned = np.zeros((capacity, 3))
        self.actuators = np.zeros((capacity, len(ACTUATOR_FIELDS)))
        self.contact: npt.NDArray[np.bool_] = np.zeros(capacity, dtype=np.bool_)
        self.length = 0

    @property
    def capacity(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def vertical_speed_m_s(self) -> npt.NDArray[np.float64]:
        """Vertical speed over ground (m/s, POSITIVE UP) of the filled rows: -(R(eta2) nu1)_down."""
        n = self.length
        phi, th = self.eta[:n, 3], self.eta[:n, 4]
        u, v, w = self.nu[:n, 0], self.nu[:n, 1], self.nu[:n, 2]
        down = -np.sin(th) * u + np.cos(th) * np.sin(phi) * v + np.cos(th) * np.cos(phi) * w
        return np.asarray(-down, dtype=np.float64)


class Vehicle(ABC):
    """A simulated vehicle: 6-DOF glider, kinematic glider, or surface vessel.

    Time advances only through :meth:`advance`, in whole steps of ``dt_ns``.
    """

    name: str
    dt_ns: int

    @property
    @abstractmethod
    def t_ns(self) -> int:
        """Simulation time of the current state."""

    @property
    @abstractmethod
    def eta(self) -> npt.NDArray[np.float64]:
        """Position (NED m) and attitude (roll, pitch, yaw rad), a copy."""

    @property
    @abstractmethod
    def nu(self) -> npt.NDArray[np.float64]:
        """Body velocities over ground (u, v, w m/s; p, q, r rad/s), a copy."""

    @property
    @abstractmethod
    def actuators(self) -> npt.NDArray[np.float64]:
        """Achieved actuator values, as :data:`ACTUATOR_FIELDS`, a copy."""

    @abstractmethod
    def set_setpoints(self, setpoints: ActuatorSetpoints) -> None:
        """New actuator setpoints, effective from the next step."""

    @abstractmethod
    def set_environment(self, current: CurrentProfile, seabed: SeabedGrid | None = None) -> None:
        """The water and the seabed around the vehicle, effective from the next step."""

    @abstractmethod
    def advance(self, n_steps: int, out: Trajectory | None = None) -> None:
        """Run ``n_steps`` fixed steps; if ``out`` is given, write rows ``out.length ..`` and bump ``length``."""
