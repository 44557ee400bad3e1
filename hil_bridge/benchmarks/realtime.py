"""Real-time figures: the wall pacer's lateness and drift, and pty throughput, round trip and pacing.

* ``rt_lateness_p50_ms`` / ``rt_lateness_p90_ms`` (goals 0.2 and 2): how far behind each deadline
  :meth:`WallPacer.wait_until` returns, at 1 kHz with a little work per tick.
* ``rt_drift_ms`` (goal under 1): wall time elapsed minus simulation time elapsed after 60 s of
  simulation at 100 Hz (10 s with ``--quick``); the absolute schedule should keep it at the size of
  one tick's lateness, not growing with the run.
* ``rt_overruns``: ticks of those runs that found their deadline already passed (VM stalls).
* ``pty_throughput_mb_s``: unpaced pty, 1 KiB messages written and read back in-process.
* ``pty_round_trip_p50_us``: 64-byte message through the transport to a reader and back.
* ``pty_paced_rate_ratio``: bytes delivered in 1 s at 115200 baud over the 11520 the baud allows
  (1.0 = exact; the schedule never lets it exceed 1 by more than one pump's worth).
"""

from __future__ import annotations

import contextlib
import os
import select
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run"]


def _lateness(seconds: float, rate_hz: int) -> tuple[np.ndarray, int, float]:
    from hil_bridge.timing import WallPacer

    p = WallPacer(1.0)
    n = int(seconds * rate_hz)
    period = 1_000_000_000 // rate_hz
    late = np.empty(n, dtype=np.int64)
    p.start(0)
    w0 = time.perf_counter_ns()
    acc = 0.0
    for k in range(1, n + 1):
        for i in range(50):  # a little work, as a run loop would do
            acc += i * 0.5
        late[k - 1] = p.wait_until(k * period)
    drift_ns = (time.perf_counter_ns() - w0) - n * period
    return late, p.stats.overruns, drift_ns / 1e6


def _pty_figures(quick: bool) -> dict[str, Any]:
    from hil_bridge.transports.pty import PtyTransport

    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        t = PtyTransport("ttyBENCH", Path(d), max_backlog=1 << 20, max_pending=1 << 20).open()
        fd = os.open(t.link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            while not t.peer_open:
                t.pump()
            t.set_pacing(None)
            msg = bytes(1024)
            total = (16 if quick else 64) << 20
            got = 0
            t0 = time.perf_counter()
            sent = 0
            while got < total:
                if sent < total and t.send(msg):
                    sent += len(msg)
                t.pump()
                with contextlib.suppress(BlockingIOError):
                    got += len(os.read(fd, 1 << 16))
            out["pty_throughput_mb_s"] = round(total / (time.perf_counter() - t0) / 1e6, 1)

            rtts = []
            ping = b"$HBTIM,1,M*00\r\n" + bytes(49)
            for _ in range(500 if quick else 2000):
                a = time.perf_counter_ns()
                t.send(ping)
                n = 0
                while n < len(ping):
                    select.select([fd], [], [], 1.0)
                    n += len(os.read(fd, 4096))
                os.write(fd, ping)
                n = 0
                while n < len(ping):
                    data = t.recv()
                    n += len(data or b"")
                rtts.append(time.perf_counter_ns() - a)
            out["pty_round_trip_p50_us"] = round(float(np.median(rtts)) / 1e3, 1)

            import termios

            attrs = termios.tcgetattr(fd)
            attrs[4] = attrs[5] = termios.B115200
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
            t.set_pacing(time.monotonic_ns)
            t.pump()
            start = time.monotonic_ns()
            delivered = 0
            while time.monotonic_ns() - start < 1_000_000_000:
                if t.pending_bytes < 2048:
                    t.send(bytes(512))
                t.pump()
                try:
                    delivered += len(os.read(fd, 1 << 16))
                except BlockingIOError:
                    time.sleep(0.0005)
            out["pty_paced_rate_ratio"] = round(delivered / 11520, 3)
        finally:
            os.close(fd)
            t.close()
    return out


def run(quick: bool) -> dict[str, Any]:
    late, overruns_a, _ = _lateness(2.0 if quick else 10.0, 1000)
    _, overruns_b, drift_ms = _lateness(10.0 if quick else 60.0, 100)
    figures: dict[str, Any] = {
        "rt_lateness_p50_ms": round(float(np.percentile(late, 50)) / 1e6, 4),
        "rt_lateness_p90_ms": round(float(np.percentile(late, 90)) / 1e6, 4),
        "rt_lateness_p99_ms": round(float(np.percentile(late, 99)) / 1e6, 3),
        "rt_drift_ms": round(abs(drift_ms), 4),
        "rt_drift_window_s": 10.0 if quick else 60.0,
        "rt_overruns": overruns_a + overruns_b,
    }
    figures.update(_pty_figures(quick))
    return figures
