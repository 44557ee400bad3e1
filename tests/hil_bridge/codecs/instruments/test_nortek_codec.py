"""Nortek PNORBT/PNORWT: golden bytes, invalid markers, pynmea2 as the independent parser, fuzzing."""

from __future__ import annotations

import datetime as dt
import math

import pynmea2
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bridge.codecs.dvl_nortek import PROTOCOLS
from hil_bridge.errors import DecodeError
from sim_core.samples import DvlSample

NOR = PROTOCOLS["nortek_pnorbt"]
UTC = 1_452_244_916_750_800_000  # 2016-01-08 09:21:56.7508


def dvl(**kw: object) -> DvlSample:
    base: dict[str, object] = dict(
        t_ns=0, utc_ns=UTC, ensemble=1, bottom_valid=True,
        beam_ranges_m=(10.0, 11.0, 12.0, 13.0),
        bt_vel_instrument=(0.123, -0.456, 0.007, 0.0),
        water_valid=True, wt_vel_instrument=(0.2, 0.1, -0.05, 0.0),
        fom_m_s=0.002, sound_speed_m_s=1500.0, pressure_dbar=20.5, temperature_c=12.34,
    )
    base.update(kw)
    return DvlSample(**base)  # type: ignore[arg-type]


def xor(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def test_pnorbt7_golden() -> None:
    body = (
        b"PNORBT7,"
        b"1452244916.7508,"  # time of the first ping, s since 1970
        b"0.012000,"  # dt1: trigger to bottom echo centre, s
        b"0.094000,"  # dt2: start of this output to bottom echo centre, s
        b"0.123,-0.456,0.007,"  # vx vy vz m/s, instrument frame
        b"0.002,"  # figure of merit m/s
        b"9.06,9.97,10.88,11.78"  # vertical distance per beam: slant range x cos 25 deg
    )
    wire = b"$" + body + b"*%02X\r\n" % xor(body)
    assert wire.endswith(b"*03\r\n")
    assert NOR.ENCODERS["PNORBT7"](dvl(), NOR.Options()) == wire
    got = NOR.decode(wire)
    assert got.kind == "PNORBT7" and got.valid and got.raw == wire
    assert got.velocity_m_s == (0.123, -0.456, 0.007) and got.distances_m == (9.06, 9.97, 10.88, 11.78)


def test_pnorbt9_golden() -> None:
    body = (
        b"PNORBT9,1452244916.7508,0.012000,0.094000,0.123,-0.456,0.007,0.002,9.06,9.97,10.88,11.78,"
        b"24.0,"  # battery V
        b"1500.0,"  # sound speed m/s
        b"20.500,"  # pressure dbar
        b"12.34,"  # temperature degC
        b"0x00000000"  # status, hex
    )
    wire = b"$" + body + b"*%02X\r\n" % xor(body)
    assert NOR.ENCODERS["PNORBT9"](dvl(), NOR.Options()) == wire
    got = NOR.decode(wire)
    assert (got.battery_v, got.sound_speed_m_s, got.pressure_dbar, got.temperature_c, got.status) == (
        24.0, 1500.0, 20.5, 12.34, 0,
    )


def test_invalid_markers() -> None:
    s = dvl(bottom_valid=False, bt_vel_instrument=(math.nan,) * 4, beam_ranges_m=(math.nan,) * 4, fom_m_s=math.nan)
    wire = NOR.ENCODERS["PNORBT7"](s, NOR.Options())
    assert b",-32.768,-32.768,-32.768,10.000,0.00,0.00,0.00,0.00*" in wire
    got = NOR.decode(wire)
    assert not got.valid and math.isnan(got.fom_m_s) and all(math.isnan(d) for d in got.distances_m)
    wt = NOR.decode(NOR.ENCODERS["PNORWT7"](dvl(water_valid=False), NOR.Options()))
    assert not wt.valid


def test_pynmea2_reads_every_sentence() -> None:
    o = NOR.Options()
    for kind, vel in (("PNORBT7", (0.123, -0.456, 0.007)), ("PNORBT9", (0.123, -0.456, 0.007)),
                      ("PNORWT7", (0.2, 0.1, -0.05)), ("PNORWT9", (0.2, 0.1, -0.05))):
        wire = NOR.ENCODERS[kind](dvl(), o)
        m = pynmea2.parse(wire.decode().strip(), check=True)
        assert type(m).__name__ == kind[1:]
        if kind.startswith("PNORBT"):
            assert m.timestamp == dt.datetime(2016, 1, 8, 9, 21, 56, 750800)
            assert (m.d1, m.d4) == (9.06, 11.78)
        assert (float(m.vx), float(m.vy), float(m.vz)) == vel
        if kind.endswith("9"):
            assert float(m.pressure) == 20.5 and float(m.sound_speed) == 1500.0


@given(
    v=st.tuples(*(st.floats(-30.0, 30.0),) * 3),
    r=st.tuples(*(st.floats(0.1, 200.0),) * 4),
    fom=st.floats(0.0, 9.99),
    kind=st.sampled_from(["PNORBT7", "PNORBT9"]),
)
def test_round_trip(v: tuple[float, float, float], r: tuple[float, ...], fom: float, kind: str) -> None:
    s = dvl(bt_vel_instrument=(*v, 0.0), beam_ranges_m=r, fom_m_s=fom)
    got = NOR.decode(NOR.ENCODERS[kind](s, NOR.Options()))
    assert all(abs(a - b) <= 0.00051 for a, b in zip(got.velocity_m_s, v, strict=True))
    cos25 = math.cos(math.radians(25.0))
    for d, slant in zip(got.distances_m, r, strict=True):
        assert abs(d - slant * cos25) <= 0.0051
    assert abs(got.fom_m_s - fom) <= 0.00051
    assert abs(got.ping_time_s - UTC / 1e9) <= 0.5e-4


def test_every_single_bit_corruption_rejected(flips) -> None:
    for kind in NOR.ENCODERS:
        wire = NOR.ENCODERS[kind](dvl(), NOR.Options())
        star = wire.rindex(b"*")
        for bad in flips(wire, 1, star + 3):
            with pytest.raises(DecodeError):
                NOR.decode(bad)
            assert NOR.make_parser().feed(bad) == []


def test_fuzz(make_fuzzer) -> None:
    corpus = [NOR.ENCODERS[k](dvl(), NOR.Options()) for k in NOR.ENCODERS]
    fz = make_fuzzer(corpus, 23)
    msgs, parser = fz.parser(NOR.make_parser)
    ok, bad = fz.decoder(NOR.decode)
    assert msgs > 0 and ok > 0 and bad > 0 and parser.stats.error_count > 0
