"""Fault tests drive the injectors directly, on real ptys read through their symlinks (as flight software
opens them) and on python-can's virtual bus; the simulation clock is a number the test sets."""

from __future__ import annotations

import contextlib
import os
import select
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil_bridge.faults.log import FaultLog
from hil_bridge.faults.script import FaultScript, parse_fault_tables
from hil_bridge.transports import open_transport
from hil_bridge.transports.pty import PtyTransport

NS = 1_000_000_000


class SimClock:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t

    def at(self, t_s: float) -> None:
        self.t = round(t_s * NS)


def script_of(*rows: dict[str, object], repeat_s: float = 0.0) -> FaultScript:
    return FaultScript(parse_fault_tables(list(rows), "test.toml"), repeat_s, "test.toml")


class PtyPair:
    """The bridge's end (a :class:`PtyTransport`, unpaced) and a reader's descriptor on its symlink."""

    def __init__(self, run_dir: Path, name: str = "ttyX") -> None:
        t = open_transport(f"pty://{name}", run_dir=run_dir)
        assert isinstance(t, PtyTransport)
        self.transport = t
        t.set_pacing(None)
        self.link = run_dir / name
        self.fd = -1
        self.reopen()

    def reopen(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
        self.fd = os.open(self.link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        end = time.monotonic() + 10
        while not self.transport.peer_open:  # the open reaches the transport through inotify
            assert time.monotonic() < end, "the transport never saw the reader open the port"
            self.transport.pump()
            time.sleep(0.002)

    def read_exact(self, n: int) -> bytes:
        """Exactly ``n`` bytes (the 10 s limit only guards against a hang; nothing is timed)."""
        buf = b""
        end = time.monotonic() + 10
        while len(buf) < n:
            assert time.monotonic() < end, f"got {len(buf)} of {n} bytes"
            self.transport.pump()
            r, _, _ = select.select([self.fd], [], [], 0.05)
            if r:
                with contextlib.suppress(BlockingIOError):
                    buf += os.read(self.fd, n - len(buf))
        return buf

    def write(self, data: bytes) -> None:
        os.write(self.fd, data)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1
        self.transport.close()


@pytest.fixture
def pty_pair(tmp_path: Path) -> Iterator[PtyPair]:
    p = PtyPair(tmp_path)
    yield p
    p.close()


def new_log(script: FaultScript) -> FaultLog:
    return FaultLog(script, keep=True)
