"""Water Linked DVL-A50: serial reports with CRC-8 (spec vectors), TCP JSON, round trips, fuzzing."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bridge.codecs.dvl_waterlinked import PROTOCOLS, A50DeadReckoning, A50Transducer, A50Velocity, crc8
from hil_bridge.errors import DecodeError
from sim_core.samples import DvlSample

SER = PROTOCOLS["waterlinked_a50"]
JS = PROTOCOLS["waterlinked_a50_json"]


def dvl(**kw: object) -> DvlSample:
    base: dict[str, object] = dict(
        t_ns=12_500_000_000,
        utc_ns=1_765_584_000_123_456_000,
        ensemble=1,
        bottom_valid=True,
        beam_ranges_m=(1.1, 1.2, 1.3, 1.4),
        bt_vel_beam=(0.1, -0.2, 0.3, -0.4),
        bt_vel_ship=(0.05, 1.0, -0.01, 0.0),  # starboard, forward, up
        altitude_m=1.2,
        fom_m_s=0.002,
        covariance=(1e-6, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 2e-6),
        distance_made_good_earth_m=(10.0, 20.0, -1.0),  # east, north, up
        heading_deg=45.0,
        pitch_deg=2.0,
        roll_deg=-1.0,
    )
    base.update(kw)
    return DvlSample(**base)  # type: ignore[arg-type]


def crc8_bitwise(data: bytes) -> int:
    """An independent bit-by-bit CRC-8 (poly 0x07, init 0, MSB first) for cross-checking."""
    c = 0
    for byte in data:
        for i in range(7, -1, -1):
            bit = ((c >> 7) ^ (byte >> i)) & 1
            c = ((c << 1) & 0xFF) ^ (0x07 if bit else 0)
    return c


def test_crc8_spec_vectors() -> None:
    assert crc8(b"wrx,125,0.05,0.01,0.001,0.5,0.1,y") == 0x6E
    assert crc8(b"wru,0,-0.005,0.06,-37,-83") == 0xC3
    assert crc8(b"123456789") == 0xF4  # the CRC-8/SMBUS check value (same parameters)
    for data in (b"", b"wrz", bytes(range(256))):
        assert crc8(data) == crc8_bitwise(data)


def test_spec_vectors_encode_and_decode() -> None:
    o = SER.options_from_dict({"report_period_ms": 125.0}, "t")
    s = dvl(bt_vel_ship=(0.01, 0.05, -0.001, 0.0), fom_m_s=0.5, altitude_m=0.1)
    wrx = (
        b"wrx,"
        b"125,"  # ms since the previous report
        b"0.05,0.01,0.001,"  # vx fwd, vy stbd, vz down (m/s), trailing zeros dropped
        b"0.5,"  # figure of merit m/s
        b"0.1,"  # altitude m
        b"y"  # valid
        b"*6e\n"  # CRC-8, lower-case hex: the spec vector
    )
    assert SER.ENCODERS["wrx"](s, o) == wrx
    got = SER.decode(wrx, o)
    assert isinstance(got, A50Velocity) and (got.vx, got.vy, got.vz, got.fom_m_s, got.altitude_m) == (
        0.05, 0.01, 0.001, 0.5, 0.1,
    )
    o2 = SER.options_from_dict({"rssi_dbm": -37.0, "nsd_dbm": -83.0}, "t")
    s2 = dvl(bt_vel_beam=(-0.005, 0.0, 0.0, 0.0), beam_ranges_m=(0.06, 1.0, 1.0, 1.0))
    wru = (
        b"wru,"
        b"0,"  # transducer id
        b"-0.005,"  # beam velocity m/s
        b"0.06,"  # distance m
        b"-37,"  # RSSI dBm
        b"-83"  # noise spectral density dBm
        b"*c3\n"  # the spec vector
    )
    assert SER.ENCODERS["wru"](s2, o2).split(b"\n")[0] + b"\n" == wru
    beam = SER.decode(wru)
    assert isinstance(beam, A50Transducer) and (beam.id, beam.velocity_m_s, beam.distance_m) == (0, -0.005, 0.06)


def test_wrz_and_wrp_golden() -> None:
    body = (
        b"wrz,"
        b"1,0.05,0.01,"  # vx = ship forward, vy = ship starboard, vz = -ship up (m/s)
        b"y,"  # valid
        b"1.2,"  # altitude m
        b"0.002,"  # fom m/s
        b"1e-06;0;0;0;1e-06;0;0;0;2e-06,"  # covariance row-major, ';'-separated
        b"1765584000123456,"  # time of validity, us since the epoch
        b"1765584000273456,"  # time of transmission (+150 ms latency)
        b"200,"  # ms since the previous report
        b"0"  # status
    )
    wire = body + b"*" + format(crc8_bitwise(body), "02x").encode() + b"\n"
    assert SER.ENCODERS["wrz"](dvl(), SER.Options()) == wire
    got = SER.decode(wire)
    assert isinstance(got, A50Velocity)
    assert (got.vx, got.vy, got.vz, got.valid, got.altitude_m) == (1.0, 0.05, 0.01, True, 1.2)
    assert got.covariance == dvl().covariance and got.time_of_validity_us == 1765584000123456
    body = b"wrp,12.5,20,10,1,0.1,-1,2,45,0"  # time s; x north, y east, z down m; std; roll pitch yaw; status
    wire = body + b"*" + format(crc8_bitwise(body), "02x").encode() + b"\n"
    assert SER.ENCODERS["wrp"](dvl(), SER.Options()) == wire
    dr = SER.decode(wire)
    assert isinstance(dr, A50DeadReckoning) and (dr.x, dr.y, dr.z, dr.yaw_deg) == (20.0, 10.0, 1.0, 45.0)


def test_invalid_report() -> None:
    s = dvl(bottom_valid=False, bt_vel_ship=(math.nan,) * 4, altitude_m=math.nan)
    wire = SER.ENCODERS["wrz"](s, SER.Options())
    assert wire.startswith(b"wrz,0,0,0,n,-1,0,")
    got = SER.decode(wire)
    assert not got.valid and math.isnan(got.vx) and math.isnan(got.altitude_m)
    j = JS.decode(JS.ENCODERS["velocity"](s, JS.Options()))
    assert not j.valid and math.isnan(j.vz)


@given(
    v=st.tuples(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0)),
    alt=st.floats(0.05, 50.0),
    fom=st.floats(0.0, 10.0),
    utc=st.integers(0, 2**62),
)
def test_serial_round_trip(v: tuple[float, float, float], alt: float, fom: float, utc: int) -> None:
    s = dvl(bt_vel_ship=(v[1], v[0], -v[2], 0.0), altitude_m=alt, fom_m_s=fom, utc_ns=utc)
    got = SER.decode(SER.ENCODERS["wrz"](s, SER.Options()))
    assert max(abs(got.vx - v[0]), abs(got.vy - v[1]), abs(got.vz - v[2])) <= 0.00051  # 3 decimals
    assert abs(got.altitude_m - alt) <= 0.0051 and abs(got.fom_m_s - fom) <= 0.00051
    assert got.time_of_validity_us == utc // 1000


@given(
    v=st.tuples(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0)),
    beams=st.tuples(*(st.floats(0.05, 60.0),) * 4),
)
def test_json_round_trip_exact(v: tuple[float, float, float], beams: tuple[float, ...]) -> None:
    s = dvl(bt_vel_ship=(v[1], v[0], -v[2], 0.0), beam_ranges_m=beams)
    line = JS.ENCODERS["velocity"](s, JS.Options())
    got = JS.decode(line)
    assert (got.vx, got.vy, got.vz) == v  # JSON floats are exact (repr)
    assert tuple(t.distance_m for t in got.transducers) == beams
    obj = json.loads(line)  # the standard library reads it as the documented object
    assert obj["type"] == "velocity" and set(obj) >= {"vx", "fom", "covariance", "transducers", "time_of_validity"}


def test_json_position_local() -> None:
    line = JS.ENCODERS["position_local"](dvl(), JS.Options())
    obj = json.loads(line)
    assert obj == {
        "ts": 12.5, "x": 20.0, "y": 10.0, "z": 1.0, "std": 0.1, "roll": -1.0, "pitch": 2.0, "yaw": 45.0,
        "type": "position_local", "status": 0, "format": "json_v3.1",
    }
    assert line.endswith(b"}\n") and line.count(b"\n") == 1
    assert JS.decode(line).x == 20.0


def test_json_rejects() -> None:
    for bad in (
        b'{"type": "velocity"}\n',
        b'{"type": "position_local", "ts": NaN, "x": 0, "y": 0, "z": 0, "std": 0, "roll": 0, "pitch": 0, '
        b'"yaw": 0, "status": 0}\n',
        b"[1, 2]\n",
        b'{"type": "weird"}\n',
        b"{" * 3000 + b"\n",
    ):
        with pytest.raises(DecodeError):
            JS.decode(bad)


def test_every_single_bit_corruption_rejected(flips) -> None:
    o = SER.Options()
    lines = [SER.ENCODERS["wrz"](dvl(), o), SER.ENCODERS["wrp"](dvl(), o), b"wrx,125,0.05,0.01,0.001,0.5,0.1,y*6e\n"]
    lines += SER.ENCODERS["wru"](dvl(), o).splitlines(keepends=True)
    for wire in lines:
        star = wire.rindex(b"*")
        for bad in flips(wire, 0, star + 3):  # every CRC-covered byte and both checksum digits
            with pytest.raises(DecodeError):
                SER.decode(bad)
            assert SER.make_parser().feed(bad) == []


def test_parser_resynchronises() -> None:
    o = SER.Options()
    good = SER.ENCODERS["wrz"](dvl(), o)
    p = SER.make_parser()
    got = p.feed(b"\xffjunk" + good[:20] + good + SER.ENCODERS["wru"](dvl(), o))
    assert [type(m).__name__ for m in got] == ["A50Velocity"] + ["A50Transducer"] * 4
    assert p.stats.errors["truncated sentence"] == 1


CORPUS = [
    SER.ENCODERS["wrz"](dvl(), SER.Options()),
    SER.ENCODERS["wrp"](dvl(), SER.Options()),
    *SER.ENCODERS["wru"](dvl(), SER.Options()).splitlines(keepends=True),
    b"wrx,125,0.05,0.01,0.001,0.5,0.1,y*6e\n",
    JS.ENCODERS["velocity"](dvl(), JS.Options()),
    JS.ENCODERS["position_local"](dvl(), JS.Options()),
]


@pytest.mark.parametrize("proto", [SER, JS], ids=lambda p: p.name)
def test_fuzz(proto, make_fuzzer) -> None:
    fz = make_fuzzer(CORPUS, 17)
    msgs, parser = fz.parser(proto.make_parser)
    ok, bad = fz.decoder(proto.decode)
    assert msgs > 0 and ok > 0 and bad > 0 and parser.stats.error_count > 0
