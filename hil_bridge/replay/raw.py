"""Raw replay: the recorded bytes of each port back out on the port of the same name, byte for byte.

Sources: the ``/raw/<port>`` and ``/can/<port>`` topics of a bag the bridge recorded
(:func:`raw_from_bag`), or ``--capture`` ``.tap`` files (:func:`raw_from_taps`). Items the bridge
SENT are replayed in their recorded order (simulation time, then the recording's sequence number);
items it RECEIVED are kept as the reference a flight-software regression compares with.

:class:`RawReplayer` drives opened transports (the command uses it until the run loop takes the
replay as a peer, :class:`RawReplayPeer`):

* ``realtime`` / ``speed`` K: each item goes out when the wall clock reaches its recorded simulation
  time divided by K (sleep, then spin the last 200 us, per ``shared/specs/interfaces.md``);
* ``max``: as fast as each port's reader takes it (an item waits while the port has no room for it,
  up to ``timeout_s``, then is sent anyway and dropped and counted by the transport);
* ``lockstep``: as ``max``, and after each ``$HBTIM`` tick on the flight-computer port the replay
  waits until the flight computer has answered that tick with ``$HBACT`` (or ``timeout_s``: a
  one-line :class:`~hil_bridge.errors.LinkTimeoutError`).
"""

from __future__ import annotations

import re
import select
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError, DecodeError, LinkTimeoutError
from hil_bridge.run.peer import CycleState, Hold, Peer, RunContext
from hil_bridge.run.source import SampleSource
from hil_bridge.transports.base import Transport
from hil_bridge.transports.can_bus import CanFrame
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["IdleSource", "RawItem", "RawRecording", "RawReplayPeer", "RawReplayer", "raw_from_bag", "raw_from_taps"]

SENT, RECEIVED, DROPPED = 0, 1, 2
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


@dataclass
class ReplayResult:
    items: int = 0
    bytes: int = 0
    dropped: int = 0
    ticks: int = 0
    per_port: dict[str, int] = field(default_factory=dict)
    received: dict[str, bytearray] = field(default_factory=dict)
    t_first_ns: int | None = None
    t_last_ns: int | None = None
    wall_s: float = 0.0
    lateness_ns: list[int] = field(default_factory=list)
    """Paced modes: how late each item went out after its due wall time (ns)."""

    def lateness_us(self) -> dict[str, float]:
        """p50, p90, p99 and max of :attr:`lateness_ns` in microseconds (paced modes)."""
        if not self.lateness_ns:
            return {}
        v = sorted(self.lateness_ns)

        def q(p: float) -> float:
            return round(v[min(len(v) - 1, int(p * len(v)))] / 1e3, 1)

        return {"p50": q(0.5), "p90": q(0.9), "p99": q(0.99), "max": round(v[-1] / 1e3, 1)}


