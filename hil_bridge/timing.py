"""Time modes: how the one simulation clock (integer ns) is tied to the wall clock, or to the flight computer.

The run loop owns simulation time and advances it in blocks. Before simulating up to ``t_sim_ns``
it calls ``pacer.wait_until(t_sim_ns)``; the pacer decides when that may happen:

* :class:`WallPacer` (modes ``realtime`` and ``speed``): simulation time ``t`` is due at wall time
  ``w0 + (t - t0) / speed`` on an absolute schedule anchored once at :meth:`Pacer.start`, so
  rounding and late wake-ups never accumulate into drift. It sleeps until about ``spin_ns``
  (200 us) before the deadline, then spins on ``perf_counter_ns`` (sleep alone is ~140 us late at
  the median, see ``shared/specs/interfaces.md``). A wait that finds its deadline already passed is
  an overrun (counted); one more than ``resync_ns`` late re-anchors the schedule (counted in
  ``resyncs``: the one deliberate drift, after a stall such as a suspended process).
  :meth:`WallPacer.set_idle` has it pump the paced transports every few ms while it waits.
* :class:`MaxSpeedPacer` (``max``): never waits.
* :class:`LockstepPacer` (``lockstep``): never waits for the wall clock; it does not let the
  simulation pass a control-cycle boundary until the flight computer's command for that cycle
  has arrived (the run loop reports arrivals with :meth:`LockstepPacer.command_received`), waiting
  through a ``poll(timeout_s)`` callback that services the links, and raises
  :class:`~hil_bridge.errors.LinkTimeoutError` with a clear message after ``timeout_s``.

:meth:`Pacer.pacing_clock` is what paced transports (``pty://``) use: the running estimate of
simulation time in the wall-locked modes (so byte pacing scales with the speed), ``None`` where
pacing is off (max speed, lockstep).

How a run loop puts the pieces together (blocks of ``block_ns``, control cycles of ``period_ns``)::

    ports = {name: open_transport(url, run_dir=run) for name, url in rig_ports.items()}
    link = make_actuator_link(open_transport(fc_url, run_dir=run), profile, mode)
    pacer = attach_lockstep(link) if mode is Mode.LOCKSTEP else make_pacer(mode, speed=k)
    for p in ports.values():                      # PtyTransport: pace on simulation time
        if isinstance(p, PtyTransport):
            p.set_pacing(pacer.pacing_clock())
    if isinstance(pacer, WallPacer):
        pacer.set_idle(lambda: [p.pump() for p in ports.values()])
    pacer.start(0)
    while t < t_end:
        if t % period_ns == 0:
            link.send_tick(t)
        pacer.wait_until(t + block_ns)             # lockstep: until the command for t arrived
        link.service(t)
        link.check_watchdog(t)
        vehicle.set_setpoints(link.setpoints)
        vehicle.advance(...); t += block_ns
        for name, p in ports.items():
            p.pump(); p.send(encoded bytes of the samples due in the block)
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import asdict, dataclass
from enum import StrEnum
from fractions import Fraction

from hil_bridge.errors import ConfigError, LinkTimeoutError

__all__ = ["LockstepPacer", "MaxSpeedPacer", "Mode", "Pacer", "PacerStats", "WallPacer", "make_pacer"]

NS_PER_S = 1_000_000_000


class Mode(StrEnum):
    """The run's time mode (the ``mode`` field of the run summary)."""

    REALTIME = "realtime"
    SPEED = "speed"
    MAX = "max"
    LOCKSTEP = "lockstep"


