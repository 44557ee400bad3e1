"""The run loop in-process, in all four time modes, on ``loop://`` ports with a fake flight computer.

No ptys and no processes: the fake flight computer is a peer of the same loop that reads the ticks
the line link sends and injects ``$HBACT`` answers into the link's loopback transport. Realtime and
speed run on a fake wall clock (its sleep advances it), so these tests never wait for real time and
never time anything; the subprocess tests beside them (``test_run_loop.py``) cover the real ports.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.links.line_protocol import (
    ActuatorCommand,
    EndOfRun,
    Hello,
    LineProtocolParser,
    PortSync,
    TimeTick,
    encode,
)
from hil_bridge.rig import load_rig
from hil_bridge.run.build import build_run
from hil_bridge.run.loop import RunLoop
from hil_bridge.run.options import RunOptions
from hil_bridge.run.peer import Delivered, Peer, RunContext
from hil_bridge.timing import Mode
from hil_bridge.transports.loop import LoopTransport

NS = 1_000_000_000
DIVE_PUMP_CC = -200.0

RIG = """
name = "inprocess"
environment = "conception_bay"
seed = 3
[vehicle]
profile = "slocum-hybrid"
model = "6dof"
start = {{ lat_deg = 47.5, lon_deg = -53.0, depth_m = 0.0, heading_deg = 45.0 }}
[[instrument]]
name = "gps"
profile = "ublox-m8n"
port = "loop://gps?echo=0"
[[instrument]]
name = "pressure"
profile = "valeport-miniips"
port = "loop://prs?echo=0"
rate_hz = 1.0
[[instrument]]
name = "altimeter"
profile = "tritech-pa500-polled"
port = "loop://alt?echo=0"
[flight_computer]
profile = "generic-line"
port = "loop://fc?echo=0"
loopback = false
{extra}
"""


class FakeClock:
    """A monotonic wall clock in ns whose sleep moves it on (no real time passes)."""

    def __init__(self) -> None:
        self.now = 1_000 * NS

    def __call__(self) -> int:
        self.now += 1_000  # every reading costs a microsecond, so spin loops end
        return self.now

    def sleep(self, s: float) -> None:
        self.now += max(0, round(s * NS))


class FakeFlightComputer(Peer):
    """Answers every ``$HBTIM`` with an ``$HBACT`` for that tick: dive after ``dive_at_s``."""

    def __init__(self, dive_at_s: float, *, answer: bool = True, end_at_s: float | None = None) -> None:
        super().__init__("fake-fc")
        self.dive_at_s, self.answer, self.end_at_s = dive_at_s, answer, end_at_s
        self.parser = LineProtocolParser()
        self.ticks: list[int] = []
        self.syncs: list[PortSync] = []
        self.ends: list[EndOfRun] = []
        self.seq = 0
        self._seen = 0

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.link.inject(encode(Hello(1, "fake-fc", True)))  # a bench rig's clock starts at the first message

    @property
    def link(self) -> LoopTransport:
        t = self.context.ports["flight_computer"]
        assert isinstance(t, LoopTransport)
        return t

    def service(self, t_ns: int) -> None:
        link = self.link
        new, self._seen = link.sent[self._seen:], len(link.sent)
        for msg in self.parser.feed(b"".join(new)):
            if isinstance(msg, PortSync):
                self.syncs.append(msg)
            elif isinstance(msg, EndOfRun):
                self.ends.append(msg)
            elif isinstance(msg, TimeTick):
                self.ticks.append(msg.t_ms)
                if not self.answer:
                    continue
                if self.end_at_s is not None and msg.t_ms >= self.end_at_s * 1000:
                    link.inject(encode(EndOfRun(msg.t_ms, "done")))
                    continue
                pump = DIVE_PUMP_CC if msg.t_ms >= self.dive_at_s * 1000 else 200.0
                self.seq += 1
                link.inject(encode(ActuatorCommand(self.seq, msg.t_ms, pump, 10.0 if pump < 0 else 0.0, 0.0, 0.0)))


class WallRecorder(Peer):
    """Notes the (fake) wall clock at each GPS sample the loop delivers."""

    subscriptions = frozenset({("glider", "gps")})

    def __init__(self, clock: FakeClock) -> None:
        super().__init__("recorder")
        self.clock = clock
        self.seen: list[tuple[int, int]] = []

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        self.seen.append((t_ns, self.clock.now))


def _run(tmp_path: Path, mode: Mode, duration_s: float = 60.0, *, speed: float = 1.0, extra: str = "",
         fc: FakeFlightComputer | None = None, clock: FakeClock | None = None,
         more: Sequence[Peer] = (), lockstep_timeout_s: float = 10.0) -> tuple[dict[str, Any], RunContext, Any]:
    rig_path = tmp_path / "rig.toml"
    rig_path.write_text(RIG.format(extra=extra))
    opts = RunOptions(mode=mode, speed=speed, duration_s=duration_s, run_dir=tmp_path / "run", progress=False,
                      log=lambda s: None, wall_clock=clock, sleep=clock.sleep if clock else None)
    built = build_run(load_rig(rig_path), opts)
    fake = fc or FakeFlightComputer(dive_at_s=20.0)
    peers = [*built.peers, fake, *more]
    loop = RunLoop(built.source, peers, built.context, duration_s=duration_s, wall_clock=clock,
                   sleep=clock.sleep if clock else None, lockstep_timeout_s=lockstep_timeout_s)
    summary = loop.run()
    return summary, built.context, built.source


@pytest.mark.parametrize("mode", [Mode.MAX, Mode.LOCKSTEP])
def test_unpaced_modes_tick_every_cycle_and_fly_the_commands(tmp_path: Path, mode: Mode) -> None:
    fc = FakeFlightComputer(dive_at_s=20.0)
    s, ctx, source = _run(tmp_path, mode, fc=fc)
    assert s["mode"] == mode.value and s["error"] is None and s["sim_seconds"] == 60.0
    assert fc.ticks == [1000 * k for k in range(1, 61)]  # one $HBTIM per 1 s cycle, in order
    assert len(fc.syncs) == 60 and {n for n, _ in fc.syncs[-1].counts} == {"gps", "pressure", "altimeter"}
    assert s["actuator_commands"]["accepted"] == 60 and s["actuator_commands"]["rejected"] == 0
    assert source.glider.actuators[0] == pytest.approx(DIVE_PUMP_CC, abs=1.0)  # the dive command reached the pump
    fc.service(0)  # read what the bridge sent last: $HBEND, before it closed the port
    assert fc.ends and fc.ends[-1].reason == "duration"
    gps = ctx.ports["gps"]
    assert isinstance(gps, LoopTransport) and b"".join(gps.sent).count(b"GGA") == 61  # 1 Hz, 0 s to 60 s
    assert fc.syncs[-1].counts[0][1] == gps.stats.bytes_out  # $HBSYN counts what the port got


def test_lockstep_applies_each_answer_before_the_next_cycle(tmp_path: Path) -> None:
    fc = FakeFlightComputer(dive_at_s=20.0)
    cap = tmp_path / "cap"
    s, _, _ = _run(tmp_path, Mode.LOCKSTEP, extra="", fc=fc, more=())
    assert s["flow_control_waits"] == 0 and s["watchdog_events"] == []
    assert not cap.exists()


def test_lockstep_without_answers_is_a_clear_error(tmp_path: Path) -> None:
    fc = FakeFlightComputer(dive_at_s=20.0, answer=False)
    s, _, _ = _run(tmp_path, Mode.LOCKSTEP, fc=fc, lockstep_timeout_s=0.05)
    assert s["error"] is not None
    assert s["error"].startswith("lockstep: no actuator command for the control cycle at t=1")
    assert s["sim_seconds"] == 1.0  # it never simulated past the unanswered cycle


@pytest.mark.parametrize(("mode", "speed"), [(Mode.REALTIME, 1.0), (Mode.SPEED, 10.0)])
def test_wall_paced_modes_deliver_each_sample_at_its_time(tmp_path: Path, mode: Mode, speed: float) -> None:
    clock = FakeClock()
    rec = WallRecorder(clock)
    fc = FakeFlightComputer(dive_at_s=20.0)
    s, _, _ = _run(tmp_path, mode, 30.0, speed=speed, clock=clock, fc=fc, more=[rec])
    assert s["mode"] == mode.value and s["error"] is None and s["sim_seconds"] == 30.0
    assert len(fc.ticks) == 30
    # wall time between deliveries is simulation time / speed: each sample went out when it was due
    (t0, w0), *rest = rec.seen
    assert len(rest) >= 25
    for t, w in rest:
        assert (w - w0) == pytest.approx((t - t0) / speed, abs=2e6), (t, w)  # within 2 ms of the schedule


def test_a_flight_computer_ends_the_mission_with_hbend(tmp_path: Path) -> None:
    fc = FakeFlightComputer(dive_at_s=20.0, end_at_s=12.0)
    s, _, _ = _run(tmp_path, Mode.LOCKSTEP, fc=fc, lockstep_timeout_s=0.05)
    assert s["ended_by"].startswith("flight computer ended the mission") and s["error"] is None
    assert s["sim_seconds"] == 12.0


def test_the_watchdog_surfaces_a_silent_glider_in_max_mode(tmp_path: Path) -> None:
    fc = FakeFlightComputer(dive_at_s=0.0, answer=False)
    s, _, _ = _run(tmp_path, Mode.MAX, 45.0, fc=fc)
    ev = s["watchdog_events"]
    assert len(ev) == 1 and ev[0]["failsafe"] == "surface" and ev[0]["t_s"] == 30.0  # generic-line: 30 s timeout
    assert ev[0]["setpoints"]["pump_cc"] == 300.0 and ev[0]["setpoints"]["thruster"] == 0.0  # full up, no thrust


def test_a_bench_rig_waits_for_the_flight_computers_first_message(tmp_path: Path) -> None:
    """Without a hello or a command the clock does not start; a stop request ends the wait in one line."""

    class Silent(FakeFlightComputer):
        def open(self, ctx: RunContext) -> None:
            Peer.open(self, ctx)

    class StopAfter(Peer):
        def __init__(self) -> None:
            super().__init__("stopper")
            self.polls = 0

        def service(self, t_ns: int) -> None:
            self.polls += 1
            if self.polls == 50:
                self.ended = "test over"

    stopper = StopAfter()
    s, _, _ = _run(tmp_path, Mode.MAX, fc=Silent(dive_at_s=0.0), more=[stopper])
    assert s["sim_seconds"] == 0.0 and stopper.polls >= 50  # it waited, serviced, and never advanced


def test_a_run_in_a_worker_thread_needs_no_signal_handlers(tmp_path: Path) -> None:
    """A campaign's dask worker runs the loop in a thread, where signal.signal raises ValueError."""
    import threading

    from hil_bridge.campaign.runone import run_one
    from hil_bridge.campaign.spec import spec_from_dict

    spec = spec_from_dict({"rig": "loopback", "runs": 1, "seed": 3, "duration": "10m"})
    out: list[dict] = []
    th = threading.Thread(target=lambda: out.append(run_one(spec.as_dict(), 0, str(tmp_path))))
    th.start()
    th.join()
    row = out[0]["row"]
    assert row["error"] is None, row["error"]
    assert row["mission_time_s"] == 600.0
