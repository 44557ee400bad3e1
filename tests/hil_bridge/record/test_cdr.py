"""The recorder's struct-packed messages are byte for byte what rosbags serialises (CDR and ROS 1).

The reference is the independent path: :class:`~hil_bridge.record.msgs.MsgFactory` builds the rosbags
message objects and rosbags' own ``serialize_cdr`` / ``serialize_ros1`` serialise them. Every converter
runs over several samples (valid, invalid, nan, inf) and frame names of every length modulo 8 (each
gives the fields after the string a different alignment).
"""

from __future__ import annotations

import functools
import math
import struct
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from hil_bridge.emit.canned_dive import example_samples
from hil_bridge.record.cdr import CDR_LE_HEADER, FastMessages, Field, Packer, flatten
from hil_bridge.record.msgs import MsgFactory, make_typestore
from sim_core.samples import (
    AltimeterSample,
    CtdSample,
    DvlSample,
    GpsSample,
    HeadingSample,
    ImuSample,
    PressureSample,
    UsblSample,
)

FRAMES = ["", "g", "gps", "dvl1", "ttyGPS", "glider_1", "altimeter", "a-much-longer-frame-name"]
UTC = [0, 1_767_225_600_123_456_789, 1_767_225_604_000_000_000]


def _pair(ros1: bool) -> tuple[MsgFactory, FastMessages]:
    ref = MsgFactory(make_typestore(ros1), ros1)
    fast_ts = make_typestore(ros1)
    counter = MsgFactory(fast_ts, ros1)  # its own seq, advanced in step with the reference's
    return ref, FastMessages(fast_ts, ros1, counter.next_seq)


@functools.cache
def _samples() -> list[Any]:
    ex = example_samples()
    gps, dvl, alt, prs = ex[GpsSample], ex[DvlSample], ex[AltimeterSample], ex[PressureSample]
    out = list(ex.values())
    out += [replace(gps, fix_quality=0), replace(gps, fix_quality=4), replace(gps, sigma_alt_m=math.nan),
            replace(dvl, bottom_valid=False), replace(dvl, covariance=tuple(float(i) for i in range(9))),
            replace(dvl, beam_ranges_m=(math.nan, 12.5, math.inf, 0.0)),
            replace(alt, valid=False), replace(alt, range_m=math.nan), replace(alt, range_m=123.456789),
            replace(prs, temperature_c=math.nan), replace(prs, temperature_c=4.25),
            CtdSample(5, 3.3, 7.5, 101.2), HeadingSample(1, 359.99, 340.0, 1.5, -20.0),
            ImuSample(2, 3.0, -12.0, 271.0, 250.0, (0.01, -0.02, 0.3), (0.1, 0.2, -9.81))]
    usbl = ex[UsblSample]
    out += [replace(usbl, valid=False, lat_deg=math.nan), replace(usbl, target_id=7)]
    return out


def test_every_sample_class_is_covered() -> None:
    ref, fast = _pair(False)
    assert set(fast.converters) == set(ref.converters)
    assert {type(s) for s in _samples()} >= set(ref.converters)


@pytest.mark.parametrize("ros1", [False, True], ids=["cdr", "ros1"])
def test_samples_byte_for_byte(ros1: bool) -> None:
    ref, fast = _pair(ros1)
    n = 0
    for frame in FRAMES:
        for utc in UTC:
            for s in _samples():
                want = [(suffix, t, ref.serialize(m, t)) for suffix, t, m in ref.sample(frame, utc, s)]
                got = fast.sample(frame, utc, s)
                assert got == want, (frame, utc, s)
                n += len(got)
    assert n > 300


@pytest.mark.parametrize("ros1", [False, True], ids=["cdr", "ros1"])
def test_own_types_byte_for_byte(ros1: bool) -> None:
    ref, fast = _pair(ros1)
    eta = np.array([10.0, -20.5, 30.25, 0.01, -0.3, 4.0])
    nu = np.array([0.3, -0.01, 0.05, 0.001, 0.002, -0.003])
    for name in FRAMES[1:]:
        for utc in UTC:
            for data in (b"", b"x", b"$GPGGA,1*00\r\n", bytes(range(256)) * 3):
                for d in (0, 1, 2):
                    kw = {"seq": 2**40 + d, "sim_ns": utc - 5, "wall_ns": 1_700_000_000_000_000_000}
                    assert fast.raw(utc, name, d, data=data, **kw) == ref.serialize(
                        ref.raw(utc, name, d, data=data, **kw), "hil_bridge_msgs/msg/RawBytes")
                    assert fast.can(utc, name, d, can_id=0x1ABCDEF, ext=True, data=data[:8], **kw) == ref.serialize(
                        ref.can(utc, name, d, can_id=0x1ABCDEF, ext=True, data=data[:8], **kw),
                        "hil_bridge_msgs/msg/CanFrame")
            for values in ((-200.0, 0.01, 0.05, 0.0), (1.0, math.nan, -0.5, 12.0)):
                assert fast.actuators(utc, name, values) == ref.serialize(ref.actuators(utc, name, values),
                                                                          "hil_bridge_msgs/msg/Actuators")
            assert fast.odometry(utc, name, eta, nu) == ref.serialize(ref.odometry(utc, name, eta, nu),
                                                                      "nav_msgs/msg/Odometry")
            for cov in (None, (1.0, 2.0, 3.0), (1.0, math.nan, 3.0)):
                kw2: dict[str, Any] = {"alt": -12.5, "status": 0, "cov": cov}
                assert fast.navsatfix("truth", utc, 47.5, -53.0, **kw2) == ref.serialize(
                    ref.navsatfix("truth", utc, 47.5, -53.0, **kw2), "sensor_msgs/msg/NavSatFix")


def test_golden_fluid_pressure() -> None:
    """FluidPressure, frame "ab", stamp 5 s 7 ns, written out by hand (ROS 2 CDR little endian)."""
    _, fast = _pair(False)
    want = (CDR_LE_HEADER
            + struct.pack("<i", 5) + struct.pack("<I", 7)   # header.stamp sec, nanosec (offsets 0, 4)
            + struct.pack("<I", 3) + b"ab\0"                # frame_id: length with the NUL, bytes, NUL (8..14)
            + b"\0"                                         # pad to 16: the float64 aligns to 8
            + struct.pack("<d", 1e5) + struct.pack("<d", 0.0))  # fluid_pressure Pa, variance
    assert fast._fluid("ab", 5_000_000_007, 10.0) == want


def test_layouts_come_from_the_typestore() -> None:
    ts = make_typestore(False)
    assert flatten(ts, "sensor_msgs/msg/FluidPressure") == (Field("p", "i"), Field("p", "I"), Field("s"),
                                                            Field("p", "d", 2))
    ts1 = make_typestore(True)
    assert flatten(ts1, "std_msgs/msg/Header")[0] == Field("p", "I")  # ROS 1 seq
    with pytest.raises(ValueError, match="strings"):  # a string after the text that varies
        Packer(flatten(ts, "hil_bridge_msgs/msg/Event"), ("run",), False, "Event")


def test_a_value_struct_refuses_raises_so_the_recorder_can_fall_back() -> None:
    _, fast = _pair(False)
    alt = example_samples()[AltimeterSample]
    with pytest.raises(OverflowError):  # float32 range: numpy would make it inf, struct refuses
        fast.sample("alt", 0, replace(alt, range_m=1e300))