class RawReplayer:
    """Sends a :class:`RawRecording` on opened transports (see the module docstring for the modes)."""

    def __init__(self, rec: RawRecording, ports: Mapping[str, Transport[Any]], *, mode: str = "max",
                 speed: float = 1.0, timeout_s: float = 10.0, fc_port: str | None = None,
                 on_received: Callable[[str, bytes | CanFrame], None] | None = None,
                 clock: Any = None) -> None:
        if mode not in ("realtime", "speed", "max", "lockstep"):
            raise ConfigError(f"replay mode {mode!r}: expected realtime, speed, max or lockstep")
        missing = sorted({i.port for i in rec.sent} - set(ports))
        if missing and not ports:
            raise ConfigError(f"replay: no port of the recording ({', '.join(rec.ports)}) is open")
        self.rec = rec
        self.ports = ports
        self.mode = mode
        self.speed = 1.0 if mode == "realtime" else float(speed)
        if self.speed <= 0:
            raise ConfigError(f"--speed {speed}: expected a number > 0")
        self.timeout_s = timeout_s
        self.fc_port = fc_port if fc_port is not None else (rec.fc_port() if mode == "lockstep" else None)
        if mode == "lockstep" and self.fc_port is None:
            raise ConfigError("--lockstep: the recording has no flight-computer port ($HBTIM ticks)")
        self.skipped_ports = missing
        self.result = ReplayResult()
        self._on_received = on_received
        self._clock = clock
        """An object whose ``t_ns`` the replay sets to each item's recorded simulation time (a --record bag)."""
        self._fc_buf = bytearray()
        self._answered: set[int] = set()

    # ------------------------------------------------------------------ input
    def _drain(self) -> None:
        for name, p in self.ports.items():
            p.pump()
            while (item := p.recv()) is not None:
                if isinstance(item, bytes | bytearray):
                    self.result.received.setdefault(name, bytearray()).extend(item)
                    if name == self.fc_port:
                        self._fc_buf.extend(item)
                if self._on_received is not None:
                    self._on_received(name, item)
        if self._fc_buf:
            cut = self._fc_buf.rfind(b"\n")
            if cut >= 0:
                for m in _ACT.finditer(bytes(self._fc_buf[: cut + 1])):
                    if m.group(1):
                        self._answered.add(int(m.group(1)))
                del self._fc_buf[: cut + 1]

    def _wait_fds(self, timeout_s: float) -> None:
        fds = [fd for p in self.ports.values() if (fd := p.fileno()) is not None]
        if fds:
            select.select(fds, [], [], max(0.0, timeout_s))
        else:
            time.sleep(max(0.0, timeout_s))

    # ------------------------------------------------------------------ output
    def _send(self, item: RawItem) -> None:
        port = self.ports.get(item.port)
        if port is None:
            return
        n = len(item.data.data) if isinstance(item.data, CanFrame) else len(item.data)
        if self.mode in ("max", "lockstep"):
            room = port.room()
            if room is not None and room < n:  # the reader is behind: let it catch up (bounded)
                deadline = time.monotonic() + self.timeout_s
                while room is not None and room < n and time.monotonic() < deadline:
                    self._drain()
                    self._wait_fds(0.0005)
                    port.pump()
                    room = port.room()
        ok = port.send(item.data)
        r = self.result
        r.items += 1
        r.bytes += n
        r.per_port[item.port] = r.per_port.get(item.port, 0) + n
        if not ok:
            r.dropped += 1

    def _wait_answer(self, t_ms: int) -> None:
        deadline = time.monotonic() + self.timeout_s
        while t_ms not in self._answered:
            left = deadline - time.monotonic()
            if left <= 0:
                raise LinkTimeoutError(f"replay --lockstep: no $HBACT for the tick at t={t_ms} ms within "
                                       f"{self.timeout_s:g} s on port {self.fc_port}")
            self._drain()
            self._wait_fds(min(left, 0.05))

    def run(self, wall_clock: Callable[[], int] = time.monotonic_ns,
            sleep: Callable[[float], None] = time.sleep) -> ReplayResult:
        """Replay everything; returns what went out (and what came back on each port)."""
        r = self.result
        items = self.rec.sent
        if not items:
            return r
        t0 = items[0].t_sim_ns
        r.t_first_ns = t0
        w0 = wall_clock()
        paced = self.mode in ("realtime", "speed")
        for item in items:
            if paced:
                due = w0 + int((item.t_sim_ns - t0) / self.speed)
                while (left := due - wall_clock()) > 200_000:
                    self._drain()
                    sleep(min((left - 200_000) / 1e9, 0.05))
                while (now := wall_clock()) < due:
                    pass
                r.lateness_ns.append(now - due)
            if self._clock is not None:
                self._clock.t_ns = item.t_sim_ns
            self._send(item)
            r.t_last_ns = item.t_sim_ns
            if self.mode == "lockstep" and item.port == self.fc_port and isinstance(item.data, bytes):
                for m in _TICK.finditer(item.data):
                    r.ticks += 1
                    self._wait_answer(int(m.group(1)))
        # let the last bytes reach their readers
        end = time.monotonic() + self.timeout_s
        while time.monotonic() < end:
            for p in self.ports.values():
                p.pump()
            if all(p.backlog() == 0 for p in self.ports.values()):
                break
            self._drain()
            self._wait_fds(0.002)
        self._drain()
        r.wall_s = (wall_clock() - w0) / 1e9
        return r


