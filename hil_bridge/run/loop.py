"""The run loop: one simulation clock, a sample source, and peers (:mod:`hil_bridge.run.peer`).

Per control cycle (the flight-computer profile's ``control_period_s``):

1. the source advances one cycle; its samples go to the peers that subscribe to them, at their
   delivery times in the wall-locked modes (the pacer waits for each instant), all at once otherwise;
2. every peer is serviced, and the loop waits while a peer holds it for ``flow`` (a reader catching up);
3. ``on_cycle`` hands every peer the state at the cycle's end (the line link sends ``$HBSYN`` and
   ``$HBTIM`` here); the loop waits while a peer holds it for ``lockstep`` (an error after the
   lockstep timeout) or ``lag`` (max mode: the flight computer trails; the loop flies on after a while);
4. the flight computer's watchdog runs and its setpoints go to the source.

The run ends at the duration, when a peer ends it (a finished mission, ``$HBEND``), on SIGINT/SIGTERM
or on an error; every peer then hears ``on_end`` and is closed in reverse order, the summary is built
(and saved first), and only then do the output writers draw their files.
"""

from __future__ import annotations

import select
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hil_bridge.errors import HilBridgeError, LinkTimeoutError
from hil_bridge.run.peer import ALL_SAMPLES, Delivered, FlightComputer, Hold, Peer, RunContext
from hil_bridge.run.source import SampleSource
from hil_bridge.run.summary import merge_summary, run_summary, save_summary
from hil_bridge.timing import MaxSpeedPacer, Mode, Pacer, WallPacer
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["RunLoop", "merge_summary"]  # merge_summary: from hil_bridge.run.summary, kept importable here

NS = 1_000_000_000
HOLD_TIMEOUT_S = {"flow": 5.0, "lag": 2.0}
MISSION_CAP_S = 2 * 86400.0
"""The longest a run without a duration lasts when nothing ends it."""


class _Stop:
    def __init__(self) -> None:
        self.reason = ""

    def __call__(self, signum: int, frame: object) -> None:
        self.reason = signal.Signals(signum).name


