"""A traffic tap: a transport wrapper that records every item with simulation and wall timestamps.

``--capture DIR`` wraps each port in a :class:`Tap` writing ``DIR/<name>.tap``. The file:

* header: the line ``HBTAP1``, then one JSON line ``{"url": ..., "kind": "bytes" | "can"}``;
* then records, each ``<qqBI`` little-endian (``t_sim_ns``, ``t_wall_ns`` since the Unix epoch,
  direction, payload length) followed by the payload. Direction: 0 sent, 1 received, 2 dropped
  (offered to ``send`` but not accepted). A CAN payload is ``<IB`` (identifier, 1 if extended) then
  the data bytes.

:func:`read_tap` yields the records back as :class:`TapRecord`.
"""

from __future__ import annotations

import json
import struct
import time
from collections.abc import Callable, Iterator
from enum import IntEnum
from pathlib import Path
from typing import BinaryIO, Generic, NamedTuple, Self, TypeVar

from hil_bridge.errors import DecodeError
from hil_bridge.transports.base import Transport, Wrapper
from hil_bridge.transports.can_bus import CanFrame

__all__ = ["MAGIC", "Direction", "Tap", "TapRecord", "read_tap"]

T = TypeVar("T")
MAGIC = b"HBTAP1\n"
_REC = struct.Struct("<qqBI")
_CAN = struct.Struct("<IB")


class Direction(IntEnum):
    SENT = 0
    RECEIVED = 1
    DROPPED = 2


class TapRecord(NamedTuple):
    t_sim_ns: int
    t_wall_ns: int
    direction: Direction
    payload: bytes | CanFrame


def _encode(item: object) -> bytes:
    if isinstance(item, CanFrame):
        return _CAN.pack(item.can_id, 1 if item.extended else 0) + item.data
    return bytes(item)  # type: ignore[call-overload]


class Tap(Wrapper[T], Generic[T]):
    """Wraps ``inner``; behaves exactly like it (same statistics object) and records its traffic.

    ``sim_clock`` returns the current simulation time in ns (the run's clock).
    """

    def __init__(self, inner: Transport[T], path: Path, sim_clock: Callable[[], int]) -> None:
        super().__init__(inner)
        self.path = Path(path)
        self._clock = sim_clock
        self._file: BinaryIO | None = None
        self.records = 0

    def _record(self, direction: Direction, item: object) -> None:
        if self._file is None:
            return
        payload = _encode(item)
        self._file.write(_REC.pack(self._clock(), time.time_ns(), direction, len(payload)) + payload)
        self.records += 1

    def open(self) -> Self:
        super().open()
        if self._file is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            kind = "can" if self.inner.scheme == "can" else "bytes"
            self._file = self.path.open("wb")
            self._file.write(MAGIC + json.dumps({"url": self.inner.url, "kind": kind}).encode() + b"\n")
        return self

    def close(self) -> None:
        super().close()
        if self._file is not None:
            self._file.close()
            self._file = None

    def send(self, item: T) -> bool:
        ok = self.inner.send(item)
        self._record(Direction.SENT if ok else Direction.DROPPED, item)
        return ok

    def recv(self) -> T | None:
        item = self.inner.recv()
        if item is not None:
            self._record(Direction.RECEIVED, item)
        return item

    def status(self) -> dict[str, object]:
        return {**self.inner.status(), "capture": str(self.path), "capture_records": self.records}

    def flush(self) -> None:
        """Push buffered records to the file (the run loop may call this now and then)."""
        if self._file is not None:
            self._file.flush()


def read_tap(path: Path) -> Iterator[TapRecord]:
    """The records of a tap file, in order. Raises :class:`DecodeError` on a damaged file."""
    with Path(path).open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise DecodeError(f"{path}: not a tap file")
        header = json.loads(f.readline())
        is_can = header.get("kind") == "can"
        while True:
            head = f.read(_REC.size)
            if not head:
                return
            if len(head) < _REC.size:
                raise DecodeError(f"{path}: truncated record header")
            t_sim, t_wall, d, n = _REC.unpack(head)
            payload = f.read(n)
            if len(payload) < n:
                raise DecodeError(f"{path}: truncated record")
            if is_can:
                cid, ext = _CAN.unpack_from(payload)
                yield TapRecord(t_sim, t_wall, Direction(d), CanFrame(cid, payload[_CAN.size:], bool(ext)))
            else:
                yield TapRecord(t_sim, t_wall, Direction(d), payload)
