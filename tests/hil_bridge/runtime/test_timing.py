"""The pacers' schedules, checked on fake clocks: deadlines, overruns, no drift, lockstep blocking/timeout."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hil_bridge.errors import ConfigError, LinkTimeoutError
from hil_bridge.timing import LockstepPacer, MaxSpeedPacer, Mode, WallPacer, make_pacer


class FakeWall:
    """A wall clock that moves 1 us per reading (so a spin loop ends) and jumps on sleep."""

    def __init__(self) -> None:
        self.now = 10_000_000_000
        self.sleeps: list[float] = []

    def clock(self) -> int:
        self.now += 1_000
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += round(s * 1e9)


def test_speed_k_deadlines_are_exact() -> None:
    w = FakeWall()
    p = WallPacer(4.0, clock=w.clock, sleep=w.sleep)
    p.start(0)
    w0 = w.now
    assert p.deadline_ns(4_000_000_000) == w0 + 1_000_000_000  # 4 s of simulation in 1 s of wall time
    late = p.wait_until(4_000_000_000)
    # slept to 200 us before the deadline, then spun in 1 us steps: at most one step late
    assert len(w.sleeps) == 1 and w.sleeps[0] == pytest.approx(1.0 - 200e-6 - 1e-6, abs=2e-6)
    assert 0 <= late <= 1_000
    assert p.stats.overruns == 0 and p.mode is Mode.SPEED


def test_realtime_schedule_does_not_drift_with_random_work() -> None:
    """10,000 blocks of 1 ms with random work before each wait: every deadline is w0 + k ms exactly."""
    w = FakeWall()
    p = WallPacer(1.0, clock=w.clock, sleep=w.sleep)
    p.start(0)
    w0 = w.now
    rng = np.random.default_rng(1)
    for k in range(1, 10_001):
        w.now += int(rng.integers(0, 900_000))  # the block's work: under the 1 ms period
        late = p.wait_until(k * 1_000_000)
        assert p.deadline_ns(k * 1_000_000) == w0 + k * 1_000_000
        assert 0 <= late <= 1_000, "returned more than one fake-clock step after the deadline"
    assert p.stats.waits == 10_000 and p.stats.overruns == 0
    # the wall clock after 10 s of simulation is 10 s after the start, to within one spin step
    assert w.now - w0 - 10_000_000_000 <= 1_000


def test_overruns_counted_and_a_long_stall_resyncs() -> None:
    w = FakeWall()
    p = WallPacer(1.0, clock=w.clock, sleep=w.sleep, resync_ns=500_000_000)
    p.start(0)
    w.now += 3_000_000  # 3 ms of work for a 1 ms block
    late = p.wait_until(1_000_000)
    assert p.stats.overruns == 1 and 2_000_000 <= late <= 2_002_000
    assert p.stats.resyncs == 0
    w.now += 2_000_000_000  # a 2 s stall (process suspended)
    p.wait_until(2_000_000)
    assert p.stats.resyncs == 1 and p.stats.overruns == 2
    # after the resync the next block is due one period after the stall, not in the past
    before = w.now
    p.wait_until(3_000_000)
    assert p.stats.overruns == 2 and w.now >= before + 1_000_000 - 2_000


def test_pacing_clock_follows_speed() -> None:
    w = FakeWall()
    p = WallPacer(10.0, clock=w.clock, sleep=w.sleep)
    p.start(5_000_000_000)
    clock = p.pacing_clock()
    assert clock is not None
    w.now += 100_000_000  # 0.1 s of wall time at 10x is 1 s of simulation
    assert clock() == pytest.approx(6_000_000_000, abs=20_000)
    assert MaxSpeedPacer().pacing_clock() is None


def test_max_speed_never_waits() -> None:
    p = MaxSpeedPacer()
    assert [p.wait_until(t) for t in (10, 10**12)] == [0, 0]
    assert p.sim_now_ns() == 10**12


def test_lockstep_blocks_until_the_command_for_the_cycle() -> None:
    w = FakeWall()
    arrivals = [0, 100_000_000, 200_000_000]  # cycle times the flight computer answers, in order
    polls: list[float] = []
    pacer: LockstepPacer

    def poll(timeout_s: float) -> None:
        polls.append(timeout_s)
        if len(polls) % 3 == 0 and arrivals:  # an answer every third poll
            pacer.command_received(arrivals.pop(0))

    pacer = LockstepPacer(100_000_000, poll, timeout_s=5.0, clock=w.clock)
    pacer.start(0)
    assert pacer.required_cycle_ns(0) is None
    assert pacer.required_cycle_ns(100_000_000) == 0  # simulating (0, 100 ms] needs cycle 0's command
    assert pacer.required_cycle_ns(100_000_001) == 100_000_000
    pacer.wait_until(100_000_000)
    assert len(polls) == 3 and pacer.acked_ns == 0
    pacer.wait_until(50_000_000 + 100_000_000)  # needs cycle 100 ms
    assert len(polls) == 6 and pacer.acked_ns == 100_000_000
    # a command already there: no polling at all
    pacer.command_received(300_000_000)
    pacer.wait_until(400_000_000)
    assert len(polls) == 6


def test_lockstep_timeout_names_the_cycle() -> None:
    w = FakeWall()

    def poll(timeout_s: float) -> None:
        w.now += round(timeout_s * 1e9)  # nothing arrives; the poll uses its whole timeout

    p = LockstepPacer(200_000_000, poll, timeout_s=2.0, clock=w.clock)
    p.start(0)
    p.command_received(0)
    p.wait_until(200_000_000)
    with pytest.raises(LinkTimeoutError) as err:
        p.wait_until(400_000_000)
    msg = str(err.value)
    assert "t=0.200 s" in msg and "within 2 s" in msg and "\n" not in msg


def test_make_pacer_and_bad_settings() -> None:
    assert make_pacer(Mode.REALTIME).mode is Mode.REALTIME
    assert make_pacer(Mode.SPEED, speed=1.0).mode is Mode.SPEED
    assert make_pacer(Mode.MAX).mode is Mode.MAX
    assert make_pacer(Mode.LOCKSTEP, period_ns=10, poll=lambda s: None).mode is Mode.LOCKSTEP
    for bad in (0.0, -2.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError):
            WallPacer(bad)
    with pytest.raises(ConfigError):
        make_pacer(Mode.LOCKSTEP, period_ns=10)
    with pytest.raises(ConfigError):
        LockstepPacer(0, lambda s: None)


def test_real_clock_never_returns_before_the_deadline() -> None:
    """On the real clock: ordering only (a wait never returns early; lateness is never negative).

    A stalled VM can make waits late, never early, so this cannot fail for timing reasons.
    """
    import time

    p = WallPacer(1.0)
    p.start(0)
    for k in range(1, 101):
        late = p.wait_until(k * 500_000)  # 2 kHz for 50 ms
        assert late >= 0
        assert time.perf_counter_ns() >= p.deadline_ns(k * 500_000)
    assert p.stats.waits == 100
    assert p.sim_now_ns() >= 100 * 500_000


def test_idle_callback_runs_through_a_long_wait() -> None:
    w = FakeWall()
    p = WallPacer(1.0, clock=w.clock, sleep=w.sleep)
    calls: list[int] = []
    p.set_idle(lambda: calls.append(w.now), every_ns=2_000_000)
    p.start(0)
    w0 = w.now
    late = p.wait_until(100_000_000)  # a 100 ms block
    # woken every 2 ms to pump: 100 ms / 2 ms = 50 calls (the last partial chunk ends 200 us early)
    assert len(calls) == 50
    assert all(b - a <= 2_000_000 + 2_000 for a, b in itertools.pairwise(calls))
    assert 0 <= late <= 1_000 and w.now - w0 >= 100_000_000


def test_lockstep_poll_can_be_replaced_and_its_errors_propagate() -> None:
    p = LockstepPacer(10, lambda s: None, timeout_s=60.0)
    p.start(0)

    def gone(timeout_s: float) -> None:
        raise ChildProcessError("flight computer exited")

    p.set_poll(gone)
    with pytest.raises(ChildProcessError):
        p.wait_until(20)
