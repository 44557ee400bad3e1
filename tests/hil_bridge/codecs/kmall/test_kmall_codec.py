"""KMALL datagrams: hand-computed bytes, round trips, the push parser, and the independent reader pykmall."""

from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bridge.codecs import kmall
from hil_bridge.codecs.registry import default_registry
from sim_core.samples import MultibeamSample

UTC = 1_780_315_200_250_000_000  # 2026-06-01T12:00:00.25Z


def _sample(n: int = 2, **kw: Any) -> MultibeamSample:
    ang = tuple(np.linspace(-45.0, 45.0, n).tolist()) if n > 1 else (0.0,)
    base: dict[str, Any] = dict(
        t_ns=250_000_000, utc_ns=UTC, ping=7, lat_deg=60.5, lon_deg=4.75, transducer_depth_m=20.0,
        heading_deg=90.0, pitch_deg=-2.0, roll_deg=1.5, sog_m_s=0.5, cog_deg=88.0, vel_ned_m_s=(0.01, 0.5, 0.02),
        rates_deg_s=(0.1, -0.2, 0.3), sound_speed_tx_m_s=1490.0, ping_rate_hz=2.0, beam_angle_deg=ang,
        beam_angle_re_rx_deg=ang, valid=(True,) * n, range_m=(10.0,) * n, two_way_travel_time_s=(0.0125,) * n,
        x_m=(0.25,) * n, y_m=tuple(np.linspace(-10.0, 10.0, n).tolist()), z_m=(10.0,) * n,
        delta_lat_deg=(1e-5,) * n, delta_lon_deg=(-2e-5,) * n, footprint_along_m=(0.17,) * n,
        footprint_across_m=(0.2,) * n, uncertainty_ver_m=(0.03,) * n, uncertainty_hor_m=(0.05,) * n,
        incidence_deg=(30.0,) * n, svp_depth_m=(0.0, 50.0), svp_sound_speed_m_s=(1490.0, 1485.5),
        svp_temperature_c=(8.0, 7.0), svp_salinity=(34.0, 35.0),
    )
    base.update(kw)
    return MultibeamSample(**base)


OPT = kmall.KmallOptions()


def test_svp_bytes_by_hand() -> None:
    data = kmall.ENCODERS["SVP"](_sample(), OPT)
    expect = b"".join([
        struct.pack("<I", 92),                 # numBytesDgm: 20 header + 28 common + 2 x 20 points + 4
        b"#SVP", bytes([1, 0]),                # dgmType, dgmVersion 1, systemID 0
        struct.pack("<H", 2040),               # echoSounderID
        struct.pack("<II", 1_780_315_200, 250_000_000),  # UTC seconds, nanoseconds
        struct.pack("<HH", 28, 2), b"S01\0",   # numBytesCmnPart, numSamples, sensorFormat S01 (CTD)
        struct.pack("<I", 1_780_315_200),      # time_sec of the profile
        struct.pack("<dd", 60.5, 4.75),        # latitude, longitude
        struct.pack("<ffIff", 0.0, 1490.0, 0, 8.0, 34.0),   # depth, sound speed, padding, T, S
        struct.pack("<ffIff", 50.0, 1485.5, 0, 7.0, 35.0),
        struct.pack("<I", 92),                 # the trailing length
    ])
    assert data == expect
    d = kmall.decode(data)
    assert d.kind == "#SVP" and d.points is not None and d.points["depth_m"].tolist() == [0.0, 50.0]


