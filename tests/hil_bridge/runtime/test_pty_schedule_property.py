"""Property: on any sequence of sends, clock advances and pumps, paced pty output is never ahead of
the line (10 bits a byte at the peer's baud since the first send) and never leaves a due byte unwritten."""

from __future__ import annotations

import os
import shutil
import tempfile
import termios
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bridge.transports.pty import PtyTransport

BAUD = 9600
steps = st.lists(
    st.one_of(
        st.tuples(st.just("send"), st.integers(1, 120)),
        st.tuples(st.just("wait"), st.integers(0, 80_000_000)),  # up to 80 ms of pacing-clock time
        st.tuples(st.just("pump"), st.just(0)),
    ),
    min_size=1,
    max_size=40,
)


@settings(max_examples=150, deadline=None)
@given(steps)
def test_schedule_never_ahead_and_work_conserving(ops: list[tuple[str, int]]) -> None:
    run = Path(tempfile.mkdtemp(prefix="hbprop-"))
    t = PtyTransport("ttyP", run, max_backlog=1 << 16, max_pending=1 << 16).open()
    fd = os.open(t.link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        a = termios.tcgetattr(fd)
        a[4] = a[5] = termios.B9600
        termios.tcsetattr(fd, termios.TCSANOW, a)
        now = [5_000_000_000]
        t.set_pacing(lambda: now[0])
        t.pump()
        assert t.peer_open and t.peer_baud == BAUD
        first: int | None = None
        accepted = 0
        for op, n in ops:
            if op == "send":
                if t.send(b"b" * n):
                    accepted += n
                    first = now[0] if first is None else first
            elif op == "wait":
                now[0] += n
            else:
                t.pump()
                due = t.next_due_ns()
                assert due is None or due > now[0], "a due byte was left unwritten after a pump"
            if first is not None:
                line_bytes = (now[0] - first) * BAUD // (10 * 1_000_000_000) + 1
                assert t.written_bytes <= line_bytes, "output ran ahead of the peer's baud rate"
            assert t.written_bytes + t.pending_bytes == accepted
            while True:  # the peer reads everything, so the port never fills
                try:
                    os.read(fd, 65536)
                except BlockingIOError:
                    break
    finally:
        os.close(fd)
        t.close()
        shutil.rmtree(run, ignore_errors=True)
