"""From a recording and a rig to a run of the loop: every replay mode is a :class:`~hil_bridge.run.loop.RunLoop`.

As :mod:`hil_bridge.run.build` turns a rig into a world and peers, this module turns a recording
into a sample source and peers, and the one run loop paces them in the replay's time mode:

=====================  ==========================================  =============================================
mode                   source                                      peers
=====================  ==========================================  =============================================
raw (bag, ``.tap``)    :class:`~hil_bridge.replay.raw.RawSource`   :class:`~hil_bridge.replay.raw.RawReplayPeer`
                       (every recorded item at its time)           on the rig's ports of the recorded names
decoded                :class:`~hil_bridge.replay.decoded.         one :class:`~hil_bridge.instruments.port.
                       BagSampleSource` (topics as samples)        InstrumentPort` per mapped instrument
regression             ``RawSource`` in lockstep                   ``RawReplayPeer`` (holds each tick for its
(``--lockstep``)                                                   answer), the loopback flight computer's
                                                                   process (:class:`FlightSoftware`)
=====================  ==========================================  =============================================

Every mode adds :class:`Readers` (the clock starts once every pty has a reader, or after a while) and,
with ``record``, :class:`PortRecorder` (the ports' traffic both ways as a bag). :func:`run_replay` runs
the loop and, in lockstep, compares the flight computer's answers with the recorded ones.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.record.bag import BagRecorder
from hil_bridge.replay.raw import RawRecording, RawReplayPeer, RawSource, ReplayClock
from hil_bridge.run.peer import CycleState, Peer, RunContext
from hil_bridge.timing import Mode
from sim_core.environment.geodesy import LocalFrame

__all__ = ["BuiltReplay", "FlightSoftware", "PortRecorder", "Readers", "ReplayOptions", "SourceEnd",
           "build_decoded", "build_raw", "build_raw_ports", "run_replay"]

NS = 1_000_000_000


@dataclass
class ReplayOptions:
    """What the ``hil-bridge replay`` flags add to a rig and a recording."""

    mode: Mode = Mode.MAX
    speed: float = 1.0
    run_dir: Path = Path("run")
    timeout_s: float = 10.0
    """The lockstep wait for each answer."""
    wait_for_readers_s: float = 20.0
    record: Path | None = None
    fc_overrides: Mapping[str, str] = field(default_factory=dict)
    """Loopback flight computer: mission parameters changed (``--fc-set KEY=VALUE``)."""
    start_fc: bool = True
    """Lockstep: start the rig's loopback flight computer (``--no-fc``: flight software runs elsewhere)."""
    log: Callable[[str], None] = print


@dataclass
class BuiltReplay:
    """Everything the loop needs, before anything is opened."""

    source: Any
    peers: list[Peer]
    context: RunContext
    duration_s: float | None
    lockstep_timeout_s: float
    raw: RawReplayPeer | None = None
    recording: RawRecording | None = None


# ---------------------------------------------------------------------------------------- peers
class Readers(Peer):
    """Holds the clock until every pty of the run has a reader, at most ``wait_s`` (then the replay goes on
    and :meth:`summary` names the ptys nobody opened)."""

    kind = "readers"

    def __init__(self, wait_s: float) -> None:
        super().__init__("readers")
        self.wait_s = wait_s
        self.absent: list[str] = []
        self._deadline = 0.0

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self._deadline = time.monotonic() + self.wait_s

    def ready(self) -> bool:
        ports = self.context.ports
        for p in ports.values():
            p.pump()
        self.absent = [n for n, p in ports.items() if p.scheme == "pty" and p.room() is None]
        return not self.absent or time.monotonic() > self._deadline

    def summary(self) -> dict[str, Any]:
        return {"readers_absent": self.absent}


class SourceEnd(Peer):
    """Ends the run once the source has delivered its last sample (a decoded replay)."""

    kind = "replay"

    def __init__(self, source: Any) -> None:
        super().__init__("replay-end")
        self.source = source

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        if self.source.finished:
            self.ended = "replay finished"


class PortRecorder(BagRecorder):
    """``--record`` of a replay: the ports' traffic both ways and the events, as a bag (no truth: a replay
    has none; no samples: a raw replay's are the bytes themselves)."""

    subscriptions = frozenset()

    def on_samples(self, t_ns: int, items: Any) -> None:
        """Not subscribed."""

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        self._maybe_flush(t_ns)


