"""``can://INTERFACE/CHANNEL``: CAN through python-can buses.

* ``can://socketcan/can0``: Linux SocketCAN (real rigs; this development machine has none).
* ``can://virtual/NAME``: python-can's in-process bus (tests; every bus on NAME in one process).
* ``can://udp_multicast/GROUP``: CAN frames in UDP multicast datagrams, across processes. GROUP is
  an IPv4 or IPv6 multicast address (empty: python-can's IPv4 default 239.74.163.2). ``hop_limit``
  defaults to 0, which keeps every datagram on this machine (the kernel loops multicast back to
  local members and sends nothing on the wire; checked: no packets leave eth0 with TTL 0, 50 with
  TTL 1). A larger hop_limit puts the frames on the LAN and is reported.
* ``can://slcan/PORT``: a serial-line CAN adapter (Lawicel protocol) on PORT; a relative PORT is
  taken in the run directory (a pty's symlink there). With no adapter, a
  :class:`~hil_bridge.transports.pty.NullModem` wires the bridge's slcan port to a flight
  computer's across processes (tested). ``settle_s=0`` skips python-can's 2 s wait after opening.

Items are :class:`CanFrame` (classic CAN data frames); error and remote frames are skipped.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

from hil_bridge.errors import ConfigError, TransportError
from hil_bridge.transports.base import Option, ParsedUrl, Transport

__all__ = ["INTERFACES", "CanFrame", "CanTransport"]

INTERFACES = ("socketcan", "virtual", "udp_multicast", "slcan")
DEFAULT_GROUP = "239.74.163.2"


class CanFrame(NamedTuple):
    """One classic CAN data frame: identifier, up to 8 data bytes, 29-bit (``extended``) or 11-bit id."""

    can_id: int
    data: bytes
    extended: bool = True


class CanTransport(Transport[CanFrame]):
    """A python-can bus as a non-blocking transport of :class:`CanFrame`."""

    scheme = "can"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "bitrate": Option(int, 250000, "bus bit rate (slcan, socketcan); NMEA 2000 uses 250000"),
        "port": Option(int, 43113, "udp_multicast: UDP port"),
        "hop_limit": Option(int, 0, "udp_multicast: TTL/hop limit; 0 keeps frames on this machine"),
        "tty_baud": Option(int, 115200, "slcan: serial baud rate to the adapter"),
        "settle_s": Option(float, 2.0, "slcan: seconds to wait after opening the port (adapters that reset)"),
    }

    def __init__(self, interface: str, channel: str, *, bitrate: int = 250000, port: int = 43113,
                 hop_limit: int = 0, tty_baud: int = 115200, settle_s: float = 2.0,
                 url: str | None = None) -> None:
        super().__init__(url or f"can://{interface}/{channel}")
        if interface not in INTERFACES:
            raise ConfigError(f"{self.url!r}: unknown CAN interface {interface!r} (one of {', '.join(INTERFACES)})")
        if interface == "udp_multicast":
            channel = channel or DEFAULT_GROUP
            try:
                ok = ipaddress.ip_address(channel).is_multicast
            except ValueError:
                ok = False
            if not ok:
                raise ConfigError(f"{self.url!r}: udp_multicast needs a multicast group address, got {channel!r}")
            if not 0 <= hop_limit <= 255:
                raise ConfigError(f"{self.url!r}: hop_limit must be 0..255, got {hop_limit}")
        elif not channel:
            raise ConfigError(f"{self.url!r}: expected can://{interface}/CHANNEL")
        self.interface, self.channel = interface, channel
        self.bitrate, self.port, self.hop_limit, self.tty_baud = bitrate, port, hop_limit, tty_baud
        self.settle_s = settle_s
        self._bus: Any = None
        self._run_dir = Path(".")

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> CanTransport:
        interface, _, channel = parsed.location.partition("/")
        t = cls(interface, channel, bitrate=parsed.get_int("bitrate"), port=parsed.get_int("port"),
                hop_limit=parsed.get_int("hop_limit"), tty_baud=parsed.get_int("tty_baud"),
                settle_s=parsed.get_float("settle_s"), url=parsed.url)
        t._run_dir = Path(run_dir)
        return t

    @property
    def address(self) -> str:
        if self.interface == "udp_multicast":  # flight software needs the UDP port to join the bus
            return f"{self.interface}:{self.channel}:{self.port}"
        return f"{self.interface}:{self.channel}"

    def fileno(self) -> int | None:
        try:
            fd = self._bus.fileno() if self._bus is not None else -1
        except (NotImplementedError, AttributeError):
            return None
        return int(fd) if fd is not None and fd >= 0 else None

    def _size(self, item: CanFrame) -> int:
        return len(item.data)

    def _open(self) -> None:
        import can

        kwargs: dict[str, Any] = {}
        channel = self.channel
        if self.interface == "udp_multicast":
            kwargs = {"port": self.port, "hop_limit": self.hop_limit, "fd": False}
            if self.hop_limit > 0:
                self.warn(f"hop_limit {self.hop_limit}: CAN frames leave this machine on the LAN")
        elif self.interface == "virtual":
            kwargs = {"receive_own_messages": False}
        elif self.interface == "slcan":
            p = Path(channel)
            channel = str(p if p.is_absolute() or "://" in channel else self._run_dir / p)
            kwargs = {"bitrate": self.bitrate, "tty_baudrate": self.tty_baud, "sleep_after_open": self.settle_s}
        elif self.interface == "socketcan":
            kwargs = {}
        try:
            self._bus = can.Bus(interface=self.interface, channel=channel, **kwargs)
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            raise TransportError(f"{self.url}: cannot open the {self.interface} bus: {exc}") from exc

    def _send(self, item: CanFrame) -> str | None:
        import can

        if len(item.data) > 8:
            return "frame longer than 8 bytes"
        msg = can.Message(arbitration_id=item.can_id, data=item.data, is_extended_id=item.extended)
        try:
            self._bus.send(msg, timeout=0)
        except can.CanError as exc:
            return f"bus refused the frame: {type(exc).__name__}"
        return None

    def send_error_frame(self) -> bool:
        """Put one CAN error frame on the bus (fault injection; readers of this transport skip them, a
        python-can reader sees ``is_error_frame``). False if the bus refused it; never raises."""
        import can

        if not self._is_open or self._bus is None:
            return False
        if self.interface == "slcan":  # the Lawicel protocol has no error frame: python-can would send id 0
            self.warn("error frames cannot be sent through an slcan adapter")
            return False
        try:
            self._bus.send(can.Message(is_error_frame=True, is_extended_id=False, arbitration_id=0, data=b""),
                           timeout=0)
        except (can.CanError, OSError, ValueError) as exc:
            self.warn(f"error frame refused: {type(exc).__name__}")
            return False
        return True

    def _recv(self) -> CanFrame | None:
        import can

        while True:
            try:
                msg = self._bus.recv(timeout=0)
            except can.CanError as exc:
                self.warn(f"receive failed: {exc}")
                return None
            if msg is None:
                return None
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            return CanFrame(int(msg.arbitration_id), bytes(msg.data), bool(msg.is_extended_id))

    def _close(self) -> None:
        if self._bus is not None:
            try:
                self._bus.shutdown()
            except Exception as exc:  # python-can back ends raise assorted errors on shutdown
                raise TransportError(f"{self.url}: shutdown failed: {exc}") from exc
            finally:
                self._bus = None
