"""Raw replay: the recorded bytes of each port back out on the port of the same name, byte for byte.

Sources: the ``/raw/<port>`` and ``/can/<port>`` topics of a bag the bridge recorded
(:func:`raw_from_bag`), or ``--capture`` ``.tap`` files (:func:`raw_from_taps`). Items the bridge
SENT are replayed in their recorded order (simulation time, then the recording's sequence number);
items it RECEIVED are kept as the reference a flight-software regression compares with.

The replay is a run of :class:`~hil_bridge.run.loop.RunLoop` (built by :mod:`hil_bridge.replay.build`):
:class:`RawSource` is its sample source (each recorded item is a "sample" of vehicle ``replay``,
sensor ``<port>``, due at its recorded simulation time) and :class:`RawReplayPeer` writes the items it
is delivered to the rig's ports. The loop's time mode does the pacing, as in a run:

* ``realtime`` / ``speed`` K: the loop's wall pacer delivers each item when the wall clock reaches its
  recorded time divided by K (sleep, then spin the last 200 us, per ``shared/specs/interfaces.md``);
  the peer measures how late each item went out (:meth:`RawReplayPeer.lateness_us`);
* ``max``: a control cycle's items at once, as fast as each port's reader takes them (an item waits
  in the peer while its port has no room and the peer holds the loop for ``flow``; when the loop gives
  up waiting, it is sent anyway, dropped and counted by the transport);
* ``lockstep``: as ``max``, and after each ``$HBTIM`` tick on the flight-computer port the peer sends
  nothing more and holds the loop (``lockstep``) until the flight computer has answered that tick with
  ``$HBACT``; the loop's lockstep timeout makes a silent flight computer a one-line
  :class:`~hil_bridge.errors.LinkTimeoutError`.
"""

from __future__ import annotations

import re
import select
import time
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError, DecodeError
from hil_bridge.run.peer import CycleState, Delivered, Hold, Peer, RunContext
from hil_bridge.run.source import SampleSource
from hil_bridge.transports.base import Transport
from hil_bridge.transports.can_bus import CanFrame
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["REPLAY_VEHICLE", "RawItem", "RawRecording", "RawReplayPeer", "RawSource", "ReplayClock", "raw_from_bag",
           "raw_from_taps"]

SENT, RECEIVED, DROPPED = 0, 1, 2
REPLAY_VEHICLE = "replay"
"""The vehicle name of the samples a :class:`RawSource` delivers (their sensor is the port's name)."""
DRAIN_S = 10.0
"""How long the end of a replay waits for the ports' queued bytes to reach their readers."""
_TICK = re.compile(rb"\$HBTIM,(\d+),")
_ACT = re.compile(rb"\$HBACT,\d+,(\d*),")


@dataclass(frozen=True)
class RawItem:
    t_sim_ns: int
    seq: int
    port: str
    data: bytes | CanFrame


@dataclass
class RawRecording:
    """What a recording holds for raw replay: items sent (in order), items received per port."""

    sent: list[RawItem] = field(default_factory=list)
    received: dict[str, list[RawItem]] = field(default_factory=dict)
    stopped: str | None = None
    source: str = ""

    @property
    def ports(self) -> list[str]:
        return sorted({i.port for i in self.sent} | set(self.received))

    def received_bytes(self, port: str) -> bytes:
        return b"".join(i.data for i in self.received.get(port, []) if isinstance(i.data, bytes))

    def ticks_in_lockstep(self) -> bool:
        """Whether the recorded ``$HBTIM`` ticks say lockstep (``L``): the flight computer answered each tick
        before the bridge went on, so its answers depend only on the bytes before the tick."""
        port = self.fc_port()
        modes = {m.group(1) for i in self.sent if i.port == port and isinstance(i.data, bytes)
                 for m in re.finditer(rb"\$HBTIM,\d+,([A-Z])", i.data)}
        return modes == {b"L"}

    def fc_port(self) -> str | None:
        """The port whose sent bytes carry the actuator line protocol's ``$HBTIM`` ticks, if any."""
        for i in self.sent:
            if isinstance(i.data, bytes) and b"$HBTIM," in i.data:
                return i.port
        return None


