"""MAVLink HIL encoders, the counting parser, the channel map and the tlog (replayed by mavutil)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from hil_bridge.links.frames import CycleInterpolator, FrameClock
from hil_bridge.links.mavlink_hil import (
    FIELDS_BARO,
    HIL_GPS,
    HIL_STATE_QUATERNION,
    ChannelMap,
    EarthField,
    MavlinkCodec,
    TlogWriter,
    decode_actuators,
    distance_sensor,
    hil_gps,
    hil_gps_args,
    hil_sensor,
    hil_state_quaternion,
    hil_state_quaternion_args,
    odometry_from_dvl,
    read_tlog,
)
from hil_bridge.run.peer import CycleState
from sim_core.samples import AltimeterSample, DvlSample, GpsSample
from sim_core.vehicles.base import ActuatorSetpoints
from tests.hil_bridge.links._helpers import profile


def _state(t_ns: int, depth: float, w: float = 0.0, yaw: float = 0.0) -> CycleState:
    return CycleState(t_ns, "glider", np.array([0.0, 0.0, depth, 0.0, 0.0, yaw]), np.array([0.5, 0.0, w, 0, 0, 0.0]),
                      np.zeros(5), ActuatorSetpoints())


def test_frame_clock_is_exact_at_1200_hz_and_rebases_on_a_rate_change() -> None:
    c = FrameClock(0)
    c.set_rate_hz(1200)
    assert c.due(240, 200_000_000) and not c.due(241, 200_000_000)  # 240 frames per 0.2 s, exactly
    assert c.time_s(1200 * 3600) == 3600.0  # an hour of frames, no drift
    c.index = 1200
    c.set_rate_hz(400)
    assert c.time_s(1) == pytest.approx(1.0025, abs=0)


def test_interpolated_state_specific_force_and_level_gravity() -> None:
    ip = CycleInterpolator()
    ip.push(_state(0, 10.0, 0.0))
    ip.push(_state(200_000_000, 10.1, 0.2))
    k = ip.at(100_000_000)
    assert k.position_ned_m[2] == pytest.approx(10.05)
    # heave acceleration 1 m/s^2 down: accelerometer reads -g + 1 on z
    assert k.specific_force_body_m_s2[2] == pytest.approx(-9.80665 + 1.0)


def test_hil_sensor_sets_the_baro_group_only_with_pressure() -> None:
    ip = CycleInterpolator()
    ip.push(_state(0, 10.0))
    k = ip.at(0)
    mag = EarthField.dipole(47.5, -53.0, -17.0).body(k)
    with_baro = hil_sensor(4000, k, mag, abs_pressure_hpa=2018.0, temperature_c=8.0, depth_m=10.0)
    without = hil_sensor(4000, k, mag, abs_pressure_hpa=None, temperature_c=8.0, depth_m=10.0)
    assert with_baro.fields_updated == 0x1BFF and without.fields_updated == 0x1FF
    assert with_baro.fields_updated & FIELDS_BARO == FIELDS_BARO and with_baro.pressure_alt == -10.0
    # the field points north and down at 47.5 N: positive x (heading 0), positive z
    assert mag[0] > 0.1 and mag[2] > 0.3


def test_hil_gps_fix_only_with_the_antenna_out() -> None:
    fix = GpsSample(0, 0, 47.5, -53.0, fix_quality=1, sog_m_s=0.3, cog_deg=90.0)
    m = hil_gps(1, fix, (0.0, 0.3, 0.0))
    assert m.fix_type == 3 and m.lat == 475_000_000 and m.cog == 9000 and m.ve == 30
    under = hil_gps(1, GpsSample(0, 0, math.nan, math.nan, fix_quality=0), (0.0, 0.0, 0.0))
    assert under.fix_type == 0 and under.lat == 0


def test_distance_sensor_down_and_odometry_body_velocity() -> None:
    d = distance_sensor(5, AltimeterSample(0, 12.34), min_m=0.3, max_m=100.0)
    assert d.orientation == 25 and d.current_distance == 1234
    assert distance_sensor(5, AltimeterSample(0, math.nan, False), min_m=0.3, max_m=100.0).current_distance == 10001
    dvl = DvlSample(0, 0, 1, True, bt_vel_ship=(0.1, 0.5, -0.05, 0.0))
    o = odometry_from_dvl(7, dvl)
    assert o is not None and (o.vx, o.vy, o.vz) == pytest.approx((0.5, 0.1, 0.05)) and o.child_frame_id == 12
    assert o.estimator_type == 2 and math.isnan(o.x)  # VISION: PX4 takes it as visual odometry, velocity only
    assert odometry_from_dvl(7, DvlSample(0, 0, 1, False)) is None


def test_channel_map_scale_offset_clamp_and_reject() -> None:
    p = profile("px4-hil")
    cm = ChannelMap(p)
    sp, clamped, why = cm.apply([0.5, -1.0, 2.0, 0.1] + [0.0] * 12)
    assert sp is not None and sp.pump_cc == 150.0 and sp.battery_m == -0.03 and sp.rudder_rad == 0.45
    assert clamped == ("rudder_rad",) and not why
    sp, _, why = cm.apply([math.nan] + [0.0] * 15)
    assert sp is None and "control0" in why


def test_parser_counts_crc_errors_garbage_and_unknown_ids(tmp_path: Path) -> None:
    tx, rx = MavlinkCodec(1, 1), MavlinkCodec()
    good = tx.pack(mavlink2.MAVLink_hil_actuator_controls_message(4000, [0.25] + [0.0] * 15, 129, 1))
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    unknown = bytearray(tx.pack(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
    unknown[7:10] = (60000).to_bytes(3, "little")  # an id no dialect defines (CRC then fails too)
    msgs = list(rx.parse(bytes(bad) + b"garbage" + good[:5]))
    msgs += list(rx.parse(good[5:] + bytes(unknown)))
    assert [m.get_type() for m in msgs] == ["HIL_ACTUATOR_CONTROLS"]
    c = rx.counts
    assert c["crc_errors"] == 1 and c["bad_frames"] >= 1 and c["unknown_ids"] + c["bad_frames"] >= 2
    dec = decode_actuators(msgs[0], ChannelMap(profile("px4-hil")))
    assert dec.armed and dec.lockstep and dec.setpoints is not None and dec.setpoints.pump_cc == 75.0


def test_tlog_replays_with_mavutil(tmp_path: Path) -> None:
    codec = MavlinkCodec()
    w = TlogWriter(tmp_path / "x.tlog")
    ip = CycleInterpolator()
    ip.push(_state(0, 3.0))
    k = ip.at(0)
    for i in range(5):
        w.write(1_700_000_000_000_000 + i * 4000, codec.pack(hil_sensor(i * 4000, k, (0.2, 0.0, 0.4),
                                                                        abs_pressure_hpa=1300.0, temperature_c=9.0,
                                                                        depth_m=3.0)))
    w.close()
    msgs = read_tlog(tmp_path / "x.tlog")
    assert [m.get_type() for m in msgs] == ["HIL_SENSOR"] * 5
    assert [m.time_usec for m in msgs] == [0, 4000, 8000, 12000, 16000]
    assert msgs[1]._timestamp == pytest.approx(1_700_000_000.004)


def test_fast_hil_sensor_bytes_equal_pymavlinks() -> None:
    from hil_bridge.links.mavlink_hil import pack_hil_sensor

    ip = CycleInterpolator()
    ip.push(_state(0, 4.0, 0.1, 2.0))
    k = ip.at(0)
    a, b = MavlinkCodec(), MavlinkCodec()
    for baro in (None, 1414.5):
        for _ in range(3):
            slow = a.pack(hil_sensor(123456, k, (0.1, -0.2, 0.4), abs_pressure_hpa=baro, temperature_c=7.5,
                                     depth_m=4.0))
            fast = pack_hil_sensor(b, 123456, k, (0.1, -0.2, 0.4), abs_pressure_hpa=baro, temperature_c=7.5,
                                   depth_m=4.0)
            assert fast == slow


def test_parser_agrees_with_pymavlink_on_a_chunked_stream_with_garbage() -> None:
    rng = np.random.default_rng(3)
    tx = MavlinkCodec(1, 1)
    msgs = [mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3),
            mavlink2.MAVLink_command_long_message(0, 0, 511, 0, 115, 5000, 0, 0, 0, 0, 0),
            mavlink2.MAVLink_hil_actuator_controls_message(4000, [0.5, -0.25] + [0.0] * 14, 129, 1),
            mavlink2.MAVLink_hil_actuator_controls_message(8000, [0.0] * 16, 1, 1)]
    stream = bytearray()
    expect = []
    for i in range(200):
        m = msgs[i % 4]
        stream += tx.pack(m)
        expect.append(m.get_type())
        if i % 17 == 0:
            stream += bytes(rng.integers(0, 0xFC, 5, dtype=np.uint8))  # garbage without a start byte
    rx = MavlinkCodec()
    got: list[str] = []
    pos = 0
    while pos < len(stream):
        n = int(rng.integers(1, 60))
        got += [m.get_type() for m in rx.parse(bytes(stream[pos:pos + n]))]
        pos += n
    assert got == expect and rx.counts["bad_frames"] == 12 and rx.counts["crc_errors"] == 0
    ref = mavlink2.MAVLink(None, 255, 0)
    ref.robust_parsing = True
    assert [m.get_type() for m in ref.parse_buffer(bytes(stream)) or [] if m.get_type() != "BAD_DATA"] == expect


def test_fast_packing_equals_pymavlink_for_every_message_we_send() -> None:
    ip = CycleInterpolator()
    ip.push(_state(0, 4.0, 0.1, 2.0))
    k = ip.at(0)
    msgs = [
        hil_gps(5, GpsSample(0, 0, 47.5, -53.0, sog_m_s=0.3, cog_deg=45.0), (0.1, 0.2, 0.0)),
        hil_state_quaternion(5, k, 47.5, -53.0),
        distance_sensor(5, AltimeterSample(0, 12.0), min_m=0.3, max_m=100.0),
        odometry_from_dvl(5, DvlSample(0, 0, 1, True, bt_vel_ship=(0.1, 0.5, -0.05, 0.0))),
        mavlink2.MAVLink_command_ack_message(511, 0, 0, 0, 1, 1),
        mavlink2.MAVLink_heartbeat_message(0, 8, 0, 0, 0, 3),
        mavlink2.MAVLink_statustext_message(6, b"text field"),
    ]
    ours = MavlinkCodec()
    ref = mavlink2.MAVLink(None, 1, 51)
    for i, m in enumerate(msgs):
        assert m is not None
        ref.seq = i
        assert ours.pack(m) == bytes(m.pack(ref)), m.get_type()


def test_packing_from_constructor_arguments_equals_pymavlink() -> None:
    """The link's hot path packs HIL_GPS and HIL_STATE_QUATERNION from their constructor arguments
    (no pymavlink object): the same bytes as pymavlink packing the message, fix or no fix."""
    ip = CycleInterpolator()
    ip.push(_state(0, 4.0, 0.1, 2.0))
    ip.push(_state(200_000_000, 4.3, 0.2, 2.2))
    ours = MavlinkCodec()
    ref = mavlink2.MAVLink(None, 1, 51)
    cases = []
    for i, t in enumerate((0, 40_000_000, 200_000_000)):
        k = ip.at(t)
        cases.append((HIL_STATE_QUATERNION, hil_state_quaternion_args(t // 1000, k, 47.5 + i * 1e-5, -53.0),
                      hil_state_quaternion(t // 1000, k, 47.5 + i * 1e-5, -53.0)))
        for g in (GpsSample(0, 0, 47.5, -53.0, sog_m_s=0.3, cog_deg=45.0), GpsSample(0, 0, math.nan, math.nan,
                                                                                     fix_quality=0), None):
            cases.append((HIL_GPS, hil_gps_args(t // 1000, g, k.velocity_ned_m_s),
                          hil_gps(t // 1000, g, k.velocity_ned_m_s)))
    for i, (cls, args, msg) in enumerate(cases):
        ref.seq = i % 256
        assert ours.pack_args(cls, *args) == bytes(msg.pack(ref)), msg.get_type()
