"""Vehicle models behind one interface (:class:`sim_core.vehicles.base.Vehicle`)."""

from sim_core.vehicles.base import ACTUATOR_FIELDS, ActuatorSetpoints, Trajectory, Vehicle

__all__ = ["ACTUATOR_FIELDS", "ActuatorSetpoints", "Trajectory", "Vehicle"]
