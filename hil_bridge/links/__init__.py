"""Flight-computer links: actuator commands in (line protocol, CAN/DBC), time and acks out, the
flight-computer profile that maps them onto :class:`sim_core.vehicles.base.ActuatorSetpoints`,
the watchdog that applies the failsafe when commands stop, and the Slocum extctl backseat codec."""

__all__: list[str] = []
