"""The extension point of the run loop: a :class:`Peer` is anything that takes part in a run.

The loop (:mod:`hil_bridge.run.loop`) owns simulation time and calls every peer in the order the
builder made them, through this one interface (template method, like
:class:`~hil_bridge.transports.base.Transport`)::

    open(ctx)                 once, before the clock starts (open ports, start processes, create files)
    ready()                   before the clock starts: True once the peer needs nothing more to begin
                              (a bench rig waits for its flight computer's first message)
    on_samples(t_ns, items)   the sensor samples delivered at t_ns (wall-paced modes: one instant;
                              unpaced modes: a whole control cycle), only those in ``subscriptions``
    on_cycle(t_ns, state)     the end of a control cycle: the true state, the setpoints in force
    service(t_ns)             read what came in (polls, commands) and write what is due; never blocks
    holds(t_ns)               why the loop must not simulate past t_ns yet (None: free to go on)
    waitables()               file descriptors that become readable when service() has work
    ended                     a reason once the peer ends the run (a mission finished), else None
    on_end(t_ns, reason)      the run is over: say so to the other side (``$HBEND``) before closing
    summary()                 the peer's part of the run summary (dicts are merged key by key)
    close()                   release everything (output writers: write their files, after the summary)

A :class:`FlightComputer` is a peer that also supplies the actuator setpoints, runs the watchdog
and says up to which control cycle it has answered.

No peer calls back into the loop: what a peer needs of the run (clock, mode, frame, start time,
directories, the ports other peers opened, transport wrappers) comes in the :class:`RunContext`.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import HilBridgeError
from hil_bridge.timing import Mode
from hil_bridge.transports.base import Transport
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import Seabed
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = [
    "ALL_SAMPLES",
    "CycleState",
    "Delivered",
    "FlightComputer",
    "Hold",
    "Peer",
    "RunContext",
    "SampleHook",
    "TransportHook",
]

log = logging.getLogger("hil_bridge.run")

NS = 1_000_000_000

TransportHook = Callable[[str, Transport[Any]], Transport[Any]]
"""Wraps the transport a peer opens for a named port (a capture tap, a fault injector); hooks apply in
the order they were added, so the first one is closest to the wire."""


class Delivered(NamedTuple):
    """One sensor sample at its delivery time: which vehicle's which sensor."""

    t_ns: int
    vehicle: str
    sensor: str
    sample: Any


SampleHook = Callable[["Delivered"], "Delivered | None"]
"""Changes (or drops, returning None) a sample on its way to the instrument ports."""


class Hold(NamedTuple):
    """Why a peer holds the loop: ``kind`` is ``lockstep`` (the wait is mandatory; timing out is an
    error), ``flow`` (a reader must catch up) or ``lag`` (a flight computer trails); ``detail`` for logs."""

    kind: str
    detail: str


ALL_SAMPLES: frozenset[tuple[str, str]] = frozenset({("*", "*")})
"""Subscribe to every sample (recorders)."""


@dataclass(frozen=True)
class CycleState:
    """The simulation at the end of a control cycle, as peers see it.

    ``eta`` = north, east, down (m), roll, pitch, yaw (rad); ``nu`` = body u, v, w (m/s), p, q, r (rad/s),
    over ground; ``actuators`` what the glider has achieved (pump cc, battery m, rudder rad, thruster);
    ``setpoints`` what the flight computer asks for. Arrays are copies: peers may keep them.
    """

    t_ns: int
    vehicle: str
    eta: npt.NDArray[np.float64]
    nu: npt.NDArray[np.float64]
    actuators: npt.NDArray[np.float64]
    setpoints: ActuatorSetpoints
    others: Mapping[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]] = field(default_factory=dict)
    """Other vehicles of the world (the vessel): name to (eta, nu)."""