class FlightSoftware(Peer):
    """The rig's loopback flight computer in a regression: its process (started as in a run, by
    :class:`~hil_bridge.loopback.supervisor.LoopbackSupervisor`, in lockstep on the replay's ports) without the
    mission score (a replay has no truth). Its exit before the replay has sent everything is an error."""

    kind = "loopback"

    def __init__(self, rig: Any, mission: Any, replay: RawReplayPeer) -> None:
        from hil_bridge.loopback.supervisor import LoopbackSupervisor

        super().__init__("loopback")
        self.sup = LoopbackSupervisor(rig, mission, None)
        self.replay = replay

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.sup.open(ctx)

    def ready(self) -> bool:
        for p in self.context.ports.values():  # the ports notice the process opening them when pumped
            p.pump()
        return self.sup.ready()

    def service(self, t_ns: int) -> None:
        proc = self.sup.proc
        if proc is None or self.ended is not None or proc.poll() is None or self.replay.ended is not None:
            return
        self.ended = "flight computer exited"
        self.error = f"the loopback flight computer exited mid-replay (see {self.context.run_dir / 'fc.log'})"

    def close(self) -> None:
        self.sup.close()


# ---------------------------------------------------------------------------------------- building
def _context(rig: Any, opts: ReplayOptions, t0_ns: int, clock: Callable[[], int]) -> RunContext:
    start = rig.require_start("replay") if rig is not None else None
    frame = LocalFrame(start.lat_deg, start.lon_deg) if start is not None else LocalFrame(0.0, 0.0)
    opts.run_dir.mkdir(parents=True, exist_ok=True)
    return RunContext(mode=opts.mode, speed=opts.speed if opts.mode is Mode.SPEED else 1.0, period_ns=_period_ns(rig),
                      frame=frame, start_utc=datetime.now(UTC), t0_ns=t0_ns, run_dir=opts.run_dir.resolve(), seed=0,
                      rig_name=rig.name if rig is not None else "replay",
                      rig_source=rig.source if rig is not None else "", sim_clock=clock, log=opts.log)


def _period_ns(rig: Any) -> int:
    fc = rig.flight_computer if rig is not None else None
    return round((fc.profile.control_period_s if fc is not None else 1.0) * NS)


def _recorder(opts: ReplayOptions) -> list[Peer]:
    if opts.record is None:
        return []
    from hil_bridge.record.bag import check_path

    check_path(opts.record, "mcap", 1.0)
    return [PortRecorder(opts.record, "mcap", min_free_mb=1.0)]


def build_raw_ports(rec: RawRecording, urls: Mapping[str, str], opts: ReplayOptions, *, rig: Any = None,
                    extra_peers: list[Peer] | None = None) -> BuiltReplay:
    """A raw replay of ``rec`` onto ``urls`` (port name to transport URL; ports the recording lacks are not
    opened). ``rig`` (optional) gives the frame, the name and the control period."""
    lockstep = opts.mode is Mode.LOCKSTEP
    fc_port = rec.fc_port()
    if lockstep and fc_port is None:
        raise ConfigError(f"{rec.source}: no flight-computer port with $HBTIM ticks to replay in lockstep")
    names = [n for n in rec.ports if n in urls]
    if rec.sent and not any(i.port in names for i in rec.sent):
        raise ConfigError(f"replay: no port of the recording ({', '.join(rec.ports)}) is a port of the rig")
    source = RawSource(rec)
    clock = ReplayClock(source)
    total = sum(1 for i in rec.sent if i.port in urls)  # the loop delivers the peer only its ports' items
    replay = RawReplayPeer({n: urls[n] for n in names}, total=total, fc_port=fc_port, lockstep=lockstep,
                           source=rec.source, stopped=rec.stopped, clock=clock)
    peers: list[Peer] = [*_recorder(opts), replay, *(extra_peers or []), Readers(opts.wait_for_readers_s)]
    ctx = _context(rig, opts, source.t0_ns, clock)
    return BuiltReplay(source, peers, ctx, None, opts.timeout_s, replay, rec)