def raw_from_bag(path: Path) -> RawRecording:
    """The raw items of a bag recorded by the bridge (``hil_bridge_msgs`` RawBytes and CanFrame)."""
    from hil_bridge.replay.bagread import open_bag

    rec = RawRecording(source=str(path))
    with open_bag(path) as bag:
        topics = {t for t, (mt, _) in bag.topics().items()
                  if mt in ("hil_bridge_msgs/msg/RawBytes", "hil_bridge_msgs/msg/CanFrame")}
        if not topics:
            raise ConfigError(f"{path}: no raw port bytes in this bag (no hil_bridge_msgs/RawBytes topic)")
        for m in bag.messages(topics):
            x = m.msg
            data: bytes | CanFrame = (CanFrame(int(x.can_id), bytes(x.data), bool(x.extended))
                                      if m.msgtype.endswith("CanFrame") else bytes(x.data))
            item = RawItem(int(x.sim_ns), int(x.seq), str(x.port), data)
            if x.direction == SENT:
                rec.sent.append(item)
            elif x.direction == RECEIVED:
                rec.received.setdefault(item.port, []).append(item)
        rec.stopped = bag.stopped
    rec.sent.sort(key=lambda i: (i.t_sim_ns, i.seq))
    for v in rec.received.values():
        v.sort(key=lambda i: (i.t_sim_ns, i.seq))
    return rec


def raw_from_taps(paths: Iterable[Path]) -> RawRecording:
    """The items of ``--capture`` ``.tap`` files (the port is the file's stem), merged in time order."""
    from hil_bridge.transports.tap import Direction, read_tap

    rec = RawRecording(source=",".join(str(p) for p in paths))
    rows: list[tuple[int, int, int, RawItem]] = []
    for p in paths:
        port = Path(p).stem
        try:
            for r in read_tap(Path(p)):
                rows.append((r.t_sim_ns, r.t_wall_ns, int(r.direction), RawItem(r.t_sim_ns, 0, port, r.payload)))
        except DecodeError as exc:
            rec.stopped = f"{exc} (replaying what came before)"
    rows.sort(key=lambda x: (x[0], x[1]))
    for k, (_, _, d, row) in enumerate(rows):
        item = RawItem(row.t_sim_ns, k, row.port, row.data)
        if d == int(Direction.SENT):
            rec.sent.append(item)
        elif d == int(Direction.RECEIVED):
            rec.received.setdefault(item.port, []).append(item)
    return rec



def _size(data: bytes | CanFrame) -> int:
    return len(data.data) if isinstance(data, CanFrame) else len(data)


@dataclass
class _Step:
    t_start_ns: int
    t_end_ns: int
    items: list[tuple[int, str, str, Any]]

    def samples(self) -> Iterator[tuple[int, str, str, Any]]:
        return iter(self.items)


class RawSource:
    """A recording's sent items as the run's :class:`~hil_bridge.run.source.SampleSource`: each item is
    delivered at its recorded simulation time as a sample of vehicle :data:`REPLAY_VEHICLE`, sensor
    ``<port>`` (the item itself). Time starts at the first item; nothing follows the setpoints."""

    def __init__(self, rec: RawRecording, vehicle: str = "glider") -> None:
        self.items = rec.sent
        self.vehicle = vehicle
        self.t0_ns = self.items[0].t_sim_ns if self.items else 0
        self._t = self.t0_ns
        self._i = 0

    @property
    def t_ns(self) -> int:
        return self._t

    @property
    def end_ns(self) -> int:
        """The time of the last item (the replay's length is ``end_ns - t0_ns``)."""
        return self.items[-1].t_sim_ns if self.items else self.t0_ns

    @property
    def finished(self) -> bool:
        return self._i >= len(self.items)

    def advance(self, duration_ns: int) -> _Step:
        start, end = self._t, self._t + duration_ns
        items, i, n = self.items, self._i, len(self.items)
        out = []
        while i < n and items[i].t_sim_ns < end:
            it = items[i]
            out.append((it.t_sim_ns, REPLAY_VEHICLE, it.port, it))
            i += 1
        self._i = i
        self._t = end
        return _Step(start, end, out)

    def apply(self, setpoints: ActuatorSetpoints) -> None:
        """A recording cannot follow setpoints: ignored."""

    def state(self, setpoints: ActuatorSetpoints) -> CycleState:
        import numpy as np

        return CycleState(self._t, self.vehicle, np.zeros(6), np.zeros(6), np.zeros(5), setpoints)

    def summary(self) -> dict[str, Any]:
        return {}


