"""pty:// with a real peer process opening the symlink: pacing, drops, close/reopen, stale bytes, baud checks.

No timing is asserted: pacing runs on a fake clock the test advances, and what is checked is how
many bytes the transport released and the peer received for a given clock reading.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil_bridge.transports import open_transport
from hil_bridge.transports.pty import PtyTransport


class FakeClock:
    def __init__(self) -> None:
        self.t = 1_000_000_000

    def __call__(self) -> int:
        return self.t


def pump_until(t: PtyTransport, cond: Callable[[], bool], what: str) -> None:
    """Pump until ``cond`` holds: the peer's open/close reaches us through inotify asynchronously."""
    end = time.monotonic() + 10
    while not cond():
        assert time.monotonic() < end, f"gave up waiting for {what}"
        t.pump()
        time.sleep(0.005)


def opened(tmp_path: Path, url: str = "pty://ttyGPS") -> PtyTransport:
    t = open_transport(url, run_dir=tmp_path)
    assert isinstance(t, PtyTransport)
    return t


def test_symlink_points_at_the_pty_and_goes_away(tmp_path: Path) -> None:
    t = opened(tmp_path)
    link = tmp_path / "ttyGPS"
    assert link.is_symlink() and str(link.resolve()) == t.device
    assert t.address == str(link)
    t.close()
    assert not link.exists()