@dataclass
class RunContext:
    """What a run hands its peers: time, mode, place, directories, and the ports opened so far."""

    mode: Mode
    speed: float
    period_ns: int
    frame: LocalFrame
    start_utc: datetime
    t0_ns: int
    run_dir: Path
    seed: int
    rig_name: str
    sim_clock: Callable[[], int]
    """The simulation time now (ns): the time the world has reached."""
    pacing_clock: Callable[[], int] | None = None
    """What paced transports pace on (the wall-locked modes' running simulation time), None when unpaced."""
    seabed: Seabed | None = None
    log: Callable[[str], None] = field(default=lambda s: log.info("%s", s))
    ports: dict[str, Transport[Any]] = field(default_factory=dict)
    """Every port opened so far by name (instrument ports, then links), for peers that report on them."""
    transport_hooks: list[TransportHook] = field(default_factory=list)
    """Wrappers applied, in order, to every transport opened through :meth:`open_port`."""
    sample_hooks: list[SampleHook] = field(default_factory=list)
    """Filters every sample passes, in order, before the instrument ports see it (sample-level faults)."""
    rig_source: str = ""
    """The rig's file (or shipped name), for messages that must say where a bad setting is."""
    event_sinks: list[Callable[[str, str, int], None]] = field(default_factory=list)
    """Recorders of events (kind, text, simulation time ns): a peer that records (the bag's ``/events``) adds
    itself at open; a peer that makes events (the fault injector) calls every one."""
    waypoints: tuple[tuple[float, float], ...] = ()
    """The mission's waypoints (lat, lon), where the rig has them: for plots and scoring."""
    remote_vehicles: dict[str, Any] = field(default_factory=dict)
    """Vehicles of other processes in this world (``<rig>/<vehicle>`` to a
    :class:`~sim_core.vehicles.remote.RemoteVehicle`): a peer that hears their states sets them."""

    def open_port(self, name: str, url: str) -> Transport[Any]:
        """Open the transport ``url`` for port ``name`` through the hooks; registered in :attr:`ports`."""
        from hil_bridge.transports import open_transport

        try:
            t: Transport[Any] = open_transport(url, run_dir=self.run_dir)
            for hook in self.transport_hooks:
                t = hook(name, t)
            t.open()
        except HilBridgeError as exc:  # one line naming the rig, the port and (in the message) the URL
            where = "[flight_computer]" if name == "flight_computer" else f"instrument {name!r}"
            msg = f"{self.rig_source or self.rig_name}: {where}: port {exc}"
            try:
                err: HilBridgeError = type(exc)(msg)
            except TypeError:
                err = HilBridgeError(msg)
            raise err from None
        t.set_pacing(self.pacing_clock)
        self.ports[name] = t
        return t

    @property
    def start_utc_ns(self) -> int:
        return int(self.start_utc.timestamp() * NS)


class Peer:
    """One participant of a run; subclasses override the hooks they need (all default to nothing)."""

    kind: ClassVar[str] = "peer"
    writes_outputs: ClassVar[bool] = False
    """Output writers (capture CSVs, plots) close after the summary is saved, so that a failure to
    write one output never loses the summary or the others."""
    subscriptions: frozenset[tuple[str, str]] = frozenset()
    """The (vehicle, sensor) samples :meth:`on_samples` receives; :data:`ALL_SAMPLES` for every one."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.ended: str | None = None
        self.error: str | None = None
        """A failure the run summary reports (the run goes on unless :attr:`ended` is set too)."""
        self.ctx: RunContext | None = None

    @property
    def context(self) -> RunContext:
        if self.ctx is None:
            raise RuntimeError(f"peer {self.name}: not open")
        return self.ctx

    def open(self, ctx: RunContext) -> None:
        """Acquire what the run needs; a :class:`~hil_bridge.errors.HilBridgeError` stops the run at start."""
        self.ctx = ctx

    def ready(self) -> bool:
        """Whether the clock may start (the loop services peers until every one is ready)."""
        return True

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        """Samples delivered at ``t_ns`` (one instant, or a cycle when unpaced), in delivery order."""

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        """The control cycle ending at ``t_ns`` is simulated and its samples delivered."""

    def service(self, t_ns: int) -> None:
        """Read input and write output that is due; never blocks, never raises on bad input."""

    def holds(self, t_ns: int) -> Hold | None:
        """A reason not to simulate past ``t_ns`` yet, or None."""
        return None

    def release(self, hold: Hold) -> None:
        """The loop gave up waiting on ``hold`` (``flow`` or ``lag``) and flies on: stop holding for it."""

    def waitables(self) -> list[int]:
        """File descriptors that become readable when :meth:`service` has something to do."""
        return []

    def on_end(self, t_ns: int, reason: str) -> None:
        """The run ends at ``t_ns`` for ``reason``; tell the other side while the ports are still open."""

    def summary(self) -> dict[str, Any]:
        """This peer's part of the run summary (merged into the others' key by key)."""
        return {}

    def close(self) -> None:
        """Release everything (idempotent, never raises)."""


class FlightComputer(Peer, ABC):
    """A peer that flies the glider: setpoints, watchdog, and the control cycles it has answered."""

    kind: ClassVar[str] = "flight_computer"

    @property
    @abstractmethod
    def setpoints(self) -> ActuatorSetpoints:
        """The setpoints in force (after the watchdog's failsafe, if it fired)."""

    @property
    @abstractmethod
    def acked_ns(self) -> int | None:
        """The latest control-cycle time the flight computer has answered, or None."""

    def check_watchdog(self, t_ns: int) -> str | None:
        """Apply the failsafe if commands stopped; a sentence describing the event when it fires."""
        return None