class ReplayClock:
    """The replay's simulation time for what stamps the ports' traffic (a ``--record`` bag of the replay):
    the recorded time of the item being sent, else the source's time."""

    def __init__(self, source: RawSource) -> None:
        self.source = source
        self.t_ns: int | None = None

    def __call__(self) -> int:
        return self.source.t_ns if self.t_ns is None else self.t_ns


class RawReplayPeer(Peer):
    """Raw replay as a peer of the run loop (see the module docstring): opens ``ports`` (name to URL),
    writes each recorded item it is delivered to the port of its name, and reads what comes back
    (:attr:`received`; in lockstep the flight computer's ``$HBACT`` answers release the ticks).

    ``total``: how many items the source will deliver; the peer ends the run once every one has gone
    out (and, in lockstep, every tick has been answered)."""

    kind = "replay"

    def __init__(self, ports: Mapping[str, str], *, total: int, fc_port: str | None = None, lockstep: bool = False,
                 source: str = "", stopped: str | None = None, clock: ReplayClock | None = None,
                 name: str = "replay") -> None:
        super().__init__(name)
        if lockstep and fc_port is None:
            raise ConfigError("--lockstep: the recording has no flight-computer port ($HBTIM ticks)")
        self.urls = dict(ports)
        self.subscriptions = frozenset((REPLAY_VEHICLE, p) for p in self.urls)
        self.total = total
        self.fc_port = fc_port
        self.lockstep = lockstep
        self.source, self.stopped = source, stopped
        self.clock = clock
        self.ports: dict[str, Transport[Any]] = {}
        self.received: dict[str, bytearray] = {}
        self.items = self.bytes = self.dropped = self.ticks = self.skipped = 0
        self.per_port: dict[str, int] = {}
        self.lateness_ns: list[int] = []
        """Wall-locked modes: how late each item went out after its due wall time (ns)."""
        self.t_first_ns: int | None = None
        self.t_last_ns: int | None = None
        self._queue: deque[RawItem] = deque()
        self._awaiting: set[int] = set()
        self._answered: set[int] = set()
        self._fc_buf = bytearray()
        self._behind: str | None = None
        self._force = False
        self._speed = 1.0
        self._paced = False
        self._fds: dict[int, str] = {}
        self._no_fd: list[str] = []
        self.drain_s = 0.0
        """Wall time the end spent letting queued bytes reach their readers (benchmarks add it to the loop's)."""

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self._speed = ctx.speed if ctx.pacing_clock is not None and ctx.speed > 0 else 1.0
        for name, url in self.urls.items():
            self.ports[name] = ctx.open_port(name, url)
        self._paced = ctx.pacing_clock is not None
        self._fds = {fd: name for name, p in self.ports.items() if (fd := p.fileno()) is not None}
        self._no_fd = [name for name in self.ports if name not in self._fds.values()]
        if self.total == 0:
            self.ended = "replay finished"

    # ------------------------------------------------------------------ input
    def _drain(self, everything: bool = False) -> None:
        """Read what came back. Unpaced, only the ports select() finds readable (a replay at max speed
        services its peers twice a cycle: pumping every port each time would cost more than the writes);
        paced (or ``everything``), every port is pumped too, which releases its paced bytes."""
        ports = self.ports
        if everything or self._paced:
            names: Iterable[str] = ports
            for p in ports.values():
                p.pump()
        else:
            fds = self._fds
            names = [fds[fd] for fd in select.select(list(fds), [], [], 0)[0]] if fds else []
            names += self._no_fd  # transports without a descriptor: asked every time
        for name in names:
            p = ports[name]
            while (item := p.recv()) is not None:
                if isinstance(item, bytes | bytearray):
                    self.received.setdefault(name, bytearray()).extend(item)
                    if name == self.fc_port:
                        self._fc_buf.extend(item)
        if self._fc_buf:
            cut = self._fc_buf.rfind(b"\n")
            if cut >= 0:
                for m in _ACT.finditer(bytes(self._fc_buf[: cut + 1])):
                    if m.group(1):
                        t = int(m.group(1))
                        self._answered.add(t)
                        self._awaiting.discard(t)
                del self._fc_buf[: cut + 1]

    # ------------------------------------------------------------------ output
    def _send_queued(self) -> None:
        """Send what is queued, in order, as far as each reader has room and no tick awaits its answer."""
        q = self._queue
        self._behind = None
        while q and not self._awaiting:
            item = q[0]
            port = self.ports[item.port]
            n = _size(item.data)
            if not self._force:
                room = port.room()
                if room is not None and room < n:
                    port.pump()
                    room = port.room()
                    if room is not None and room < n:
                        self._behind = item.port
                        return
            q.popleft()
            self._send(port, item, n)
        if not q:
            self._force = False

    def _send(self, port: Transport[Any], item: RawItem, n: int) -> None:
        if self.clock is not None:
            self.clock.t_ns = item.t_sim_ns
        ok = port.send(item.data)
        self.items += 1
        self.bytes += n
        self.per_port[item.port] = self.per_port.get(item.port, 0) + n
        if not ok:
            self.dropped += 1
        if self.t_first_ns is None:
            self.t_first_ns = item.t_sim_ns
        self.t_last_ns = item.t_sim_ns
        if item.port == self.fc_port and isinstance(item.data, bytes):
            for m in _TICK.finditer(item.data):
                self.ticks += 1
                t = int(m.group(1))
                if self.lockstep and t not in self._answered:
                    self._awaiting.add(t)

    def _check_end(self) -> None:
        if self.ended is None and not self._queue and not self._awaiting and self.items + self.skipped >= self.total:
            self.ended = "replay finished"

    # ------------------------------------------------------------------ the loop's hooks
    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        ctx = self.context
        clock = ctx.pacing_clock
        if clock is not None:
            late = round((clock() - t_ns) / self._speed)
            self.lateness_ns.extend([max(0, late)] * len(items))
        for d in items:
            item = d.sample
            if isinstance(item, RawItem) and item.port in self.ports:
                self._queue.append(item)
            else:
                self.skipped += 1
        self._send_queued()
        self._check_end()

    def service(self, t_ns: int) -> None:
        self._drain()
        if self._queue:
            self._send_queued()
        self._check_end()

    def holds(self, t_ns: int) -> Hold | None:
        if self._awaiting:
            t = min(self._awaiting)
            return Hold("lockstep", f"no $HBACT answer to the tick at t={t} ms on port {self.fc_port}")
        if self._behind is not None:
            return Hold("flow", f"replay: the reader of {self._behind} is behind")
        return None

    def release(self, hold: Hold) -> None:
        if hold.kind == "flow":  # the reader stays behind: send anyway (dropped and counted by the transport)
            self._force = True

    def waitables(self) -> list[int]:
        return [fd for p in self.ports.values() if (fd := p.fileno()) is not None]

    def on_end(self, t_ns: int, reason: str) -> None:
        """Let the queued bytes reach their readers (bounded by :data:`DRAIN_S`) before the ports close."""
        t0 = time.perf_counter()
        end = time.monotonic() + DRAIN_S
        while time.monotonic() < end:
            for p in self.ports.values():
                p.pump()
            if all(p.backlog() == 0 for p in self.ports.values()):
                break
            self._drain(everything=True)
            time.sleep(0.002)
        self._drain(everything=True)
        self.drain_s = time.perf_counter() - t0

    def lateness_us(self) -> dict[str, float]:
        """p50, p90, p99 and max of :attr:`lateness_ns` in microseconds (wall-locked modes)."""
        if not self.lateness_ns:
            return {}
        v = sorted(self.lateness_ns)

        def q(p: float) -> float:
            return round(v[min(len(v) - 1, int(p * len(v)))] / 1e3, 1)

        return {"p50": q(0.5), "p90": q(0.9), "p99": q(0.99), "max": round(v[-1] / 1e3, 1)}

    def summary(self) -> dict[str, Any]:
        return {"replay": {"source": self.source, "items": self.items, "bytes": self.bytes, "dropped": self.dropped,
                           "per_port": dict(self.per_port), "ticks": self.ticks, "stopped": self.stopped,
                           "sim_seconds": ((self.t_last_ns or 0) - (self.t_first_ns or 0)) / 1e9,
                           "lateness_us": self.lateness_us(), "drain_s": round(self.drain_s, 4)}}

    def close(self) -> None:
        for p in self.ports.values():
            p.close()


def _is_a_sample_source(s: RawSource) -> SampleSource:
    """mypy checks here that :class:`RawSource` is a SampleSource."""
    return s

