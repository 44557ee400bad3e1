"""PD4, PD5 and PD6 golden bytes written out by hand, checked by the encoders and the parsers."""

from __future__ import annotations

import math

import pytest

from hil_bridge.codecs import rdi_ascii, rdi_pd45
from hil_bridge.errors import DecodeError
from sim_core.samples import DvlSample

BT = (0.5, -0.25, 0.01, 0.002)  # vehicle over the bottom, every frame alike for the test
WT = (0.1, 0.2, -0.05, 0.0)  # vehicle through the water
SAMPLE = DvlSample(
    t_ns=0, utc_ns=1396902158530000000,  # 2014-04-07 20:22:38.53 UTC
    ensemble=1, bottom_valid=True, beam_ranges_m=(30.0, 31.0, 29.5, math.nan),
    bt_vel_instrument=BT, bt_vel_ship=BT, bt_vel_earth=BT,
    water_valid=True, wt_vel_instrument=WT, wt_vel_ship=WT, wt_vel_earth=WT,
    heading_deg=78.3, pitch_deg=0.1, roll_deg=9.7, depth_m=12.3, temperature_c=20.23, salinity_psu=35.0,
    sound_speed_m_s=1521.0, pressure_dbar=12.345, altitude_m=29.8, time_since_bottom_s=0.25,
    distance_made_good_earth_m=(10.0, -5.0, 0.5),
)
H = bytes.fromhex
PD4_BODY = b"".join([
    H("7d"),  # ID
    H("00"),  # PD4
    H("2d00"),  # nbytes 45 (checksum excluded)
    H("b3"),  # system config: ship frame (10), tilts, 3-beam, 600 kHz (011)
    H("f401 06ff 0a00 0200"),  # bottom velocity X/Y/Z/err mm/s: +500, -250, +10, +2 (vehicle motion)
    H("b80b 1c0c 860b 0000"),  # beam ranges cm: 3000, 3100, 2950, 0 (beam 4 no bottom)
    H("08"),  # BT status: beam 4 without bottom
    H("6400 c800 ceff 0000"),  # reference-layer velocity: +100, +200, -50, 0
    H("0a00"),  # reference layer start 10 dm
    H("3200"),  # reference layer end 50 dm
    H("00"),  # reference layer status: good
    H("14 16 26 35"),  # time of first ping 20:22:38.53
    H("0000"),  # BIT
    H("f105"),  # sound speed 1521 m/s
    H("e707"),  # temperature 2023 = 20.23 C
])
PD5_BODY = b"".join([
    H("7d 01 5600"),  # ID, PD5, nbytes 86
    PD4_BODY[4:],  # the PD4 fields, unchanged
    H("23"),  # salinity 35 ppt
    H("7b00"),  # depth 123 dm
    H("0a00"),  # pitch 10 = 0.10 deg
    H("ca03"),  # roll 970 = 9.70 deg
    H("961e"),  # heading 7830 = 78.30 deg
    H("64000000 ceffffff 05000000 00000000"),  # distance made good over bottom E/N/U/err dm: 100, -50, 5, 0
    H("00000080 00000080 00000080 00000080"),  # relative to water: unknown (bad marker)
])


def _ck(body: bytes) -> bytes:
    return (sum(body) % 65536).to_bytes(2, "little")  # the rule, not the codec


PD4 = PD4_BODY + _ck(PD4_BODY)
PD5 = PD5_BODY + _ck(PD5_BODY)
OPT45 = rdi_pd45.Options(coord_frame="ship")


def test_pd4_golden() -> None:
    assert len(PD4) == 47
    assert rdi_pd45.encode_pd4(SAMPLE, OPT45) == PD4
    m = rdi_pd45.decode(PD4)
    assert m.kind == "PD4" and m.coord_frame == "ship" and m.pitch_deg is None
    assert m.velocity_m_s == pytest.approx(BT, abs=1e-12)
    assert m.range_m[:3] == pytest.approx((30.0, 31.0, 29.5)) and math.isnan(m.range_m[3])
    assert m.ref_velocity_m_s == pytest.approx(WT, abs=1e-12) and m.bt_status == 8
    assert (m.tofp_hour, m.tofp_minute, m.tofp_second, m.tofp_hundredths) == (20, 22, 38, 53)
    assert m.temperature_c == pytest.approx(20.23) and m.sound_speed_m_s == 1521


