"""Byte- and link-level faults on real ptys (and python-can's virtual bus): each fault damages exactly the
messages sent while it is scripted, and nothing else; one seed, one injection."""

from __future__ import annotations

import functools
import operator
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil_bridge.faults.sample import fault_rng
from hil_bridge.faults.wire import WIRE_FAULTS, uart_misread
from hil_bridge.transports import open_transport
from hil_bridge.transports.base import Transport
from hil_bridge.transports.can_bus import CanFrame

from .conftest import NS, PtyPair, SimClock, new_log, script_of

AT, FOR = 10, 5  # every test's fault: from 10 s for 5 s
N = 30  # messages, one a second from t = 0


def line(i: int) -> bytes:
    body = f"GPTST,{i:03d},ABCDEFGHIJKLMNOP".encode()
    ck = functools.reduce(operator.xor, body, 0)
    return b"$" + body + f"*{ck:02X}\r\n".encode()


def wrap(t: Transport[Any], fault: str, clock: SimClock, seed: int = 7, **params: Any) -> tuple[Any, Any]:
    script = script_of({"at": AT, "for": FOR, "on": "x", "fault": fault, **params})
    log = new_log(script)
    spec = script.faults[0]
    w = WIRE_FAULTS[fault](t, spec, script, log, clock=clock, rng=fault_rng(seed, spec))
    return w, log


def in_window(i: int) -> bool:
    return AT <= i < AT + FOR


def send_all(w: Any, clock: SimClock) -> list[bytes]:
    sent = []
    for i in range(N):
        clock.at(i)
        w.send(line(i))
        w.pump()
        sent.append(line(i))
    return sent


def lines_of(data: bytes) -> list[bytes]:
    return [p + b"\n" for p in data.split(b"\n") if p]


def assert_events_in_window(log: Any) -> None:
    """Every injection inside [AT, AT + FOR); a port's reopening (``end``) at AT + FOR."""
    assert log.events, "nothing was injected"
    for e in log.events:
        if e.event == "end":
            assert e.t_ns == (AT + FOR) * NS
        else:
            assert AT * NS <= e.t_ns < (AT + FOR) * NS, e


def test_bit_flips_only_inside_the_window(pty_pair: PtyPair) -> None:
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "bit_flips", clock, rate=0.01)
    send_all(w, clock)
    got = lines_of(pty_pair.read_exact(pty_pair.transport.stats.bytes_out))
    # bit flips keep the length but may flip a newline away: compare message by message on the raw stream
    raw = b"".join(got)
    assert len(raw) == N * len(line(0))
    k = len(line(0))
    damaged = {i for i in range(N) if raw[i * k:(i + 1) * k] != line(i)}
    assert damaged and all(in_window(i) for i in damaged)
    assert_events_in_window(log)
    # the events name exactly the bits that differ
    flipped = sum(bin(a ^ b).count("1") for a, b in zip(raw, b"".join(line(i) for i in range(N)), strict=True))
    assert flipped == sum(len(e.detail.split()) - 1 for e in log.events)


def test_truncate_cuts_the_messages_in_the_window(pty_pair: PtyPair) -> None:
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "truncate", clock)
    send_all(w, clock)
    data = pty_pair.read_exact(pty_pair.transport.stats.bytes_out)
    for i in range(N):
        assert (line(i) in data) == (not in_window(i)), i
    assert len(log.events) == FOR
    assert log.bytes_removed["x"] == N * len(line(0)) - len(data)
    assert_events_in_window(log)


def test_split_delivers_every_byte_in_order_the_tail_later(pty_pair: PtyPair) -> None:
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "split", clock, gap_s=0.5)
    writes: list[tuple[int, bytes]] = []
    inner_send = pty_pair.transport.send

    def spy(item: bytes) -> bool:
        writes.append((clock.t, bytes(item)))
        return inner_send(item)

    pty_pair.transport.send = spy  # type: ignore[method-assign]
    for i in range(N):
        clock.at(i)
        w.send(line(i))
        clock.at(i + 0.6)
        w.pump()
    data = pty_pair.read_exact(N * len(line(0)))
    assert data == b"".join(line(i) for i in range(N))  # nothing lost, nothing reordered
    split_writes = [(t, d) for t, d in writes if not d.startswith(b"$")]
    assert len(split_writes) == FOR
    assert all(in_window(round(t / NS - 0.6)) for t, _ in split_writes)
    assert_events_in_window(log)


