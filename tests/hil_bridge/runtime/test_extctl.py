"""Slocum extctl codec: golden sentences from the spec, extctl.ini indexing, round trips, resync, fuzzing."""

from __future__ import annotations

from functools import reduce

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bridge.codecs.fuzz import fuzz_parser
from hil_bridge.errors import ConfigError, DecodeError
from hil_bridge.links.extctl import (
    ExtctlParser,
    FileChunk,
    FileOp,
    FileRead,
    Goodbye,
    Hello,
    ModeBits,
    SensorData,
    SensorWrite,
    ddmm_to_deg,
    decode,
    deg_to_ddmm,
    encode,
    parse_extctl_ini,
)

INI = """\
# a backseat setup in the layout of a glider's extctl.ini
mp   # mission parameters
u_mission_param_a          # 0
os   # written by the backseat
c_heading rad              # 1
c_pitch rad                # 2
is   # reported by the glider
m_present_time timestamp   # 3
m_depth m                  # 4
m_lat lat                  # 5

baud
9600
packet_size
600
"""


def xor(body: bytes) -> int:
    return reduce(lambda a, b: a ^ b, body, 0)


def test_spec_golden_sentences() -> None:
    assert encode(Hello()) == b"$HI*01\r\n"  # 'H' ^ 'I' = 0x48 ^ 0x49
    assert encode(Goodbye()) == b"$BY*1B\r\n"  # 'B' ^ 'Y' = 0x42 ^ 0x59
    sd = b"$SD,3:1700000000,4:12.5,5:4130.25*"
    raw = sd + format(xor(sd[1:-1]), "02X").encode() + b"\r\n"
    msg = SensorData(((3, 1700000000.0), (4, 12.5), (5, 4130.25)))
    assert encode(msg) == raw and decode(raw) == msg
    assert encode(ModeBits(6, 2)) == b"$MD,6,2*" + format(xor(b"MD,6,2"), "02X").encode() + b"\r\n"


def test_lowercase_checksums_written_on_request_and_always_accepted() -> None:
    assert encode(Goodbye(), lowercase=True) == b"$BY*1b\r\n"
    assert decode(b"$BY*1b\r\n") == Goodbye()


def test_ini_indices_run_across_sections() -> None:
    cfg = parse_extctl_ini(INI)
    assert [(s.index, s.name, s.section) for s in cfg.sensors] == [
        (0, "u_mission_param_a", "mp"), (1, "c_heading", "os"), (2, "c_pitch", "os"),
        (3, "m_present_time", "is"), (4, "m_depth", "is"), (5, "m_lat", "is"),
    ]
    assert cfg.baud == 9600 and cfg.packet_size == 600 and cfg.sensor(4).unit == "m"
    sw = SensorWrite.from_names(cfg, {"c_heading": 1.0, "c_pitch": -0.4})
    assert encode(sw).startswith(b"$SW,1:1,2:-0.4*")
    assert SensorData(((4, 20.0), (5, 4130.0))).named(cfg) == {"m_depth": 20.0, "m_lat": 4130.0}


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("m_depth m\n", "extctl.ini:1: sensor 'm_depth' before any section"),
        ("is\nm_depth m extra\n", "extctl.ini:2: expected 'name [unit]'"),
        ("is\nm_depth\nm_depth\n", "extctl.ini:3: sensor 'm_depth' listed twice"),
        ("is\nbaud\nfast\n", "extctl.ini:3: baud: expected a positive integer"),
        ("is\nbaud\n", "baud: the value line is missing"),
    ],
)
def test_ini_errors_are_one_line(text: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_extctl_ini(text)
    assert fragment in str(err.value) and "\n" not in str(err.value)


pairs = st.lists(st.tuples(st.integers(0, 63), st.floats(-1e6, 1e6, allow_nan=False)), min_size=1, max_size=12)


@settings(max_examples=200, deadline=None)
@given(st.one_of(
    st.builds(SensorData, pairs.map(tuple)),
    st.builds(SensorWrite, pairs.map(tuple)),
    st.builds(ModeBits, st.integers(0, 2**31), st.integers(0, 2**31)),
    st.builds(FileRead, st.from_regex(r"[a-z0-9_]{1,12}\.[a-z]{3}", fullmatch=True)),
    st.builds(FileChunk, st.binary(max_size=200)),
    st.just(Hello()), st.just(Goodbye()),
))
def test_round_trip(msg: object) -> None:
    back = decode(encode(msg))  # type: ignore[arg-type]
    if isinstance(msg, SensorData | SensorWrite):
        assert type(back) is type(msg)
        for (i, v), (j, w) in zip(msg.values, back.values, strict=True):
            assert i == j and w == pytest.approx(v, rel=1e-9, abs=1e-9)  # 10 significant digits
    else:
        assert back == msg


def test_resync_on_the_last_dollar_and_errors_counted() -> None:
    p = ExtctlParser()
    out = p.feed(b"$SD,3:1,4:$HI*01\r\n" + b"$SW,1:nan*00\r\n" + b"$MD,1*" + b"00\r\n" + encode(Goodbye()))
    assert out == [Hello(), Goodbye()]
    assert p.stats.errors["truncated sentence"] == 1 and p.stats.error_count == 3


def test_strict_decode_rejects() -> None:
    for raw in (b"$SW*" + format(xor(b"SW"), "02X").encode(), b"$XX*" + format(xor(b"XX"), "02X").encode(),
                b"$FI,!!!*" + format(xor(b"FI,!!!"), "02X").encode()):
        with pytest.raises(DecodeError):
            decode(raw)
    assert decode(encode(FileOp("FW", ("log.txt", "12")))) == FileOp("FW", ("log.txt", "12"))
    with pytest.raises(ValueError):
        encode(SensorData(((1, float("nan")),)))


def test_ddmm_round_trip() -> None:
    assert deg_to_ddmm(41.5) == pytest.approx(4130.0)
    assert deg_to_ddmm(-70.25) == pytest.approx(-7015.0)
    for d in (0.0, 12.3456789, -89.999, 179.5):
        assert ddmm_to_deg(deg_to_ddmm(d)) == pytest.approx(d, abs=1e-12)


def test_fuzz_parser() -> None:
    corpus = [encode(Hello()), encode(Goodbye()), encode(SensorData(((3, 1.0), (4, 2.5)))),
              encode(SensorWrite(((1, -0.3),))), encode(ModeBits(3, 1)), encode(FileChunk(b"abc"))]
    rep = fuzz_parser(ExtctlParser, corpus, 20_000, seed=11)  # type: ignore[arg-type]
    assert rep.inputs == 20_000 and rep.messages > 0 and rep.errors > 0
