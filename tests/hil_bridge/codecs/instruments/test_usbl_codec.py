"""USBL telegrams: golden bytes, a logged EvoLogics notification, round trips, checksum flips, fuzzing."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bridge.codecs.usbl import PROTOCOLS
from hil_bridge.errors import DecodeError
from sim_core.samples import UsblSample

KONG = PROTOCOLS["kongsberg_psimssb"]
IX = PROTOCOLS["ixblue_ptsag"]
SON = PROTOCOLS["sonardyne_psonlld"]
EVO = PROTOCOLS["evologics_usbllong"]

UTC = 1_765_627_384_567_000_000  # 2025-12-13 12:03:04.567


def usbl(**kw: object) -> UsblSample:
    base: dict[str, object] = dict(
        t_ns=10446_991_981_000, utc_ns=UTC, target_id=3, valid=True, slant_range_m=100.0, bearing_deg=45.0,
        elevation_deg=60.0, relative_ned_m=(35.36, 35.36, 86.6), relative_xyz_m=(50.0, -10.0, 86.6),
        lat_deg=47.123456789, lon_deg=-122.98765432, depth_m=86.6, accuracy_m=0.35, vessel_heading_deg=30.0,
        propagation_time_s=0.0667, rssi_db=-36.4,
    )
    base.update(kw)
    return UsblSample(**base)  # type: ignore[arg-type]


def xor(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def nmea(body: bytes) -> bytes:
    return b"$" + body + b"*%02X\r\n" % xor(body)


GOLDEN = [
    (
        KONG, {}, "PSIMSSB",
        nmea(
            b"PSIMSSB,"
            b"120304.567,"  # UTC hhmmss.sss
            b"B03,"  # transponder code
            b"A,"  # status OK
            b","  # error code: none
            b"C,N,F,"  # Cartesian, north up, filtered
            b"35.36,35.36,"  # X east, Y north (m)
            b"86.60,"  # depth m
            b"0.35,"  # expected accuracy m
            b"N,,"  # no additional information, two empty values
        ),
    ),
    (
        KONG, {"orientation": "H", "time_decimals": 2}, "PSIMSSB",
        nmea(b"PSIMSSB,120304.57,B03,A,,C,H,F,-10.00,50.00,86.60,0.35,N,,"),  # X stbd, Y fwd; hhmmss.ss
    ),
    (
        IX, {}, "PTSAG",
        nmea(
            b"PTSAG,"
            b"#27384,"  # frame counter: UTC second mod 100000
            b"120304.567,"  # UTC
            b"13,12,2025,"  # day, month, year
            b"3,"  # transponder id (0 = ship)
            b"4707.40741,N,"  # latitude ddmm.mmmmm
            b"12259.25926,W,"  # longitude dddmm.mmmmm
            b"1,86.60,"  # position valid with computed depth, depth m
            b"0,9999.00"  # no sensor depth
        ),
    ),
    (IX, {}, "PTSAX", nmea(b"PTSAX,#27384,120304.567,13,12,2025,3,50.00,-10.00,1,86.60,0,9999.00")),
    (
        SON, {}, "PSONLLD",
        nmea(
            b"PSONLLD,"
            b"120304.567,"  # UTC
            b"3,"  # beacon id
            b"A,"  # valid
            b"47.1234568,-122.9876543,"  # latitude, longitude, decimal degrees
            b"86.60,"  # depth m
            b"0.35,0.35,0.0"  # error ellipse major, minor (m), orientation (deg): UNCONFIRMED trailing fields
        ),
    ),
    (SON, {"trailing": "none"}, "PSONLLD", nmea(b"PSONLLD,120304.567,3,A,47.1234568,-122.9876543,86.60")),
    (
        EVO, {}, "USBLLONG",
        b"+++AT:128:"  # data-mode prefix: length of what follows
        b"USBLLONG,"
        b"10446.991981,10446.491981,"  # current and measurement time, device clock s
        b"3,"  # remote address
        b"50.0000,-10.0000,86.6000,"  # X, Y, Z in the transceiver frame, m
        b"35.3600,35.3600,-86.6000,"  # east, north, up, m
        b"0.0000,0.0000,0.5236,"  # roll, pitch, yaw of the transceiver, rad
        b"66700,"  # propagation time, us
        b"-36,300,"  # RSSI dB, integrity
        b"0.3500"  # accuracy m
        b"\r\n",
    ),
    (
        EVO, {"framing": "command", "eol": "\n"}, "USBLANGLES",
        b"USBLANGLES,10446.991981,10446.491981,3,"
        b"0.2618,-1.0472,"  # bearing and elevation in the transceiver frame, rad (elevation + up)
        b"0.7854,-1.0472,"  # bearing and elevation in the earth frame, rad
        b"0.0000,0.0000,0.5236,-36,300,0.3500\n",
    ),
]


@pytest.mark.parametrize(("proto", "opts", "msg", "wire"), GOLDEN)
def test_golden(proto, opts, msg, wire) -> None:
    o = proto.options_from_dict(opts, "t")
    assert proto.ENCODERS[msg](usbl(), o) == wire
    got = proto.decode(wire, o)
    assert got.kind == msg and got.valid and got.raw == wire


def test_golden_decoded_values() -> None:
    o = KONG.Options()
    k = KONG.decode(GOLDEN[0][3], o)
    assert (k.target, k.east_m, k.north_m, k.depth_m, k.accuracy_m) == ("B03", 35.36, 35.36, 86.6, 0.35)
    assert k.time_of_day_s == pytest.approx(12 * 3600 + 3 * 60 + 4.567)
    h = KONG.decode(GOLDEN[1][3], KONG.options_from_dict({"orientation": "H"}, "t"))
    assert (h.x_m, h.y_m) == (50.0, -10.0)
    g = IX.decode(GOLDEN[2][3])
    assert g.date == (13, 12, 2025) and g.frame_counter == 27384 and math.isnan(g.sensor_depth_m)
    assert g.lat_deg == pytest.approx(47.123456789, abs=1e-5 / 60) and g.lon_deg < 0
    e = EVO.decode(GOLDEN[6][3])
    assert (e.x_m, e.up_m, e.propagation_time_s, e.rssi_db, e.integrity) == (50.0, -86.6, 0.0667, -36, 300)
    a = EVO.decode(GOLDEN[7][3], EVO.options_from_dict({"eol": "\n"}, "t"))
    assert a.bearing_deg == pytest.approx(45.0, abs=0.003) and a.elevation_deg == pytest.approx(60.0, abs=0.003)


def test_logged_evologics_notification() -> None:
    # as logged by an EvoLogics S2C USBL in data mode (quoted in the comments of a public driver)
    line = (
        b"+++AT:124:USBLLONG,10446.991981,10446.534643,3,-0.0604,-1.0888,-0.5851,-0.4233,-1.0020,-0.5901,"
        b"0.0063,0.0269,-0.3295,825,-36,77,1.2375\r\n"
    )
    got = EVO.decode(line)
    assert (got.target, got.x_m, got.north_m, got.integrity, got.accuracy_m) == ("3", -0.0604, -1.002, 77, 1.2375)
    assert got.propagation_time_s == pytest.approx(825e-6)
    with pytest.raises(DecodeError, match="length"):
        EVO.decode(line.replace(b":124:", b":123:"))


def test_invalid_fixes() -> None:
    bad = usbl(valid=False)
    assert KONG.ENCODERS["PSIMSSB"](bad, KONG.Options()).startswith(b"$PSIMSSB,120304.567,B03,V,E,C,N,F,,,,,N,,*")
    assert not KONG.decode(KONG.ENCODERS["PSIMSSB"](bad, KONG.Options())).valid
    assert not IX.decode(IX.ENCODERS["PTSAG"](bad, IX.Options())).valid
    s = SON.decode(SON.ENCODERS["PSONLLD"](bad, SON.Options()))
    assert not s.valid and math.isnan(s.lat_deg)


def test_time_rounding_rolls_the_date() -> None:
    # 23:59:59.9996 prints as 00:00:00.000 of the NEXT day, never as 240000 or with the old date
    late = usbl(utc_ns=(UTC // 86_400_000_000_000 + 1) * 86_400_000_000_000 - 400_000)
    g = IX.decode(IX.ENCODERS["PTSAG"](late, IX.Options()))
    assert g.time_of_day_s == 0.0 and g.date == (14, 12, 2025)
    assert KONG.decode(KONG.ENCODERS["PSIMSSB"](late, KONG.Options())).time_of_day_s == 0.0


@given(
    lat=st.floats(-89.9999, 89.9999),
    lon=st.floats(-179.9999, 179.9999),
    depth=st.floats(0.0, 6000.0),
    tid=st.integers(0, 99),
    utc=st.integers(0, 4_000_000_000 * 10**9),
)
def test_position_round_trips(lat: float, lon: float, depth: float, tid: int, utc: int) -> None:
    s = usbl(lat_deg=lat, lon_deg=lon, depth_m=depth, target_id=tid, utc_ns=utc)
    g = IX.decode(IX.ENCODERS["PTSAG"](s, IX.Options()))
    assert abs(g.lat_deg - lat) <= 0.51e-5 / 60 and abs(g.lon_deg - lon) <= 0.51e-5 / 60
    assert abs(g.depth_m - depth) <= 0.0051 and g.target == str(tid)
    so = SON.decode(SON.ENCODERS["PSONLLD"](s, SON.Options()))
    assert abs(so.lat_deg - lat) <= 0.51e-7 and abs(so.lon_deg - lon) <= 0.51e-7
    r = KONG.options_from_dict({"coordinates": "R"}, "t")
    k = KONG.decode(KONG.ENCODERS["PSIMSSB"](s, r), r)
    assert abs(k.lat_deg - lat) <= math.degrees(0.51e-9) and abs(k.lon_deg - lon) <= math.degrees(0.51e-9)
    tod = (utc % 86_400_000_000_000) / 1e9
    assert abs(((k.time_of_day_s - tod + 43200) % 86400) - 43200) <= 0.00051  # modulo the day boundary


@given(
    ned=st.tuples(st.floats(-5000.0, 5000.0), st.floats(-5000.0, 5000.0), st.floats(0.0, 5000.0)),
    prop=st.floats(0.0, 10.0),
    data_mode=st.booleans(),
)
def test_evologics_round_trip(ned: tuple[float, float, float], prop: float, data_mode: bool) -> None:
    o = EVO.options_from_dict({"framing": "data" if data_mode else "command"}, "t")
    s = usbl(relative_ned_m=ned, relative_xyz_m=ned, propagation_time_s=prop)
    got = EVO.decode(EVO.ENCODERS["USBLLONG"](s, o), o)
    assert abs(got.north_m - ned[0]) <= 0.51e-4 and abs(got.east_m - ned[1]) <= 0.51e-4
    assert abs(got.up_m + ned[2]) <= 0.51e-4 and abs(got.propagation_time_s - prop) <= 0.51e-6


def test_evologics_cr_only_lines() -> None:
    o = EVO.options_from_dict({"eol": "\r"}, "t")
    wire = EVO.ENCODERS["USBLLONG"](usbl(), o) + EVO.ENCODERS["USBLANGLES"](usbl(), o)
    assert b"\n" not in wire
    assert [m.kind for m in EVO.make_parser(o).feed(wire)] == ["USBLLONG", "USBLANGLES"]


@pytest.mark.parametrize("index", [0, 2, 3, 4])
def test_every_single_bit_corruption_rejected(index: int, flips) -> None:
    proto, opts, _, wire = GOLDEN[index]
    o = proto.options_from_dict(opts, "t")
    star = wire.rindex(b"*")
    for bad in flips(wire, 1, star + 3):
        with pytest.raises(DecodeError):
            proto.decode(bad, o)
        assert proto.make_parser(o).feed(bad) == []


CORPUS = [w for *_, w in GOLDEN]


@pytest.mark.parametrize("proto", [KONG, IX, SON, EVO], ids=lambda p: p.name)
def test_fuzz(proto, make_fuzzer) -> None:
    fz = make_fuzzer(CORPUS, 31)
    msgs, parser = fz.parser(proto.make_parser)
    ok, bad = fz.decoder(proto.decode)
    assert msgs > 0 and ok > 0 and bad > 0 and parser.stats.error_count > 0
