"""PD0 golden bytes written out by hand, one comment per field, checked against encoder and decoder.

A 2-cell Workhorse ensemble with every block type (fixed and variable leaders, velocity, correlation,
echo intensity, percent good, status, bottom track) and the Workhorse's 2 reserved bytes. The checksum
is not copied from the encoder: the test computes it from the hand-written bytes by the rule (sum of
bytes [0, nbytes) mod 65536), so the golden is independent of the code under test.
"""

from __future__ import annotations

import math

import pytest

from hil_bridge.codecs import rdi_pd0
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import DvlSample

NAN = math.nan
UTC_NS = 1396902158530000000  # 2014-04-07 20:22:38.53 UTC

SAMPLE = DvlSample(
    t_ns=0,
    utc_ns=UTC_NS,
    ensemble=65537,  # > 65535: MSB byte 1, u16 1
    bottom_valid=True,
    beam_ranges_m=(30.0, 31.0, 29.5, 700.0),  # 700 m: 70000 cm needs the range MSB
    bt_vel_earth=(0.5, -0.25, 0.01, 0.002),  # the VEHICLE's motion: PD0 writes it negated
    cell_frame="earth",
    cell_velocities=((0.1, -0.2, 0.003, 0.004), (NAN, NAN, NAN, NAN)),
    heading_deg=78.3,
    pitch_deg=0.1,
    roll_deg=9.7,
    depth_m=12.3,
    temperature_c=20.23,
    salinity_psu=35.0,
    sound_speed_m_s=1521.0,
    pressure_dbar=12.345,
)
OPTIONS = rdi_pd0.Options(
    variant="workhorse", cells=2, cell_size_m=2.0, blank_m=0.88, serial_number=648292,
    blocks=("fixed", "variable", "velocity", "correlation", "echo", "percent_good", "status", "bottom_track"),
)

