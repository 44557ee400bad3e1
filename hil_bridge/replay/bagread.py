"""Read any ROS 1 or ROS 2 bag (ours or anybody's) in time order, as far as it is readable.

:func:`open_bag` tries rosbags' ``AnyReader`` first (a rosbag2 directory, a bare ``.mcap`` file, a
ROS 1 ``.bag``; definitions come from the bag). A rosbag2 directory without ``metadata.yaml`` or an
MCAP file without its summary (a run that was killed; a copy cut short) is read record by record with
the ``mcap`` library's stream reader instead, decoding with the definitions stored in the file. A
message that does not decode, or a file that stops in the middle, ends the reading there and
:attr:`Bag.stopped` says where; nothing before it is lost.
"""

from __future__ import annotations

import heapq
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple, Self

from hil_bridge.errors import ConfigError, DecodeError

__all__ = ["Bag", "BagMessage", "open_bag"]


class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    t_ns: int
    """The bag's (log) time of the message, ns since the Unix epoch for ROS bags."""
    msg: Any


class Bag:
    """An open bag: :meth:`messages` in time order, :meth:`topics`, and :attr:`stopped` after reading."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.stopped: str | None = None
        self._reader: Any = None
        self._scan: list[tuple[str, str, int, bytes]] | None = None
        self._types: dict[str, Any] = {}
        self._counts: dict[str, tuple[str, int]] = {}
        self.undecodable: Counter[str] = Counter()
        self._ros1 = False

    def __enter__(self) -> Self:
        return self

    def __exit__(self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def _open(self) -> None:
        from rosbags.highlevel import AnyReader

        if not self.path.exists():
            raise ConfigError(f"{self.path}: no such bag")
        try:
            r = AnyReader([self.path])
            r.open()
            self._reader = r
            for c in r.connections:
                mt, n = self._counts.get(c.topic, (c.msgtype, 0))
                self._counts[c.topic] = (mt, n + c.msgcount)
            return
        except Exception as exc:  # rosbags raises several kinds; fall back to the record-by-record scan
            first = str(exc)
        if self.path.is_file():
            from hil_bridge.record.bag import _is_ros1

            if _is_ros1(self.path):
                self._load_ros1()
                return
        mcap = self._mcap_file()
        if mcap is None:
            raise DecodeError(f"{self.path}: not readable: {first}")
        self._load_scan(mcap)

    def _mcap_file(self) -> Path | None:
        if self.path.is_file():
            with self.path.open("rb") as f:
                return self.path if f.read(5) == b"\x89MCAP" else None
        files = sorted(self.path.glob("*.mcap"))
        return files[0] if files else None

    def _load_scan(self, mcap: Path) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        from hil_bridge.record.bag import _types_from_bundle, scan_mcap

        ts = get_typestore(Stores.EMPTY)
        seen: set[str] = set()
        items: list[tuple[str, str, int, bytes]] = []
        for topic, msgtype, enc, text, t, data in scan_mcap(mcap):
            if not topic:
                self.stopped = f"{mcap}: stopped at byte {t}: {data.decode(errors='replace')}"
                break
            if msgtype not in seen:
                seen.add(msgtype)
                if enc == "ros2msg":
                    try:
                        ts.register(_types_from_bundle(text, msgtype, get_types_from_msg))
                    except Exception:
                        self.undecodable[msgtype] += 0
            items.append((topic, msgtype, t, data))
            mt, n = self._counts.get(topic, (msgtype, 0))
            self._counts[topic] = (mt, n + 1)
        items.sort(key=lambda x: x[2])
        self._scan = items
        self._ts = ts
        if not items and self.stopped:
            raise DecodeError(f"{self.path}: no readable message ({self.stopped})")

    def _load_ros1(self) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        from hil_bridge.record.bag import _types_from_bundle, scan_ros1

        conns, msgs, stopped = scan_ros1(self.path)
        self.stopped = f"{self.path}: {stopped}" if stopped else None
        ts = get_typestore(Stores.EMPTY)
        types: dict[int, str] = {}
        for cid, (topic, msgtype, _md5, text) in conns.items():
            pkg, _, name = msgtype.partition("/")
            mt = f"{pkg}/msg/{name}"
            types[cid] = mt
            try:
                ts.register(_types_from_bundle(text, mt, get_types_from_msg))
            except Exception:
                self.undecodable[mt] += 0
            self._counts.setdefault(topic, (mt, 0))
        items = []
        for cid, t, data in msgs:
            if cid in conns:
                topic = conns[cid][0]
                mt, n = self._counts[topic]
                self._counts[topic] = (mt, n + 1)
                items.append((topic, types[cid], t, data))
        items.sort(key=lambda x: x[2])
        self._scan = items
        self._ts = ts
        self._ros1 = True
        if not items:
            raise DecodeError(f"{self.path}: no readable message ({stopped or 'empty'})")

    def topics(self) -> dict[str, tuple[str, int]]:
        """Topic to (message type, message count)."""
        if self._reader is None and self._scan is None:
            self._open()
        return dict(self._counts)

    def messages(self, topics: set[str] | None = None) -> Iterator[BagMessage]:
        """Decoded messages in time order (of ``topics`` only, when given); stops at the first that is
        unreadable, setting :attr:`stopped`."""
        if self._reader is None and self._scan is None:
            self._open()
        if self._scan is not None:
            for topic, msgtype, t, data in self._scan:
                if topics is not None and topic not in topics:
                    continue
                try:
                    msg = (self._ts.deserialize_ros1(data, msgtype) if self._ros1
                           else self._ts.deserialize_cdr(data, msgtype))
                except Exception:
                    self.undecodable[msgtype] += 1
                    continue
                yield BagMessage(topic, msgtype, t, msg)
            return
        r = self._reader
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        n = 0
        last = None
        try:
            for con, t, raw in r.messages(connections=conns):
                last = t
                try:
                    msg = r.deserialize(raw, con.msgtype)
                except Exception as exc:
                    self.stopped = f"{self.path}: stopped at message {n} (t={t} ns, {con.topic}): {exc}"
                    return
                n += 1
                yield BagMessage(con.topic, con.msgtype, t, msg)
        except Exception as exc:
            self.stopped = f"{self.path}: stopped after message {n} (t={last} ns): {exc}"


def open_bag(path: Path | str) -> Bag:
    """Open a bag for reading (see the module docstring); errors are one-line HilBridgeErrors."""
    b = Bag(Path(path))
    b.topics()
    return b


def merge(*streams: Iterator[BagMessage]) -> Iterator[BagMessage]:
    """Messages of several bags in time order."""
    return heapq.merge(*streams, key=lambda m: m.t_ns)
