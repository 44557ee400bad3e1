"""NMEA 2000 PGNs on CAN: identifiers, golden payloads, the nmea2000 package as the independent decoder,
fast-packet reassembly under interleaving and loss, fuzzing."""

from __future__ import annotations

import math
import struct

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nmea2000 import _canboat as canboat
from nmea2000.decoder import NMEA2000Decoder

from hil_bridge.codecs import nmea2000 as n2k
from hil_bridge.errors import DecodeError
from sim_core.samples import AltimeterSample, CtdSample, GpsSample, HeadingSample

DAY = 20435  # 2025-12-13, days since 1970-01-01
UTC = (DAY * 86400 + 12 * 3600 + 1) * 10**9 + 500_000_000  # 12:00:01.5


def gps(**kw: float) -> GpsSample:
    base = dict(
        t_ns=0, utc_ns=UTC, lat_deg=47.5, lon_deg=-122.25, alt_msl_m=-3.5, geoid_sep_m=-17.5,
        fix_quality=1, num_sats=9, hdop=0.9, pdop=1.7, sog_m_s=1.5, cog_deg=90.0,
    )
    base.update(kw)
    return GpsSample(**base)  # type: ignore[arg-type]


def theirs(frames: list[can.Message]) -> dict[str, object]:
    """Decode with the independent nmea2000 package (canboat's database); raw values by field id."""
    dec = NMEA2000Decoder()
    out = None
    for f in frames:
        out = dec.decode(f) or out
    assert out is not None, "nmea2000 did not complete the message"
    return {f.id: f.raw_value for f in out.fields}


# ---- identifiers -------------------------------------------------------------------------------


def test_identifier_spec_vectors() -> None:
    assert n2k.can_id(129025, 2, 2) == 0x09F80102
    assert n2k.can_id(129029, 3, 0x23) == 0x0DF80523
    assert n2k.split_can_id(0x0DF80523) == (129029, 3, 0x23, 0xFF)
    # and the independent composer agrees for every PGN we send
    for pgn in n2k.LAYOUTS:
        assert n2k.can_id(pgn, 6, 0x42) == canboat.can_id_compose(6, pgn, 0x42, 255)
    # PDU1 (PF < 240): PS is the destination
    assert n2k.split_can_id(n2k.can_id(59904, 6, 1, destination=0x22)) == (59904, 6, 1, 0x22)


def test_frames_are_extended_with_pgn_priorities() -> None:
    o = n2k.Options(source_address=2)
    msgs = n2k.ENCODERS["129025"](gps(), o)
    assert len(msgs) == 1 and msgs[0].is_extended_id and msgs[0].arbitration_id == 0x09F80102
    ids = {name: n2k.ENCODERS[name](s, o)[0].arbitration_id >> 26 for name, s in SAMPLES.items()}
    assert ids == {"129025": 2, "129026": 2, "127250": 2, "128267": 3, "130311": 5, "129029": 3}
    forced = n2k.options_from_dict({"priority": 7}, "t")
    assert n2k.ENCODERS["129025"](gps(), forced)[0].arbitration_id >> 26 == 7


# ---- golden payloads -----------------------------------------------------------------------------

SAMPLES = {
    "129025": gps(),
    "129026": gps(),
    "129029": gps(),
    "127250": HeadingSample(
        t_ns=0, heading_true_deg=90.0, heading_mag_deg=80.0, deviation_deg=1.5, variation_deg=-3.25
    ),
    "128267": AltimeterSample(t_ns=0, range_m=12.34),
    "130311": CtdSample(t_ns=0, conductivity_s_m=4.0, temperature_c=12.5, pressure_dbar=10.0),
}

