"""TcpTransport as a server: send() no longer accept()s on every call (one system call less per message of
a lockstep link), yet a client that connects later still gets the stream from send() alone."""

from __future__ import annotations

import contextlib
import socket
import time
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.transports import net, open_transport
from hil_bridge.transports.net import TcpTransport


class _CountingServer:
    """The real listening socket, counting accept() calls (everything else passes through)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock, self.accepts = sock, 0

    def accept(self) -> tuple[socket.socket, Any]:
        self.accepts += 1
        return self.sock.accept()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.sock, name)


def _server(tmp_path: Path) -> tuple[TcpTransport, int]:
    t = open_transport("tcp://127.0.0.1:0?listen", run_dir=tmp_path)
    assert isinstance(t, TcpTransport)
    return t, t.local_address()[1]


def _read_until(sock: socket.socket, n: int, server: TcpTransport, msg: bytes) -> bytes:
    got = b""
    deadline = time.monotonic() + 10
    sock.settimeout(0.05)
    while len(got) < n and time.monotonic() < deadline:
        server.send(msg)  # send() only: no pump()
        with contextlib.suppress(TimeoutError):
            got += sock.recv(65536)
    return got


def test_send_accepts_at_most_once_per_interval(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    server, port = _server(tmp_path)
    counting = _CountingServer(server._server)  # type: ignore[arg-type]
    server._server = counting  # type: ignore[assignment]
    client = socket.create_connection(("127.0.0.1", port))
    try:
        assert _read_until(client, 5, server, b"hello")[:5] == b"hello"
        now = time.monotonic_ns()
        monkeypatch.setattr(net.time, "monotonic_ns", lambda: now)  # the wall clock stands still
        before = counting.accepts
        for _ in range(500):
            assert server.send(b"x" * 40)
        assert counting.accepts - before <= 1  # not one per send
        monkeypatch.setattr(net.time, "monotonic_ns", lambda: now + net.ACCEPT_EVERY_NS + 1)
        server.send(b"y")
        assert counting.accepts - before >= 1  # the interval passed: send() looks for new clients again
    finally:
        client.close()
        server.close()


def test_a_client_that_connects_later_gets_the_stream_from_send_alone(tmp_path: Path) -> None:
    server, port = _server(tmp_path)
    first = socket.create_connection(("127.0.0.1", port))
    try:
        assert _read_until(first, 3, server, b"abc")[:3] == b"abc"
        second = socket.create_connection(("127.0.0.1", port))
        try:
            got = _read_until(second, 3, server, b"def")
            assert b"def" in got and server.connected == 2
        finally:
            second.close()
    finally:
        first.close()
        server.close()
