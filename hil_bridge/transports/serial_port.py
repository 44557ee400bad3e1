"""``serial:///dev/ttyUSB0?baud=9600``: a real serial port through pyserial.

The UART paces the bytes itself; this transport only keeps the bridge from blocking: output the
driver cannot take now waits in a bounded queue (written by :meth:`pump`), and a message that would
push more than ``max_backlog`` bytes into the queue and the driver's buffer is dropped and counted.
A location containing ``://`` is handed to ``serial.serial_for_url`` (``rfc2217://``, ``socket://``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

from hil_bridge.errors import ConfigError, TransportError
from hil_bridge.transports.base import Option, ParsedUrl, Transport

__all__ = ["SerialTransport"]

_PARITY = {"N": "N", "E": "E", "O": "O"}


def _parity(text: str) -> str:
    t = text.upper()
    if t not in _PARITY:
        raise ValueError("expected N, E or O")
    return t


class SerialTransport(Transport[bytes]):
    """A serial port opened non-blocking (``timeout=0``, ``write_timeout=0``)."""

    scheme = "serial"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "baud": Option(int, 9600, "bits per second"),
        "parity": Option(_parity, "N", "N, E or O"),
        "max_backlog": Option(int, 4096, "unsent bytes allowed before messages are dropped"),
    }

    def __init__(self, port: str, *, baud: int = 9600, parity: str = "N", max_backlog: int = 4096,
                 url: str | None = None) -> None:
        super().__init__(url or f"serial://{port}?baud={baud}")
        self.port, self.baud, self.parity, self.max_backlog = port, baud, parity, max_backlog
        self._ser: Any = None
        self._pending = bytearray()

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> SerialTransport:
        if not parsed.location:
            raise ConfigError(f"{parsed.url!r}: expected serial:///dev/ttyXXX")
        return cls(parsed.location, baud=parsed.get_int("baud"), parity=str(parsed.options["parity"]),
                   max_backlog=parsed.get_int("max_backlog"), url=parsed.url)

    @property
    def address(self) -> str:
        return self.port

    def fileno(self) -> int | None:
        return int(self._ser.fileno()) if self._ser is not None and hasattr(self._ser, "fileno") else None

    def _open(self) -> None:
        import serial

        try:
            if "://" in self.port:
                ser = serial.serial_for_url(self.port, baudrate=self.baud, parity=self.parity, timeout=0,
                                            write_timeout=0)
            else:
                ser = serial.Serial(self.port, baudrate=self.baud, parity=self.parity, timeout=0,
                                    write_timeout=0)
        except (serial.SerialException, ValueError) as exc:
            raise TransportError(f"{self.url}: cannot open: {exc}") from exc
        self._ser = ser

    def _queued(self) -> int:
        try:
            return len(self._pending) + int(self._ser.out_waiting)
        except (OSError, AttributeError, NotImplementedError):
            return len(self._pending)

    def _send(self, item: bytes) -> str | None:
        if self._queued() + len(item) > self.max_backlog:
            return "port backlog full"
        self._pending += item
        self._flush()
        return None

    def _flush(self) -> None:
        import serial

        if not self._pending:
            return
        try:
            n = self._ser.write(bytes(self._pending))
        except serial.SerialTimeoutException:
            n = 0
        except (serial.SerialException, OSError) as exc:
            self.warn(f"write failed: {exc}")
            self._pending.clear()
            return
        del self._pending[: n or 0]

    def _pump(self) -> None:
        self._flush()

    def _recv(self) -> bytes | None:
        import serial

        try:
            data = self._ser.read(65536)
        except (serial.SerialException, OSError) as exc:
            self.warn(f"read failed: {exc}")
            return None
        return bytes(data) or None

    def _close(self) -> None:
        if self._ser is not None:
            self._ser.close()
            self._ser = None
