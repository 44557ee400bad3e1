"""The energy a run uses: buoyancy pump, battery (pitch) motor, thruster and hotel load.

Integrated once per control cycle from the achieved actuators and the true state (J); every
parameter comes from the vehicle profile except the two efficiencies and the hotel load, which are
campaign-spec parameters (``[energy]``) because the profiles do not carry them:

* **Pump** (``pump_j``): hydraulic work against the sea, E = p dV / eta_pump for every cc pumped OUT
  (dV > 0), p = rho g z + p_atm the absolute pressure at the glider's depth (the internal reservoir is
  near vacuum); pumping in is valve-driven and costs nothing here. This is the buoyancy-engine energy
  balance of Webb, Simonetti & Jones (2001, IEEE JOE 26(4), "SLOCUM: an underwater glider propelled by
  environmental energy") and Eriksen et al. (2001, IEEE JOE 26(4), "Seaglider"), who put the deep pump's
  overall efficiency well below one; ``pump_efficiency`` = 0.5 by default is an assumption of that order,
  not a measured Slocum figure.
* **Battery motor** (``battery_motor_j``): lifting the moving battery mass (profile ``mass.battery_kg``)
  along the hull tilted at the pitch, E = m_b g |sin(theta)| |dx| / eta_motor, plus nothing when it
  stands (a lead screw holds without power); ``battery_motor_efficiency`` = 0.3 by default (assumed).
* **Thruster** (``thruster_j``): the electrical power the model already computes from the profile's
  quadratic power curve (``thruster.power_*_w``), integrated over time: this part is the profile's own.
* **Hotel** (``hotel_j``): ``hotel_w`` x the mission time (0 by default: sensors and the computer are
  left out unless the spec gives their draw).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EnergyMeter"]

P_ATM = 101_325.0  # Pa
CC = 1e-6  # m^3


@dataclass
class EnergyMeter:
    """Accumulates the energy parts cycle by cycle (J)."""

    rho: float
    g: float
    battery_kg: float
    pump_efficiency: float = 0.5
    battery_motor_efficiency: float = 0.3
    hotel_w: float = 0.0
    pump_j: float = 0.0
    battery_motor_j: float = 0.0
    thruster_j: float = 0.0
    hotel_j: float = 0.0
    _last: tuple[float, float] | None = None

    def add(self, dt_s: float, depth_m: float, *, pitch_rad: float, pump_cc: float, battery_m: float,
            thruster_w: float) -> None:
        if self._last is not None:
            pump0, bat0 = self._last
            dv = (pump_cc - pump0) * CC
            if dv > 0:
                p = self.rho * self.g * max(depth_m, 0.0) + P_ATM
                self.pump_j += p * dv / self.pump_efficiency
            dx = abs(battery_m - bat0)
            lift = self.battery_kg * self.g * abs(math.sin(pitch_rad)) * dx
            self.battery_motor_j += lift / self.battery_motor_efficiency
        self._last = (pump_cc, battery_m)
        self.thruster_j += max(thruster_w, 0.0) * dt_s
        self.hotel_j += self.hotel_w * dt_s

    @property
    def total_j(self) -> float:
        return self.pump_j + self.battery_motor_j + self.thruster_j + self.hotel_j