H = bytes.fromhex
BODY = b"".join([
    # ---- header (22 bytes) ----
    H("7f7f"),  # header ID, data source ID
    H("2301"),  # nbytes 291 = 0x0123: up to the checksum, the 2 reserved bytes included
    H("00"),  # spare
    H("08"),  # 8 data types
    H("1600 5100 9200 a400 ae00 b800 c200 cc00"),  # offsets 22, 81, 146, 164, 174, 184, 194, 204
    # ---- fixed leader at 22 (59 bytes) ----
    H("0000"),  # ID
    H("33 29"),  # firmware 51.41 (Workhorse default)
    H("4b 42"),  # system config: 600 kHz, convex, head attached, down | 30 deg, 4-beam Janus
    H("00"),  # real data
    H("0d"),  # lag length 13
    H("04"),  # 4 beams
    H("02"),  # 2 cells
    H("0100"),  # 1 ping per ensemble
    H("c800"),  # cell size 200 cm
    H("5800"),  # blank 88 cm
    H("01"),  # signal processing mode 1
    H("40"),  # low correlation threshold 64
    H("09"),  # code repetitions 9
    H("00"),  # percent good minimum 0
    H("d007"),  # error velocity max 2000 mm/s
    H("00 00 00"),  # time between pings 00:00.00
    H("1f"),  # EX: earth (11), tilts, 3-beam, bin mapping
    H("0000"),  # heading alignment 0
    H("0000"),  # heading bias 0
    H("5d"),  # EZ (Workhorse layout): sound speed b6, heading b4, pitch b3, roll b2, temperature b0
    H("5d"),  # sensors available: the same
    H("2001"),  # bin 1 distance 288 cm (blank + cell size)
    H("c800"),  # transmit pulse length 200 cm
    H("01 05"),  # reference layer cells 1..5
    H("32"),  # false target threshold 50
    H("00"),  # spare
    H("0000"),  # transmit lag 0 cm
    H("0000000000000000"),  # CPU board serial
    H("0000"),  # bandwidth: broadband
    H("ff"),  # power
    H("00"),  # spare
    H("64e40900"),  # serial number 648292
    H("1e"),  # beam angle 30 deg
    # ---- variable leader at 81 (65 bytes) ----
    H("8000"),  # ID
    H("0100"),  # ensemble number, low 16 bits: 65537 & 0xFFFF = 1
    H("0e 04 07 14 16 26 35"),  # RTC 14-04-07 20:22:38.53
    H("01"),  # ensemble MSB: 65537 >> 16
    H("0000"),  # BIT result
    H("f105"),  # sound speed 1521 m/s
    H("7b00"),  # transducer depth 123 dm
    H("961e"),  # heading 7830 = 78.30 deg
    H("0a00"),  # pitch 10 = 0.10 deg
    H("ca03"),  # roll 970 = 9.70 deg
    H("2300"),  # salinity 35 ppt
    H("e707"),  # temperature 2023 = 20.23 C
    H("00 00 00"),  # pre-ping wait
    H("00 00 00"),  # heading / pitch / roll standard deviations
    H("0000000000000000"),  # ADC channels
    H("00000000"),  # error status word
    H("0000"),  # reserved
    H("39300000"),  # pressure 12345 daPa = 12.345 dbar
    H("00000000"),  # pressure variance
    H("00"),  # spare
    H("14 0e 04 07 14 16 26 35"),  # Y2K RTC: century 20, 14-04-07 20:22:38.53
    # ---- velocity at 146 (2 + 8 * 2 bytes), earth frame, mm/s ----
    H("0001"),  # ID
    H("6400 38ff 0300 0400"),  # cell 1: E +100, N -200, U +3, error +4
    H("0080 0080 0080 0080"),  # cell 2: all bad (-32768)
    # ---- correlation at 164 ----
    H("0002"),  # ID
    H("78787878"),  # cell 1: 120 counts on every beam
    H("00000000"),  # cell 2: bad -> 0
    # ---- echo intensity at 174 ----
    H("0003"),  # ID
    H("3c3c3c3c 3c3c3c3c"),  # 60 counts everywhere
    # ---- percent good at 184 (earth: 3-beam, rejected, too few beams, 4-beam) ----
    H("0004"),  # ID
    H("00000064"),  # cell 1: 100 % 4-beam solutions
    H("00006400"),  # cell 2: 100 % bad (not enough beams)
    # ---- status at 194 ----
    H("0005"),  # ID
    H("00000000 00000000"),  # no status flags
    # ---- bottom track at 204 (85 bytes on a Workhorse) ----
    H("0006"),  # ID
    H("0100"),  # BT pings 1
    H("0000"),  # reacquire delay
    H("dc"),  # correlation minimum 220
    H("1e"),  # evaluation amplitude minimum 30
    H("00"),  # percent good minimum
    H("05"),  # BT mode 5
    H("d007"),  # error velocity max 2000 mm/s
    H("00000000"),  # reserved
    H("b80b 1c0c 860b 7011"),  # range LSW cm: 3000, 3100, 2950, 70000 & 0xFFFF = 0x1170
    H("0cfe fa00 f6ff feff"),  # velocity mm/s, the BOTTOM's motion: -500, +250, -10, -2
    H("dcdcdcdc"),  # correlation 220
    H("50505050"),  # evaluation amplitude 80
    H("64646464"),  # percent good 100
    H("0a00 0a00 3200"),  # reference layer min 10, near 10, far 50 dm
    H("0080 0080 0080 0080"),  # reference-layer velocity: bad
    H("00000000"),  # reference correlation
    H("00000000"),  # reference echo intensity
    H("00000000"),  # reference percent good
    H("e803"),  # max tracking depth 1000 dm
    H("50505050"),  # RSSI 80
    H("01"),  # gain high
    H("00 00 00 01"),  # range MSB: beam 4 70000 >> 16 = 1
    H("00000000"),  # reserved (Workhorse)
    # ---- 2 reserved bytes, inside nbytes ----
    H("0000"),
])
CHECKSUM = (sum(BODY) % 65536).to_bytes(2, "little")  # the rule, computed here, not by the codec
GOLDEN = BODY + CHECKSUM


