"""Pressure/depth codecs: Digiquartz, Keller Series 30, miniIPS, SBE 37."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bridge.codecs.pressure import PROTOCOLS, KellerFrame, keller_crc, keller_request
from hil_bridge.errors import DecodeError
from sim_core.samples import CtdSample, PressureSample

DQ = PROTOCOLS["paroscientific_digiquartz"]
KEL = PROTOCOLS["keller_s30"]
IPS = PROTOCOLS["valeport_miniips"]
SBE = PROTOCOLS["seabird_sbe37"]


def ps(p: float, depth: float = 0.0, t: float = math.nan) -> PressureSample:
    return PressureSample(t_ns=0, pressure_dbar=p, depth_m=depth, temperature_c=t)


def crc16_bitwise(data: bytes) -> int:
    """An independent CRC-16/MODBUS, bit by bit (the codec uses a table)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


# ---- Digiquartz ------------------------------------------------------------------------------


def test_digiquartz_golden() -> None:
    # 100 dbar sea pressure + 10.1325 atmosphere = 110.1325 dbar = 159.7337 psia (x 1.450377377)
    wire = (
        b"*"  # start
        b"00"  # destination: the host
        b"01"  # source: unit 01
        b"159.7337"  # pressure, psia, 4 decimals
        b"\r\n"
    )
    o = DQ.Options()
    assert DQ.ENCODERS["P3"](ps(100.0), o) == wire
    got = DQ.decode(wire, o)
    assert (got.destination, got.source, got.value) == (0, 1, 159.7337)
    assert got.pressure_dbar == pytest.approx(100.0, abs=1e-4 / 1.45)  # 1e-4 psi quantisation
    bar = DQ.options_from_dict({"units": "bar", "decimals": 5}, "t")
    assert DQ.ENCODERS["P4"](ps(100.0), bar) == b"*000111.01325\r\n"


def test_digiquartz_answers_only_its_commands() -> None:
    s = ps(5.0)
    o = DQ.Options()
    reply = DQ.answer(b"*0100P3\r\n", s, o)
    assert reply == DQ.ENCODERS["P3"](s, o)
    assert DQ.answer(b"*0100P4\r\n", s, o) == reply
    assert DQ.answer(b"*9900P3\r\n", s, o) == reply  # the global address
    assert DQ.answer(b"*0107P3\r\n", s, o) == b"*0701" + reply[5:]  # reply goes back to the source
    for other in (b"*0200P3\r\n", b"*0100P2\r\n", b"*0100Q3\r\n", b"0100P3\r\n", b"Z", b""):
        assert DQ.answer(other, s, o) is None
    o5 = DQ.options_from_dict({"address": 5}, "t")
    assert DQ.answer(b"*0500P3\r\n", s, o5) is not None
    assert DQ.answer(b"*0100P3\r\n", s, o5) is None


@given(p=st.floats(-10.0, 7000.0), units=st.sampled_from(["psia", "bar", "kpa", "hpa", "mh2o"]))
def test_digiquartz_round_trip(p: float, units: str) -> None:
    o = DQ.options_from_dict({"units": units}, "t")
    got = DQ.decode(DQ.ENCODERS["P3"](ps(p), o), o)
    # 4 decimals in the chosen unit; bar is the coarsest (1e-4 bar = 1e-3 dbar)
    assert abs(got.pressure_dbar - p) <= 0.0011


# ---- Keller ------------------------------------------------------------------------------------


def test_keller_crc_published_vector() -> None:
    # Keller's own F48 example to the transparent address 250: FA 30 | CRC 04 43 (high byte first).
    assert keller_request(250, 48) == bytes([0xFA, 0x30, 0x04, 0x43])
    # the algorithm is CRC-16/MODBUS (whose check value over "123456789" is 0x4B37)
    assert keller_crc(b"123456789") == 0x4B37
    for data in (b"\x01\x49\x01", b"\x01\x30", bytes(range(40))):
        assert keller_crc(data) == crc16_bitwise(data)


