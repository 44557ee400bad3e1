"""Altimeter codecs: golden bytes, round trips, polling, fuzzing, checksum corruption."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bridge.codecs.altimeters import PROTOCOLS, AltimeterReading, fixed
from hil_bridge.codecs.registry import CodecRegistry
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import AltimeterSample

TRI = PROTOCOLS["tritech_pa500"]
VA = PROTOCOLS["valeport_va500"]
BEN = PROTOCOLS["benthos_psa916"]


def alt(r: float, valid: bool = True, p: float = math.nan) -> AltimeterSample:
    return AltimeterSample(t_ns=0, range_m=r, valid=valid, pressure_dbar=p)


# ---- golden bytes ---------------------------------------------------------------------------

GOLDEN = [
    # (protocol, options, message, sample, bytes)
    (
        VA, {}, "PRVAT", alt(0.115, p=10.073 - 10.1325),
        b"$PRVAT,"  # proprietary Valeport altimeter sentence
        b"00.115,M,"  # altitude xx.xxx metres
        b"0010.073,dBar"  # absolute pressure xxxx.xxx dBar (sea pressure + 10.1325)
        b"*39\r\n",  # XOR checksum: the spec vector
    ),
    (
        TRI, {}, "RANGE", alt(12.3456),
        b"012.346"  # 3P3: three digits, point, three decimals (rounded)
        b"m\r\n",  # units label, CR LF
    ),
    (TRI, {"digits": "2P3"}, "RANGE", alt(1.5), b"01.500m\r\n"),  # 2P3: xx.xxx
    (TRI, {"digits": "3P2"}, "RANGE", alt(1.5), b"001.50m\r\n"),  # 3P2: xxx.xx
    (TRI, {"address": "C"}, "RANGE", alt(7.25), b"C007.250m\r\n"),  # addressed: letter prefix
    (TRI, {}, "RANGE", alt(math.nan, False), b"000.000m\r\n"),  # no echo, "zero" switch setting
    (TRI, {"no_echo": "maximum", "max_range_m": 50.0}, "RANGE", alt(math.nan, False), b"050.000m\r\n"),
    (
        TRI, {}, "PADBT", alt(10.0),
        b"$PADBT,"
        b"32.81,f,"  # feet: 10 / 0.3048 = 32.808
        b"10.00,M,"  # metres
        b"5.47,F"  # fathoms: 10 / 1.8288 = 5.468
        b"*3F\r\n",  # XOR of PADBT,32.81,f,10.00,M,5.47,F
    ),
    (TRI, {}, "PADBT", alt(math.nan, False), b"$PADBT,,f,,M,,F*2E\r\n"),  # no echo: empty values
    (
        BEN, {}, "RANGE", alt(5.25),
        b"R"  # range marker
        b"05.25"  # metres xx.xx
        b"\r\n",
    ),
    (BEN, {}, "RANGE", alt(0.5), b"R00.00\r\n"),  # below the 0.80 m minimum: no-echo value
]


@pytest.mark.parametrize(("proto", "opts", "msg", "sample", "wire"), GOLDEN)
def test_golden_encode_and_decode(proto, opts, msg, sample, wire) -> None:
    o = proto.options_from_dict(opts, "test")
    assert proto.ENCODERS[msg](sample, o) == wire
    got = proto.decode(wire, o)
    assert isinstance(got, AltimeterReading)
    assert got.raw == wire
    assert got.valid == (sample.valid and not (proto is BEN and sample.range_m < 0.8))
    if got.valid:
        assert got.range_m == pytest.approx(sample.range_m, abs=0.0051)  # 2-decimal formats quantise to 0.005
    else:
        assert math.isnan(got.range_m)


def test_golden_checksums_hand_computed() -> None:
    # the PADBT checksums above, recomputed independently of the codec
    def xor(body: bytes) -> int:
        c = 0
        for b in body:
            c ^= b
        return c

    assert xor(b"PADBT,32.81,f,10.00,M,5.47,F") == 0x3F
    assert xor(b"PADBT,,f,,M,,F") == 0x2E
    assert xor(b"PRVAT,00.115,M,0010.073,dBar") == 0x39  # the spec vector


def test_no_negative_zero_on_the_wire() -> None:
    assert fixed(-0.0004, 3, 3) == "000.000"
    assert fixed(-0.0, 2, 3) == "00.000"
    assert fixed(-0.0006, 3, 3) == "-000.001"
    assert VA.ENCODERS["PRVAT"](alt(0.0, p=-10.1325004), VA.Options()).startswith(b"$PRVAT,00.000,M,0000.000,dBar")


def test_va500_pressure_field_sea_reference() -> None:
    o = VA.options_from_dict({"pressure_reference": "sea"}, "t")
    assert VA.ENCODERS["PRVAT"](alt(3.0, p=20.5), o) == b"$PRVAT,03.000,M,0020.500,dBar*3D\r\n"
    assert VA.decode(b"$PRVAT,03.000,M,0020.500,dBar*3D\r\n", o).pressure_dbar == 20.5


# ---- round trips ------------------------------------------------------------------------------


@given(r=st.floats(0.001, 49.9995), digits=st.sampled_from(["2P3", "3P2", "3P3"]))
def test_tritech_round_trip(r: float, digits: str) -> None:
    o = TRI.options_from_dict({"digits": digits}, "t")
    got = TRI.decode(TRI.ENCODERS["RANGE"](alt(r), o), o)
    q = 0.0051 if digits == "3P2" else 0.00051
    if round(r, 2 if digits == "3P2" else 3) == 0.0:  # rounds to the no-echo value
        assert not got.valid
    else:
        assert got.valid and abs(got.range_m - r) <= q


@given(r=st.floats(0.0, 10000.0) | st.just(math.nan))
def test_tritech_out_of_range_is_no_echo(r: float) -> None:
    # beyond the 50 m setting the unit reports no echo, as the real one does
    o = TRI.Options()
    got = TRI.decode(TRI.ENCODERS["RANGE"](alt(r), o), o)
    assert got.valid == (math.isfinite(r) and 0.0005 <= r <= 50.0)


@given(r=st.floats(0.0, 400.0))
def test_padbt_round_trip(r: float) -> None:
    o = TRI.Options()
    got = TRI.decode(TRI.ENCODERS["PADBT"](alt(r), o), o)
    assert got.valid and abs(got.range_m - r) <= 0.0051


@given(a=st.floats(0.0005, 49.9995), p=st.floats(-10.0, 9989.0))
def test_prvat_round_trip(a: float, p: float) -> None:
    o = VA.Options()
    got = VA.decode(VA.ENCODERS["PRVAT"](alt(a, p=p), o), o)
    assert got.valid and abs(got.range_m - a) <= 0.00051
    assert abs(got.pressure_dbar - p) <= 0.00051


@given(r=st.floats(0.80, 99.99))
def test_benthos_round_trip_whole_span(r: float) -> None:
    got = BEN.decode(BEN.ENCODERS["RANGE"](alt(r), BEN.Options()))
    assert got.valid and abs(got.range_m - r) <= 0.0051


# ---- polling ----------------------------------------------------------------------------------


def test_tritech_answers_only_its_interrogation() -> None:
    s = alt(3.5)
    plain = TRI.Options()
    assert TRI.answer(b"Z", s, plain) == b"003.500m\r\n"
    assert TRI.answer(b"Z\r\n", s, plain) == b"003.500m\r\n"
    for other in (b"A", b"z", b"ZZ", b"", b"*0100P3\r\n"):
        assert TRI.answer(other, s, plain) is None
    addressed = TRI.options_from_dict({"address": "D"}, "t")
    assert TRI.answer(b"D", s, addressed) == b"D003.500m\r\n"
    for other in (b"Z", b"A", b"H", b"d"):
        assert TRI.answer(other, s, addressed) is None


# ---- parser behaviour -------------------------------------------------------------------------


def test_parsers_resynchronise_and_count() -> None:
    p = VA.make_parser()
    good = VA.ENCODERS["PRVAT"](alt(1.0, p=0.0), VA.Options())
    stream = b"\x00garbage" + good[:10] + good + good.replace(b"*", b"0*") + good
    msgs = []
    for i in range(0, len(stream), 3):  # arbitrary chunking
        msgs += p.feed(stream[i : i + 3])
    assert len(msgs) == 2  # the truncated and the corrupted sentence are rejected
    assert p.stats.errors["truncated sentence"] == 1
    assert p.stats.error_count == 2
    assert p.stats.bytes_dropped == len(b"\x00garbage")


def test_tritech_mixed_stream() -> None:
    p = TRI.make_parser()
    o = TRI.Options()
    data = TRI.ENCODERS["RANGE"](alt(1.0), o) + b"12.3m\r\n" + TRI.ENCODERS["PADBT"](alt(2.0), o)
    got = p.feed(data)
    assert [m.kind for m in got] == ["RANGE", "PADBT"]
    assert p.stats.error_count == 1


def test_strict_decode_rejects() -> None:
    with pytest.raises(DecodeError):
        VA.decode(b"$PRVAT,00.115,M,0010.073,dBar*39")  # no line end: incomplete
    with pytest.raises(DecodeError):
        VA.decode(b"$PRVAT,00.115,M,0010.073,dBar*39\r\n" * 2)
    with pytest.raises(DecodeError):
        TRI.decode(b"012.346m\n")  # Tritech ends CR LF
    with pytest.raises(DecodeError):
        BEN.decode(b"R5.25\r\n")


def test_options_rejected_with_one_line() -> None:
    with pytest.raises(ConfigError, match=r"^prof: options\.address: expected one of"):
        TRI.options_from_dict({"address": "Q"}, "prof")
    with pytest.raises(ConfigError, match=r"options\.colour: expected one of"):
        VA.options_from_dict({"colour": 1}, "prof")
    with pytest.raises(ConfigError, match=r"options\.no_echo_m: expected a finite number"):
        BEN.options_from_dict({"no_echo_m": "x"}, "prof")


def test_registry_sees_every_altimeter() -> None:
    reg = CodecRegistry(modules=("hil_bridge.codecs.altimeters",))
    assert reg.names() == ["benthos_psa916", "tritech_pa500", "valeport_va500"]
    assert reg.get("tritech_pa500").can_answer_polls
    assert reg.get("valeport_va500").default_options() == VA.Options()


# ---- fuzzing and corruption --------------------------------------------------------------------

CORPUS = [wire for *_, wire in GOLDEN]


@pytest.mark.parametrize("proto", [TRI, VA, BEN], ids=lambda p: p.name)
def test_fuzz(proto, make_fuzzer) -> None:
    fz = make_fuzzer(CORPUS, 4)
    msgs, parser = fz.parser(proto.make_parser)
    ok, bad = fz.decoder(proto.decode)
    # the mutations leave some inputs intact and break most: both outcomes must occur
    assert msgs > 0 and parser.stats.error_count > 0
    assert ok > 0 and bad > 0


@pytest.mark.parametrize("wire", [GOLDEN[0][4], GOLDEN[7][4], GOLDEN[8][4]])
def test_every_single_bit_corruption_rejected(wire: bytes, flips) -> None:
    star = wire.index(b"*")
    # every byte strictly between '$' and '*' and both checksum digits
    for bad in flips(wire, 1, star + 3):
        proto = VA if wire.startswith(b"$PRVAT") else TRI
        with pytest.raises(DecodeError):
            proto.decode(bad)
        assert proto.make_parser().feed(bad) == []