GOLDEN_PAYLOADS = {
    "129025": (
        struct.pack("<i", 475_000_000)  # latitude 47.5 deg, 1e-7
        + struct.pack("<i", -1_222_500_000)  # longitude -122.25 deg
    ),
    "129026": (
        bytes([0x00])  # SID: (t_ns // 100 ms) % 253
        + bytes([0b1111_1100])  # COG reference 0 (true) in bits 0-1, reserved bits all 1
        + struct.pack("<H", 15708)  # COG pi/2 rad, 1e-4 rad
        + struct.pack("<H", 150)  # SOG 1.5 m/s, 0.01
        + b"\xff\xff"  # reserved
    ),
    "127250": (
        bytes([0x00])  # SID
        + struct.pack("<H", 15708)  # heading 90 deg true, 1e-4 rad
        + struct.pack("<h", 262)  # deviation 1.5 deg = 0.02618 rad
        + struct.pack("<h", -567)  # variation -3.25 deg = -0.05672 rad
        + bytes([0b1111_1100])  # reference 0 (true), reserved 6 bits 1
    ),
    "128267": (
        bytes([0x00])  # SID
        + struct.pack("<I", 1234)  # depth 12.34 m, 0.01 m
        + struct.pack("<h", 0)  # offset 0, 0.001 m
        + bytes([0xFF])  # range: not available
    ),
    "130311": (
        bytes([0x00])  # SID
        + bytes([0b1100_0000])  # temperature source 0 (sea) bits 0-5, humidity source n/a (3) bits 6-7
        + struct.pack("<H", 28565)  # 285.65 K, 0.01 K
        + struct.pack("<h", 0x7FFF)  # humidity not available
        + struct.pack("<H", 0xFFFF)  # atmospheric pressure not available
    ),
    "129029": (
        bytes([0x00])  # SID
        + struct.pack("<H", DAY)  # date, days since 1970
        + struct.pack("<I", 432_015_000)  # time 43201.5 s since midnight, 1e-4 s
        + struct.pack("<q", 475_000_000_000_000_000)  # latitude 47.5 deg, 1e-16
        + struct.pack("<q", -1_222_500_000_000_000_000)  # longitude
        + struct.pack("<q", -3_500_000)  # altitude -3.5 m, 1e-6 m
        + bytes([0x10])  # GNSS type 0 (GPS) bits 0-3, method 1 (GNSS fix) bits 4-7
        + bytes([0b1111_1100])  # integrity 0 bits 0-1, reserved 6 bits 1
        + bytes([9])  # satellites
        + struct.pack("<h", 90)  # HDOP 0.9, 0.01
        + struct.pack("<h", 170)  # PDOP 1.7
        + struct.pack("<i", -1750)  # geoidal separation -17.5 m, 0.01 m
        + bytes([0])  # reference stations: none
    ),
}


@pytest.mark.parametrize("name", list(GOLDEN_PAYLOADS))
def test_golden_payloads(name: str) -> None:
    frames = n2k.ENCODERS[name](SAMPLES[name], n2k.Options())
    got = n2k.decode(frames)
    assert got.raw == GOLDEN_PAYLOADS[name]
    if name != "129029":
        assert len(frames) == 1 and bytes(frames[0].data) == GOLDEN_PAYLOADS[name]
    assert got.pgn == int(name) and got.source == 0x23


def test_golden_fast_packet_frames() -> None:
    frames = n2k.ENCODERS["129029"](SAMPLES["129029"], n2k.Options(source_address=0x23))
    p = GOLDEN_PAYLOADS["129029"]
    assert len(p) == 43
    expect = [
        bytes([0x00, 43]) + p[0:6],  # frame 0: sequence 0 | index 0, total length, 6 bytes
        bytes([0x01]) + p[6:13],  # frames 1-5: sequence 0 | index, 7 bytes each
        bytes([0x02]) + p[13:20],
        bytes([0x03]) + p[20:27],
        bytes([0x04]) + p[27:34],
        bytes([0x05]) + p[34:41],
        bytes([0x06]) + p[41:43] + b"\xff" * 5,  # last frame padded with 0xFF
    ]
    assert [bytes(f.data) for f in frames] == expect
    assert all(f.arbitration_id == 0x0DF80523 and f.is_extended_id and f.dlc == 8 for f in frames)
    assert [bytes(f.data) for f in frames] == canboat.fast_packet_fragment(0, p)  # independent framing