def test_garbage_between_messages_only_in_the_window(pty_pair: PtyPair) -> None:
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "garbage", clock, max_bytes=8)
    send_all(w, clock)
    data = pty_pair.read_exact(pty_pair.transport.stats.bytes_out)
    assert len(data) == N * len(line(0)) + log.bytes_added["x"]
    pos = 0
    for i in range(N):
        j = data.index(line(i), pos)
        assert (j > pos) == in_window(i), i  # bytes before message i exactly when it was in the window
        if j > pos:
            junk = next(e for e in log.events if round(e.t_ns / NS) == i).detail.split()[-1]
            assert data[pos:j].hex() == junk
        pos = j + len(line(i))
    assert_events_in_window(log)


def test_wrong_baud_is_what_a_uart_at_that_speed_reads(pty_pair: PtyPair) -> None:
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "wrong_baud", clock, reader_baud=4800, line_baud=9600)
    send_all(w, clock)
    data = pty_pair.read_exact(pty_pair.transport.stats.bytes_out)
    for i in range(N):
        assert (line(i) in data) == (not in_window(i))
    assert uart_misread(line(12), 9600, 4800) in data
    assert_events_in_window(log)


def test_uart_misread_at_the_right_speed_is_the_identity() -> None:
    data = bytes(range(256))
    assert uart_misread(data, 9600, 9600) == data
    assert uart_misread(data, 9600, 9650) == data  # 0.5 % off: a UART still frames it
    seen = uart_misread(b"$GPGGA,123\r\n", 9600, 4800)  # half speed: half as many bytes, none of them right
    assert 0 < len(seen) <= 7 and b"$GPGGA" not in seen
    fast = uart_misread(b"$GPGGA,123\r\n", 4800, 9600)  # a faster reader frames each bit twice
    assert len(fast) > 12


def test_port_cycle_really_closes_and_reopens_the_pty(pty_pair: PtyPair) -> None:
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "port_cycle", clock)
    first_device = pty_pair.transport.device
    for i in range(N):
        clock.at(i)
        w.send(line(i))
        w.pump()
        if i == AT:  # the reader sees the hang-up: reading its old descriptor fails or ends
            with pytest.raises(OSError):
                for _ in range(100):
                    if os.read(pty_pair.fd, 4096) == b"":
                        raise OSError("end of file")
                    time.sleep(0.01)
        if i == AT + FOR:  # reopened: a new pty behind the same symlink; the reader opens it again
            assert pty_pair.transport.device != first_device
            pty_pair.reopen()
            clock.at(i + 0.5)
            w.send(line(i) + b"again\r\n")
    # line 15 went out as the port reopened, before the reader had opened it again: the new pty either
    # kept it for the reader or dropped it (whether the transport had noticed the reader yet)
    tail = line(AT + FOR) + b"again\r\n" + b"".join(line(i) for i in range(AT + FOR + 1, N))
    data = pty_pair.read_exact(len(tail))
    if data != tail:
        data += pty_pair.read_exact(len(line(0)))
        assert data == line(AT + FOR) + tail
    assert [e.event for e in log.events if e.event != "inject"] == ["start", "end"]
    assert sum(1 for e in log.events if e.event == "inject") == FOR  # the messages not sent while closed
    assert pty_pair.transport.stats.drop_reasons["fault: port closed"] == FOR
    assert_events_in_window(log)


def test_link_faults_on_commands_and_acks(pty_pair: PtyPair) -> None:
    """The flight computer's $HBACT lines (read by the bridge) and the bridge's $HBACK lines (read by it)."""
    clock = SimClock()
    w, log = wrap(pty_pair.transport, "link_duplicate", clock, direction="both")
    got_cmds: list[bytes] = []
    for i in range(N):
        clock.at(i)
        pty_pair.write(f"$HBACT,{i},{i * 1000},0,0,0,0*00\r\n".encode())
        buf = b""
        end = time.monotonic() + 10
        while buf.count(b"\n") < (2 if in_window(i) else 1):
            assert time.monotonic() < end
            chunk = w.recv()
            if chunk:
                buf += chunk
        got_cmds.extend(lines_of(buf))
        w.send(f"$HBACK,{i},A*00\r\n".encode() + b"$HBTIM,1,M*00\r\n")
    assert len(got_cmds) == N + FOR
    seqs = [int(c.split(b",")[1]) for c in got_cmds]
    assert seqs == sorted(seqs) and all(seqs.count(i) == (2 if in_window(i) else 1) for i in range(N))
    acks = lines_of(pty_pair.read_exact(pty_pair.transport.stats.bytes_out))
    ack_seqs = [int(a.split(b",")[1]) for a in acks if a.startswith(b"$HBACK")]
    assert all(ack_seqs.count(i) == (2 if in_window(i) else 1) for i in range(N))
    assert sum(a.startswith(b"$HBTIM") for a in acks) == N  # other sentences are not link commands or acks
    assert_events_in_window(log)