@dataclass
class PacerStats:
    """What the pacer saw. Lateness is wall ns behind the deadline when ``wait_until`` returned."""

    waits: int = 0
    overruns: int = 0  # deadline already passed when wait_until was called
    resyncs: int = 0  # schedule re-anchored after falling more than resync_ns behind
    lateness_max_ns: int = 0
    lateness_sum_ns: int = 0
    blocked_ns: int = 0  # lockstep: wall time spent waiting for the flight computer

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class Pacer(ABC):
    """Ties simulation time to something outside: the wall clock, nothing, or the flight computer."""

    mode: Mode

    def __init__(self) -> None:
        self.stats = PacerStats()
        self.t_sim_ns = 0  # the latest simulation time wait_until let through
        self.started = False

    def start(self, t_sim_ns: int = 0) -> None:
        """Anchor the schedule: simulation time ``t_sim_ns`` is now."""
        self.t_sim_ns = t_sim_ns
        self.started = True

    @abstractmethod
    def wait_until(self, t_sim_ns: int) -> int:
        """Return when the simulation may reach ``t_sim_ns``; the lateness in wall ns (0 if not wall-locked)."""

    def sim_now_ns(self) -> int:
        """The simulation time it is now (wall-locked modes interpolate; others: the last reached time)."""
        return self.t_sim_ns

    def pacing_clock(self) -> Callable[[], int] | None:
        """The clock paced transports should use (``None``: pacing off)."""
        return None

    def summary(self) -> dict[str, object]:
        """The pacer's part of the run summary."""
        return {"mode": str(self.mode), **self.stats.as_dict()}


