"""A real separate peer process for pty tests: it opens the port by its symlink, like flight software.

The peer reads one command per line on stdin and answers one JSON line on stdout:

* ``open BAUD``: open with pyserial at BAUD (pyserial sets raw mode and the baud rate, flushes input)
* ``rawopen BAUD``: ``os.open`` the port and set BAUD with termios, WITHOUT flushing what is queued
* ``read N``: read exactly N bytes (10 s limit), answer them as hex
* ``quiet``: wait 0.3 s, then answer how many bytes are waiting unread (proves nothing extra came)
* ``write HEX``: write bytes to the bridge
* ``close``, ``exit``
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

PEER = r'''
import fcntl, json, os, select, struct, sys, termios, time
import serial
port = sys.argv[1]
ser = None
fd = -1
def reply(**kw):
    print(json.dumps(kw), flush=True)
for line in sys.stdin:
    cmd, *args = line.split()
    if cmd == "open":
        ser = serial.Serial(port, int(args[0]), timeout=0)
        fd = ser.fileno(); reply(ok=True)
    elif cmd == "rawopen":
        fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        a = termios.tcgetattr(fd); sp = getattr(termios, "B" + args[0]); a[4] = a[5] = sp
        termios.tcsetattr(fd, termios.TCSANOW, a); reply(ok=True)
    elif cmd == "read":
        n = int(args[0]); buf = b""; end = time.monotonic() + 10
        while len(buf) < n and time.monotonic() < end:
            r, _, _ = select.select([fd], [], [], 0.05)
            if r:
                try:
                    buf += os.read(fd, n - len(buf))
                except BlockingIOError:
                    pass
        reply(data=buf.hex())
    elif cmd == "quiet":
        time.sleep(0.3)
        q = struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]
        reply(waiting=q)
    elif cmd == "write":
        os.write(fd, bytes.fromhex(args[0])); reply(ok=True)
    elif cmd == "close":
        if ser is not None:
            ser.close(); ser = None
        else:
            os.close(fd)
        fd = -1; reply(ok=True)
    elif cmd == "exit":
        reply(ok=True); break
'''


class Peer:
    """Drives the peer process; every call waits for its answer."""

    def __init__(self, port: Path, script: Path) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(script), str(port)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )

    def cmd(self, line: str) -> dict[str, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        assert answer, f"peer died on {line!r}"
        out: dict[str, Any] = json.loads(answer)
        return out

    def read(self, n: int) -> bytes:
        return bytes.fromhex(self.cmd(f"read {n}")["data"])

    def stop(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(AssertionError, BrokenPipeError, OSError):
                self.cmd("exit")
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()


@pytest.fixture
def peer_factory(tmp_path: Path) -> Iterator[Any]:
    script = tmp_path / "peer.py"
    script.write_text(PEER)
    peers: list[Peer] = []

    def make(port: Path) -> Peer:
        p = Peer(port, script)
        peers.append(p)
        return p

    yield make
    for p in peers:
        p.stop()
