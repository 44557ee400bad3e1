"""The actuator line protocol: golden bytes, round trips, rejection of garbage and NaN, fuzzing."""

from __future__ import annotations

from functools import reduce

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bridge.codecs.fuzz import fuzz_decoder, fuzz_parser
from hil_bridge.codecs.nmea_framing import frame
from hil_bridge.errors import DecodeError
from hil_bridge.links.line_protocol import (
    AckStatus,
    ActuatorCommand,
    CommandAck,
    Hello,
    LineProtocolParser,
    TimeTick,
    decode_line,
    encode,
)

GOLDEN = [
    (
        ActuatorCommand(17, 36000, -250.0, 12.5, -5.0, 0.0),
        b"$HBACT,"
        b"17,"  # seq
        b"36000,"  # t_ms: the tick at 36 s this answers
        b"-250.0,"  # pump_cc, 1 decimal
        b"12.50,"  # battery_mm, 2 decimals
        b"-5.00,"  # rudder_deg, 2 decimals
        b"0.0"  # thruster_pct, 1 decimal
        b"*5B\r\n",
    ),
    (
        # largest seq, no time, pump and rudder kept (empty), a tiny negative battery written as 0.00 (no "-0.00")
        ActuatorCommand(4294967295, None, None, 0.0, None, 100.0),
        b"$HBACT,4294967295,,,0.00,,100.0*60\r\n",
    ),
    (TimeTick(36000, "L"), b"$HBTIM,36000,L*23\r\n"),  # t_ms, mode L = lockstep
    (CommandAck(17, AckStatus.CLAMPED), b"$HBACK,17,C*06\r\n"),  # seq 17 clamped
    (Hello(1, "loopback-fc", True), b"$HBHLO,1,loopback-fc,1*52\r\n"),  # version, name, lockstep
]


@pytest.mark.parametrize(("msg", "raw"), GOLDEN)
def test_golden_bytes(msg: object, raw: bytes) -> None:
    body = raw[1 : raw.index(b"*")]
    assert int(raw[raw.index(b"*") + 1 : -2], 16) == reduce(lambda a, b: a ^ b, body), "hand-checked XOR"
    assert encode(msg) == raw  # type: ignore[arg-type]
    assert decode_line(raw) == msg


def test_negative_zero_is_written_without_sign() -> None:
    assert encode(ActuatorCommand(1, 0, -0.001, -0.0, -0.001, -0.04)) == frame("HBACT,1,0,0.0,0.00,0.00,0.0")


finite = st.floats(min_value=-99999, max_value=99999, allow_nan=False)
opt = st.none() | finite


@settings(max_examples=300, deadline=None)
@given(st.builds(ActuatorCommand, st.integers(0, 2**32 - 1), st.none() | st.integers(0, 2**32 - 1),
                 opt, opt, opt, opt))
def test_round_trip_within_the_written_resolution(msg: ActuatorCommand) -> None:
    seq, t_ms = msg.seq, msg.t_ms
    pump, batt, rud, thr = msg.pump_cc, msg.battery_mm, msg.rudder_deg, msg.thruster_pct
    back = decode_line(encode(msg))
    assert isinstance(back, ActuatorCommand)
    assert (back.seq, back.t_ms) == (seq, t_ms)
    for got, want, half_step in ((back.pump_cc, pump, 0.05), (back.battery_mm, batt, 0.005),
                                 (back.rudder_deg, rud, 0.005), (back.thruster_pct, thr, 0.05)):
        if want is None:
            assert got is None
        else:
            assert got is not None and abs(got - want) <= half_step + 1e-9  # rounding to the written decimals


@settings(max_examples=100, deadline=None)
@given(st.lists(st.sampled_from([g[1] for g in GOLDEN]), min_size=1, max_size=20), st.integers(1, 17))
def test_parser_any_chunking(lines: list[bytes], chunk: int) -> None:
    stream = b"".join(lines)
    p = LineProtocolParser()
    out = []
    for i in range(0, len(stream), chunk):
        out += p.feed(stream[i : i + chunk])
    assert out == [decode_line(x) for x in lines]
    assert p.stats.error_count == 0


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ("HBACT,1,0,nan,0,0,0", "HBACT pump_cc: not a plain decimal"),
        ("HBACT,1,0,0,inf,0,0", "HBACT battery_mm: not a plain decimal"),
        ("HBACT,1,0,0,0,1e3,0", "HBACT rudder_deg: not a plain decimal"),
        ("HBACT,1,0,0,0,0, 5", "HBACT thruster_pct: not a plain decimal"),
        ("HBACT,1,0,0,0,0", "HBACT: expected 6 fields"),
        ("HBACT,-1,0,0,0,0,0", "HBACT seq: not an unsigned 32-bit integer"),
        ("HBACT,4294967296,0,0,0,0,0", "HBACT seq: not an unsigned 32-bit integer"),
        ("HBTIM,5,X", "HBTIM: expected t_ms and a mode R/S/M/L"),
        ("HBXYZ,1", "unknown sentence"),
    ],
)
def test_bad_lines_rejected_with_reason(body: str, reason: str) -> None:
    with pytest.raises(DecodeError) as err:
        decode_line(frame(body))
    assert str(err.value) == reason
    p = LineProtocolParser()
    assert p.feed(frame(body) + GOLDEN[2][1]) == [GOLDEN[2][0]]  # the next good line still comes through
    assert p.stats.errors[reason] == 1


def test_garbage_and_bad_checksums_are_counted_and_skipped() -> None:
    good = GOLDEN[0][1]
    bad_ck = good.replace(b"*5B", b"*5C")
    p = LineProtocolParser()
    out = p.feed(b"\x00\xffnoise" + bad_ck + b"$HBACT,1,2" + good + b"garbage\r\n" + good)
    assert out == [GOLDEN[0][0], GOLDEN[0][0]]
    assert p.stats.errors["checksum mismatch"] == 1
    assert p.stats.errors["truncated sentence"] == 1


def test_encoder_refuses_what_it_cannot_carry() -> None:
    for bad in (ActuatorCommand(1, 0, float("nan")), ActuatorCommand(1, 0, None, float("inf")),
                ActuatorCommand(-1, 0), ActuatorCommand(2**32, 0)):
        with pytest.raises(ValueError):
            encode(bad)
    with pytest.raises(ValueError):
        encode(Hello(1, "has space", False))


def test_fuzz_100k_through_the_parser_and_decoder() -> None:
    corpus = [g[1] for g in GOLDEN] + [frame("HBACT,1,0,nan,,,"), b"$HBACT,1*00\r\n"]
    rep = fuzz_parser(LineProtocolParser, corpus, 100_000, seed=5)  # type: ignore[arg-type]
    # most mutants break the checksum: some still parse (mutations that hit nothing decisive), many are errors
    assert rep.inputs == 100_000 and rep.messages > 1000 and rep.errors > 10_000
    rep2 = fuzz_decoder(decode_line, corpus, 20_000, seed=6)
    assert rep2.inputs == 20_000 and rep2.messages > 0 and rep2.errors > 0
