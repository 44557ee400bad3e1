"""Shared bits of the autopilot-link tests: free ports, profiles with test settings."""

from __future__ import annotations

import dataclasses
import socket
from typing import Any

from hil_bridge.links.profile import FlightComputerProfile, load_flight_computer


def free_port(kind: socket.SocketKind = socket.SOCK_STREAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def profile(name: str, **settings: Any) -> FlightComputerProfile:
    p = load_flight_computer(name)
    return dataclasses.replace(p, settings={**p.settings, **settings})