@pytest.mark.parametrize("fault", ["link_drop", "link_delay"])
def test_link_drop_and_delay_of_commands(fault: str, pty_pair: PtyPair) -> None:
    clock = SimClock()
    extra = {"delay_s": FOR + 1} if fault == "link_delay" else {}
    w, log = wrap(pty_pair.transport, fault, clock, direction="commands", **extra)
    arrived: dict[int, float] = {}
    for i in range(N):
        clock.at(i)
        pty_pair.write(f"$HBACT,{i},{i * 1000},0,0,0,0*00\r\n".encode())
        end = time.monotonic() + 0.5 if in_window(i) else time.monotonic() + 10
        while i not in arrived and time.monotonic() < end:
            chunk = w.recv()
            for c in lines_of(chunk or b""):
                arrived[int(c.split(b",")[1])] = clock.t / NS
    clock.at(N + 10)
    for _ in range(5):
        for c in lines_of(w.recv() or b""):
            arrived[int(c.split(b",")[1])] = clock.t / NS
    for i in range(N):
        if not in_window(i):
            assert arrived[i] == i
        elif fault == "link_drop":
            assert i not in arrived
        else:
            assert arrived[i] >= i + FOR + 1
    assert_events_in_window(log)


def test_can_bus_off_and_error_frames_on_a_virtual_bus(tmp_path: Path) -> None:
    import can

    clock = SimClock()
    bus = open_transport("can://virtual/faults_test", run_dir=tmp_path)
    reader = can.Bus(interface="virtual", channel="faults_test", receive_own_messages=False)
    try:
        w, log = wrap(bus, "can_bus_off", clock)
        script2 = script_of({"at": 2.0, "for": 3.0, "on": "x", "fault": "can_error_frames"})
        log2 = new_log(script2)
        w2 = WIRE_FAULTS["can_error_frames"](w, script2.faults[0], script2, log2, clock=clock,
                                             rng=fault_rng(1, script2.faults[0]))
        for i in range(N):
            clock.at(i)
            w2.send(CanFrame(0x09F80100 + i, bytes([i] * 8)))
        got = []
        while (m := reader.recv(timeout=0.5)) is not None:
            got.append(m)
        data_ids = [m.arbitration_id - 0x09F80100 for m in got if not m.is_error_frame]
        assert data_ids == [i for i in range(N) if not in_window(i)]
        errors_before = [i for i, m in enumerate(got) if m.is_error_frame]
        assert len(errors_before) == 3  # one before each data frame at 2, 3, 4 s
        assert [got[k + 1].arbitration_id - 0x09F80100 for k in errors_before] == [2, 3, 4]
        assert bus.stats.drop_reasons["fault: CAN bus-off"] == FOR
        assert_events_in_window(log)
    finally:
        reader.shutdown()
        bus.close()


def _run_flips(tmp_path: Path, seed: int) -> tuple[bytes, list[str]]:
    p = PtyPair(tmp_path, f"ttyS{seed}{len(list(tmp_path.iterdir()))}")
    try:
        clock = SimClock()
        w, log = wrap(p.transport, "bit_flips", clock, seed=seed, rate=0.02)
        send_all(w, clock)
        return p.read_exact(p.transport.stats.bytes_out), [e.detail for e in log.events]
    finally:
        p.close()


def test_one_seed_one_injection(tmp_path: Path) -> None:
    a = _run_flips(tmp_path, 3)
    b = _run_flips(tmp_path, 3)
    c = _run_flips(tmp_path, 4)
    assert a == b
    assert a != c


def test_rng_is_per_fault_and_seed() -> None:
    s = script_of({"at": 0, "for": 1, "on": "x", "fault": "dropout"},
                  {"at": 0, "for": 1, "on": "y", "fault": "dropout"})
    r = [fault_rng(1, f).random(4) for f in s.faults]
    assert not np.array_equal(r[0], r[1])
    assert np.array_equal(fault_rng(1, s.faults[0]).random(4), r[0])