class WallPacer(Pacer):
    """Realtime (``speed=1``) or ``speed``-times-realtime on an absolute wall-clock schedule.

    ``clock`` (ns, monotonic) and ``sleep`` (seconds) are injectable so that tests can check the
    schedule on a fake clock instead of timing anything.
    """

    def __init__(
        self,
        speed: float = 1.0,
        *,
        mode: Mode | None = None,
        spin_ns: int = 200_000,
        resync_ns: int = NS_PER_S,
        clock: Callable[[], int] = time.perf_counter_ns,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        super().__init__()
        if not (math.isfinite(speed) and speed > 0):
            raise ConfigError(f"speed must be a positive finite factor, got {speed!r}")
        self.mode = mode or (Mode.REALTIME if speed == 1.0 else Mode.SPEED)
        self.speed = speed
        # a rational speed keeps the schedule exact in integer ns
        self._ratio = Fraction(speed).limit_denominator(1_000_000)
        self.spin_ns = spin_ns
        self.resync_ns = resync_ns
        self._clock = clock
        self._sleep = sleep
        self._w0 = 0
        self._t0 = 0
        self._idle: Callable[[], None] | None = None
        self._idle_every_ns = 0

    def set_idle(self, idle: Callable[[], None] | None, every_ns: int = 2_000_000) -> None:
        """Call ``idle()`` (e.g. pump the paced transports) at least every ``every_ns`` while waiting.

        Blocks may be long (100 ms) while a 9600-baud port wants a byte every ~1 ms; with this the
        run loop keeps paced output flowing during the wait. ``idle`` must be short.
        """
        self._idle = idle
        self._idle_every_ns = every_ns

    def start(self, t_sim_ns: int = 0) -> None:
        super().start(t_sim_ns)
        self._t0 = t_sim_ns
        self._w0 = self._clock()

    def deadline_ns(self, t_sim_ns: int) -> int:
        """The wall-clock time (``clock`` domain) at which ``t_sim_ns`` is due."""
        return self._w0 + (t_sim_ns - self._t0) * self._ratio.denominator // self._ratio.numerator

    def sim_now_ns(self) -> int:
        if not self.started:
            return self.t_sim_ns
        return self._t0 + (self._clock() - self._w0) * self._ratio.numerator // self._ratio.denominator

    def pacing_clock(self) -> Callable[[], int] | None:
        return self.sim_now_ns

    def wait_until(self, t_sim_ns: int) -> int:
        if not self.started:
            self.start(self.t_sim_ns)
        st = self.stats
        st.waits += 1
        deadline = self.deadline_ns(t_sim_ns)
        now = self._clock()
        if now >= deadline:
            st.overruns += 1
            late = now - deadline
            if late > self.resync_ns:
                # a stall far beyond any block: carry on from here rather than race to catch up
                st.resyncs += 1
                self._t0, self._w0 = t_sim_ns, now
        else:
            idle = self._idle
            while True:
                remaining = deadline - now
                if remaining <= self.spin_ns:
                    break
                if idle is None:
                    self._sleep((remaining - self.spin_ns) / NS_PER_S)
                    break
                idle()
                chunk = min(remaining - self.spin_ns, self._idle_every_ns)
                self._sleep(chunk / NS_PER_S)
                now = self._clock()
            now = self._clock()
            while now < deadline:
                now = self._clock()
            late = now - deadline
        st.lateness_sum_ns += late
        st.lateness_max_ns = max(st.lateness_max_ns, late)
        self.t_sim_ns = t_sim_ns
        return late


class MaxSpeedPacer(Pacer):
    """As fast as the computer allows: never waits."""

    mode = Mode.MAX

    def wait_until(self, t_sim_ns: int) -> int:
        self.stats.waits += 1
        self.t_sim_ns = t_sim_ns
        return 0


class LockstepPacer(Pacer):
    """The simulation waits at each control-cycle boundary for the flight computer's command for it.

    Control cycles are at ``t0 + k * period_ns`` (k = 0, 1, ...). Simulating past boundary ``c``
    (to any ``t > c``) needs a command for cycle ``c``: the run loop sends the instrument data up
    to ``c``, then calls ``wait_until(t)``; meanwhile ``poll(timeout_s)`` (the run loop's link
    service) must read the actuator link and call :meth:`command_received` with the cycle time the
    command names. Commands naming a later cycle also satisfy earlier ones.
    """

    mode = Mode.LOCKSTEP

    def __init__(
        self,
        period_ns: int,
        poll: Callable[[float], None],
        *,
        timeout_s: float = 10.0,
        clock: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        super().__init__()
        if period_ns <= 0:
            raise ConfigError(f"lockstep control period must be positive, got {period_ns} ns")
        if not timeout_s > 0:
            raise ConfigError(f"lockstep timeout must be positive, got {timeout_s!r} s")
        self.period_ns = period_ns
        self.timeout_s = timeout_s
        self._poll = poll
        self._clock = clock
        self._t0 = 0
        self.acked_ns: int | None = None  # latest cycle time a command arrived for

    def start(self, t_sim_ns: int = 0) -> None:
        super().start(t_sim_ns)
        self._t0 = t_sim_ns

    def set_poll(self, poll: Callable[[float], None]) -> None:
        """Replace the poll callback (e.g. to also check that the flight-computer process is alive;
        an exception it raises propagates out of :meth:`wait_until`)."""
        self._poll = poll

    def command_received(self, t_cycle_ns: int) -> None:
        """The flight computer's command for the cycle at ``t_cycle_ns`` arrived."""
        if self.acked_ns is None or t_cycle_ns > self.acked_ns:
            self.acked_ns = t_cycle_ns

    def required_cycle_ns(self, t_sim_ns: int) -> int | None:
        """The last boundary strictly before ``t_sim_ns`` (whose command is needed), or ``None``."""
        if t_sim_ns <= self._t0:
            return None
        k = (t_sim_ns - 1 - self._t0) // self.period_ns
        return self._t0 + k * self.period_ns

    def wait_until(self, t_sim_ns: int) -> int:
        if not self.started:
            self.start(self.t_sim_ns)
        self.stats.waits += 1
        need = self.required_cycle_ns(t_sim_ns)
        if need is not None and (self.acked_ns is None or self.acked_ns < need):
            begin = self._clock()
            give_up = begin + int(self.timeout_s * NS_PER_S)
            while self.acked_ns is None or self.acked_ns < need:
                now = self._clock()
                if now >= give_up:
                    self.stats.blocked_ns += now - begin
                    raise LinkTimeoutError(
                        f"lockstep: no actuator command for the control cycle at t={need / NS_PER_S:.3f} s "
                        f"within {self.timeout_s:g} s (is the flight computer running, and in lockstep mode?)"
                    )
                self._poll(min(0.05, (give_up - now) / NS_PER_S))
            self.stats.blocked_ns += self._clock() - begin
        self.t_sim_ns = t_sim_ns
        return 0


def make_pacer(
    mode: Mode,
    *,
    speed: float = 1.0,
    period_ns: int = 0,
    poll: Callable[[float], None] | None = None,
    timeout_s: float = 10.0,
) -> Pacer:
    """The pacer for a mode (``speed`` for SPEED; ``period_ns`` and ``poll`` for LOCKSTEP)."""
    if mode is Mode.REALTIME:
        return WallPacer(1.0)
    if mode is Mode.SPEED:
        return WallPacer(speed, mode=Mode.SPEED)
    if mode is Mode.MAX:
        return MaxSpeedPacer()
    if poll is None:
        raise ConfigError("lockstep needs the run loop's link poll callback")
    return LockstepPacer(period_ns, poll, timeout_s=timeout_s)
