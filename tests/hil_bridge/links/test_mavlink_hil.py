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
    air_pressure_hpa,
    altitude_from_air_hpa,
    decode_actuators,
    distance_sensor,
    hil_gps,
    hil_gps_args,
    hil_sensor,
    hil_state_quaternion,
    hil_state_quaternion_args,
    odometry_from_dvl,
    read_tlog,
    sensor_noise,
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


def test_compiled_step_framing_equals_pymavlinks_own_encoding() -> None:
    """The PX4 link frames a cycle's steps at once (numpy payload tables, one compiled call for the
    frames, CRCs and tlog records). Each step's bytes must be what pymavlink itself writes for the same
    fields, message by message (an independent encoder: its own struct packing and x25crc), with the
    sequence numbers running on (wrapping past 255), the HIL_STATE_QUATERNION and baro schedules as
    the link keeps them, and each tlog record the 8-byte big-endian stamp then the frame."""
    import struct

    from hil_bridge.links.mavlink_hil import (
        frame_px4_steps,
        hil_sensor_rows,
        hil_state_quaternion_rows,
    )
    from hil_bridge.links.px4 import _next_tick

    ip = CycleInterpolator()
    ip.push(_state(0, 4.0, 0.1, 3.1))
    ip.push(_state(200_000_000, 4.3, -0.2, -3.1))  # yaw across +-pi, heave reversing
    earth = EarthField.dipole(47.5, -53.0, -17.0)
    clock = FrameClock(0)
    clock.set_period(4_000_000)
    n0, step, den = clock.times(1)
    k = ip.at_frames(n0, step, 50, den)
    us = [t // 1000 for t in k.t_ns]
    lat = 47.5 + np.arange(50) * 1e-6
    lon = -53.0 - np.arange(50) * 1e-6
    hpa = np.full(50, 1414.5)
    plain, baro = hil_sensor_rows(us, k, earth.body_many(k), abs_pressure_hpa=hpa, temperature_c=7.5)
    state = hil_state_quaternion_rows(us, k, lat, lon)
    codec = MavlinkCodec()
    codec.mav.seq = 250
    wire, tlog, out = np.zeros(50 * 160, np.uint8), np.zeros(50 * 176, np.uint8), np.zeros((50, 6), np.int64)
    stamps = np.array([1_700_000_000_000_000 + u for u in us], dtype=np.int64)
    frame_px4_steps(codec, 0, np.array(us, dtype=np.int64), stamps, state, plain, baro, (0, 5000, 0, 20000),
                    wire, tlog, out)
    ref = mavlink2.MAVLink(None, 1, 51)
    ref.seq = 250
    expect, expect_tlog = b"", b""
    next_state = next_baro = 0
    for i in range(50):
        row = k.row(i)
        msgs = []
        if us[i] >= next_state:
            msgs.append(hil_state_quaternion(us[i], row, float(lat[i]), float(lon[i])))
            next_state = _next_tick(next_state, 5000, us[i])
        with_baro = us[i] >= next_baro
        if with_baro:
            next_baro = _next_tick(next_baro, 20000, us[i])
        msgs.append(hil_sensor(us[i], row, earth.body(row), abs_pressure_hpa=1414.5 if with_baro else None,
                               temperature_c=7.5, depth_m=row.position_ned_m[2]))
        step_bytes = b""
        for m in msgs:
            b = bytes(m.pack(ref))
            ref.seq = (ref.seq + 1) % 256  # (pymavlink's send() moves it; pack() does not)
            step_bytes += b
            expect_tlog += struct.pack(">Q", int(stamps[i])) + b
        expect += step_bytes
        assert out[i, 3] == ref.seq  # the sequence number after the step, for the link to carry on
    assert wire[:out[-1, 0]].tobytes() == expect
    assert tlog[:out[-1, 1]].tobytes() == expect_tlog
    assert int(out[:, 2].sum()) == 41 + 50  # ground truth on the 5 ms ticks 0..200 ms (41 of them) + HIL_SENSOR
    rx = mavlink2.MAVLink(None, 255, 0)
    got = rx.parse_buffer(expect) or []
    assert [m.get_type() for m in got].count("HIL_SENSOR") == 50 and all(m.get_type() != "BAD_DATA" for m in got)


def test_framing_again_from_a_step_continues_the_sequence() -> None:
    """When something else is sent in between (a GPS fix), the link frames the rest of the cycle again
    from that step with the new sequence number: the bytes from there are pymavlink's with that seq."""
    from hil_bridge.links.mavlink_hil import frame_px4_steps, hil_sensor_rows

    ip = CycleInterpolator()
    ip.push(_state(0, 4.0))
    k = ip.at_frames(4_000_000, 4_000_000, 10)
    us = [t // 1000 for t in k.t_ns]
    plain, baro = hil_sensor_rows(us, k, np.zeros((10, 3)), abs_pressure_hpa=np.full(10, 1100.0), temperature_c=9.0)
    codec = MavlinkCodec()
    arrays = np.zeros(10 * 160, np.uint8), np.zeros(10 * 176, np.uint8), np.zeros((10, 6), np.int64)
    none = np.zeros((10, 1), np.uint8)
    u = np.array(us, dtype=np.int64)
    frame_px4_steps(codec, 0, u, u, none, plain, baro, (0, 0, 0, 20000), *arrays)
    codec.mav.seq = 77
    frame_px4_steps(codec, 4, u, u, none, plain, baro, (0, 0, int(arrays[2][3, 5]), 20000), *arrays)
    wire, _, out = arrays
    ref = mavlink2.MAVLink(None, 1, 51)
    ref.seq = 77
    tail = b""
    for i in range(4, 10):
        m = hil_sensor(us[i], k.row(i), (0.0, 0.0, 0.0), abs_pressure_hpa=1100.0 if us[i] % 20000 == 0 else None,
                       temperature_c=9.0, depth_m=4.0)
        tail += bytes(m.pack(ref))
        ref.seq += 1
    assert wire[out[3, 0]:out[9, 0]].tobytes() == tail


def test_frame_equals_pymavlink_for_each_message_type() -> None:
    """MavlinkCodec.frame (the per-message fast framer) against pymavlink's own pack, message by message."""
    from hil_bridge.links.mavlink_hil import wire_dtype

    ip = CycleInterpolator()
    ip.push(_state(0, 4.0, 0.1, 2.0))
    k = ip.at(0)
    msgs = [hil_sensor(5, k, (0.1, 0.2, 0.3), abs_pressure_hpa=1200.0, temperature_c=8.0, depth_m=4.0),
            hil_state_quaternion(5, k, 47.5, -53.0),
            hil_gps(5, GpsSample(0, 0, 47.5, -53.0, sog_m_s=0.3, cog_deg=45.0), (0.1, 0.2, 0.0)),
            distance_sensor(5, AltimeterSample(0, 12.0), min_m=0.3, max_m=100.0),
            mavlink2.MAVLink_hil_actuator_controls_message(4000, [0.5] + [0.0] * 15, 129, 1),
            mavlink2.MAVLink_heartbeat_message(0, 8, 0, 0, 0, 3)]
    ours = MavlinkCodec()
    ref = mavlink2.MAVLink(None, 1, 51)
    ours.mav.seq = ref.seq = 254
    for m in msgs:
        ref.seq = ours.mav.seq
        cls = type(m)
        vals = []
        for name, n in zip(m.ordered_fieldnames, m.array_lengths, strict=True):
            v = getattr(m, name)
            vals.extend(v) if n else vals.append(v)
        payload = cls.unpacker.pack(*vals)
        assert wire_dtype(cls).itemsize == len(payload)
        assert ours.frame(cls, payload) == bytes(m.pack(ref)), m.get_type()


def test_actuator_controls_fast_read_agrees_with_the_parser() -> None:
    codec, ref = MavlinkCodec(), MavlinkCodec()
    tx = mavlink2.MAVLink(None, 1, 1)
    good = bytes(mavlink2.MAVLink_hil_actuator_controls_message(4000, [0.25] * 16, 129, 1).pack(tx))
    v = codec.actuator_controls(good)
    (m,) = list(ref.parse(good + b""))
    assert v is not None and v[0] == m.time_usec == 4000 and v[1] == 1 and v[2:18] == tuple(m.controls)
    bad = bytearray(good)
    bad[20] ^= 1
    assert codec.actuator_controls(bytes(bad)) is None  # a CRC error: left to the parser, which counts it
    assert codec.actuator_controls(good[:-1]) is None
    assert codec.counts["in_HIL_ACTUATOR_CONTROLS"] == ref.counts["in_HIL_ACTUATOR_CONTROLS"] == 1


def test_interpolating_a_cycle_at_once_equals_one_time_at_a_time() -> None:
    ip = CycleInterpolator()
    ip.push(_state(0, 4.0, 0.1, 3.1))
    ip.push(_state(200_000_000, 4.3, -0.2, -3.1))
    c = FrameClock(0)
    c.set_rate_hz(1200)
    n0, step, den = c.times(1)
    assert c.last_due(200_000_000) == 240 and c.due(240, 200_000_000) and not c.due(241, 200_000_000)
    batch = ip.at_frames(n0, step, 241, den)  # the last one is past the cycle: clamped to its end
    for i in (0, 1, 119, 239, 240):
        assert batch.row(i) == ip.at(n0 + i * step, den)
    assert batch.row(240).position_ned_m == batch.row(239).position_ned_m
    assert abs(batch.row(120).attitude_rad[2]) == pytest.approx(math.pi, abs=0.05)  # the short way round pi
    mag = EarthField.dipole(47.5, -53.0).body_many(batch)
    assert tuple(mag[17].tolist()) == EarthField.dipole(47.5, -53.0).body(batch.row(17))


def test_sensor_noise_is_a_function_of_the_step_not_of_the_call() -> None:
    sigma = (0.5, 2.0, 0.0)
    whole = sensor_noise(7, 0, 2000, sigma)
    assert np.array_equal(sensor_noise(7, 1234, 10, sigma), whole[1234:1244])  # any grouping of steps
    assert not np.array_equal(sensor_noise(8, 0, 2000, sigma), whole)  # another seed, other noise
    assert np.all(whole[:, 2] == 0.0)
    big = sensor_noise(3, 10**9, 200_000, (1.0, 1.0))
    assert abs(big.mean()) < 0.01 and abs(big.std() - 1.0) < 0.01
    assert abs(np.corrcoef(big[:-1, 0], big[1:, 0])[0, 1]) < 0.01  # white: no step-to-step correlation
    assert abs(np.corrcoef(big[:, 0], big[:, 1])[0, 1]) < 0.01  # the columns are independent


def test_air_pressure_is_the_standard_atmosphere_that_px4_inverts() -> None:
    # ICAO standard atmosphere: 898.76 hPa at 1000 m, 1013.25 at 0; PX4's constants (R 287.1) within 0.1
    p = air_pressure_hpa(np.array([0.0, 1000.0, -10.0, -1000.0]))
    assert p[0] == 1013.25 and abs(p[1] - 898.76) < 0.1 and p[2] > p[0] and p[3] > p[2]
    for alt in (-1000.0, -10.0, -0.3, 0.0, 500.0):
        assert abs(altitude_from_air_hpa(float(air_pressure_hpa(np.array([alt]))[0])) - alt) < 1e-9