def test_pd5_golden() -> None:
    assert len(PD5) == 88
    assert rdi_pd45.encode_pd5(SAMPLE, OPT45) == PD5
    m = rdi_pd45.decode(PD5)
    assert m.kind == "PD5" and m.salinity_ppt == 35 and m.depth_m == pytest.approx(12.3)
    assert (m.pitch_deg, m.roll_deg, m.heading_deg) == pytest.approx((0.1, 9.7, 78.3))
    assert m.dmg_bottom_m == pytest.approx((10.0, -5.0, 0.5, 0.0))
    assert m.dmg_ref_m is not None and all(math.isnan(x) for x in m.dmg_ref_m)


def test_pd45_parser_finds_both_kinds_among_garbage() -> None:
    parser = rdi_pd45.make_parser()
    stream = b"\x7d\x00junk" + PD4 + b"\x00\x7d" + PD5 + PD4[:-1] + b"\x00" + PD4
    got = [m for i in range(0, len(stream), 5) for m in parser.feed(stream[i : i + 5])]
    assert [m.kind for m in got] == ["PD4", "PD5", "PD4"]
    assert dict(parser.stats.errors) == {"checksum mismatch": 1}  # the PD4 with a wrong checksum byte
    with pytest.raises(DecodeError, match="nbytes"):
        rdi_pd45.decode(PD4[:1] + b"\x01" + PD4[2:])  # a PD5 ID with PD4's length


PD6_SPACE = (
    b":SA, +0.10, +9.70, 78.30\r\n"
    b":TS,14040720223853,35.0,+20.2,  12.3,1521.0,  0\r\n"  # time, salinity, temp, depth m, sound speed, BIT
    b":RA,123.45, 300.00, 310.00, 295.00,   0.00\r\n"  # pressure kPa, beam ranges dm
    b":WI,  +100,  +200,   -50,    +0,A\r\n"
    b":WS,  +100,  +200,   -50,A\r\n"
    b":WE,  +100,  +200,   -50,A\r\n"
    b":WD,       +0.00,       +0.00,       +0.00,   0.00,  0.00\r\n"
    b":BI,  +500,  -250,   +10,    +2,A\r\n"
    b":BS,  +500,  -250,   +10,A\r\n"
    b":BE,  +500,  -250,   +10,A\r\n"
    b":BD,      +10.00,       -5.00,       +0.50,  29.80,  0.25\r\n"
)


def test_pd6_golden_space_padding() -> None:
    assert rdi_ascii.encode_pd6(SAMPLE, rdi_ascii.Options()) == PD6_SPACE
    lines = rdi_ascii.make_parser().feed(PD6_SPACE)
    by = {m.kind: m for m in lines}
    assert len(lines) == 11 and by["SA"].values == {"pitch_deg": 0.1, "roll_deg": 9.7, "heading_deg": 78.3}
    assert by["BI"].values == {"x_mm_s": 500, "y_mm_s": -250, "z_mm_s": 10, "error_mm_s": 2} and by["BI"].valid
    assert by["BD"]["range_m"] == 29.8 and by["TS"]["time"] == "14040720223853"


def test_pd6_golden_zero_padding_and_bad_status() -> None:
    o = rdi_ascii.Options(padding="zero")
    assert rdi_ascii.encode_line("SA", SAMPLE, o) == b":SA,+00.10,+09.70,078.30\r\n"
    assert rdi_ascii.encode_line("BS", SAMPLE, o) == b":BS,+00500,-00250,+00010,A\r\n"
    lost = DvlSample(t_ns=0, utc_ns=0, ensemble=1, bottom_valid=False)
    assert rdi_ascii.encode_line("BI", lost, o) == b":BI,-32768,-32768,-32768,-32768,V\r\n"
    m = rdi_ascii.decode(b":BI,-32768,-32768,-32768,-32768,V\r\n")
    assert not m.valid and all(math.isnan(x) for x in m.values.values())


def test_pd6_parser_resynchronises_and_counts() -> None:
    parser = rdi_ascii.make_parser()
    stream = (b"noise:BS,  +500,  -250\x00"  # cut off by the next line start
              b":BS,  +500,  -250,   +10,A\n"  # LF-only ending is accepted
              b":XX,1,2\r\n"  # unknown line kind
              b":BS,  +500,  -250,A\r\n"  # a field missing
              b":BE,  +5x0,  -250,   +10,A\r\n"  # not a number
              b":BE,  +500,  -250,   +10,A\r\n")
    got = parser.feed(stream)
    assert [m.kind for m in got] == ["BS", "BE"]
    assert parser.stats.error_count == 4 and parser.stats.bytes_dropped == len(b"noise")
    with pytest.raises(DecodeError):
        rdi_ascii.decode(b":SA, +0.10, +9.70, 78.30\r\n:SA, +0.10, +9.70, 78.30\r\n")