def test_keller_f73_golden() -> None:
    # P1 of a PAA (absolute) sensor at 100 dbar sea pressure: 11.01325 bar
    assert struct.pack(">f", 11.01325) == bytes([0x41, 0x30, 0x36, 0x46])
    body = bytes(
        [
            0x01,  # device address 1
            0x49,  # function 73
            0x41, 0x30, 0x36, 0x46,  # B3 B2 B1 B0: IEEE754 single 11.01325, big-endian
            0x00,  # STAT
        ]
    )
    wire = body + crc16_bitwise(body).to_bytes(2, "big")  # CRC high byte first
    assert wire[-2:] == bytes([0xF8, 0xE4])
    o = KEL.Options()
    assert KEL.ENCODERS["F73"](ps(100.0), o) == wire
    got = KEL.decode(wire, o)
    assert isinstance(got, KellerFrame)
    assert (got.address, got.function, got.is_reply, got.status) == (1, 73, True, 0)
    assert got.value == pytest.approx(11.01325, rel=1e-7)  # float32
    assert got.pressure_dbar == pytest.approx(100.0, abs=1e-4)  # read back as sea pressure (P1 channel)
    tob = KEL.options_from_dict({"channel": 4}, "t")
    t = KEL.decode(KEL.ENCODERS["F73"](ps(0.0, t=7.25), tob), tob)
    assert t.temperature_c == 7.25 and math.isnan(t.pressure_dbar)


def test_keller_f48_golden() -> None:
    body = bytes(
        [
            0x01,  # address
            0x30,  # function 48
            0x05,  # class 5: Series 30
            0x14,  # group 20
            0x0A,  # firmware year 10
            0x14,  # firmware week 20
            0x0A,  # receive buffer 10 bytes
            0x00,  # STAT
        ]
    )
    wire = body + crc16_bitwise(body).to_bytes(2, "big")
    assert KEL.ENCODERS["F48"](ps(0.0), KEL.Options()) == wire
    assert KEL.decode(wire).device == (5, 20, 10, 20, 10)


def test_keller_answers() -> None:
    s = ps(50.0, t=11.5)
    o = KEL.Options()
    assert KEL.answer(bytes([0xFA, 0x30, 0x04, 0x43]), s, o) == KEL.ENCODERS["F48"](s, o)
    assert KEL.answer(keller_request(1, 48), s, o) == KEL.ENCODERS["F48"](s, o)
    p1 = KEL.decode(KEL.answer(keller_request(1, 73, 1), s, o))
    assert p1.value == pytest.approx(6.01325, rel=1e-7)
    tob1 = KEL.decode(KEL.answer(keller_request(1, 73, 4), s, o))
    assert tob1.value == 11.5
    exc = KEL.decode(KEL.answer(keller_request(1, 73, 9), s, o))
    assert exc.exception == 2  # illegal data address
    assert KEL.answer(keller_request(2, 73, 1), s, o) is None  # another device
    bad = bytearray(keller_request(1, 73, 1))
    bad[2] ^= 0x10
    assert KEL.answer(bytes(bad), s, o) is None  # corrupt frame: silence
    assert KEL.answer(KEL.ENCODERS["F73"](s, o), s, o) is None  # a reply is not a request
    gauge = KEL.options_from_dict({"pressure_reference": "sea"}, "t")
    assert KEL.decode(KEL.answer(keller_request(1, 73, 1), s, gauge)).value == pytest.approx(5.0, rel=1e-7)


@given(p=st.floats(-10.0, 100000.0), addr=st.integers(1, 250))
def test_keller_round_trip(p: float, addr: int) -> None:
    o = KEL.options_from_dict({"address": addr}, "t")
    got = KEL.decode(KEL.ENCODERS["F73"](ps(p), o), o)
    assert got.address == addr
    assert got.value == pytest.approx((p + 10.1325) / 10.0, rel=6e-8, abs=1e-7)  # float32 rounding
    # float32 keeps 24 bits: relative 6e-8 of the absolute pressure in dbar, plus the atmosphere's share
    assert abs(got.pressure_dbar - p) <= 6e-8 * (abs(p) + 10.1325) + 1e-9


