"""The peer module of the rig's ``[flight_computer]``: the link its profile names, as a run-loop peer.

The profile's ``link`` picks the module from :data:`hil_bridge.run.registry.LINK_KINDS` (the line
protocol and DBC frames here; MAVLink, ArduPilot JSON and Slocum extctl plug in the same way).
"""

from __future__ import annotations

from hil_bridge.run.peer import Peer
from hil_bridge.run.registry import RunSpec, link_module

__all__ = ["make_peers"]


def make_peers(spec: RunSpec) -> list[Peer]:
    fc = spec.rig.flight_computer
    if fc is None:
        return []
    return [link_module(str(fc.profile.link)).make_link(spec, fc)]