def test_golden_lengths_are_the_layout() -> None:
    assert len(BODY) == 291 == int.from_bytes(BODY[2:4], "little")
    assert len(GOLDEN) == 293


def test_encoder_writes_the_golden_bytes() -> None:
    assert rdi_pd0.encode_pd0(SAMPLE, OPTIONS) == GOLDEN


def test_decoder_reads_the_golden_bytes() -> None:
    e = rdi_pd0.decode(GOLDEN)
    f, v, bt = e.fixed, e.variable, e.bottom_track
    assert f is not None and v is not None and bt is not None
    assert e.block_ids == (0x0000, 0x0080, 0x0100, 0x0200, 0x0300, 0x0400, 0x0500, 0x0600)
    assert (f.fw_version, f.fw_revision, f.frequency_khz, f.system_beam_angle_deg) == (51, 41, 600, 30)
    assert (f.cells, f.cell_size_m, f.blank_m, f.bin1_distance_m, f.coord_frame) == (2, 2.0, 0.88, 2.88, "earth")
    assert f.sensors("workhorse") == ("sound_speed", "heading", "pitch", "roll", "temperature")
    assert f.serial_number == 648292 and f.beam_angle_deg == 30 and not f.up_facing
    assert v.ensemble == 65537 and v.year == 2014
    assert (v.rtc_month, v.rtc_day, v.rtc_hour, v.rtc_minute, v.rtc_second, v.rtc_hundredths) == (4, 7, 20, 22, 38, 53)
    assert v.heading_deg == pytest.approx(78.3, abs=1e-9) and v.pitch_deg == pytest.approx(0.1, abs=1e-9)
    assert v.roll_deg == pytest.approx(9.7, abs=1e-9) and v.temperature_c == pytest.approx(20.23, abs=1e-9)
    assert v.depth_m == pytest.approx(12.3, abs=1e-9) and v.pressure_dbar == pytest.approx(12.345, abs=1e-9)
    assert v.sound_speed_m_s == 1521 and v.salinity_ppt == 35
    assert e.velocity_m_s is not None
    assert e.velocity_m_s[0] == pytest.approx((0.1, -0.2, 0.003, 0.004), abs=1e-12)
    assert all(math.isnan(x) for x in e.velocity_m_s[1])
    assert e.correlation == ((120,) * 4, (0,) * 4) and e.echo_intensity == ((60,) * 4,) * 2
    assert e.percent_good == ((0, 0, 0, 100), (0, 0, 100, 0)) and e.status == ((0,) * 4,) * 2
    assert bt.range_m == pytest.approx((30.0, 31.0, 29.5, 700.0), abs=1e-9) and bt.range_msb == (0, 0, 0, 1)
    assert bt.velocity_m_s == pytest.approx((-0.5, 0.25, -0.01, -0.002), abs=1e-12)  # bottom relative to DVL
    assert bt.vehicle_velocity_m_s == pytest.approx(SAMPLE.bt_vel_earth, abs=1e-12)
    assert math.isnan(bt.ref_velocity_m_s[0]) and bt.reserved_tail == bytes(4)
    assert e.reserved == b"\x00\x00" and e.raw == GOLDEN
    assert rdi_pd0.encode_ensemble(e) == GOLDEN


def test_checksum_rule_covers_the_reserved_bytes() -> None:
    """The checksum covers [0, nbytes): changing a reserved byte (inside nbytes) without fixing it fails."""
    assert rdi_pd0.checksum(BODY) == int.from_bytes(CHECKSUM, "little")
    tampered = bytearray(GOLDEN)
    tampered[289] = 0x01  # first reserved byte
    with pytest.raises(DecodeError, match="checksum"):
        rdi_pd0.decode(bytes(tampered))
    fixed = bytes(tampered[:291]) + (sum(tampered[:291]) % 65536).to_bytes(2, "little")
    assert rdi_pd0.decode(fixed).reserved == b"\x01\x00"


