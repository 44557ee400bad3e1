"""Where a run's samples and truth come from: the :class:`SampleSource` protocol.

The loop never names :class:`~sim_core.world.World`: it asks its source to advance one control cycle,
delivers the samples the source yields, gives the flight computer's setpoints back to it, and asks it
for the state of the controlled vehicle. :class:`WorldSource` is the simulation; a recorded bag that is
replayed is another source (it ignores the setpoints, or follows them where it can).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Protocol

from hil_bridge.run.peer import CycleState
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["SampleSource", "SourceStep"]


class SourceStep(Protocol):
    """One advance of a source: the samples delivered in it."""

    t_start_ns: int
    t_end_ns: int

    def samples(self) -> Iterator[tuple[int, str, str, Any]]:
        """``(deliver_ns, vehicle, sensor, sample)`` in delivery order."""
        ...


class SampleSource(Protocol):
    """A simulation (or a recording) the run loop advances cycle by cycle."""

    @property
    def t_ns(self) -> int:
        """The time the source has reached (ns)."""
        ...

    def advance(self, duration_ns: int) -> SourceStep:
        """Advance by ``duration_ns`` and return what was delivered."""
        ...

    def apply(self, setpoints: ActuatorSetpoints) -> None:
        """The flight computer's setpoints for the next cycle."""
        ...

    def state(self, setpoints: ActuatorSetpoints) -> CycleState:
        """The controlled vehicle now (with the setpoints in force, for the record)."""
        ...

    def summary(self) -> dict[str, Any]:
        """The source's part of the run summary (seabed contacts, ...)."""
        ...
