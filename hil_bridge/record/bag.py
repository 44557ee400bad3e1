"""``--record PATH``: a ROS bag of the run, written through rosbags, that survives the bridge being killed.

What goes in (topics; types in :mod:`hil_bridge.record.msgs`, definitions stored in the bag):

=====================================  ==============================================================
``/hil_bridge/run_info``               std_msgs/String: JSON (rig, start UTC, t0, seed, format), first
``/<vehicle>/truth/odom``              nav_msgs/Odometry every control cycle (``map`` ENU, FLU body)
``/<vehicle>/truth/fix``               sensor_msgs/NavSatFix of the true position
``/<vehicle>/<sensor>/<kind>``         each sample as its standard message (``fix``, ``imu``,
                                       ``pressure``, ``temperature``, ``range``, ``dvl``, ``usbl``,
                                       ``heading``)
``/raw/<port>``                        hil_bridge_msgs/RawBytes: every item each port sent, received
                                       or dropped, with simulation and wall stamps
``/can/<port>``                        hil_bridge_msgs/CanFrame: the same for CAN ports
``/<vehicle>/setpoints``               hil_bridge_msgs/Actuators: the setpoints in force each cycle
``/<vehicle>/actuators``               hil_bridge_msgs/Actuators: what the actuators achieved
``/events``                            hil_bridge_msgs/Event: every line the run logs (watchdog,
                                       link, run), every injected fault (kind ``fault``) and the
                                       end of the run
=====================================  ==============================================================

Timestamps: the bag time and every ``header.stamp`` are the simulation time as UTC (start UTC plus
simulation time since the start).

Speed: the hot types (every sample, truth, setpoints, actuators, raw bytes, CAN frames) are packed by
:mod:`hil_bridge.record.cdr` straight into bytes (the same bytes rosbags would serialise; layouts from
the typestore's definitions); only the run info and events are built as rosbags objects. For MCAP the
message is appended to rosbags' open chunk and the chunk closed by :meth:`BagWriter._mcap_append` and
:meth:`BagWriter._mcap_close_chunk`, which write what rosbags 0.11's ``Writer.write`` and
``McapWriter.close_chunk`` write (a test compares the whole file with one rosbags wrote); rosbags still
opens the bag and writes its summary, footer and ``metadata.yaml``. SQLite3 and ROS 1 go through
rosbags' ``Writer.write`` with the packed bytes.

Crash safety. MCAP (the default): the rosbags writer collects messages in a chunk; the recorder
closes the chunk and flushes the file each simulated second, so after a SIGKILL the file holds every
message written before the last second boundary as complete chunk records (the schemas and channels
are inside the first chunks). It lacks the summary, the footer and ``metadata.yaml``:
``hil-bridge bag recover PATH`` reads the records that are whole (the ``mcap`` library's
:class:`~mcap.stream_reader.StreamReader` reads the same) and writes a proper bag beside it. SQLite3:
committed each simulated second (``recover`` rebuilds ``metadata.yaml`` from the database). ROS 1:
a chunk is written each second; ``recover`` reads the whole chunks of a killed ``.bag`` (no index)
and writes them as a complete ``<name>-recovered.bag``.

Errors: an unwritable path, an existing path or too little free space (``--record-min-free-mb``) is
one :class:`~hil_bridge.errors.ConfigError` line at ``open()``, before the clock starts. A write that
fails mid-run (disk full) stops the recording with one logged line and a count of what was lost in
the summary; the run itself goes on.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sqlite3
import struct
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from struct import error as struct_error
from typing import Any, Generic, TypeVar

from hil_bridge.errors import ConfigError, DecodeError
from hil_bridge.record.cdr import PACK_ERRORS, FastMessages
from hil_bridge.record.msgs import RUN_INFO_TOPIC, MsgFactory, make_typestore
from hil_bridge.run.peer import ALL_SAMPLES, CycleState, Delivered, Peer, RunContext
from hil_bridge.transports.base import Transport, Wrapper
from hil_bridge.transports.can_bus import CanFrame

__all__ = ["FORMATS", "BagRecorder", "BagWriter", "RawTap", "add_arguments", "make_peers", "recover"]

NS = 1_000_000_000
FORMATS = ("mcap", "sqlite3", "ros1")
T = TypeVar("T")
# an MCAP Message record (op 0x05): op, record length, channel id, sequence, log time, publish time
# (https://mcap.dev/spec#message-op0x05); the data follows
_MCAP_MESSAGE = struct.Struct("<BQHIQQ")
_MCAP_MESSAGE_FIXED = _MCAP_MESSAGE.size - 9
# a Chunk record's head (op 0x06): op, length, start, end, uncompressed size, crc, compression (""), data length
_MCAP_CHUNK_HEAD = struct.Struct("<BQQQQIIQ")
_MCAP_CHUNK_BYTES = 2**20  # rosbags' McapWriter closes a chunk past this size


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("recording (ROS bag)")
    g.add_argument("--record", metavar="PATH", type=Path, default=None,
                   help="write a ROS bag of the run to PATH (a rosbag2 directory; a .bag file for ros1)")
    g.add_argument("--record-format", choices=FORMATS, default="mcap",
                   help="rosbag2 with MCAP storage (default), rosbag2 SQLite3, or ROS 1 .bag")
    g.add_argument("--record-min-free-mb", type=float, default=64.0, metavar="MB",
                   help="refuse to start when the bag's file system has less free space (default 64)")


def make_peers(spec: Any) -> list[Peer]:
    extra = getattr(spec, "extra", {}) or {}
    path = extra.get("record")
    if path is None:
        return []
    fmt = str(extra.get("record_format", "mcap"))
    min_free = float(extra.get("record_min_free_mb", 64.0))
    # checked when the run is built, before any port opens or the flight computer starts: one line, no summary
    check_path(Path(path), fmt, min_free)
    return [BagRecorder(Path(path), fmt=fmt, min_free_mb=min_free)]


def check_path(p: Path, fmt: str, min_free_mb: float) -> None:
    """A one-line :class:`ConfigError` unless a bag of ``fmt`` can be created at ``p``: a new path in a
    writable directory of a file system with ``min_free_mb`` free."""
    import os

    if fmt not in FORMATS:
        raise ConfigError(f"--record-format: {fmt!r}: expected one of {', '.join(FORMATS)}")
    if p.exists():
        raise ConfigError(f"--record {p}: exists already (a bag is never overwritten)")
    parent = p.parent if p.parent != Path("") else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"--record {p}: {parent} is not a directory")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"--record {p}: {parent} is not writable")
    try:
        free = shutil.disk_usage(parent).free / 2**20
    except OSError as exc:
        raise ConfigError(f"--record {p}: {parent}: {exc.strerror or exc}") from None
    if free < min_free_mb:
        raise ConfigError(f"--record {p}: only {free:.0f} MB free on its file system (need {min_free_mb:g} MB)")


# ---------------------------------------------------------------------------------------- writer


class BagWriter:
    """One bag through rosbags, any of :data:`FORMATS`, with :meth:`flush` making everything so far durable
    against the process being killed (not against power loss: no fsync)."""

    def __init__(self, path: Path, fmt: str = "mcap", *, min_free_mb: float = 0.0) -> None:
        if fmt not in FORMATS:
            raise ConfigError(f"--record-format: {fmt!r}: expected one of {', '.join(FORMATS)}")
        self.path = Path(path)
        self.fmt = fmt
        self.ros1 = fmt == "ros1"
        self.ts = make_typestore(self.ros1)
        self.msgs = MsgFactory(self.ts, self.ros1)
        # the hot types as bytes straight away (the same bytes; see hil_bridge.record.cdr)
        self.fast = FastMessages(self.ts, self.ros1, self.msgs.next_seq)
        self._conns: dict[str, Any] = {}
        self._writer: Any = None
        self.messages = 0
        self._open(min_free_mb)

    def _open(self, min_free_mb: float) -> None:
        p = self.path
        check_path(p, self.fmt, min_free_mb)
        try:
            if self.ros1:
                from rosbags.rosbag1 import Writer as Writer1

                w: Any = Writer1(p)
            else:
                from rosbags.rosbag2 import StoragePlugin, Writer

                plugin = StoragePlugin.MCAP if self.fmt == "mcap" else StoragePlugin.SQLITE3
                w = Writer(p, version=9, storage_plugin=plugin)
            w.open()
            self._writer = w
            self._check_flushable(w)
            if self.fmt == "sqlite3":
                # commits survive the process being killed without an fsync each (not power loss)
                w.storage.conn.execute("PRAGMA synchronous=OFF")
            self.flush()
        except ConfigError:
            raise
        except OSError as exc:
            raise ConfigError(f"--record {p}: cannot write: {exc.strerror or exc}") from None
        except Exception as exc:  # rosbags' WriterError and friends
            raise ConfigError(f"--record {p}: cannot write: {exc}") from None

    def _check_flushable(self, w: Any) -> None:
        """The per-second flush uses the rosbags writers' storage objects (rosbags 0.11): say so if they changed."""
        need = {"ros1": (w, ("chunks", "write_chunk", "bio")),
                "mcap": (getattr(w, "storage", None), ("chunk", "close_chunk", "bio", "message_start_time",
                                                        "message_end_time", "channel_stats")),
                "sqlite3": (getattr(w, "storage", None), ("conn",))}[self.fmt]
        obj, attrs = need
        missing = [a for a in attrs if not hasattr(obj, a)]
        if self.fmt == "mcap":
            chunk = getattr(obj, "chunk", None)
            missing += [f"chunk.{a}" for a in ("bio", "msgs", "message_start_time", "message_end_time")
                        if not hasattr(chunk, a)]
            missing += [a for a in ("counts", "min_timestamp", "max_timestamp") if not hasattr(w, a)]
            if getattr(obj, "compression", None) != "" or not isinstance(getattr(obj, "chunks", None), list):
                missing.append("uncompressed chunks")
        if missing:
            w.close()
            raise ConfigError(f"--record: this rosbags version's {self.fmt} writer lacks {', '.join(missing)} "
                              "(the per-second flush needs rosbags 0.11's writer internals)")

    def connection(self, topic: str, msgtype: str) -> Any:
        c = self._conns.get(topic)
        if c is None:
            c = self._writer.add_connection(topic, msgtype, typestore=self.ts)
            self._conns[topic] = c
        return c

    def write(self, topic: str, msgtype: str, t_ns: int, msg: Any) -> None:
        """Serialize (through rosbags) and write one message (raises OSError when the disk refuses it)."""
        self.write_bytes(topic, msgtype, t_ns, self.msgs.serialize(msg, msgtype))

    def write_bytes(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        """Write one serialised message (raises OSError when the disk refuses it)."""
        c = self._conns.get(topic)
        if c is None:
            c = self.connection(topic, msgtype)
        if self.fmt == "mcap":
            self._mcap_append(c.id, t_ns, data)
        else:
            self._writer.write(c, t_ns, data)
        self.messages += 1

    def _mcap_append(self, cid: int, t_ns: int, data: bytes) -> None:
        """What rosbags' ``Writer.write`` and ``McapWriter.write`` (0.11) do for an uncompressed message, in
        one struct call: the record appended to the open chunk, its index entry, the time spans and counts
        (the closing summary and metadata.yaml come from them). ``test_bag_fastpath`` checks the file is
        the same bytes as rosbags' own ``Writer.write`` makes."""
        # (compares, not min()/max() calls: this runs for every message)
        w = self._writer
        st = w.storage
        ch = st.chunk
        if t_ns < ch.message_start_time:
            ch.message_start_time = t_ns
            if t_ns < st.message_start_time:  # noqa: PLR1730
                st.message_start_time = t_ns
            if t_ns < w.min_timestamp:  # noqa: PLR1730
                w.min_timestamp = t_ns
        if t_ns > ch.message_end_time:
            ch.message_end_time = t_ns
            if t_ns > st.message_end_time:  # noqa: PLR1730
                st.message_end_time = t_ns
            if t_ns > w.max_timestamp:  # noqa: PLR1730
                w.max_timestamp = t_ns
        st.channel_stats[cid] += 1
        w.counts[cid] += 1
        bio = ch.bio
        ch.msgs[cid].append((t_ns, bio.tell()))
        bio.write(_MCAP_MESSAGE.pack(5, _MCAP_MESSAGE_FIXED + len(data), cid, 0, t_ns, t_ns))
        bio.write(data)
        if bio.tell() > _MCAP_CHUNK_BYTES:
            self._mcap_close_chunk()

    def _mcap_close_chunk(self) -> None:
        """What rosbags' ``McapWriter.close_chunk`` (0.11, no compression) does, with a few struct calls in
        place of a write per field: the Chunk record (op 0x06), one MessageIndex (0x07) per channel, and the
        ChunkIndex (0x08) kept for the summary (https://mcap.dev/spec). Same bytes (``test_bag``)."""
        from collections import defaultdict
        from io import BytesIO
        from itertools import chain

        st = self._writer.storage
        ch = st.chunk
        body = ch.bio.getvalue()
        n = len(body)
        out = st.bio
        chunk_start = out.tell()
        # start, end, uncompressed size, uncompressed crc (0: none), compression "" (its length), data length
        head = _MCAP_CHUNK_HEAD.pack(6, 40 + n, ch.message_start_time, ch.message_end_time, n, 0, 0, n)
        chunk_end = chunk_start + len(head) + n
        parts = [head, body]
        offsets: list[int] = []
        pos = chunk_end
        for cid, msgs in ch.msgs.items():
            k = len(msgs)
            offsets += (cid, pos)
            rec = struct.pack(f"<BQHI{2 * k}Q", 7, 6 + 16 * k, cid, 16 * k, *chain.from_iterable(msgs))
            parts.append(rec)
            pos += len(rec)
        out.write(b"".join(parts))
        nidx = len(offsets) // 2
        idx = BytesIO()
        idx.write(struct.pack(f"<QQQQI{'HQ' * nidx}QIQQ", ch.message_start_time, ch.message_end_time, chunk_start,
                              chunk_end - chunk_start, 10 * nidx, *offsets, pos - chunk_end, 0, n, n))
        st.chunks.append(idx)
        st.chunk = type(ch)(2**63 - 1, 0, BytesIO(), defaultdict(list))

    def flush(self) -> None:
        """Close the pending chunk (MCAP, ROS 1) or commit (SQLite3), and push it to the file."""
        w = self._writer
        if w is None:
            return
        if self.ros1:
            chunk = w.chunks[-1]
            if chunk.data.tell():
                w.write_chunk(chunk)
            w.bio.flush()
            return
        st = w.storage
        if self.fmt == "mcap":
            if st.chunk.bio.tell():
                self._mcap_close_chunk()
            st.bio.flush()
        else:
            st.conn.commit()

    def close(self) -> None:
        w, self._writer = self._writer, None
        if w is not None:
            w.close()

    def abort(self) -> None:
        """Stop without the closing records (after a write error): what was flushed stays recoverable."""
        w, self._writer = self._writer, None
        if w is None:
            return
        try:
            if self.ros1:
                w.bio.close()
            elif self.fmt == "mcap":
                w.storage.bio.close()
            else:
                w.storage.conn.close()
        except OSError:
            pass


# ---------------------------------------------------------------------------------------- raw tap


class RawTap(Wrapper[T], Generic[T]):
    """A transport wrapper that hands every item it carries to ``sink(port, direction, item)``:
    direction 0 sent, 1 received, 2 dropped (as :class:`~hil_bridge.transports.tap.Direction`)."""

    def __init__(self, inner: Transport[T], port: str, sink: Callable[[str, int, object], None]) -> None:
        super().__init__(inner)
        self.port = port
        self._sink = sink

    def send(self, item: T) -> bool:
        ok = self.inner.send(item)
        self._sink(self.port, 0 if ok else 2, item)
        return ok

    def recv(self) -> T | None:
        item = self.inner.recv()
        if item is not None:
            self._sink(self.port, 1, item)
        return item


# ---------------------------------------------------------------------------------------- the peer


class BagRecorder(Peer):
    """The ``--record`` peer: see the module docstring for the topics."""

    kind = "recorder"
    subscriptions = ALL_SAMPLES

    def __init__(self, path: Path, fmt: str = "mcap", *, min_free_mb: float = 64.0, name: str = "record") -> None:
        super().__init__(name)
        self.path = Path(path)
        self.fmt = fmt
        self.min_free_mb = min_free_mb
        self.bag: BagWriter | None = None
        self.error: str | None = None
        self.lost = 0
        self.written = 0
        self._seq = 0
        self.unmapped: dict[str, int] = {}
        self.unencodable: dict[str, int] = {}
        self._next_flush_ns = 0
        self._utc0 = 0
        self._t0 = 0
        self._log: Callable[[str], None] | None = None
        self._topics: dict[tuple[str, str, str], str] = {}
        self._raw_topics: dict[str, str] = {}
        self._cycle_topics: dict[str, tuple[str, str]] = {}

    # ------------------------------------------------------------------ lifecycle
    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.bag = BagWriter(self.path, self.fmt, min_free_mb=self.min_free_mb)
        self._utc0 = ctx.start_utc_ns
        self._t0 = ctx.t0_ns
        self._next_flush_ns = (ctx.t0_ns // NS + 1) * NS
        info = {"rig": ctx.rig_name, "start_utc": ctx.start_utc.isoformat(), "t0_ns": ctx.t0_ns, "seed": ctx.seed,
                "mode": str(getattr(ctx.mode, "value", ctx.mode)), "period_ns": ctx.period_ns, "format": self.fmt,
                "origin": [ctx.frame.lat0_deg, ctx.frame.lon0_deg]}
        self._write(RUN_INFO_TOPIC, "std_msgs/msg/String", ctx.t0_ns, self.bag.msgs.string(json.dumps(info)))
        self._flush()
        ctx.transport_hooks.append(self._hook)
        ctx.event_sinks.append(self.event)  # e.g. every injected fault (kind "fault")
        # every line the run logs (watchdog, link events) also goes into /events
        self._log = ctx.log
        ctx.log = self._logged

    def _hook(self, port: str, t: Transport[Any]) -> Transport[Any]:
        return RawTap(t, port, self._raw)

    def _logged(self, line: str) -> None:
        self.event("log", line)
        if self._log is not None:
            self._log(line)

    def close(self) -> None:
        bag, self.bag = self.bag, None
        if bag is not None:
            try:
                bag.close()
            except Exception as exc:
                self._fail(f"closing: {exc}")
                bag.abort()

    # ------------------------------------------------------------------ writing
    def utc(self, t_ns: int) -> int:
        return self._utc0 + t_ns - self._t0

    def _write(self, topic: str, msgtype: str, t_ns: int, msg: Any) -> None:
        """Write a message object (serialised through rosbags: the run info and events)."""
        if self.bag is None:
            self.lost += 1
            return
        try:
            data = self.bag.msgs.serialize(msg, msgtype)
        except Exception as exc:  # a value rosbags cannot serialise: counted, the run goes on
            self.lost += 1
            self.unencodable[msgtype] = self.unencodable.get(msgtype, 0) + 1
            if self._log is not None and self.unencodable[msgtype] == 1:
                self._log(f"record: a {msgtype} message cannot be serialised ({exc}); such messages are skipped")
            return
        self._put(topic, msgtype, t_ns, data)

    def _put(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        """Write a serialised message stamped with simulation time ``t_ns``."""
        bag = self.bag
        if bag is None:
            self.lost += 1
            return
        try:
            bag.write_bytes(topic, msgtype, self._utc0 + t_ns - self._t0, data)
            self.written += 1
        except OSError as exc:
            self.lost += 1
            self._fail(str(exc.strerror or exc))

    def _fail(self, why: str) -> None:
        if self.error is None:
            self.error = why
            if self._log is not None:
                self._log(f"record: {self.path}: recording stopped: {why} (flushed data stays recoverable)")
        if self.bag is not None:
            self.bag.abort()
            self.bag = None

    def _flush(self) -> None:
        if self.bag is None:
            return
        try:
            self.bag.flush()
        except OSError as exc:
            self._fail(str(exc.strerror or exc))

    def _maybe_flush(self, t_ns: int) -> None:
        if t_ns >= self._next_flush_ns:
            self._flush()
            self._next_flush_ns = (t_ns // NS + 1) * NS

    def _now(self) -> int:
        return self.context.sim_clock()

    def _raw(self, port: str, direction: int, item: object) -> None:
        if self.bag is None:
            self.lost += 1
            return
        t = self._now()
        f = self.bag.fast
        self._seq += 1
        if isinstance(item, CanFrame):
            self._put(f"/can/{port}", "hil_bridge_msgs/msg/CanFrame", t,
                      f.can(self.utc(t), port, direction, seq=self._seq, sim_ns=t, wall_ns=time.time_ns(),
                            can_id=item.can_id, ext=item.extended, data=bytes(item.data)))
        else:
            topic = self._raw_topics.get(port)
            if topic is None:
                topic = self._raw_topics[port] = f"/raw/{port}"
            self._put(topic, "hil_bridge_msgs/msg/RawBytes", t,
                      f.raw(self.utc(t), port, direction, seq=self._seq, sim_ns=t, wall_ns=time.time_ns(),
                            data=bytes(item)))  # type: ignore[call-overload]
        if t >= self._next_flush_ns:
            self._maybe_flush(t)

    def event(self, kind: str, text: str, t_ns: int | None = None) -> None:
        """Record one event (the loop may call this for watchdog and link events it sees)."""
        if self.bag is None or self.ctx is None:
            return
        t = self._now() if t_ns is None else t_ns
        self._write("/events", "hil_bridge_msgs/msg/Event", t, self.bag.msgs.event(self.utc(t), kind, text))

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        if self.bag is None:
            self.lost += len(items)
            return
        f = self.bag.fast
        for d in items:
            utc = self.utc(d.t_ns)
            try:
                out = f.sample(d.sensor, utc, d.sample)
            except PACK_ERRORS:  # e.g. a float32 field out of range: rosbags' path (numpy makes it inf)
                out = self._slow_sample(d.sensor, utc, d.sample)
            for suffix, msgtype, data in out:
                key = (d.vehicle, d.sensor, suffix)
                topic = self._topics.get(key)
                if topic is None:
                    topic = self._topics[key] = f"/{d.vehicle}/{d.sensor}/{suffix}"
                self._put(topic, msgtype, d.t_ns, data)
            if type(d.sample) not in f.converters:
                name = type(d.sample).__name__
                self.unmapped[name] = self.unmapped.get(name, 0) + 1
        self._maybe_flush(t_ns)

    def _slow_sample(self, frame: str, utc: int, sample: Any) -> list[tuple[str, str, bytes]]:
        assert self.bag is not None
        m = self.bag.msgs
        out = []
        for suffix, msgtype, msg in m.sample(frame, utc, sample):
            try:
                out.append((suffix, msgtype, m.serialize(msg, msgtype)))
            except Exception as exc:  # counted and skipped, the run goes on
                self.lost += 1
                self.unencodable[msgtype] = self.unencodable.get(msgtype, 0) + 1
                if self._log is not None and self.unencodable[msgtype] == 1:
                    self._log(f"record: a {msgtype} message cannot be serialised ({exc}); such messages are skipped")
        return out

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        if self.bag is None:
            return
        f = self.bag.fast
        utc = self.utc(t_ns)
        topics = self._cycle_topics
        frame = self.context.frame
        for name, (eta, nu) in {state.vehicle: (state.eta, state.nu), **state.others}.items():
            odom_t, fix_t = topics.get(name) or topics.setdefault(name, (f"/{name}/truth/odom", f"/{name}/truth/fix"))
            self._put(odom_t, "nav_msgs/msg/Odometry", t_ns, f.odometry(utc, name, eta, nu))
            lat, lon, h = frame.geodetic_of(float(eta[0]), float(eta[1]), float(eta[2]))
            self._put(fix_t, "sensor_msgs/msg/NavSatFix", t_ns,
                      f.navsatfix("truth", utc, lat, lon, alt=h, status=0, cov=None))
        sp = state.setpoints
        v = state.vehicle
        self._put(f"/{v}/setpoints", "hil_bridge_msgs/msg/Actuators", t_ns,
                  f.actuators(utc, v, (sp.pump_cc, sp.battery_m, sp.rudder_rad, sp.thruster)))
        a = [float(x) for x in state.actuators[:4]]
        while len(a) < 4:
            a.append(float("nan"))
        self._put(f"/{v}/actuators", "hil_bridge_msgs/msg/Actuators", t_ns, f.actuators(utc, v, a))
        self._maybe_flush(t_ns)

    def service(self, t_ns: int) -> None:
        self._maybe_flush(t_ns)

    def on_end(self, t_ns: int, reason: str) -> None:
        self.event("run", f"end: {reason}", t_ns)
        self._flush()

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"path": str(self.path), "format": self.fmt, "messages": self.written,
                               "lost": self.lost}
        if self.error:
            out["error"] = self.error
        if self.unmapped:
            out["unmapped_samples"] = dict(self.unmapped)
        if self.unencodable:
            out["unencodable"] = dict(self.unencodable)
        return {"record": out}


# ---------------------------------------------------------------------------------------- recovery


@dataclass
class Recovered:
    """What :func:`recover` got back: messages per topic, the time span, and why it stopped reading."""

    out: Path
    messages: int
    topics: dict[str, int]
    last_ns: int | None
    stopped: str | None


def _mcap_file(path: Path) -> Path:
    if path.is_file():
        return path
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise DecodeError(f"{path}: no .mcap file in it")
    return files[0]


def scan_mcap(path: Path) -> Iterator[tuple[str, str, str, str, int, bytes]]:
    """(topic, msgtype, schema encoding, schema text, log_time, data) of every whole message record of an
    MCAP file, in file order, with or without its summary and footer. The last item yielded (instead of
    raising) when the file stops in the middle of a record is a ``("", "", "", "", offset, b"")`` marker."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with path.open("rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    sc = schemas.get(ch.schema_id) if ch is not None else None
                    if ch is None or sc is None:
                        continue
                    yield ch.topic, sc.name, sc.encoding, sc.data.decode(), rec.log_time, rec.data
        except (McapError, EOFError, ValueError, struct_error) as exc:
            yield "", "", "", "", f.tell(), (str(exc) or type(exc).__name__).encode()


def _rihs01(text: str, msgtype: str, enc: str) -> str:
    """The type hash of a stored definition (rosbags needs one per connection)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if enc != "ros2msg":
        return "RIHS01_" + "0" * 64
    ts = get_typestore(Stores.EMPTY)
    ts.register(_types_from_bundle(text, msgtype, get_types_from_msg))
    return str(ts.hash_rihs01(msgtype))


def recover(path: Path, out: Path | None = None) -> Recovered:
    """Rewrite the readable part of a bag (a killed MCAP or SQLite3 rosbag2) as a complete bag at ``out``
    (default: ``<path>-recovered``). Raises :class:`DecodeError` when nothing is readable."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: no such bag")
    dst = Path(out) if out is not None else path.with_name(path.name.rstrip("/") + "-recovered")
    if dst.exists():
        raise ConfigError(f"{dst}: exists already (remove it or give --out)")
    from rosbags.rosbag2 import StoragePlugin, Writer

    db3 = sorted(path.glob("*.db3")) if path.is_dir() else []
    if db3:
        items: Iterator[tuple[str, str, str, str, int, bytes]] = _scan_db3(db3[0])
    elif path.is_file() and _is_ros1(path):
        return _recover_ros1(path, dst if out is not None else path.with_name(path.stem + "-recovered.bag"))
    else:
        items = scan_mcap(_mcap_file(path))
    w = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conns: dict[tuple[str, str], Any] = {}
    topics: dict[str, int] = {}
    n = 0
    last: int | None = None
    stopped: str | None = None
    try:
        for topic, msgtype, enc, text, t, data in items:
            if not topic:
                stopped = f"stopped at byte {t}: {data.decode(errors='replace')}"
                break
            key = (topic, msgtype)
            c = conns.get(key)
            if c is None:
                c = conns[key] = w.add_connection(topic, msgtype, msgdef=text, rihs01=_rihs01(text, msgtype, enc))
            w.write(c, t, data)
            n += 1
            topics[topic] = topics.get(topic, 0) + 1
            last = t if last is None else max(last, t)
    finally:
        w.close()
    if n == 0:
        shutil.rmtree(dst, ignore_errors=True)
        raise DecodeError(f"{path}: no readable message ({stopped or 'empty'})")
    return Recovered(dst, n, topics, last, stopped)


def _types_from_bundle(text: str, msgtype: str, parse: Callable[[str, str], Any]) -> dict[str, Any]:
    """The types of a ros2msg schema: the main definition, then ``=====``-separated ``MSG: pkg/Name`` parts."""
    sep = "=" * 80 + "\n"
    parts = text.split(sep)
    types: dict[str, Any] = dict(parse(parts[0], msgtype))
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        if head.startswith("MSG: "):
            name = head[5:].strip()
            if "/msg/" not in name:
                pkg, _, base = name.partition("/")
                name = f"{pkg}/msg/{base}"
            types.update(parse(body, name))
    return types


ROS1_MAGIC = b"#ROSBAG V2.0\n"


def _is_ros1(path: Path) -> bool:
    with path.open("rb") as f:
        return f.read(len(ROS1_MAGIC)) == ROS1_MAGIC


def _ros1_fields(buf: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    i = 0
    while i + 4 <= len(buf):
        (n,) = struct.unpack_from("<I", buf, i)
        name, _, value = buf[i + 4: i + 4 + n].partition(b"=")
        out[name.decode()] = value
        i += 4 + n
    return out


def _ros1_records(buf: bytes, start: int = 0) -> Iterator[tuple[int, dict[str, bytes], bytes, int]]:
    """(offset, header fields, data, end offset) of each whole record from ``start``; stops at a cut record."""
    i = start
    while i + 4 <= len(buf):
        (hl,) = struct.unpack_from("<I", buf, i)
        if i + 4 + hl + 4 > len(buf):
            return
        hdr = _ros1_fields(buf[i + 4: i + 4 + hl])
        (dl,) = struct.unpack_from("<I", buf, i + 4 + hl)
        end = i + 8 + hl + dl
        if end > len(buf):
            return
        yield i, hdr, buf[i + 8 + hl: end], end
        i = end


def scan_ros1(path: Path) -> tuple[dict[int, tuple[str, str, str, str]], list[tuple[int, int, bytes]], str | None]:
    """Connections (id to topic, type, md5sum, definition) and messages (conn, time ns, data) of the whole
    chunks of a ROS 1 bag, index or not (a killed writer's), and where the reading stopped (None: the end)."""
    import bz2

    data = path.read_bytes()
    conns: dict[int, tuple[str, str, str, str]] = {}
    msgs: list[tuple[int, int, bytes]] = []
    pos = len(ROS1_MAGIC)
    stopped: str | None = None

    def inner(buf: bytes) -> None:
        for _, h, d, _ in _ros1_records(buf):
            op = h.get("op", b"\0")[0]
            if op == 0x07:
                c = _ros1_fields(d)
                cid = struct.unpack("<I", h["conn"])[0]
                conns[cid] = (c["topic"].decode(), c["type"].decode(), c["md5sum"].decode(),
                              c.get("message_definition", b"").decode())
            elif op == 0x02:
                cid = struct.unpack("<I", h["conn"])[0]
                sec, nsec = struct.unpack("<II", h["time"])
                msgs.append((cid, sec * 1_000_000_000 + nsec, d))

    for off, h, d, end in _ros1_records(data, pos):
        op = h.get("op", b"\0")[0]
        if op == 0x05:
            comp = h.get("compression", b"none").decode()
            try:
                raw = d if comp == "none" else bz2.decompress(d) if comp == "bz2" else None
            except (OSError, ValueError) as exc:
                stopped = f"stopped at byte {off}: chunk does not decompress ({exc})"
                break
            if raw is None:
                stopped = f"stopped at byte {off}: {comp} chunks are not recovered here"
                break
            inner(raw)
        elif op == 0x07:
            inner(data[off:end])
        pos = end
    if stopped is None and pos < len(data):
        stopped = f"stopped at byte {pos} of {len(data)}: the record there is cut short"
        # an uncompressed chunk cut short still holds whole records up to the cut
        if pos + 4 <= len(data):
            (hl,) = struct.unpack_from("<I", data, pos)
            h = _ros1_fields(data[pos + 4: pos + 4 + hl]) if pos + 4 + hl <= len(data) else {}
            if h.get("op", b"\0")[0] == 0x05 and h.get("compression", b"none") == b"none":
                inner(data[pos + 8 + hl:])
    return conns, msgs, stopped


def _recover_ros1(path: Path, dst: Path) -> Recovered:
    from rosbags.rosbag1 import Writer as Writer1

    if dst.exists():
        raise ConfigError(f"{dst}: exists already (remove it or give --out)")
    conns, msgs, stopped = scan_ros1(path)
    if not msgs:
        raise DecodeError(f"{path}: no readable message ({stopped or 'empty'})")
    topics: dict[str, int] = {}
    with Writer1(dst) as w:
        out = {}
        for cid, (topic, msgtype, md5, text) in sorted(conns.items()):
            pkg, _, name = msgtype.partition("/")
            out[cid] = w.add_connection(topic, f"{pkg}/msg/{name}", msgdef=text, md5sum=md5)
        for cid, t, d in msgs:
            if cid in out:
                w.write(out[cid], t, d)
                topic = conns[cid][0]
                topics[topic] = topics.get(topic, 0) + 1
    return Recovered(dst, sum(topics.values()), topics, max(t for _, t, _ in msgs), stopped)


def _scan_db3(db: Path) -> Iterator[tuple[str, str, str, str, int, bytes]]:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        defs = {r[0]: (r[1], r[2]) for r in con.execute(
            "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions")}
        topics = {r[0]: (r[1], r[2]) for r in con.execute("SELECT id, name, type FROM topics")}
        for tid, t, data in con.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp"):
            name, msgtype = topics[tid]
            enc, text = defs.get(msgtype, ("ros2msg", ""))
            yield name, msgtype, enc, text, int(t), bytes(data)
        con.close()
    except sqlite3.DatabaseError as exc:
        yield "", "", "", "", 0, str(exc).encode()