class RunLoop:
    """One run: ``RunLoop(source, peers, ctx, ...).run()`` returns the summary (see the module docstring)."""

    def __init__(self, source: SampleSource, peers: list[Peer], ctx: RunContext, *, duration_s: float | None,
                 lockstep_timeout_s: float = 10.0, summary_path: Path | None = None,
                 progress: Callable[[int, float], None] | None = None, announce_wait: bool = True,
                 wall_clock: Callable[[], int] | None = None, sleep: Callable[[float], None] | None = None) -> None:
        self.source, self.peers, self.ctx = source, peers, ctx
        self.fc = next((p for p in peers if isinstance(p, FlightComputer)), None)
        self.duration_s, self.lockstep_timeout_s = duration_s, lockstep_timeout_s
        self.summary_path, self.progress, self.announce_wait = summary_path, progress, announce_wait
        self._clock = wall_clock or time.monotonic_ns
        self.pacer: Pacer = self._pacer(wall_clock, sleep)
        self.stop = _Stop()
        self.hold_waits: dict[str, int] = {}
        self.watchdog_log: list[str] = []
        self._subs = [(p, p.subscriptions) for p in peers if p.subscriptions]
        self.on_open: Callable[[], None] | None = None
        """Called once every peer is open, before the clock starts (the CLI prints the ports here)."""

    def _pacer(self, clock: Callable[[], int] | None, sleep: Callable[[float], None] | None) -> Pacer:
        if self.ctx.mode not in (Mode.REALTIME, Mode.SPEED):
            return MaxSpeedPacer()
        kw: dict[str, Any] = {} if clock is None else {"clock": clock, "sleep": sleep or (lambda s: None)}
        pacer = WallPacer(self.ctx.speed if self.ctx.mode is Mode.SPEED else 1.0, mode=self.ctx.mode, **kw)
        pacer.set_idle(self._service_all)
        self.ctx.pacing_clock = pacer.sim_now_ns
        return pacer

    # ------------------------------------------------------------------------------------ running
    def run(self) -> dict[str, Any]:
        # a run in a worker thread (a dask task) cannot take signals: Python allows handlers in the main thread only
        main = threading.current_thread() is threading.main_thread()
        old = {s: signal.signal(s, self.stop) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
        t0, error, wall0, opened = self.source.t_ns, None, time.perf_counter(), 0
        try:
            for p in self.peers:
                p.open(self.ctx)
                opened += 1
            if self.on_open is not None:
                self.on_open()
            self._wait_ready()
            self.pacer.start(t0)
            limit = t0 + round((self.duration_s if self.duration_s is not None else MISSION_CAP_S) * NS)
            wall0 = time.perf_counter()
            while self.source.t_ns < limit and not self._ended():
                self._cycle()
                if self.progress is not None:
                    self.progress(self.source.t_ns - t0, time.perf_counter() - wall0)
        except (LinkTimeoutError, HilBridgeError) as exc:
            error = str(exc)
        finally:
            wall = time.perf_counter() - wall0
            reason = self._ended() or self.stop.reason or ("error" if error else "duration")
            self._finish(self.peers[:opened], reason)
            for s, h in old.items():
                signal.signal(s, h)
        return self._summarise(t0, wall, reason, error)

    def _ended(self) -> str:
        return self.stop.reason or next((p.ended for p in self.peers if p.ended), "")

    def _wait_ready(self) -> None:
        said = False
        while not self._ended() and not all(p.ready() for p in self.peers):
            if self.announce_wait and not said and self.fc is not None and not self.fc.ready():
                port = self.ctx.ports.get(self.fc.name)
                self.ctx.log(f"waiting for the flight computer's first message on {port.address if port else '?'} "
                             "(the clock starts then; --no-wait starts it now)")
                said = True
            self._poll(0.01)
        if self.stop.reason:
            raise HilBridgeError(f"stopped by {self.stop.reason} before the flight computer connected")
        # a peer that ended the run before it began (a finished replay, a mission refused) ends it here

    def _cycle(self) -> None:
        ctx, pacer = self.ctx, self.pacer
        t_start = self.source.t_ns
        step = self.source.advance(ctx.period_ns)
        paced = isinstance(pacer, WallPacer)
        if paced and pacer.stats.waits == 0:
            pacer.start(t_start)  # after the first block's one-off costs (compilation, tiles)
        group: list[Delivered] = []
        for item in step.samples():
            d = Delivered(*item)
            for hook in ctx.sample_hooks:
                d = hook(d)  # type: ignore[assignment]
                if d is None:
                    break
            if d is None:
                continue
            if paced and group and d.t_ns != group[0].t_ns:
                self._deliver(group)
                group = []
            group.append(d)
        if group:
            self._deliver(group)
        t_end = step.t_end_ns
        if paced and t_end > pacer.t_sim_ns:
            pacer.wait_until(t_end)
        self._service_all()
        self._settle(t_end, ("flow",))
        sp = self.fc.setpoints if self.fc is not None else ActuatorSetpoints()
        state = self.source.state(sp)
        for p in self.peers:
            p.on_cycle(t_end, state)
        self._service_all()
        self._settle(t_end, ("flow", "lockstep", "lag"))
        if self.fc is not None:
            self.fc.service(t_end)
            said = self.fc.check_watchdog(t_end)
            if said is not None:
                self.watchdog_log.append(said)
                ctx.log(said)
            self.source.apply(self.fc.setpoints)

    def _deliver(self, group: list[Delivered]) -> None:
        t = group[0].t_ns
        if isinstance(self.pacer, WallPacer):
            if t > self.pacer.t_sim_ns:
                self.pacer.wait_until(t)
            self._service_all()
        for peer, subs in self._subs:
            mine = group if subs is ALL_SAMPLES else [d for d in group if (d.vehicle, d.sensor) in subs]
            if mine:
                peer.on_samples(t, mine)

    def _service_all(self) -> None:
        t = self.source.t_ns
        for p in self.peers:
            p.service(t)

    def _poll(self, timeout_s: float) -> None:
        fds = [fd for p in self.peers for fd in p.waitables()]
        if fds:
            select.select(fds, [], [], timeout_s)
        else:
            time.sleep(min(timeout_s, 0.001))
        self._service_all()

    def _holds(self, t_ns: int, kinds: tuple[str, ...]) -> Iterator[tuple[Peer, Hold]]:
        for p in self.peers:
            h = p.holds(t_ns)
            if h is not None and h.kind in kinds:
                yield p, h

    def _settle(self, t_ns: int, kinds: tuple[str, ...]) -> None:
        """Wait while a peer holds the loop at ``t_ns`` for one of ``kinds``."""
        started: dict[str, int] = {}
        waited = False
        while not self._ended():
            pending = list(self._holds(t_ns, kinds))
            if not pending:
                return
            if not waited:  # an in-process peer may have answered since the last service: look again first
                waited = True
                self._service_all()
                continue
            now = self._clock()
            for peer, hold in pending:
                if hold.kind not in started:
                    started[hold.kind] = now
                    self.hold_waits[hold.kind] = self.hold_waits.get(hold.kind, 0) + 1
                limit = self.lockstep_timeout_s if hold.kind == "lockstep" else HOLD_TIMEOUT_S.get(hold.kind, 5.0)
                if now - started[hold.kind] > limit * NS:
                    if hold.kind == "lockstep":
                        raise LinkTimeoutError(f"lockstep: {hold.detail} within {limit:g} s (is the flight "
                                               "computer running, and in lockstep mode?)")
                    peer.release(hold)
            self._poll(0.05 if "lockstep" in kinds else 0.0005)

    # ------------------------------------------------------------------------------------ ending
    def _finish(self, peers: list[Peer], reason: str) -> None:
        t = self.source.t_ns
        for p in peers:
            try:
                p.on_end(t, reason)
            except Exception as exc:  # one peer's failure must not lose the others' results
                self.ctx.log(f"{p.name}: at the end of the run: {exc}")
        for p in reversed([p for p in peers if not p.writes_outputs]):
            _close(p, self.ctx)

    def _summarise(self, t0: int, wall: float, reason: str, error: str | None) -> dict[str, Any]:
        summary = run_summary(self, t0, wall, reason, error)
        save_summary(summary, self.summary_path, self.ctx.log)
        failed = [err for p in self.peers if p.writes_outputs and (err := _close(p, self.ctx))]
        if failed:
            summary["output_errors"] = failed
            save_summary(summary, self.summary_path, self.ctx.log)
        return summary


def _close(p: Peer, ctx: RunContext) -> str | None:
    try:
        p.close()
    except Exception as exc:  # never lose the other peers' results to one that fails to close
        msg = f"{p.name}: {exc}"
        ctx.log(msg)
        return msg
    return None