class RawReplayPeer(Peer):
    """Raw replay as a peer of the run loop: opens ``ports`` (name to URL) and sends each recorded item when
    the run's simulation time reaches it (the loop's own clock and mode do the pacing). The loop's
    source is then an idle one advancing time (no samples): see the report on what the loop must provide."""

    kind = "replay"

    def __init__(self, rec: RawRecording, ports: Mapping[str, str], name: str = "replay") -> None:
        super().__init__(name)
        self.rec = rec
        self.urls = dict(ports)
        self._i = 0
        self._t0 = rec.sent[0].t_sim_ns if rec.sent else 0
        self._replayer: RawReplayer | None = None
        self._behind: str | None = None

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        opened = {name: ctx.open_port(name, url) for name, url in self.urls.items()}
        self._replayer = RawReplayer(self.rec, opened, mode="max")

    def service(self, t_ns: int) -> None:
        """Send every item the run's time has reached, as far as each reader has room (never blocks)."""
        rp = self._replayer
        if rp is None:
            return
        rp._drain()
        items = self.rec.sent
        self._behind = None
        while self._i < len(items) and items[self._i].t_sim_ns - self._t0 <= t_ns - self.context.t0_ns:
            item = items[self._i]
            port = rp.ports.get(item.port)
            if port is not None:
                n = len(item.data.data) if isinstance(item.data, CanFrame) else len(item.data)
                room = port.room()
                if room is not None and room < n:
                    self._behind = item.port
                    return
                rp._send(item)
            self._i += 1
        if self._i >= len(items):
            self.ended = "replay finished"

    def holds(self, t_ns: int) -> Hold | None:
        if self._behind is not None:
            return Hold("flow", f"replay: the reader of {self._behind} is behind")
        return None

    def waitables(self) -> list[int]:
        rp = self._replayer
        return [] if rp is None else [fd for p in rp.ports.values() if (fd := p.fileno()) is not None]

    def summary(self) -> dict[str, Any]:
        rp = self._replayer
        if rp is None:
            return {}
        r = rp.result
        return {"replay": {"source": self.rec.source, "items": r.items, "bytes": r.bytes, "dropped": r.dropped,
                           "stopped": self.rec.stopped}}

    def close(self) -> None:
        rp = self._replayer
        if rp is not None:
            for p in rp.ports.values():
                p.close()


@dataclass
class _EmptyStep:
    t_start_ns: int
    t_end_ns: int

    def samples(self) -> Iterator[tuple[int, str, str, Any]]:
        return iter(())


@dataclass
class IdleSource:
    """The run's :class:`~hil_bridge.run.source.SampleSource` for a raw replay: time goes on, nothing is
    sampled (every byte comes from the recording through :class:`RawReplayPeer`)."""

    t0_ns: int = 0
    vehicle: str = "glider"

    def __post_init__(self) -> None:
        self._t = self.t0_ns

    @property
    def t_ns(self) -> int:
        return self._t

    def advance(self, duration_ns: int) -> _EmptyStep:
        start = self._t
        self._t += duration_ns
        return _EmptyStep(start, self._t)

    def apply(self, setpoints: ActuatorSetpoints) -> None:
        """Nothing to steer: ignored."""

    def state(self, setpoints: ActuatorSetpoints) -> CycleState:
        import numpy as np

        return CycleState(self._t, self.vehicle, np.zeros(6), np.zeros(6), np.zeros(5), setpoints)

    def summary(self) -> dict[str, Any]:
        return {}


def _is_a_sample_source(s: IdleSource) -> SampleSource:
    """mypy checks here that :class:`IdleSource` is a SampleSource."""
    return s
