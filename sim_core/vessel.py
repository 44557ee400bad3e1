"""The surface vessel: a kinematic ship that follows a waypoint track or holds station in the surface current.

The vessel carries the USBL transceiver. Its model is kinematic (no hydrodynamics): a speed through
the water along its heading, limited in speed, acceleration and turn rate, plus the surface current
(the current profile at 0 m). Guidance picks the over-ground velocity it wants (towards the next
waypoint at cruise speed, or towards the station slowing down as it gets close), subtracts the
current to get the water velocity that achieves it (so it crabs into a cross current), and steers
and throttles towards that within its limits. Holding station it keeps ``station_radius_m``; a
track ends by holding station at its last waypoint unless it loops.

``set_setpoints`` is accepted and ignored: the vessel is driven by :meth:`SurfaceVessel.follow_track`
and :meth:`SurfaceVessel.hold_station`, not by the glider's actuators.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Self

import numpy as np
import numpy.typing as npt

from sim_core.fields import CurrentProfile, SeabedGrid
from sim_core.sensors.config import check_positive, strict_from_dict
from sim_core.vehicles.base import ACTUATOR_FIELDS, ActuatorSetpoints, Trajectory, Vehicle

__all__ = ["SurfaceVessel", "VesselConfig"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class VesselConfig:
    """Limits and guidance of the vessel (speeds m/s, turn rate deg/s, acceleration m/s^2, distances m)."""

    max_speed_m_s: float = 3.0
    cruise_speed_m_s: float = 2.0
    max_turn_rate_deg_s: float = 3.0
    max_accel_m_s2: float = 0.1
    waypoint_radius_m: float = 20.0
    station_radius_m: float = 5.0
    approach_time_s: float = 60.0
    """Holding station, the wanted speed over ground is distance / approach_time (capped at cruise)."""

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<vessel>") -> Self:
        """Strict construction from a profile table (unknown keys and bad values raise ProfileError)."""
        return strict_from_dict(cls, d, source, "vessel")

    def validate(self, source: str = "<vessel>") -> None:
        for k in ("max_speed_m_s", "cruise_speed_m_s", "max_turn_rate_deg_s", "max_accel_m_s2", "approach_time_s"):
            check_positive(source, f"vessel.{k}", getattr(self, k))
        check_positive(source, "vessel.waypoint_radius_m", self.waypoint_radius_m, allow_zero=True)
        check_positive(source, "vessel.station_radius_m", self.station_radius_m, allow_zero=True)


class SurfaceVessel(Vehicle):
    """A kinematic surface vessel (see the module docstring). Starts holding station where it is."""

    def __init__(
        self,
        name: str,
        config: VesselConfig | None = None,
        *,
        dt_s: float = 1.0,
        north_m: float = 0.0,
        east_m: float = 0.0,
        heading_rad: float = 0.0,
        t0_ns: int = 0,
    ) -> None:
        self.name = name
        self.config = config or VesselConfig()
        self.config.validate()
        self.dt_ns = round(dt_s * 1e9)
        if self.dt_ns <= 0:
            raise ValueError("SurfaceVessel: dt_s must be positive")
        self._t_ns = t0_ns
        self._n, self._e, self._psi = float(north_m), float(east_m), float(heading_rad)
        self._speed = 0.0  # through the water, along the heading
        self._r = 0.0
        self._nu = np.zeros(6)
        self._current = (0.0, 0.0)
        self._waypoints: list[tuple[float, float]] = []
        self._loop = False
        self._wp = 0
        self._station: tuple[float, float] | None = (self._n, self._e)

    # ---------------------------------------------------------------- guidance commands
    def follow_track(self, waypoints: Sequence[tuple[float, float]], loop: bool = False) -> None:
        """Follow local-NED waypoints (north, east m) in order; then hold at the last (or loop)."""
        if not waypoints:
            raise ValueError("SurfaceVessel.follow_track: at least one waypoint")
        self._waypoints = [(float(n), float(e)) for n, e in waypoints]
        self._loop = loop
        self._wp = 0
        self._station = None

    def hold_station(self, north_m: float, east_m: float) -> None:
        """Keep within ``station_radius_m`` of a point."""
        self._station = (float(north_m), float(east_m))
        self._waypoints = []

    @property
    def mode(self) -> str:
        """``"track"`` or ``"station"``."""
        return "station" if self._station is not None else "track"

    # ---------------------------------------------------------------- Vehicle interface
    @property
    def t_ns(self) -> int:
        return self._t_ns

    @property
    def eta(self) -> FloatArray:
        return np.array([self._n, self._e, 0.0, 0.0, 0.0, self._psi])

    @property
    def nu(self) -> FloatArray:
        return self._nu.copy()

    @property
    def actuators(self) -> FloatArray:
        return np.zeros(len(ACTUATOR_FIELDS))

    def set_setpoints(self, setpoints: ActuatorSetpoints) -> None:
        """Ignored: the vessel follows its track or station (see the module docstring)."""

    def set_environment(self, current: CurrentProfile, seabed: SeabedGrid | None = None) -> None:
        cn, ce, _ = current.at(0.0)
        self._current = (cn, ce)

    def _target(self) -> tuple[float, float, bool]:
        """(north, east, is_station) the guidance steers to, advancing past reached waypoints."""
        c = self.config
        skipped = 0
        while self._station is None:
            n, e = self._waypoints[self._wp]
            if math.hypot(n - self._n, e - self._e) > c.waypoint_radius_m:
                return n, e, False
            skipped += 1
            if self._wp + 1 < len(self._waypoints):
                self._wp += 1
            elif self._loop and skipped <= len(self._waypoints):
                self._wp = 0
            else:  # the end of the track (or a loop whose every waypoint is here): hold station
                self._station = (n, e)
        return self._station[0], self._station[1], True

    def advance(self, n_steps: int, out: Trajectory | None = None) -> None:
        c = self.config
        k0 = out.length if out is not None else 0
        rec = out if out is not None else Trajectory(n_steps)
        if out is not None and out.capacity < k0 + n_steps:
            raise ValueError("SurfaceVessel.advance: the Trajectory is too small for the block")
        base = k0 if out is not None else 0
        done = 0
        # guidance targets change only at waypoints: run the compiled loop up to the next arrival
        while done < n_steps:
            tn, te, station = self._target()
            state = np.array([self._n, self._e, self._psi, self._speed, *self._nu])
            limits = np.array([
                c.cruise_speed_m_s, c.max_speed_m_s, math.radians(c.max_turn_rate_deg_s), c.max_accel_m_s2,
                c.waypoint_radius_m, c.station_radius_m, c.approach_time_s, self._current[0], self._current[1],
            ])
            k = _kernel()(state, limits, tn, te, station, self.dt_ns * 1e-9, self._t_ns, self.dt_ns,
                          n_steps - done, base + done, rec.t_ns, rec.eta, rec.nu, rec.nu_dot, rec.current_ned)
            self._n, self._e, self._psi, self._speed = (float(x) for x in state[:4])
            self._nu = state[4:10].copy()
            self._r = float(self._nu[5])
            self._t_ns += k * self.dt_ns
            done += k
        rec.actuators[base:base + n_steps] = 0.0
        rec.contact[base:base + n_steps] = False
        if out is not None:
            out.length = k0 + n_steps


def _kernel() -> Any:
    from sim_core import _vessel_kernel

    return _vessel_kernel.run_vessel
