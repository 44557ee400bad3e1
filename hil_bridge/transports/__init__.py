"""Transports: how bytes and frames reach the flight computer, addressed by URL-like strings.

``open_transport("pty://GPS", run_dir=run)`` parses the URL, checks its options against the
transport's table (one-line :class:`~hil_bridge.errors.ConfigError` on anything wrong) and returns
the opened transport. Schemes: ``pty``, ``serial``, ``udp``, ``tcp``, ``can`` and ``loop`` (see each module).
New transports register in :data:`TRANSPORTS`.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.transports.base import Option, ParsedUrl, Transport, TransportStats, parse_url
from hil_bridge.transports.can_bus import CanFrame, CanTransport
from hil_bridge.transports.loop import LoopTransport
from hil_bridge.transports.net import TcpTransport, UdpTransport
from hil_bridge.transports.pty import PtyTransport
from hil_bridge.transports.serial_port import SerialTransport
from hil_bridge.transports.tap import Tap, read_tap

__all__ = [
    "TRANSPORTS",
    "CanFrame",
    "LoopTransport",
    "Option",
    "ParsedUrl",
    "Tap",
    "Transport",
    "TransportRegistry",
    "TransportStats",
    "open_transport",
    "parse_transport_url",
    "read_tap",
]


class TransportRegistry:
    """Scheme name -> transport class. The one place new transports are added."""

    def __init__(self) -> None:
        self._classes: dict[str, type[Transport[Any]]] = {}

    def register(self, cls: type[Transport[Any]]) -> type[Transport[Any]]:
        if not cls.scheme or cls.scheme in self._classes:
            raise ValueError(f"transport scheme {cls.scheme!r} missing or already registered")
        self._classes[cls.scheme] = cls
        return cls

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._classes))

    def __contains__(self, scheme: object) -> bool:
        return scheme in self._classes

    def parse(self, url: str) -> tuple[type[Transport[Any]], ParsedUrl]:
        """The class for ``url`` and the URL with its options checked. Raises :class:`ConfigError`."""
        if "://" not in url:
            raise ConfigError(f"{url!r}: not a transport URL (expected scheme://..., e.g. pty://GPS)")
        scheme = url.split("://", 1)[0]
        cls = self._classes.get(scheme)
        if cls is None:
            raise ConfigError(
                f"{url!r}: unknown transport {scheme!r} (one of {', '.join(self)}; e.g. pty://GPS)"
            )
        return cls, parse_url(url, cls.OPTIONS)

    def create(self, url: str, run_dir: Path) -> Transport[Any]:
        """Build the transport for ``url`` without opening it."""
        cls, parsed = self.parse(url)
        return cls.from_url(parsed, Path(run_dir))


TRANSPORTS = TransportRegistry()
for _cls in (PtyTransport, SerialTransport, UdpTransport, TcpTransport, CanTransport, LoopTransport):
    TRANSPORTS.register(_cls)


def parse_transport_url(url: str) -> ParsedUrl:
    """Check ``url`` without building anything (for validating rig files). Raises :class:`ConfigError`."""
    return TRANSPORTS.parse(url)[1]


def open_transport(url: str, *, run_dir: Path | str = ".") -> Transport[Any]:
    """Build and open the transport ``url`` names; ptys put their symlinks in ``run_dir``."""
    t = TRANSPORTS.create(url, Path(run_dir))
    return t.open()