def test_sums_beyond_16_bits_wrap() -> None:
    """1000 bytes of 0xFF sum to 255000, past 16 bits: the checksum is that sum mod 65536."""
    data = b"\xff" * 1000
    assert rdi_pd0.checksum(data) == (255 * 1000) % 65536


def test_explorer_variants_drop_the_reserved_bytes_and_beam_angle() -> None:
    o = rdi_pd0.Options(variant="explorer_fw34", cells=2)
    e = rdi_pd0.decode(rdi_pd0.encode_pd0(SAMPLE, o))
    assert e.reserved == b"" and e.fixed is not None and e.fixed.beam_angle_deg is None
    assert e.variable is not None and e.variable.y2k_month == 4 and e.variable.y2k_day is None  # 60 bytes
    assert e.bottom_track is not None and e.bottom_track.reserved_tail is None  # 81 bytes
    d = rdi_pd0.decode(rdi_pd0.encode_pd0(SAMPLE, rdi_pd0.Options(variant="explorer_dvl_fw19", cells=2)))
    assert d.variable is not None and d.variable.pressure_dbar is None  # 46-byte leader
    assert d.fixed is not None and d.fixed.sensor_source == 0x5D  # fw 19.13: the Workhorse EZ layout
    p = rdi_pd0.decode(rdi_pd0.encode_pd0(SAMPLE, rdi_pd0.Options(variant="pathfinder", cells=2)))
    assert p.variable is not None and p.variable.pathfinder_health == bytes(12)  # 77 bytes
    # the Pathfinder EZ layout puts the same sensors one bit higher
    assert p.fixed is not None and p.fixed.sensor_source == 0x5D << 1


def test_tilt_sign_and_frame_options() -> None:
    flipped = rdi_pd0.decode(rdi_pd0.encode_pd0(SAMPLE, rdi_pd0.Options(cells=2, pitch_sign=-1, roll_sign=-1)))
    assert flipped.variable is not None and flipped.variable.pitch_deg == pytest.approx(-0.1)
    assert flipped.variable.roll_deg == pytest.approx(-9.7)
    with pytest.raises(ConfigError, match="cell_frame"):
        rdi_pd0.encode_pd0(SAMPLE, rdi_pd0.Options(cells=2, coord_frame="ship"))


def test_options_from_dict_rejects_bad_keys_and_values() -> None:
    o = rdi_pd0.options_from_dict({"variant": "pathfinder", "cells": 8, "blocks": ["fixed", "variable"]}, "p.toml")
    assert o.blocks == ("fixed", "variable") and o.cells == 8
    with pytest.raises(ConfigError, match=r"^p.toml: options.colour: expected one of"):
        rdi_pd0.options_from_dict({"colour": 1}, "p.toml")
    with pytest.raises(ConfigError, match=r"^p.toml: options.variant: expected one of"):
        rdi_pd0.options_from_dict({"variant": "sentinel"}, "p.toml")
    with pytest.raises(ConfigError, match=r"options.cells: expected an integer"):
        rdi_pd0.options_from_dict({"cells": "20"}, "p.toml")
    with pytest.raises(ConfigError, match=r"options.ez_layout"):
        rdi_pd0.options_from_dict({"ez_layout": "other"}, "p.toml")


@pytest.mark.parametrize(("key", "value"), [("firmware", [51]), ("firmware", [51, 300]), ("bin1_distance_m", "x"),
                                            ("bt_pings", 70000), ("blocks", ["fixed", "fixed"]),
                                            ("fixed_leader_bytes", 60), ("pitch_sign", 2), ("tilts_used", 1)])
def test_options_reject_each_bad_value_in_one_line(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=rf"^dvl.toml: options.{key}: expected") as info:
        rdi_pd0.options_from_dict({key: value}, "dvl.toml")
    assert "\n" not in str(info.value)
