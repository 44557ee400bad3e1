"""URL parsing, udp/tcp over loopback, serial over a real pty, CAN on the virtual bus and across
processes over udp_multicast kept on this machine, and the traffic tap."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.errors import ConfigError, TransportError
from hil_bridge.transports import CanFrame, Tap, Transport, open_transport, parse_transport_url, read_tap
from hil_bridge.transports.net import TcpTransport, UdpTransport
from hil_bridge.transports.pty import make_raw_pty
from hil_bridge.transports.tap import Direction


def until(cond: Callable[[], bool], what: str, pump: Callable[[], object] | None = None) -> None:
    end = time.monotonic() + 10
    while not cond():
        assert time.monotonic() < end, f"gave up waiting for {what}"
        if pump is not None:
            pump()
        time.sleep(0.002)


def pumping(*ts: Transport[Any]) -> Callable[[], None]:
    def step() -> None:
        for t in ts:
            t.pump()

    return step


def recv_one(t: Transport[Any], *others: Transport[Any]) -> Any:
    got: list[Any] = []

    def step() -> None:
        for o in (t, *others):
            o.pump()
        item = t.recv()
        if item is not None:
            got.append(item)

    until(lambda: bool(got), f"an item on {t.url}", step)
    return got[0]


@pytest.mark.parametrize(
    ("url", "fragment"),
    [
        ("GPS", "not a transport URL"),
        ("ftp://x", "unknown transport 'ftp'"),
        ("pty://GPS?baud=9600", "unknown option 'baud'"),
        ("pty://GPS?min_baud=fast", "min_baud='fast'"),
        ("pty://GPS?min_baud=1&min_baud=2", "given twice"),
        ("pty://bad/name", "is a path, but a pty is named, not placed"),
        ("udp://localhost", "expected host:port"),
        ("udp://127.0.0.1:99999", "0..65535"),
        ("tcp://127.0.0.1:x", "port must be a number"),
        ("tcp://127.0.0.1:5000?listen=maybe", "expected a flag"),
        ("can://bogus/can0", "unknown CAN interface"),
        ("can://udp_multicast/10.0.0.1", "multicast group"),
        ("can://virtual/", "expected can://virtual/CHANNEL"),
        ("serial://?baud=9600", "expected serial:///dev/tty"),
        ("serial:///dev/ttyUSB0?parity=X", "expected N, E or O"),
    ],
)
def test_bad_urls_give_one_line(tmp_path: Path, url: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        open_transport(url, run_dir=tmp_path)
    msg = str(err.value)
    assert fragment in msg and "\n" not in msg, msg


def test_good_urls_parse_with_defaults() -> None:
    p = parse_transport_url("udp://:14550?listen")
    assert p.options["listen"] is True and p.location == ":14550"
    assert parse_transport_url("can://udp_multicast/239.74.163.2").options["hop_limit"] == 0


def test_missing_serial_port_is_a_transport_error(tmp_path: Path) -> None:
    with pytest.raises(TransportError) as err:
        open_transport("serial:///dev/does-not-exist?baud=9600", run_dir=tmp_path)
    assert "cannot open" in str(err.value)


def test_udp_server_answers_the_last_sender_on_loopback(tmp_path: Path) -> None:
    server = open_transport("udp://:0?listen", run_dir=tmp_path)
    assert isinstance(server, UdpTransport)
    host, port = server.local_address()
    assert host == "127.0.0.1", "servers bind to loopback by default"
    assert not server.send(b"nobody yet")
    assert server.stats.drop_reasons["no peer yet"] == 1
    client = open_transport(f"udp://127.0.0.1:{port}", run_dir=tmp_path)
    assert client.send(b"hello")
    assert recv_one(server) == b"hello"
    assert server.send(b"back")
    assert recv_one(client) == b"back"
    assert server.stats.messages_in == 1 and client.stats.bytes_in == 4
    client.close()
    server.close()


def test_tcp_client_reconnects_and_server_broadcasts(tmp_path: Path) -> None:
    server = open_transport("tcp://:0?listen", run_dir=tmp_path)
    assert isinstance(server, TcpTransport)
    _, port = server.local_address()
    client = open_transport(f"tcp://127.0.0.1:{port}?retry_s=0.01", run_dir=tmp_path)
    assert isinstance(client, TcpTransport)
    until(lambda: client.connected == 1 and server.connected == 1, "the connection", pumping(client, server))
    assert server.send(b"$GPGGA...\r\n")
    assert recv_one(client, server) == b"$GPGGA...\r\n"
    assert client.send(b"cmd\n")
    assert recv_one(server, client) == b"cmd\n"
    client.close()
    until(lambda: server.connected == 0, "the server to see the close", server.recv)
    assert not server.send(b"lost")
    assert server.stats.drop_reasons["not connected"] == 1
    server.close()


def test_tcp_client_before_the_server_exists_drops_then_connects(tmp_path: Path) -> None:
    probe = open_transport("tcp://:0?listen", run_dir=tmp_path)
    assert isinstance(probe, TcpTransport)
    _, port = probe.local_address()
    probe.close()  # a free port nobody listens on
    client = open_transport(f"tcp://127.0.0.1:{port}?retry_s=0.01", run_dir=tmp_path)
    assert isinstance(client, TcpTransport)
    assert not client.send(b"early")
    server = open_transport(f"tcp://127.0.0.1:{port}?listen", run_dir=tmp_path)
    until(lambda: client.connected == 1, "the retry to connect", pumping(client, server))
    assert client.send(b"late")
    assert recv_one(server, client) == b"late"
    client.close()
    server.close()


def test_serial_over_a_real_pty(tmp_path: Path) -> None:
    master, slave = make_raw_pty()
    try:
        t = open_transport(f"serial://{os.ttyname(slave)}?baud=19200", run_dir=tmp_path)
        assert t.send(b"$SDDBT,1*00\r\n")
        got = b""
        end = time.monotonic() + 10
        while len(got) < 13 and time.monotonic() < end:
            got += os.read(master, 100)
        assert got == b"$SDDBT,1*00\r\n"
        os.write(master, b"poll\r")
        assert recv_one(t) == b"poll\r"
        t.close()
    finally:
        os.close(master)
        os.close(slave)


# the same test on a real SocketCAN interface where a rig has one (HIL_SOCKETCAN=vcan0), as python-can does
_SOCKETCAN = os.environ.get("HIL_SOCKETCAN")
_BUSES = ["virtual/hb-test-1"] + ([f"socketcan/{_SOCKETCAN}"] if _SOCKETCAN else [])


@pytest.mark.parametrize("bus", _BUSES)
def test_can_bus_both_ways(tmp_path: Path, bus: str) -> None:
    a = open_transport(f"can://{bus}", run_dir=tmp_path)
    b = open_transport(f"can://{bus}", run_dir=tmp_path)
    assert a.send(CanFrame(0x09F80102, b"\x01\x02\x03\x04\x05\x06\x07\x08", True))
    assert recv_one(b) == CanFrame(0x09F80102, b"\x01\x02\x03\x04\x05\x06\x07\x08", True)
    assert b.send(CanFrame(0x210, b"\xaa", False))
    assert recv_one(a) == CanFrame(0x210, b"\xaa", False)
    assert not a.send(CanFrame(0x1, b"123456789", False))
    assert a.stats.drop_reasons["frame longer than 8 bytes"] == 1
    assert a.stats.bytes_out == 8 and b.stats.bytes_in == 8
    a.close()
    b.close()


_CAN_PEER = r'''
import sys, can
bus = can.Bus(interface="udp_multicast", channel=sys.argv[1], port=int(sys.argv[2]), hop_limit=0, fd=False)
print("ready", flush=True)
msg = bus.recv(20.0)
if msg is not None:
    bus.send(can.Message(arbitration_id=msg.arbitration_id + 1, data=bytes(msg.data)[::-1],
                         is_extended_id=msg.is_extended_id))
print("done" if msg is not None else "timeout", flush=True)
bus.shutdown()
'''


def test_can_udp_multicast_across_processes_on_this_machine(tmp_path: Path) -> None:
    port = 43000 + os.getpid() % 1000  # keep parallel test runs apart
    url = f"can://udp_multicast/239.74.163.2?port={port}"
    try:
        bridge = open_transport(url, run_dir=tmp_path)
    except TransportError as exc:  # no multicast route at all on this host
        pytest.skip(f"udp_multicast unavailable here: {exc}")
    script = tmp_path / "can_peer.py"
    script.write_text(_CAN_PEER)
    proc = subprocess.Popen([sys.executable, str(script), "239.74.163.2", str(port)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        got: list[CanFrame] = []

        def step() -> None:
            # resend until the peer has answered: the peer may join the group a moment after "ready"
            bridge.send(CanFrame(0x100, b"\x01\x02\x03", False))
            for _ in range(5):
                item = bridge.recv()
                if item is not None and item.can_id == 0x101:
                    got.append(item)
                time.sleep(0.01)

        until(lambda: bool(got), "the other process's answer", step)
        assert got[0] == CanFrame(0x101, b"\x03\x02\x01", False)
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        bridge.close()


def test_tap_records_every_item_with_sim_time(tmp_path: Path) -> None:
    sim = [5_000_000_000]
    a = open_transport("can://virtual/hb-tap", run_dir=tmp_path)
    b = open_transport("can://virtual/hb-tap", run_dir=tmp_path)
    tap = Tap(a, tmp_path / "cap" / "can.tap", lambda: sim[0]).open()
    assert tap.send(CanFrame(0x55, b"\x10\x20", False))
    sim[0] += 1
    assert not tap.send(CanFrame(0x56, b"0123456789", False))  # dropped: recorded as such
    assert b.send(CanFrame(0x57, b"\x01", True))
    assert recv_one(tap) == CanFrame(0x57, b"\x01", True)
    assert tap.stats is a.stats and tap.stats.messages_out == 1
    tap.close()
    b.close()
    recs = list(read_tap(tmp_path / "cap" / "can.tap"))
    assert [(r.direction, r.payload) for r in recs] == [
        (Direction.SENT, CanFrame(0x55, b"\x10\x20", False)),
        (Direction.DROPPED, CanFrame(0x56, b"0123456789", False)),
        (Direction.RECEIVED, CanFrame(0x57, b"\x01", True)),
    ]
    assert [r.t_sim_ns for r in recs] == [5_000_000_000, 5_000_000_001, 5_000_000_001]
    assert all(r.t_wall_ns > 1_600_000_000 * 10**9 for r in recs)  # wall stamps are Unix-epoch ns


def test_tap_on_a_byte_stream(tmp_path: Path) -> None:
    server = open_transport("udp://:0?listen", run_dir=tmp_path)
    assert isinstance(server, UdpTransport)
    client = open_transport(f"udp://127.0.0.1:{server.local_address()[1]}", run_dir=tmp_path)
    tap = Tap(client, tmp_path / "udp.tap", lambda: 42).open()
    assert tap.send(b"abc")
    assert recv_one(server) == b"abc"
    tap.close()
    server.close()
    assert [(r.t_sim_ns, r.direction, r.payload) for r in read_tap(tmp_path / "udp.tap")] == [
        (42, Direction.SENT, b"abc")
    ]


_SLCAN_PEER = r'''
import sys, can
bus = can.Bus(interface="slcan", channel=sys.argv[1], bitrate=250000, sleep_after_open=0)
print("ready", flush=True)
while True:
    msg = bus.recv(20.0)
    if msg is None or msg.arbitration_id == 0x100:
        break
if msg is not None:
    bus.send(can.Message(arbitration_id=0x101, data=bytes(msg.data)[::-1], is_extended_id=msg.is_extended_id))
print("done" if msg is not None else "timeout", flush=True)
bus.shutdown()
'''


def test_can_slcan_across_processes_over_a_null_modem(tmp_path: Path) -> None:
    from hil_bridge.transports.pty import NullModem

    modem = NullModem(tmp_path, "ttyCANbridge", "ttyCANfc").open()
    bridge = open_transport("can://slcan/ttyCANbridge?settle_s=0", run_dir=tmp_path)  # relative: in run_dir
    script = tmp_path / "slcan_peer.py"
    script.write_text(_SLCAN_PEER)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / "ttyCANfc")], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        got: list[CanFrame] = []

        def step() -> None:
            bridge.send(CanFrame(0x100, b"\x0a\x0b\x0c", False))
            for _ in range(10):
                modem.pump()
                item = bridge.recv()
                if item is not None and item.can_id == 0x101:
                    got.append(item)
                time.sleep(0.005)

        until(lambda: bool(got), "the slcan peer's answer", step)
        assert got[0] == CanFrame(0x101, b"\x0c\x0b\x0a", False)
        assert modem.relayed_bytes > 0 and modem.dropped_bytes == 0
        for _ in range(20):
            modem.pump()
            time.sleep(0.01)
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        bridge.close()
        modem.close()