# ---- the independent decoder ---------------------------------------------------------------------


def test_nmea2000_package_decodes_every_pgn() -> None:
    o = n2k.Options()
    t = theirs(n2k.ENCODERS["129025"](SAMPLES["129025"], o))
    assert t["latitude"] == pytest.approx(47.5) and t["longitude"] == pytest.approx(-122.25)
    t = theirs(n2k.ENCODERS["129026"](SAMPLES["129026"], o))
    assert t["cogReference"] == 0 and t["cog"] == pytest.approx(1.5708) and t["sog"] == pytest.approx(1.5)
    t = theirs(n2k.ENCODERS["127250"](SAMPLES["127250"], o))
    assert t["heading"] == pytest.approx(1.5708) and t["deviation"] == pytest.approx(0.0262)
    assert t["variation"] == pytest.approx(-0.0567) and t["reference"] == 0
    t = theirs(n2k.ENCODERS["128267"](SAMPLES["128267"], o))
    assert t["depth"] == pytest.approx(12.34) and t["offset"] == 0 and t["range"] is None
    t = theirs(n2k.ENCODERS["130311"](SAMPLES["130311"], o))
    assert t["temperature"] == pytest.approx(285.65) and t["humidity"] is None
    assert t["atmosphericPressure"] is None and t["temperatureSource"] == 0
    t = theirs(n2k.ENCODERS["129029"](SAMPLES["129029"], o))
    assert t["date"] == DAY and t["time"] == pytest.approx(43201.5)
    assert t["latitude"] == pytest.approx(47.5, abs=1e-12) and t["longitude"] == pytest.approx(-122.25, abs=1e-12)
    assert t["altitude"] == pytest.approx(-3.5) and t["numberOfSvs"] == 9 and t["method"] == 1
    assert t["hdop"] == pytest.approx(0.9) and t["pdop"] == pytest.approx(1.7)
    assert t["geoidalSeparation"] == pytest.approx(-17.5) and t["referenceStations"] == 0


@settings(max_examples=60, deadline=None)
@given(
    lat=st.floats(-90.0, 90.0),
    lon=st.floats(-180.0, 180.0),
    alt=st.floats(-1000.0, 20000.0),
    utc=st.integers(0, 65532 * 86400 * 10**9),
    sats=st.integers(0, 60),
    fix=st.integers(0, 8),
)
def test_gnss_round_trip_ours_and_theirs(*, lat: float, lon: float, alt: float, utc: int, sats: int, fix: int) -> None:
    s = gps(lat_deg=lat, lon_deg=lon, alt_msl_m=alt, utc_ns=utc, num_sats=sats, fix_quality=fix)
    frames = n2k.ENCODERS["129029"](s, n2k.Options())
    ours = n2k.decode(frames).values
    t = theirs(frames)
    if fix == 0:  # no fix: position not available
        assert ours["latitude"] is None and t["latitude"] is None
        return
    # half a 1e-16 deg step plus one double rounding of the result
    assert abs(ours["latitude"] - lat) <= 0.5e-16 + math.ulp(lat)  # type: ignore[operator]
    assert abs(ours["longitude"] - lon) <= 0.5e-16 + math.ulp(lon)  # type: ignore[operator]
    assert abs(ours["altitude"] - alt) <= 0.51e-6  # type: ignore[operator]
    assert abs(ours["utc_ns"] - utc) <= 50_000  # type: ignore[operator]  # 1e-4 s time field
    # canboat multiplies by 1e-16 (two roundings): a few ulps apart at most
    assert t["latitude"] == pytest.approx(ours["latitude"], abs=4 * math.ulp(lat) + 1e-16)
    assert t["longitude"] == pytest.approx(ours["longitude"], abs=4 * math.ulp(lon) + 1e-16)
    assert t["date"] == ours["date"] and t["method"] == fix and t["numberOfSvs"] == sats