@pytest.mark.parametrize("fault", ["truncate", "garbage", "bit_flips"])
def test_a_capture_tap_on_the_wire_side_records_each_fault_exactly_in_its_window(
        fault: str, pty_pair: PtyPair, tmp_path: Path) -> None:
    """With the capture's hook added before the fault peer's (the tap closest to the wire), the .tap file
    holds the damaged bytes, stamped with their simulation time, inside the window and nowhere else."""
    from hil_bridge.transports.tap import Direction, Tap, read_tap

    clock = SimClock()
    tap = Tap(pty_pair.transport, tmp_path / "x.tap", clock).open()
    w, log = wrap(tap, fault, clock, **({"rate": 0.01} if fault == "bit_flips" else {}))
    send_all(w, clock)
    pty_pair.read_exact(pty_pair.transport.stats.bytes_out)
    tap.close()
    records = [r for r in read_tap(tmp_path / "x.tap") if r.direction == Direction.SENT]
    odd = [r for r in records if r.payload not in {line(i) for i in range(N)}]
    assert odd and all(AT * NS <= r.t_sim_ns < (AT + FOR) * NS for r in odd)
    clean = {round(r.t_sim_ns / NS) for r in records if r.payload == line(round(r.t_sim_ns / NS))}
    assert clean >= {i for i in range(N) if not in_window(i)}
    assert {round(e.t_ns / NS) for e in log.events} == {round(r.t_sim_ns / NS) for r in odd}


@pytest.mark.parametrize(("profile", "fault", "params"), [
    ("ublox-m8n", "bit_flips", {"rate": 0.002}),
    ("rdi-explorer-pd0", "bit_flips", {"rate": 0.0005}),
    ("valeport-va500", "garbage", {"max_bytes": 12}),
    ("ublox-m8n", "truncate", {}),
])
def test_real_parsers_count_the_damage_and_decode_everything_else(profile: str, fault: str, params: dict[str, Any],
                                                                   tmp_path: Path) -> None:
    """An instrument's real bytes (the canned dive) through a fault on a real pty, read back and fed message by
    message to the instrument's own push parser: every message before the window decodes with no error; the
    damage is counted (a bad checksum is rejected, not decoded); after the window decoding resumes."""
    from hil_bridge.codecs.registry import default_registry
    from hil_bridge.emit.emitter import dive_messages
    from hil_bridge.instruments import load_instrument

    prof = load_instrument(profile)
    codec = default_registry().get(prof.protocol)
    sent = [(em.t_ns, bytes(em.data)) for em, _ in dive_messages(prof, duration_s=40.0)]
    t_first = sent[0][0]
    p = PtyPair(tmp_path, "ttyI")
    clock = SimClock()
    parser = codec.make_parser(prof.options)
    rows = []  # (second, decoded now, errors + dropped bytes so far)
    try:
        w, log = wrap(p.transport, fault, clock, **params)
        for t_ns, raw in sent:
            clock.t = t_ns - t_first
            before = p.transport.stats.bytes_out
            w.send(raw)
            n = len(parser.feed(p.read_exact(p.transport.stats.bytes_out - before)))
            rows.append((clock.t // NS, n, parser.stats.error_count + parser.stats.bytes_dropped))
    finally:
        p.close()
    assert log.events and all(AT * NS <= e.t_ns < (AT + FOR) * NS for e in log.events)
    before_w = [r for r in rows if r[0] < AT]
    inside = [r for r in rows if AT <= r[0] < AT + FOR]
    after = [r for r in rows if r[0] >= AT + FOR + 1]
    assert all(n == 1 for _, n, _ in before_w) and before_w[-1][2] == 0  # clean until the fault
    assert inside[-1][2] > 0  # the damage was seen and counted
    if fault != "garbage":  # damaged messages are rejected, not decoded as something
        assert sum(n for _, n, _ in inside) <= len(inside) - len(log.events) + 1
    assert sum(n for _, n, _ in after) >= len(after) - 1  # and decoding resumes
    assert after[-1][2] == inside[-1][2] or fault == "truncate"  # no new errors after the window


def test_link_fault_on_an_unterminated_ack_sends_it_once_or_not_at_all(tmp_path: Path) -> None:
    """loop:// (in-process, echoing) stands in for the link here: the unit under test is the line splitting."""
    clock = SimClock()
    t = open_transport("loop://acks", run_dir=tmp_path)
    w, log = wrap(t, "link_drop", clock, direction="acks")
    clock.at(AT)
    assert not w.send(b"$HBACK,1,A*00") or t.recv() is None
    w.send(b"$HBTIM,1,M*00")
    assert t.recv() == b"$HBTIM,1,M*00"
    clock.at(AT + FOR)
    w.send(b"$HBACK,2,A*00")
    assert t.recv() == b"$HBACK,2,A*00" and t.recv() is None
    assert [e.detail for e in log.events] == ["ack dropped: $HBACK,1,A*00"]
