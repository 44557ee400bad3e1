"""Where the run finds its peers: one registry of peer modules, one of flight-computer link kinds.

A *peer module* adds something to ``hil-bridge run`` (a recorder, a publisher, a fault injector)
without touching any other module: it defines

* ``add_arguments(parser)`` (optional): its command-line options of ``hil-bridge run``;
* ``make_peers(spec: RunSpec) -> list[Peer]``: the peers it contributes to this run (often none,
  when its option is not given and the rig does not ask for it).

A *link kind* is a flight-computer link (the ``link`` of a flight-computer profile): its module
defines ``make_link(spec: RunSpec, fc: FlightComputerSpec) -> FlightComputer``.

Both registries are plain tables of ``module`` names (imported when a run is built, so ``--help``
stays fast) and can be extended by installed packages through the entry-point groups
``hil_bridge.peers`` and ``hil_bridge.links`` (the entry point's value is the module name).
The order of :data:`PEER_MODULES` is the order peers open and see each hook (and the reverse of the
order they close in): peers that install transport hooks (capture taps, fault injectors, raw-byte
recorders) open before the ports they wrap; instrument ports open before the links and supervisors
that report on them.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from types import ModuleType
from typing import TYPE_CHECKING, Any

from hil_bridge.errors import ConfigError

if TYPE_CHECKING:
    from hil_bridge.rig import Rig
    from hil_bridge.run.options import RunOptions

__all__ = ["LINK_KINDS", "PEER_MODULES", "RunSpec", "link_module", "peer_modules"]

PEER_MODULES: tuple[str, ...] = (
    # peers that wrap transports (their hooks) open first; the first hook is closest to the wire
    "hil_bridge.record.capture",       # --capture DIR: .tap files, truth, actuators, samples
    "hil_bridge.record.kmall",         # a multibeam instrument: its .kmall (the --capture folder) and map numbers
    "hil_bridge.record.bag",           # --record PATH: a ROS bag (installs its raw-byte hook first)
    "hil_bridge.faults.peer",          # --faults FILE and rig [[fault]]: faults between the wire and us
    "hil_bridge.instruments.port",     # one peer per [[instrument]]
    "hil_bridge.links.peer",           # the [flight_computer] link, by its kind (LINK_KINDS)
    "hil_bridge.slocum.peer",          # --mission/--set of the slocum link (its make_peers adds none)
    "hil_bridge.loopback.supervisor",  # the loopback flight-computer process and its mission score
    "hil_bridge.record.plots",         # --plots DIR
    "hil_bridge.telemetry.zenoh_peer", # --zenoh: live telemetry and commands over zenoh
    "hil_bridge.telemetry.foxglove_view",  # --foxglove [PORT]: a live view in Foxglove
)

LINK_KINDS: Mapping[str, str] = {
    "line": "hil_bridge.links.actuator_peer",
    "can": "hil_bridge.links.actuator_peer",
    "px4": "hil_bridge.links.px4",
    "ardupilot_json": "hil_bridge.links.ardupilot_json",
    "slocum": "hil_bridge.slocum.peer",
    "zenoh": "hil_bridge.telemetry.zenoh_link",
    "loopback-inprocess": "hil_bridge.loopback.inprocess",
}


@dataclass(frozen=True)
class RunSpec:
    """What peer factories build from: the validated rig and the run's options (``extra`` holds the
    options that peer modules added to the command line, by their argparse ``dest``)."""

    rig: Rig
    options: RunOptions
    extra: Mapping[str, Any] = field(default_factory=dict)


def _entry_point_modules(group: str) -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=group)}


def peer_modules() -> Iterator[ModuleType]:
    """The peer modules in order: the built-in table, then installed entry points."""
    names = [*PEER_MODULES, *(m for m in _entry_point_modules("hil_bridge.peers").values() if m not in PEER_MODULES)]
    for name in names:
        yield importlib.import_module(name)


def link_module(kind: str) -> ModuleType:
    """The module of link kind ``kind``; a one-line error names the known kinds."""
    table = {**LINK_KINDS, **_entry_point_modules("hil_bridge.links")}
    if kind not in table:
        raise ConfigError(f"no flight-computer link of kind {kind!r} (known: {', '.join(sorted(table))})")
    return importlib.import_module(table[kind])


def add_peer_arguments(parser: argparse.ArgumentParser) -> None:
    """Every peer module's own options of ``hil-bridge run``."""
    for mod in peer_modules():
        add = getattr(mod, "add_arguments", None)
        if add is not None:
            add(parser)
