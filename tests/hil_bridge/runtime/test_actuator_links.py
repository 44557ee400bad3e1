"""Actuator links end to end: the DBC codec through cantools, the CAN link on the virtual bus, the
line link over a real pty with a separate process sending garbage and commands, and lockstep
against a separate process that answers every tick."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bridge.codecs.nmea_framing import frame
from hil_bridge.errors import DecodeError
from hil_bridge.links.actuator_link import CanActuatorLink, LineActuatorLink, attach_lockstep, make_actuator_link
from hil_bridge.links.can_actuators import CanActuatorCodec
from hil_bridge.links.line_protocol import AckStatus, ActuatorCommand, CommandAck, LineProtocolParser, TimeTick, encode
from hil_bridge.links.profile import load_flight_computer
from hil_bridge.timing import Mode
from hil_bridge.transports import CanFrame, open_transport
from hil_bridge.transports.pty import PtyTransport

S = 1_000_000_000


def codec() -> CanActuatorCodec:
    prof = load_flight_computer("generic-can")
    assert prof.can is not None
    return CanActuatorCodec(prof.can)


def test_dbc_golden_frame() -> None:
    c = codec()
    f = c.encode_command(ActuatorCommand(5, None, -250.0, 12.5, -5.0, 50.0))
    assert f.can_id == 0x210 and not f.extended
    assert f.data == bytes([
        0x05,  # cycle 5
        0x3C, 0xF6,  # pump -250.0 cc / 0.1 = -2500 = 0xF63C, little-endian
        0xE2, 0x04,  # battery 12.5 mm / 0.01 = 1250 = 0x04E2
        0xCE,  # rudder -5.0 deg / 0.1 = -50 = 0xFCE (12 bits): low byte
        0x4F,  # rudder's top nibble 0xF | thruster's low nibble 0x4 << 4
        0x1F,  # thruster 50.0 % / 0.1 = 500 = 0x1F4: top 8 bits
    ])
    # cantools on the DBC file itself agrees (independently of our codec's tables)
    db: Any = cantools.database.load_file(str(load_flight_computer("generic-can").can.dbc))  # type: ignore[union-attr]
    d = db.decode_message(0x210, f.data)
    assert d["pump_cc"] == pytest.approx(-250.0) and d["thruster_pct"] == pytest.approx(50.0)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 255), st.floats(-3000, 3000), st.floats(-300, 300), st.floats(-200, 200),
       st.floats(-200, 200))
def test_dbc_round_trip(cycle: int, pump: float, batt: float, rud: float, thr: float) -> None:
    c = codec()
    back = c.decode_command(c.encode_command(ActuatorCommand(cycle, None, pump, batt, rud, thr)))
    assert back.seq == cycle
    # within half a signal step (0.1 cc, 0.01 mm, 0.1 deg, 0.1 %) plus float slack
    assert back.pump_cc == pytest.approx(pump, abs=0.05 + 1e-6)
    assert back.battery_mm == pytest.approx(batt, abs=0.005 + 1e-6)
    assert back.rudder_deg == pytest.approx(rud, abs=0.05 + 1e-6)
    assert back.thruster_pct == pytest.approx(thr, abs=0.05 + 1e-6)


def test_dbc_ticks_map_cycles_back_to_time_and_bad_frames_raise() -> None:
    c = codec()
    for k in range(300):  # past the 8-bit wrap
        tick = c.decode_tick(c.encode_tick(k * 1000, "L"))
        assert tick == (k * 1000, "L", k % 256)
    cmd = c.decode_command(c.encode_command(ActuatorCommand(299 % 256, None, 1.0, 0.0, 0.0, 0.0)))
    assert cmd.t_ms == 299_000, "cycle 43 now stands for the latest tick with that number"
    with pytest.raises(DecodeError):
        c.decode_command(CanFrame(0x210, b"\x00" * 7, False))
    with pytest.raises(DecodeError):
        c.decode_command(CanFrame(0x211, b"\x00" * 8, False))
    with pytest.raises(ValueError):
        c.encode_command(ActuatorCommand(1, None, 5000.0))  # beyond the 16-bit signal


def test_can_link_on_the_virtual_bus(tmp_path: Path) -> None:
    prof = load_flight_computer("generic-can")
    bridge_bus = open_transport("can://virtual/hb-act", run_dir=tmp_path)
    fc_bus = open_transport("can://virtual/hb-act", run_dir=tmp_path)
    link = make_actuator_link(bridge_bus, prof, Mode.MAX)
    assert isinstance(link, CanActuatorLink)
    fc = codec()
    assert link.send_tick(7 * S)
    tick_frame = fc_bus.recv()
    assert tick_frame is not None and fc.decode_tick(tick_frame).t_ms == 7000
    fc_bus.send(CanFrame(0x09F80102, b"\x01" * 8, True))  # instrument traffic: not ours, not counted
    fc_bus.send(CanFrame(0x210, b"\x00" * 3, False))  # a short command frame: rejected
    fc_bus.send(fc.encode_command(ActuatorCommand(0, None, 100.0, -20.0, 30.0, 0.0)))
    verdicts = link.service(7 * S)
    assert [v.status for v in verdicts] == [AckStatus.CLAMPED]  # 30 deg rudder > 0.45 rad
    assert link.setpoints.pump_cc == pytest.approx(100.0) and link.setpoints.rudder_rad == 0.45
    assert link.input.counts.rejected == 1 and link.input.counts.received == 2
    assert link.input.last_t_ms == 7000
    bridge_bus.close()
    fc_bus.close()


def _drain(t: PtyTransport, link: LineActuatorLink, want: int) -> None:
    end = time.monotonic() + 10
    while link.input.counts.received < want:
        assert time.monotonic() < end, f"only {link.input.counts.received} of {want} commands arrived"
        t.pump()
        link.service(0)
        time.sleep(0.005)


def test_line_link_over_a_pty_counts_garbage_and_acks(tmp_path: Path, peer_factory: Any) -> None:
    prof = load_flight_computer("generic-line")
    t = open_transport("pty://ttyACT", run_dir=tmp_path)
    assert isinstance(t, PtyTransport)
    t.set_pacing(None)
    link = make_actuator_link(t, prof, Mode.MAX)
    assert isinstance(link, LineActuatorLink)
    peer = peer_factory(t.link)
    peer.cmd("open 115200")
    stream = (
        encode(ActuatorCommand(1, 0, -100.0, 5.0, 2.0, 0.0))
        + b"\x00\xff random noise \r\n"
        + frame("HBACT,2,0,nan,0,0,0")  # NaN: rejected by the parser
        + encode(ActuatorCommand(3, 0, 100.0)).replace(b"*", b"*F")[:-2] + b"\r\n"  # broken checksum
        + encode(ActuatorCommand(4, 0, 900.0, None, None, None))  # clamped to 300 cc
    )
    peer.cmd("write " + stream.hex())
    _drain(t, link, 4)
    c = link.input.counts
    assert (c.received, c.accepted, c.rejected, c.clamped) == (4, 2, 2, 1)
    assert c.reasons["HBACT pump_cc: not a plain decimal"] == 1
    assert link.setpoints.pump_cc == 300.0 and link.setpoints.battery_m == pytest.approx(0.005)
    # the peer gets an ack per decoded command: accepted 1, clamped 4
    acks = LineProtocolParser().feed(peer.read(len(encode(CommandAck(1, AckStatus.ACCEPTED))) * 2))
    assert acks == [CommandAck(1, AckStatus.ACCEPTED), CommandAck(4, AckStatus.CLAMPED)]
    t.close()


_FC = r'''
import sys, serial
sys.path[:0] = [sys.argv[2]]
from hil_bridge.links.line_protocol import LineProtocolParser, TimeTick, ActuatorCommand, Hello, encode
port = serial.Serial(sys.argv[1], 115200, timeout=0.05)
port.write(encode(Hello(1, "test-fc", True)))  # ready: the bridge starts the clock on this
p = LineProtocolParser()
seq = 0
answered = 0
while answered < int(sys.argv[3]):
    for m in p.feed(port.read(4096)):
        if isinstance(m, TimeTick):
            seq += 1
            port.write(encode(ActuatorCommand(seq, m.t_ms, -10.0 * seq, 0.0, 0.0, 0.0)))
            answered += 1
print(answered, flush=True)
'''


def test_lockstep_against_a_separate_process(tmp_path: Path) -> None:
    prof = load_flight_computer("generic-line")
    t = open_transport("pty://ttyLOCK", run_dir=tmp_path)
    assert isinstance(t, PtyTransport)
    t.set_pacing(None)
    link = make_actuator_link(t, prof, Mode.LOCKSTEP)
    assert isinstance(link, LineActuatorLink)
    pacer = attach_lockstep(link, timeout_s=20.0)
    assert pacer.period_ns == prof.control_period_ns
    script = tmp_path / "fc.py"
    script.write_text(_FC)
    cycles = 20
    repo = str(Path(__file__).resolve().parents[3])
    proc = subprocess.Popen([sys.executable, str(script), str(t.link), repo, str(cycles)], stdout=subprocess.PIPE,
                            text=True)
    try:
        end = time.monotonic() + 20
        while link.hello is None:
            assert time.monotonic() < end, "the flight computer never said hello"
            link.poll(0.05, 0)
        assert link.hello.lockstep and link.input.counts.received == 0
        pacer.start(0)
        for k in range(cycles):
            tk = k * prof.control_period_ns
            assert link.send_tick(tk)
            pacer.wait_until(tk + prof.control_period_ns)  # blocks until the command for tk arrived
            assert pacer.acked_ns == tk, f"ran past cycle {tk} without its command"
            assert link.input.last_t_ms == tk // 1_000_000
        assert link.input.counts.accepted == cycles and link.input.counts.rejected == 0
        assert link.setpoints.pump_cc == pytest.approx(-10.0 * cycles)
        assert proc.wait(20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        t.close()


def test_lockstep_moves_on_when_the_answer_is_rejected(tmp_path: Path) -> None:
    """A command for the cycle whose values are rejected still answers the cycle (no stall)."""
    from hil_bridge.transports.loop import LoopTransport

    loop = open_transport("loop://act?echo=0", run_dir=tmp_path)
    assert isinstance(loop, LoopTransport)
    link = make_actuator_link(loop, load_flight_computer("generic-line"), Mode.LOCKSTEP)
    pacer = attach_lockstep(link, timeout_s=5.0)
    pacer.start(0)
    assert link.send_tick(0)
    assert loop.sent == [encode(TimeTick(0, "L"))]
    loop.inject(encode(ActuatorCommand(1, 0, 10.0)))
    pacer.wait_until(S)
    loop.inject(encode(ActuatorCommand(1, 1000, 20.0)))  # a duplicate seq: rejected, but it answers t=1 s
    pacer.wait_until(2 * S)
    assert pacer.acked_ns == S and link.input.counts.rejected == 1
    assert link.setpoints.pump_cc == 10.0, "the rejected values were not applied"
    assert loop.sent[-1] == encode(CommandAck(1, AckStatus.REJECTED))
