"""The same contract checked over every byte transport (python-can back2back style): order, counts,
both directions, the closed state. Peers are the plain OS objects a user's software would hold."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.errors import TransportError
from hil_bridge.transports import Transport, open_transport
from hil_bridge.transports.net import TcpTransport, UdpTransport
from hil_bridge.transports.pty import PtyTransport, make_raw_pty


@dataclass
class Harness:
    bridge: Transport[Any]
    write: Callable[[bytes], object]  # the peer writes to the bridge
    read_some: Callable[[], bytes]  # the peer reads whatever has arrived (b"" if nothing)
    datagrams: bool
    cleanup: Callable[[], None]


def _nb_read(fd: int) -> bytes:
    try:
        return os.read(fd, 65536)
    except BlockingIOError:
        return b""


def _pty(tmp: Path) -> Harness:
    t = open_transport("pty://ttyC", run_dir=tmp)
    assert isinstance(t, PtyTransport)
    t.set_pacing(None)
    fd = os.open(t.link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    end = time.monotonic() + 10
    while not t.peer_open:
        assert time.monotonic() < end
        t.pump()
    return Harness(t, lambda b: os.write(fd, b), lambda: _nb_read(fd), False, lambda: os.close(fd))


def _serial(tmp: Path) -> Harness:
    m, s = make_raw_pty()
    os.set_blocking(m, False)
    t = open_transport(f"serial://{os.ttyname(s)}?baud=115200", run_dir=tmp)

    def cleanup() -> None:
        os.close(m)
        os.close(s)

    return Harness(t, lambda b: os.write(m, b), lambda: _nb_read(m), False, cleanup)


def _sock_read(sock: socket.socket) -> bytes:
    try:
        return sock.recv(65536)
    except BlockingIOError:
        return b""


def _udp(tmp: Path) -> Harness:
    t = open_transport("udp://:0?listen", run_dir=tmp)
    assert isinstance(t, UdpTransport)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.setblocking(False)
    addr = t.local_address()
    peer.sendto(b"", addr)  # the server answers whoever spoke last: introduce ourselves
    end = time.monotonic() + 10
    while t.recv() is None:
        assert time.monotonic() < end
    t.stats.messages_in = t.stats.bytes_in = 0
    return Harness(t, lambda b: peer.sendto(b, addr), lambda: _sock_read(peer), True, peer.close)


def _tcp(tmp: Path) -> Harness:
    t = open_transport("tcp://:0?listen", run_dir=tmp)
    assert isinstance(t, TcpTransport)
    peer = socket.create_connection(t.local_address(), timeout=5)
    peer.setblocking(False)
    end = time.monotonic() + 10
    while t.connected == 0:
        assert time.monotonic() < end
        t.pump()
    return Harness(t, peer.sendall, lambda: _sock_read(peer), False, peer.close)


@pytest.fixture(params=[_pty, _serial, _udp, _tcp], ids=["pty", "serial", "udp", "tcp"])
def harness(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Harness]:
    h: Harness = request.param(tmp_path)
    yield h
    h.bridge.close()
    h.cleanup()


def test_bridge_to_peer_in_order_and_counted(harness: Harness) -> None:
    msgs = [f"$MSG,{i},{'x' * (i % 37)}*00\r\n".encode() for i in range(200)]
    got: list[bytes] = []
    for m in msgs:
        # a reading peer: a pty holds only max_backlog unread bytes before it drops (tested elsewhere)
        assert harness.bridge.send(m)
        harness.bridge.pump()
        chunk = harness.read_some()
        if chunk:
            got.append(chunk)
    end = time.monotonic() + 10
    while sum(map(len, got)) < sum(map(len, msgs)):
        assert time.monotonic() < end, "not everything arrived"
        harness.bridge.pump()
        chunk = harness.read_some()
        if chunk:
            got.append(chunk)
    if harness.datagrams:
        assert got == msgs, "one datagram per message, in order on loopback"
    assert b"".join(got) == b"".join(msgs)
    st = harness.bridge.stats
    assert st.messages_out == 200 and st.bytes_out == sum(map(len, msgs)) and st.dropped_messages == 0


def test_peer_to_bridge_in_order_and_counted(harness: Harness) -> None:
    msgs = [f"$HBACT,{i},0,1.0,,,*00\r\n".encode() for i in range(100)]
    for m in msgs:
        harness.write(m)
    got = b""
    end = time.monotonic() + 10
    while len(got) < sum(map(len, msgs)):
        assert time.monotonic() < end, "not everything arrived"
        harness.bridge.pump()
        got += harness.bridge.recv() or b""
    assert got == b"".join(msgs)
    assert harness.bridge.stats.bytes_in == len(got)
    assert harness.bridge.recv() is None, "recv does not block and has nothing more"


def test_closed_transport_refuses_and_close_is_idempotent(harness: Harness) -> None:
    status = harness.bridge.status()
    for key in ("url", "address", "messages_out", "bytes_in", "dropped_messages", "warnings"):
        assert key in status
    harness.bridge.close()
    harness.bridge.close()
    assert not harness.bridge.is_open
    with pytest.raises(TransportError, match="not open"):
        harness.bridge.send(b"x")
    with pytest.raises(TransportError, match="not open"):
        harness.bridge.recv()