def test_gnss_date_rollover() -> None:
    end = (DAY + 1) * 86400 * 10**9
    # 23:59:59.99994 rounds down to the last 1e-4 s tick of the day
    v = n2k.decode(n2k.ENCODERS["129029"](gps(utc_ns=end - 60_000), n2k.Options())).values
    assert v["date"] == DAY and v["time"] == pytest.approx(86399.9999, abs=1e-9)
    # 23:59:59.99996 rounds up to midnight: it must carry into the next day, not print time 86400.0
    for utc in (end - 40_000, end):
        v = n2k.decode(n2k.ENCODERS["129029"](gps(utc_ns=utc), n2k.Options())).values
        assert v["date"] == DAY + 1 and v["time"] == 0


@settings(max_examples=80, deadline=None)
@given(
    heading=st.floats(0.0, 359.99) | st.sampled_from([0.0, -0.0, 359.99]),
    dev=st.floats(-180.0, 180.0),
    var=st.floats(-180.0, 180.0),
)
def test_heading_round_trip(heading: float, dev: float, var: float) -> None:
    s = HeadingSample(0, heading, heading, dev, var)
    frames = n2k.ENCODERS["127250"](s, n2k.Options())
    v = n2k.decode(frames).values
    q = math.degrees(0.5e-4) + 1e-9  # half a 1e-4 rad step
    assert abs(v["heading"] - heading) <= q  # type: ignore[operator]
    assert abs(v["deviation"] - dev) <= q and abs(v["variation"] - var) <= q  # type: ignore[operator]
    assert theirs(frames)["heading"] == pytest.approx(math.radians(v["heading"]), abs=1e-9)  # type: ignore[arg-type]


@settings(max_examples=80, deadline=None)
@given(lat=st.floats(-90.0, 90.0), lon=st.floats(-180.0, 180.0), sog=st.floats(0.0, 655.0), cog=st.floats(0.0, 359.99))
def test_rapid_round_trip(lat: float, lon: float, sog: float, cog: float) -> None:
    s = gps(lat_deg=lat, lon_deg=lon, sog_m_s=sog, cog_deg=cog)
    v = n2k.decode(n2k.ENCODERS["129025"](s, n2k.Options())).values
    assert abs(v["latitude"] - lat) <= 0.51e-7 and abs(v["longitude"] - lon) <= 0.51e-7  # type: ignore[operator]
    v = n2k.decode(n2k.ENCODERS["129026"](s, n2k.Options())).values
    assert abs(v["sog"] - sog) <= 0.0051  # type: ignore[operator]
    assert abs(v["cog"] - cog) <= math.degrees(0.5e-4) + 1e-9  # type: ignore[operator]


@given(depth=st.floats(0.0, 1e7), temp=st.floats(-2.0, 40.0))
def test_depth_and_environment_round_trip(depth: float, temp: float) -> None:
    v = n2k.decode(n2k.ENCODERS["128267"](AltimeterSample(0, depth), n2k.Options())).values
    assert abs(v["depth"] - depth) <= 0.0051  # type: ignore[operator]
    v = n2k.decode(n2k.ENCODERS["130311"](CtdSample(0, 4.0, temp, 0.0), n2k.Options())).values
    assert abs(v["temperature"] - temp) <= 0.0051  # type: ignore[operator]


