"""Shared pieces of the record/replay tests: a run context on a settable clock, samples, a cycle state."""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from hil_bridge.run.peer import CycleState, RunContext
from hil_bridge.timing import Mode
from sim_core.environment.geodesy import LocalFrame
from sim_core.samples import AltimeterSample, DvlSample, GpsSample, ImuSample, PressureSample, UsblSample
from sim_core.vehicles.base import ActuatorSetpoints

NS = 1_000_000_000
START = datetime(2026, 7, 1, 12, 0, 0, tzinfo=UTC)


class Clock:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


def context(run_dir: Path, clock: Clock, lines: list[str] | None = None) -> RunContext:
    sink = lines if lines is not None else []
    return RunContext(mode=Mode.MAX, speed=1.0, period_ns=4 * NS, frame=LocalFrame(47.5, -53.0), start_utc=START,
                      t0_ns=0, run_dir=run_dir, seed=1, rig_name="test", sim_clock=clock, log=sink.append)


def samples(t_ns: int) -> list[tuple[str, object]]:
    """One of each sample the recorder maps, at ``t_ns``."""
    utc = int(START.timestamp() * NS) + t_ns
    k = t_ns / NS
    return [
        ("gps", GpsSample(t_ns, utc, 47.5 + 1e-6 * k, -53.0, sigma_lat_m=1.5, sigma_lon_m=1.2, sigma_alt_m=3.0)),
        ("pressure", PressureSample(t_ns, 10.0 + k * 0.01, 9.9 + k * 0.01, temperature_c=4.5)),
        ("altimeter", AltimeterSample(t_ns, 30.0 - 0.01 * k)),
        ("imu", ImuSample(t_ns, 1.0, -20.0, 45.0, 60.0, (0.01, 0.02, 0.03), (0.1, 0.2, -9.8))),
        ("dvl", DvlSample(t_ns, utc, int(k), True, beam_ranges_m=(35.0, 35.1, 34.9, 35.2),
                          bt_vel_ship=(0.01, 0.3, -0.1, 0.0), bt_vel_beam=(0.1, 0.2, 0.3, 0.4), altitude_m=30.0)),
        ("usbl", UsblSample(t_ns, utc, 1, True, 300.0, 45.0, 10.0, (200.0, 200.0, 50.0), (1.0, 2.0, 3.0), 47.5,
                            -53.0, 50.0, 2.0)),
    ]


def state(t_ns: int, pump: float = 100.0) -> CycleState:
    k = t_ns / NS
    eta = np.array([0.3 * k, 0.1 * k, min(40.0, 0.1 * k), 0.0, math.radians(-20.0), math.radians(45.0)])
    nu = np.array([0.3, 0.0, 0.05, 0.0, 0.0, 0.0])
    return CycleState(t_ns=t_ns, vehicle="glider", eta=eta, nu=nu, actuators=np.array([pump, 0.01, 0.0, 0.0, 0.0]),
                      setpoints=ActuatorSetpoints(pump, 0.01, 0.0, 0.0),
                      others={"ship": (np.array([300.0, 200.0, 0.0, 0.0, 0.0, 0.0]), np.zeros(6))})


FIELD_T0 = 1_751_371_200 * NS  # 2025-07-01T12:00:00Z


def write_field_bag(path: Path, n: int = 60) -> Path:
    """A bag as a field glider's ROS 2 stack would leave it, written by Foxglove's mcap-ros2-support writer
    (its own CDR serializer): NavSatFix /fix at 1 Hz, FluidPressure /depth, Range /alt, Imu /imu, plus a
    type the bridge does not know (/battery, sensor_msgs/BatteryState)."""
    from mcap_ros2.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with path.open("wb") as f:
        w = Writer(f)
        sch = {t: w.register_msgdef(t, ts.generate_msgdef(t, ros_version=2)[0]) for t in (
            "sensor_msgs/msg/NavSatFix", "sensor_msgs/msg/FluidPressure", "sensor_msgs/msg/Range",
            "sensor_msgs/msg/Imu", "sensor_msgs/msg/BatteryState")}
        for k in range(n):
            t = FIELD_T0 + k * NS
            hdr = {"stamp": {"sec": t // NS, "nanosec": t % NS}, "frame_id": "gps"}
            w.write_message("/fix", sch["sensor_msgs/msg/NavSatFix"], {
                "header": hdr, "status": {"status": 0, "service": 1}, "latitude": 47.5 + k * 1e-5,
                "longitude": -53.0 - k * 1e-5, "altitude": 0.0, "position_covariance": [0.0] * 9,
                "position_covariance_type": 0}, log_time=t, publish_time=t)
            w.write_message("/depth", sch["sensor_msgs/msg/FluidPressure"], {
                "header": hdr, "fluid_pressure": (10.1325 + k * 0.5) * 1e4, "variance": 0.0}, log_time=t,
                publish_time=t)
            w.write_message("/alt", sch["sensor_msgs/msg/Range"], {
                "header": hdr, "radiation_type": 0, "field_of_view": 0.1, "min_range": 0.5, "max_range": 100.0,
                "range": 40.0 - 0.25 * k}, log_time=t, publish_time=t)
            w.write_message("/imu", sch["sensor_msgs/msg/Imu"], {
                "header": hdr, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": [0.0] * 9, "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
                "angular_velocity_covariance": [0.0] * 9, "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.8},
                "linear_acceleration_covariance": [0.0] * 9}, log_time=t, publish_time=t)
            w.write_message("/battery", sch["sensor_msgs/msg/BatteryState"], {"header": hdr, "voltage": 15.0},
                            log_time=t, publish_time=t)
        w.finish()
    return path


def write_ros1_bag(path: Path, n: int = 30) -> Path:
    """A ROS 1 bag (rosbags' ROS 1 writer, Noetic types): NavSatFix /gps/fix and FluidPressure /pressure."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    with Writer(path) as w:
        cf = w.add_connection("/gps/fix", "sensor_msgs/msg/NavSatFix", typestore=ts)
        cp = w.add_connection("/pressure", "sensor_msgs/msg/FluidPressure", typestore=ts)
        for k in range(n):
            t = FIELD_T0 + k * NS
            hdr = T["std_msgs/msg/Header"](seq=k, stamp=T["builtin_interfaces/msg/Time"](sec=t // NS, nanosec=0),
                                           frame_id="gps")
            fix = T["sensor_msgs/msg/NavSatFix"](
                header=hdr, status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1), latitude=10.0 + k * 1e-4,
                longitude=20.0, altitude=5.0, position_covariance=np.zeros(9), position_covariance_type=0)
            w.write(cf, t, ts.serialize_ros1(fix, "sensor_msgs/msg/NavSatFix"))
            pr = T["sensor_msgs/msg/FluidPressure"](header=hdr, fluid_pressure=(10.1325 + k) * 1e4, variance=0.0)
            w.write(cp, t, ts.serialize_ros1(pr, "sensor_msgs/msg/FluidPressure"))
    return path