def test_keller_parser_sniffs_bus() -> None:
    o = KEL.Options()
    s = ps(1.0)
    req, rep = keller_request(1, 73, 1), KEL.ENCODERS["F73"](s, o)
    stream = b"\x00\x55" + req + rep + rep[:4] + keller_request(250, 48) + KEL.ENCODERS["F48"](s, o)
    p = KEL.make_parser()
    got = []
    for b in stream:  # byte by byte, the worst chunking
        got += p.feed(bytes([b]))
    kinds = [(f.function, f.is_reply) for f in got]
    assert kinds == [(73, False), (73, True), (48, False), (48, True)]
    assert p.stats.bytes_dropped + p.stats.error_count >= 2


def test_keller_every_single_bit_corruption_rejected(flips) -> None:
    o = KEL.Options()
    for wire in (KEL.ENCODERS["F73"](ps(12.0), o), KEL.ENCODERS["F48"](ps(12.0), o), keller_request(1, 73, 1)):
        for bad in flips(wire, 0, len(wire)):  # every byte is covered by the CRC or is the CRC
            with pytest.raises(DecodeError):
                KEL.decode(bad)
            assert KEL.make_parser().feed(bad) == []


# ---- miniIPS -----------------------------------------------------------------------------------

IPS_GOLDEN = [
    # (options, message, sample, wire): the manual's own examples where it has them
    ({"units": "M"}, "PIPS", ps(1.0, depth=1.0), b"$PIPS,0001.00,M*78\r\n"),  # manual example
    ({"units": "M", "show_units": False}, "PIPS", ps(1.0, depth=1.0), b"$PIPS,0001.00,*19\r\n"),  # manual
    ({"units": "M"}, "STANDARD", ps(9.9, depth=9.996), b"0009.996,M,0.000\r\n"),  # manual example
    ({"units": "M", "show_units": False}, "STANDARD", ps(0.0, depth=9.996), b"0009.996,0.000\r\n"),  # manual
    ({"units": "M"}, "CSV", ps(0.0, depth=9.996), b"0009.996,M\r\n"),  # manual example
    ({}, "PIPS", ps(12.345), b"$PIPS,0012.35,d*55\r\n"),  # default unit dBar
]


@pytest.mark.parametrize(("opts", "msg", "sample", "wire"), IPS_GOLDEN)
def test_miniips_golden(opts, msg, sample, wire) -> None:
    o = IPS.options_from_dict(opts, "t")
    assert IPS.ENCODERS[msg](sample, o) == wire
    got = IPS.decode(wire, o)
    assert got.kind == msg and got.raw == wire
    expect = sample.depth_m if o.units == "M" else sample.pressure_dbar
    assert (got.depth_m if o.units == "M" else got.pressure_dbar) == pytest.approx(expect, abs=0.0051)


def test_pips_checksum_hand_computed() -> None:
    def xor(b: bytes) -> int:
        c = 0
        for x in b:
            c ^= x
        return c

    assert xor(b"PIPS,0001.00,M") == 0x78
    assert xor(b"PIPS,0001.00") == 0x19  # the unit-less example leaves the trailing comma out
    assert xor(b"PIPS,0012.35,d") == 0x55