def test_paced_at_the_peer_baud_in_bytes(tmp_path: Path, peer_factory: Any) -> None:
    t = opened(tmp_path)
    clock = FakeClock()
    t.set_pacing(clock)
    peer = peer_factory(t.link)
    peer.cmd("open 9600")
    pump_until(t, lambda: t.peer_open and t.peer_baud == 9600, "the peer to open at 9600 baud")
    msg = bytes(range(256)) * 4  # 1024 bytes
    assert t.send(msg)
    # at the send instant one byte is due (byte 0 starts at once)
    assert t.written_bytes == 1
    clock.t += 100_000_000  # 0.1 s at 9600 baud, 10 bits a byte: 96 more bytes are due, no more
    t.pump()
    assert t.written_bytes == 97
    assert t.pending_bytes == len(msg) - 97
    # the next byte is due exactly at byte 97's slot on the absolute schedule
    assert t.next_due_ns() == 1_000_000_000 - (-97 * 10 * 1_000_000_000 // 9600)  # rounded up to whole ns
    assert peer.read(97) == msg[:97]
    assert peer.cmd("quiet")["waiting"] == 0, "the peer received bytes faster than its baud rate allows"
    # a late pump catches up on the absolute schedule instead of drifting: at 1.0 s, 961 bytes in all
    clock.t = 1_000_000_000 + 1_000_000_000
    t.pump()
    assert t.written_bytes == 961
    assert peer.read(961 - 97) == msg[97:961]
    t.close()


def test_baud_change_reschedules_and_low_baud_is_reported(tmp_path: Path, peer_factory: Any) -> None:
    t = opened(tmp_path, "pty://ttyDVL?min_baud=19200")
    clock = FakeClock()
    t.set_pacing(clock)
    peer = peer_factory(t.link)
    peer.cmd("open 9600")
    pump_until(t, lambda: t.peer_baud == 9600, "the peer's baud rate")
    assert t.baud_too_low
    assert any("9600" in w and "19200" in w for w in t.warnings), t.warnings
    peer.cmd("close")
    peer.cmd("open 115200")
    pump_until(t, lambda: t.peer_baud == 115200 and t.peer_open, "the new baud rate")
    assert not t.baud_too_low
    assert t.send(b"x" * 200)
    clock.t += 10_000_000  # 10 ms at 115200: 115.2 byte times -> bytes 0..115 released
    t.pump()
    assert t.written_bytes == 116
    t.close()


def test_messages_too_big_for_the_baud_are_dropped_and_counted(tmp_path: Path, peer_factory: Any) -> None:
    t = opened(tmp_path, "pty://ttyX?max_pending=500")
    clock = FakeClock()
    t.set_pacing(clock)
    peer = peer_factory(t.link)
    peer.cmd("open 1200")
    pump_until(t, lambda: t.peer_open and t.peer_baud == 1200, "the peer")
    sent = sum(t.send(b"y" * 100) for _ in range(10))
    # the queue holds 500 bytes: 5 messages fit, the other 5 are dropped whole (1 byte released at once
    # does not make room for a sixth 100-byte message)
    assert sent == 5
    assert t.stats.dropped_messages == 5 and t.stats.drop_reasons["baud too low"] == 5
    assert any("too low" in w for w in t.warnings)
    t.close()


def test_dropped_while_closed_flushed_on_reopen_and_resumes(tmp_path: Path, peer_factory: Any) -> None:
    t = opened(tmp_path)
    t.set_pacing(None)  # max speed: no pacing, the stream is limited only by the reader
    # nobody has the port open yet: dropped and counted
    assert not t.peer_open
    assert not t.send(b"$EARLY*00\r\n")
    assert t.stats.drop_reasons["peer closed"] == 1
    peer = peer_factory(t.link)
    peer.cmd("rawopen 9600")  # plain open(): no input flush by a library
    pump_until(t, lambda: t.peer_open, "the peer to open")
    assert t.send(b"ONE\n")
    assert peer.read(4) == b"ONE\n"
    # bytes the peer never reads, then it closes
    assert t.send(b"STALE-STALE\n")
    peer.cmd("close")
    pump_until(t, lambda: not t.peer_open, "the peer to close")
    # the bridge flushed what was left unread (the kernel itself sometimes discards it at the close
    # first, so the count is at most the stale line; what matters is what the reopened peer reads)
    assert t.flushed_bytes <= len(b"STALE-STALE\n")
    assert not t.send(b"WHILE-CLOSED\n")
    assert t.stats.drop_reasons["peer closed"] == 2
    peer.cmd("rawopen 9600")
    pump_until(t, lambda: t.peer_open, "the peer to reopen")
    assert t.send(b"FRESH\n")
    # the first bytes the reopened peer sees are the fresh ones: no stale, no dropped-while-closed bytes
    assert peer.read(6) == b"FRESH\n"
    assert peer.cmd("quiet")["waiting"] == 0
    assert t.peer_opens == 2 and t.peer_closes == 1
    t.close()


def test_peer_not_reading_drops_whole_messages(tmp_path: Path, peer_factory: Any) -> None:
    t = opened(tmp_path, "pty://ttyY?max_backlog=1000")
    t.set_pacing(None)
    peer = peer_factory(t.link)
    peer.cmd("open 9600")
    pump_until(t, lambda: t.peer_open, "the peer")
    accepted = 0
    for _ in range(30):
        if t.send(b"z" * 100):
            accepted += 1
            # the kernel queues written bytes for the reader a moment later: wait for that event
            want = 100 * accepted
            pump_until(t, lambda: t.unread_bytes == want, "the bytes to reach the port")  # noqa: B023
    # 1000 bytes may wait unread: exactly 10 messages, the remaining 20 dropped as whole messages
    assert accepted == 10
    assert t.stats.drop_reasons["peer not reading"] == 20
    assert t.stats.dropped_bytes == 2000
    assert peer.read(1000) == b"z" * 1000
    t.pump()
    assert t.send(b"again\n"), "a peer that reads again gets the stream back"
    assert peer.read(6) == b"again\n"
    t.close()


def test_bytes_from_the_peer_are_received(tmp_path: Path, peer_factory: Any) -> None:
    t = opened(tmp_path)
    peer = peer_factory(t.link)
    peer.cmd("open 9600")
    peer.cmd("write " + b"$HBACT,1*00\r\n".hex())
    got = b""
    end = time.monotonic() + 10
    while len(got) < 13 and time.monotonic() < end:
        got += t.recv() or b""
        time.sleep(0.002)
    assert got == b"$HBACT,1*00\r\n"
    assert t.stats.bytes_in == 13
    t.close()


def test_stale_symlink_is_replaced(tmp_path: Path) -> None:
    (tmp_path / "ttyOLD").symlink_to("/dev/pts/does-not-exist")
    t = opened(tmp_path, "pty://ttyOLD")
    assert str((tmp_path / "ttyOLD").resolve()) == t.device
    t.close()


def test_wall_paced_output_is_never_ahead_of_the_baud(tmp_path: Path, peer_factory: Any) -> None:
    """On the real clock: bytes released never exceed what the baud rate allows since the send.

    Stalls can only make the transport fall behind its schedule, never ahead, so this bound holds
    however loaded the machine is.
    """
    t = opened(tmp_path)
    peer = peer_factory(t.link)
    peer.cmd("open 9600")
    pump_until(t, lambda: t.peer_open and t.peer_baud == 9600, "the peer")
    t.set_pacing(time.monotonic_ns)
    t0 = time.monotonic_ns()
    assert t.send(b"w" * 2000)
    for _ in range(40):
        t.pump()
        time.sleep(0.005)
    t1 = time.monotonic_ns()
    allowed = (t1 - t0) * 9600 // (10 * 1_000_000_000) + 1
    assert 0 < t.written_bytes <= allowed
    assert peer.read(t.written_bytes) == b"w" * t.written_bytes
    t.close()


def test_one_peer_reopening_costs_the_other_ports_nothing(tmp_path: Path, peer_factory: Any) -> None:
    gps = opened(tmp_path, "pty://ttyGPS")
    dvl = opened(tmp_path, "pty://ttyDVL")
    for t in (gps, dvl):
        t.set_pacing(None)
    gps_peer, dvl_peer = peer_factory(gps.link), peer_factory(dvl.link)
    gps_peer.cmd("open 4800")
    dvl_peer.cmd("open 115200")
    pump_until(gps, lambda: gps.peer_open, "the GPS peer")
    pump_until(dvl, lambda: dvl.peer_open, "the DVL peer")
    dvl_sent = b""
    for k in range(30):
        if k == 10:
            gps_peer.cmd("close")
            pump_until(gps, lambda: not gps.peer_open, "the GPS peer to close")
        if k == 20:
            gps_peer.cmd("open 4800")
            pump_until(gps, lambda: gps.peer_open, "the GPS peer to reopen")
        line = f"$PD0,{k:03d}\r\n".encode()
        assert dvl.send(line)
        dvl_sent += line
        ok = gps.send(f"$GPGGA,{k:03d}\r\n".encode())
        assert ok == (k < 10 or k >= 20), f"GPS message {k}: accepted {ok}"
        if k < 10:
            assert gps_peer.read(12) == f"$GPGGA,{k:03d}\r\n".encode()
    # every DVL byte arrived, in order, none dropped, while the GPS peer was away
    assert dvl_peer.read(len(dvl_sent)) == dvl_sent
    assert dvl.stats.dropped_messages == 0
    # the GPS stream resumed at message 20 with nothing stale before it
    assert gps_peer.read(120) == b"".join(f"$GPGGA,{k:03d}\r\n".encode() for k in range(20, 30))
    assert gps_peer.cmd("quiet")["waiting"] == 0
    assert gps.stats.drop_reasons["peer closed"] == 10
    gps.close()
    dvl.close()


def test_a_file_in_the_way_is_an_error_without_leaks(tmp_path: Path) -> None:
    import os

    import pytest

    from hil_bridge.errors import TransportError

    (tmp_path / "ttyBUSY").write_text("not a port")
    before = len(os.listdir("/proc/self/fd"))
    with pytest.raises(TransportError, match="exists and is not a symlink"):
        open_transport("pty://ttyBUSY", run_dir=tmp_path)
    assert len(os.listdir("/proc/self/fd")) == before
    assert (tmp_path / "ttyBUSY").read_text() == "not a port"


def test_a_peer_that_sets_its_speed_with_termios2_bother_is_read_at_that_speed(tmp_path: Path) -> None:
    """ArduPilot SITL sets every serial speed with TCSETS2 + BOTHER (AP_HAL_SITL/UART_utils.cpp): the
    classic speed field then reads BOTHER, which was taken for a hang-up (baud 0) and every GPS byte of a
    real ArduSub run was dropped. The peer here does exactly what SITL does, on the port's symlink."""
    import fcntl
    import os
    import struct
    import termios

    t = opened(tmp_path)
    clock = FakeClock()
    t.set_pacing(clock)
    fd = os.open(t.link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        t2 = struct.Struct("4IB19sII")  # struct termios2 (asm-generic/termbits.h)
        for rate in (9600, 250000):  # 250000: a rate with no B constant at all
            f = list(t2.unpack(fcntl.ioctl(fd, 0x802C542A, bytes(t2.size))))  # TCGETS2
            f[2] = (f[2] & ~termios.CBAUD) | 0o010000  # BOTHER
            f[-2] = f[-1] = rate
            fcntl.ioctl(fd, 0x402C542B, t2.pack(*f))  # TCSETS2
            assert termios.tcgetattr(fd)[5] == 0o010000
            pump_until(t, lambda r=rate: t.peer_open and t.peer_baud == r, f"the peer's {rate} baud")
        assert t.send(b"$GNGGA,*00\r\n")
        clock.t += 10**9
        t.pump()
        assert os.read(fd, 100) == b"$GNGGA,*00\r\n"
    finally:
        os.close(fd)
        t.close()