def test_mrz_layout_by_hand() -> None:
    s = _sample(2)
    data = kmall.ENCODERS["MRZ"](s, OPT)
    # header 20, partition 4, common part 12, ping info 144, one tx sector 36, rx info 32, 2 x 120, trailer 4
    assert len(data) == 20 + 4 + 12 + 144 + 36 + 32 + 240 + 4 == struct.unpack_from("<I", data, 0)[0]
    assert data[4:8] == b"#MRZ" and data[8] == 0 and struct.unpack_from("<H", data, 10)[0] == 2040
    assert struct.unpack_from("<HH", data, 20) == (1, 1)                       # numOfDgms, dgmNum
    assert struct.unpack_from("<HH", data, 24) == (12, 7)                      # numBytesCmnPart, pingCnt
    pi = 36
    assert struct.unpack_from("<H", data, pi)[0] == 144                       # numBytesInfoData
    assert struct.unpack_from("<f", data, pi + 4)[0] == 2.0                   # pingRate_Hz
    assert data[pi + 8] == 1                                                   # beamSpacing: equiangle
    assert struct.unpack_from("<f", data, pi + 16)[0] == 300000.0             # frequencyMode_Hz
    assert struct.unpack_from("<HH", data, pi + 92) == (1, 36)                 # numTxSectors, bytes each
    assert struct.unpack_from("<f", data, pi + 96)[0] == 90.0                 # headingVessel_deg
    assert struct.unpack_from("<f", data, pi + 100)[0] == 1490.0              # soundSpeedAtTxDepth
    assert struct.unpack_from("<ff", data, pi + 104) == (20.0, -20.0)         # tx depth, z_waterLevelReRefPoint
    assert struct.unpack_from("<dd", data, pi + 124) == (60.5, 4.75)          # latitude, longitude
    rx = pi + 144 + 36
    assert struct.unpack_from("<HHHH", data, rx) == (32, 2, 2, 120)            # rx info sizes and counts
    s0 = rx + 32
    assert struct.unpack_from("<H", data, s0)[0] == 0 and data[s0 + 3] == 0   # index 0, detectionType normal
    assert data[s0 + 4] == 2                                                   # detectionMethod: phase (|45| deg)
    # range and angle data start 12 + 6 x 4 + 2 x 2 + 8 x 4 = 72 bytes into the sounding
    assert struct.unpack_from("<ffff", data, s0 + 72) == pytest.approx((-45.0, 0.0, 0.0125, 0.0))
    assert struct.unpack_from("<fffff", data, s0 + 88) == pytest.approx((1e-5, -2e-5, 10.0, -10.0, 0.25))
    assert struct.unpack_from("<I", data, len(data) - 4)[0] == len(data)


finite = st.floats(-1000.0, 1000.0, allow_nan=False, width=32)


@st.composite
def samples(draw: st.DrawFn) -> MultibeamSample:
    n = draw(st.integers(1, 24))
    beams = st.lists(finite, min_size=n, max_size=n).map(tuple)
    valid = draw(st.lists(st.booleans(), min_size=n, max_size=n).map(tuple))
    ang = draw(st.lists(st.floats(-89.0, 89.0, width=32), min_size=n, max_size=n).map(tuple))
    m = draw(st.integers(0, 8))
    return _sample(
        n, ping=draw(st.integers(0, 10**6)), utc_ns=draw(st.integers(0, 2**32 * 10**9 - 1)),
        lat_deg=draw(st.floats(-90, 90)), lon_deg=draw(st.floats(-180, 180)),
        transducer_depth_m=draw(st.floats(0.0, 6000.0, width=32)), heading_deg=draw(st.floats(0, 360, width=32)),
        beam_angle_deg=ang, beam_angle_re_rx_deg=ang, valid=valid, x_m=draw(beams), y_m=draw(beams),
        z_m=draw(beams), two_way_travel_time_s=draw(st.lists(st.floats(0.0, 10.0, width=32), min_size=n,
                                                             max_size=n).map(tuple)),
        svp_depth_m=tuple(float(k * 10) for k in range(m)), svp_sound_speed_m_s=(1500.0,) * m,
        svp_temperature_c=(5.0,) * m, svp_salinity=(35.0,) * m,
    )


@settings(max_examples=60, deadline=None)
@given(samples())
def test_every_datagram_round_trips_exactly(s: MultibeamSample) -> None:
    for name, enc in kmall.ENCODERS.items():
        data = enc(s, OPT)
        d = kmall.decode(data)
        assert d.kind == "#" + name and kmall.encode_datagram(d) == data, name
        assert d.time_ns == s.utc_ns
    d = kmall.decode(kmall.ENCODERS["MRZ"](s, OPT))
    _, _, depth, valid = kmall.soundings_geographic(d)
    assert valid.tolist() == list(s.valid)
    v = np.array(s.valid)
    np.testing.assert_array_equal(d.soundings["y_reRefPoint_m"][v], np.float32(np.array(s.y_m)[v]))
    np.testing.assert_allclose(depth[v], np.float32(np.array(s.z_m)[v]) + np.float32(s.transducer_depth_m),
                               rtol=1e-6, atol=1e-3)
    assert d.parts["pingInfo"]["latitude_deg"] == s.lat_deg and d.parts["cmnPart"]["pingCnt"] == s.ping % 65536