@given(
    v=st.floats(-999.0, 9999.0),
    units=st.sampled_from(["m", "d", "B", "M", "f", "P"]),
    msg=st.sampled_from(["PIPS", "STANDARD", "CSV"]),
)
def test_miniips_round_trip(v: float, units: str, msg: str) -> None:
    o = IPS.options_from_dict({"units": units}, "t")
    if units == "m" and abs(v) > 99.0:
        v = v / 100.0  # mBar has 4 integer digits: the instrument's range in mBar is 0-9999
    got = IPS.decode(IPS.ENCODERS[msg](ps(v, depth=v), o), o)
    dec = 2 if msg == "PIPS" else 3
    scale = {"m": 100.0, "d": 1.0, "B": 0.1, "M": 1.0, "f": 1 / 0.3048, "P": 1.450377377}[units]
    tol = 0.51 * 10**-dec / scale
    back = got.depth_m if units in "Mf" else got.pressure_dbar
    assert abs(back - v) <= tol


def test_miniips_bit_flips_rejected(flips) -> None:
    for wire in (IPS_GOLDEN[0][3], IPS_GOLDEN[1][3]):
        star = wire.index(b"*")
        for bad in flips(wire, 1, star + 3):
            with pytest.raises(DecodeError):
                IPS.decode(bad)


# ---- SBE 37 ----------------------------------------------------------------------------------


def test_sbe37_golden() -> None:
    s = CtdSample(t_ns=0, conductivity_s_m=4.12345, temperature_c=23.7658, pressure_dbar=100.5, salinity_psu=35.1234)
    wire = (
        b"23.7658, "  # temperature degC, 4 decimals
        b"4.12345, "  # conductivity S/m, 5 decimals
        b"100.500"  # pressure dbar, 3 decimals
        b"\r\n"
    )
    assert SBE.ENCODERS["CTD"](s, SBE.Options()) == wire
    got = SBE.decode(wire)
    assert (got.temperature_c, got.conductivity_s_m, got.pressure_dbar) == (23.7658, 4.12345, 100.5)
    o = SBE.options_from_dict({"salinity": True, "conductivity_units": "mS/cm", "padded": True}, "t")
    wire2 = b"  23.7658,  41.23450,   100.500,   35.1234\r\n"
    assert SBE.ENCODERS["CTD"](s, o) == wire2
    got2 = SBE.decode(wire2, o)
    assert got2.conductivity_s_m == pytest.approx(4.12345) and got2.salinity_psu == 35.1234


@given(
    t=st.floats(-5.0, 45.0), c=st.floats(0.0, 7.0), p=st.floats(0.0, 7000.0), sal=st.booleans(), sv=st.booleans()
)
def test_sbe37_round_trip(t: float, c: float, p: float, sal: bool, sv: bool) -> None:
    o = SBE.options_from_dict({"salinity": sal, "sound_speed": sv}, "t")
    s = CtdSample(0, c, t, p, salinity_psu=35.0, sound_speed_m_s=1500.0)
    got = SBE.decode(SBE.ENCODERS["CTD"](s, o), o)
    assert abs(got.temperature_c - t) <= 0.51e-4
    assert abs(got.conductivity_s_m - c) <= 0.51e-5
    assert abs(got.pressure_dbar - p) <= 0.51e-3
    assert math.isnan(got.salinity_psu) != sal


# ---- fuzzing -----------------------------------------------------------------------------------

CORPUS = [
    DQ.ENCODERS["P3"](ps(100.0), DQ.Options()),
    b"*0100P3\r\n",
    KEL.ENCODERS["F73"](ps(100.0), KEL.Options()),
    KEL.ENCODERS["F48"](ps(100.0), KEL.Options()),
    keller_request(1, 73, 1),
    *(w for *_, w in IPS_GOLDEN),
    b"23.7658, 4.12345, 100.500\r\n",
]


@pytest.mark.parametrize("proto", [DQ, KEL, IPS, SBE], ids=lambda p: p.name)
def test_fuzz(proto, make_fuzzer) -> None:
    fz = make_fuzzer(CORPUS, 11)
    msgs, parser = fz.parser(proto.make_parser)
    ok, bad = fz.decoder(proto.decode)
    assert msgs > 0 and ok > 0 and bad > 0
    assert parser.stats.error_count + parser.stats.bytes_dropped > 0