def test_not_available_markers() -> None:
    nofix = gps(fix_quality=0, cog_deg=math.nan)
    v = n2k.decode(n2k.ENCODERS["129025"](nofix, n2k.Options())).values
    assert v == {"latitude": None, "longitude": None}
    assert bytes(n2k.ENCODERS["129025"](nofix, n2k.Options())[0].data) == bytes.fromhex("ffffff7fffffff7f")
    v = n2k.decode(n2k.ENCODERS["128267"](AltimeterSample(0, math.nan, valid=False), n2k.Options())).values
    assert v["depth"] is None
    assert theirs(n2k.ENCODERS["128267"](AltimeterSample(0, math.nan, valid=False), n2k.Options()))["depth"] is None


# ---- fast-packet reassembly ------------------------------------------------------------------------


def _fp(src: int, t_ns: int) -> list[can.Message]:
    return n2k.ENCODERS["129029"](gps(t_ns=t_ns), n2k.Options(source_address=src))


def test_interleaved_sources_and_sequences() -> None:
    a, b, c = _fp(1, 0), _fp(2, 0), _fp(1, 100_000_000)  # c: same source, next sequence counter
    mixed = [f for trio in zip(a, b, c, strict=True) for f in trio]
    p = n2k.make_parser()
    got = p.feed(mixed)
    assert sorted((m.source, m.pgn) for m in got) == [(1, 129029), (1, 129029), (2, 129029)]
    assert all(m.frames == 7 for m in got)
    assert p.stats.error_count == 0


def test_lost_frames_are_counted_and_recovered_from() -> None:
    p = n2k.make_parser()
    a = _fp(1, 0)
    single = n2k.ENCODERS["129025"](gps(), n2k.Options(source_address=1))
    got = p.feed([*a[:3], *a[4:], *single, *_fp(1, 0)])  # frame 3 lost, then a good transfer
    assert [m.pgn for m in got] == [129025, 129029]
    assert p.stats.errors["fast packet frame lost"] == 1
    assert p.stats.errors["fast packet without start"] == 2  # frames 5 and 6 after the drop
    p2 = n2k.make_parser()
    assert p2.feed([*a[:4], *a]) and p2.stats.errors["fast packet incomplete"] == 1  # restarted
    p3 = n2k.make_parser()
    assert p3.feed(a[1:]) == [] and p3.stats.errors["fast packet without start"] == 6


def test_strict_decode_rejects() -> None:
    a = _fp(1, 0)
    with pytest.raises(DecodeError):
        n2k.decode(a[:-1])  # incomplete
    with pytest.raises(DecodeError):
        n2k.decode([*a, *a])  # two messages
    with pytest.raises(DecodeError):
        n2k.decode(can.Message(arbitration_id=0x123, data=b"\x00" * 8, is_extended_id=False))
    with pytest.raises(DecodeError):
        n2k.decode(can.Message(arbitration_id=0x09F80102, data=b"\x00" * 3, is_extended_id=True))


# ---- fuzzing -------------------------------------------------------------------------------------


def _frame_bytes(m: can.Message) -> bytes:
    return m.arbitration_id.to_bytes(4, "big") + bytes(m.data)


def _bytes_frame(b: bytes) -> can.Message:
    ident = int.from_bytes(b[:4].ljust(4, b"\x00"), "big") & 0x1FFFFFFF
    return can.Message(arbitration_id=ident, data=b[4:12], is_extended_id=b[:1] != b"\x7f")


def test_fuzz_frames(make_fuzzer) -> None:
    corpus = [_frame_bytes(m) for name, s in SAMPLES.items() for m in n2k.ENCODERS[name](s, n2k.Options())]
    fz = make_fuzzer(corpus, 29)
    frames = [_bytes_frame(b) for b in fz.inputs]
    p = n2k.make_parser()
    msgs = 0
    for i in range(0, len(frames), 7):
        msgs += len(p.feed(frames[i : i + 7]))  # never raises
    ok = bad = 0
    for f in frames:  # the strict decoder on the same 100,000 frames: only DecodeError may escape
        try:
            n2k.decode(f)
            ok += 1
        except DecodeError:
            bad += 1
    assert msgs > 0 and p.stats.error_count > 0
    assert ok > 0 and bad > 0