def test_parser_resynchronises_and_counts_bad_datagrams() -> None:
    s = _sample(8)
    dgms = [enc(s, OPT) for enc in kmall.ENCODERS.values()]
    bad = bytearray(dgms[3])
    bad[-1] ^= 0xFF  # trailing length broken
    stream = b"junk#no" + dgms[0] + b"\x00\x01#" + dgms[1] + bytes(bad) + dgms[5]
    rng = np.random.default_rng(1)
    p = kmall.make_parser()
    got: list[kmall.KmallDatagram] = []
    i = 0
    while i < len(stream):
        k = int(rng.integers(1, 200))
        got += p.feed(stream[i : i + k])
        i += k
    assert [d.kind for d in got] == ["#IIP", "#IOP", "#MRZ"]
    assert p.stats.error_count >= 1 and p.stats.bytes_dropped > 0
    with pytest.raises(kmall.DecodeError):
        kmall.decode(dgms[5][:-8] + dgms[5][-4:])


def test_registered_with_its_messages() -> None:
    c = default_registry().get("kmall")
    assert set(c.messages) == {"IIP", "IOP", "SVP", "SPO", "SKM", "MRZ"}
    assert c.default_options().echo_sounder_id == 2040


def test_pykmall_reads_our_file_and_its_soundings_match_the_dem(tmp_path: Path) -> None:
    """The independent reader (pykmall, UNH CCOM) over a canned dive's file, checked against the DEM."""
    kmall_reader = pytest.importorskip("KMALL", reason="pykmall is in the test extra").kmall
    from hil_bridge.emit.canned_dive import DiveSpec, dive_truth
    from hil_bridge.instruments import load_instrument
    from hil_bridge.record.kmall import KmallWriter
    from sim_core.environment.geodesy import LocalFrame
    from sim_core.sensors.multibeam import MultibeamSensor

    prof = load_instrument("glider-mbes-kmall")
    truth = dive_truth(DiveSpec(), 300.0)
    sensor = MultibeamSensor("multibeam", prof.sensor_config, np.random.default_rng(0))
    sensor.start(0)
    pings = [p for p in sensor.sample_block(truth.block_view()) if p.transducer_depth_m > 5.0]
    assert len(pings) > 50
    path = tmp_path / "dive.kmall"
    with KmallWriter(str(path), prof.options) as w:
        for p in pings:
            w.write(p)
    k = kmall_reader(str(path))
    k.index_file()
    counts = k.Index["MessageType"].value_counts().to_dict()
    assert counts["b'#MRZ'"] == len(pings) and counts["b'#IIP'"] == 1 and counts["b'#SKM'"] == len(pings)
    lon, lat, z = k.extractLonLatZ()
    valid = np.concatenate([np.array(p.valid) for p in pings])
    unc = np.concatenate([np.array(p.uncertainty_ver_m) for p in pings])[valid]
    assert lon.shape == valid.shape
    frame = LocalFrame(truth.spec.origin_lat_deg, truth.spec.origin_lon_deg)
    n, e, _ = frame.to_ned(lat[valid], lon[valid], 0.0)
    dem = truth.seabed.depth_many(n, e)
    resid = (z[valid] - dem) / unc
    assert np.isfinite(resid).all()
    # within the beam noise: unbiased, the spread the uncertainty says (the seabed's slope adds a little)
    assert abs(resid.mean()) < 0.1 and 0.8 < resid.std() < 1.3
    first = k.read_first_datagram("SKM")["sample"]["KMdefault"]
    assert first["heading_deg"][0] == pytest.approx(pings[0].heading_deg, abs=1e-4)
    iip = k.read_first_datagram("IIP")["install_txt"]
    assert iip["sonar_model_number"] == "EM2040C" and iip["pu_serial_number"] == "4501"
    assert not math.isnan(k.read_first_datagram("SPO")["sensorData"]["correctedLat_deg"])


def test_datagrams_over_udp_one_per_packet(tmp_path: Path) -> None:
    """As an EM processing unit sends them: each datagram one UDP packet, to a listener (a plain socket here)."""
    import socket

    from hil_bridge.transports import open_transport

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5.0)
    tx = open_transport(f"udp://127.0.0.1:{rx.getsockname()[1]}", run_dir=tmp_path)
    s = _sample(256)
    sent = [enc(s, OPT) for enc in kmall.ENCODERS.values()]
    assert len(sent[-1]) == 20 + 4 + 12 + 144 + 36 + 32 + 256 * 120 + 4  # 30,972 bytes: one packet
    for d in sent:
        assert tx.send(d)
    got = [rx.recv(65536) for _ in sent]
    tx.close()
    rx.close()
    assert got == sent
    p = kmall.make_parser()
    assert [d.kind for g in got for d in p.feed(g)] == ["#" + k for k in kmall.ENCODERS]