def _mission(rig: Any, overrides: Mapping[str, str]) -> Any:
    mission = dataclasses.asdict(rig.mission)
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in mission or isinstance(mission[key], tuple | list):
            raise ConfigError(f"--fc-set {key}={value}: expected KEY=VALUE with KEY one of "
                              f"{', '.join(sorted(k for k, v in mission.items() if not isinstance(v, tuple | list)))}")
        try:
            changes[key] = type(mission[key])(json.loads(value))
        except (ValueError, TypeError):
            raise ConfigError(f"--fc-set {key}={value}: expected a {type(mission[key]).__name__}") from None
    return dataclasses.replace(rig.mission, **changes)


def build_raw(rig: Any, rec: RawRecording, opts: ReplayOptions) -> BuiltReplay:
    """A raw replay (or, in lockstep, a regression) of ``rec`` onto the rig's ports of the same names."""
    urls = {i.name: i.port for i in rig.instruments}
    if rig.flight_computer is not None:
        urls["flight_computer"] = rig.flight_computer.port
    fc = rig.flight_computer
    loopback = opts.mode is Mode.LOCKSTEP and fc is not None and fc.loopback and opts.start_fc
    if loopback and rec.fc_port() not in urls:
        raise ConfigError(f"{rec.source}: no flight-computer port with $HBTIM ticks to replay in lockstep")
    built = build_raw_ports(rec, urls, opts, rig=rig)
    if loopback:
        assert built.raw is not None
        # the flight computer reads the instruments the replay opened, as it would in a run of the rig
        played = dataclasses.replace(rig, instruments=tuple(i for i in rig.instruments if i.name in built.raw.urls))
        built.peers.insert(-1, FlightSoftware(played, _mission(rig, opts.fc_overrides), built.raw))
    elif opts.fc_overrides:
        raise ConfigError("--fc-set: only a lockstep replay that starts the rig's loopback flight computer takes it")
    return built


def build_decoded(rig: Any, bag: Path, mapping: Mapping[str, str], opts: ReplayOptions,
                  labels: Mapping[str, str] | None = None) -> BuiltReplay:
    """A decoded replay: the bag's mapped topics through the rig's instrument profiles onto their ports."""
    from hil_bridge.instruments.port import InstrumentPort
    from hil_bridge.replay.decoded import BagSampleSource, rig_instruments

    if opts.mode is Mode.LOCKSTEP:
        raise ConfigError("--lockstep replays the raw bytes of a recording; this bag has none (decoded mode only)")
    start = rig.require_start("replay")
    src = BagSampleSource(bag, rig_instruments(rig), mapping, lat_deg=start.lat_deg, labels=dict(labels or {}))
    names = {r.instrument for r in src.routes}
    ports: list[Peer] = [InstrumentPort(i) for i in rig.instruments if i.name in names]
    peers: list[Peer] = [*_recorder(opts), *ports, SourceEnd(src), Readers(opts.wait_for_readers_s)]
    ctx = _context(rig, opts, src.t0_ns, lambda: src.t_ns)
    return BuiltReplay(src, peers, ctx, None, opts.timeout_s)


# ---------------------------------------------------------------------------------------- running
def run_replay(built: BuiltReplay, *, on_open: Callable[[RunContext], None] | None = None,
               tolerance: Mapping[str, float] | None = None, summary_path: Path | None = None
               ) -> tuple[dict[str, Any], Any]:
    """Run the replay's loop; the summary and, in lockstep, the regression's
    :class:`~hil_bridge.replay.regression.Report` (None otherwise)."""
    from hil_bridge.run.loop import RunLoop

    loop = RunLoop(built.source, built.peers, built.context, duration_s=built.duration_s,
                   lockstep_timeout_s=built.lockstep_timeout_s, summary_path=None, announce_wait=False)
    if on_open is not None:
        loop.on_open = lambda: on_open(built.context)
    summary = loop.run()
    report = None
    raw, rec = built.raw, built.recording
    if raw is not None and rec is not None and built.context.mode is Mode.LOCKSTEP and raw.fc_port is not None:
        from hil_bridge.replay.regression import commands, compare

        report = compare(commands(rec.received_bytes(raw.fc_port)),
                         commands(bytes(raw.received.get(raw.fc_port, b""))), tolerance)
        summary["regression"] = {"passed": report.passed, "compared": report.compared,
                                 "missing": len(report.missing), "first_divergence": report.first,
                                 "worst": {f: w.diff for f, w in report.worst.items()}}
    if summary_path is not None:
        summary_path.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary, report

