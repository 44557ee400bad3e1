"""ROS message definitions of the bridge's recordings and the sample-to-message conversions.

Every bag the bridge writes stores these definitions (rosbags writes each connection's full ``.msg``
text into the bag), so any reader decodes them without this package.

Standard types (ROS 2 Humble / ROS 1 Noetic, as rosbags ships them):

============================  =====================================================================
``GpsSample``                 ``sensor_msgs/msg/NavSatFix`` (altitude above the WGS84 ellipsoid)
``ImuSample``                 ``sensor_msgs/msg/Imu`` (REP 103: orientation ENU, body FLU)
``PressureSample``            ``sensor_msgs/msg/FluidPressure`` (absolute Pa) and, when measured,
                              ``sensor_msgs/msg/Temperature``
``CtdSample``                 ``FluidPressure`` and ``Temperature`` (conductivity/salinity: not kept)
``AltimeterSample``           ``sensor_msgs/msg/Range`` (``+inf`` when there is no return, REP 117)
``DvlSample``                 ``marine_acoustic_msgs/msg/Dvl`` (the definition of the ROS
                              ``marine_msgs`` repository, registered from its field list)
truth                         ``nav_msgs/msg/Odometry`` (frame ``map`` ENU about the run's origin,
                              child ``base_link`` FLU) and ``sensor_msgs/msg/NavSatFix``
============================  =====================================================================

The bridge's own types (package ``hil_bridge_msgs``, definitions in :data:`CUSTOM_MSGS`):
``RawBytes`` (bytes that crossed a port), ``CanFrame``, ``Actuators`` (setpoints and achieved),
``Event`` (watchdog, link and run events), ``Heading`` (compass output) and ``UsblFix``.

Every ``header.stamp`` (and every bag timestamp) is the simulation time as UTC: the run's start UTC
plus the simulation time since the run's start. The ``frame_id`` is the instrument (sensor) name.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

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

__all__ = ["CUSTOM_MSGS", "DVL_MSG", "MsgFactory", "make_typestore", "quat_enu_flu"]

# Field list of marine_acoustic_msgs/msg/Dvl (github.com/apl-ocean-engineering/marine_msgs,
# marine_acoustic_msgs/msg/Dvl.msg, BSD): the names, types and order must stay exactly as there.
DVL_MSG = """
uint8 DVL_MODE_BOTTOM=1
uint8 DVL_MODE_WATER=2
uint8 DVL_TYPE_PISTON=0
uint8 DVL_TYPE_PHASED_ARRAY=1
# stamp: when the velocity is valid; frame: x vehicle forward, z along the DVL's axis (down)
std_msgs/Header header
uint8 velocity_mode
uint8 dvl_type
geometry_msgs/Vector3 velocity
float64[9] velocity_covar
float64 altitude
float64 course_gnd
float64 speed_gnd
uint8 num_good_beams
float32 sound_speed
bool beam_ranges_valid
bool beam_velocities_valid
geometry_msgs/Vector3[4] beam_unit_vec
float64[4] range
float32[4] range_covar
float32[4] beam_quality
float32[4] beam_velocity
float32[4] beam_velocity_covar
"""

CUSTOM_MSGS: dict[str, str] = {
    "hil_bridge_msgs/msg/RawBytes": """
# Bytes that crossed one port of the bridge, in one direction, as one transport item.
# seq orders the items of all ports of the run (several share a simulation time).
uint8 SENT=0
uint8 RECEIVED=1
uint8 DROPPED=2
std_msgs/Header header
string port
uint8 direction
uint64 seq
int64 sim_ns
int64 wall_ns
uint8[] data
""",
    "hil_bridge_msgs/msg/CanFrame": """
# One classic CAN frame on a port of the bridge (direction as RawBytes).
std_msgs/Header header
string port
uint8 direction
uint64 seq
int64 sim_ns
int64 wall_ns
uint32 can_id
bool extended
uint8[] data
""",
    "hil_bridge_msgs/msg/Actuators": """
# Actuator values of one vehicle: setpoints in force, or what the actuators achieved.
# pump_cc positive more buoyant; battery_m positive forward; rudder_rad positive nose to starboard;
# thruster: a fraction of full scale (setpoints) or newtons (achieved).
std_msgs/Header header
string vehicle
float64 pump_cc
float64 battery_m
float64 rudder_rad
float64 thruster
""",
    "hil_bridge_msgs/msg/Event": """
# Something the run reported: kind is watchdog, link, run or log.
std_msgs/Header header
string kind
string text
""",
    "hil_bridge_msgs/msg/Heading": """
# A compass or gyro heading, degrees.
std_msgs/Header header
float64 heading_true_deg
float64 heading_mag_deg
float64 deviation_deg
float64 variation_deg
""",
    "hil_bridge_msgs/msg/UsblFix": """
# A USBL fix of one transponder from a transceiver on a surface vessel.
# relative_ned: north, east, down (m) from transceiver to target; relative_xyz: vessel frame
# x forward, y starboard, z down; elevation positive below the horizontal; nan where unknown.
std_msgs/Header header
uint32 target_id
bool valid
float64 slant_range_m
float64 bearing_deg
float64 elevation_deg
geometry_msgs/Point relative_ned
geometry_msgs/Point relative_xyz
float64 latitude
float64 longitude
float64 depth_m
float64 accuracy_m
float64 vessel_latitude
float64 vessel_longitude
float64 vessel_heading_deg
float64 propagation_time_s
float64 rssi_db
""",
}

RUN_INFO_TOPIC = "/hil_bridge/run_info"
"""A std_msgs/String with the run's JSON description (rig, start UTC, seed), written first."""


def make_typestore(ros1: bool = False) -> Any:
    """The ROS 2 Humble (or ROS 1 Noetic) typestore with the DVL and the bridge's types registered."""
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    types.update(get_types_from_msg(DVL_MSG, "marine_acoustic_msgs/msg/Dvl"))
    for name, text in CUSTOM_MSGS.items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


def quat_enu_flu(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a body FLU in ENU, from NED roll, pitch (nose-up), yaw (true heading)."""
    r, p, y = roll_rad, -pitch_rad, math.pi / 2.0 - yaw_rad
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def _f(v: float) -> float:
    return float(v)


class MsgFactory:
    """Builds the typestore's message objects; ``ros1`` adds ROS 1 Header's ``seq``."""

    def __init__(self, ts: Any, ros1: bool = False) -> None:
        self.ts = ts
        self.ros1 = ros1
        t = ts.types
        self.T = t
        self._Time = t["builtin_interfaces/msg/Time"]
        self._Header = t["std_msgs/msg/Header"]
        self._V3 = t["geometry_msgs/msg/Vector3"]
        self._P = t["geometry_msgs/msg/Point"]
        self._Q = t["geometry_msgs/msg/Quaternion"]
        self._seq = 0
        # sample class -> converter returning [(suffix, msgtype, msg)]
        self.converters: dict[type, Callable[[str, int, Any], list[tuple[str, str, Any]]]] = {
            GpsSample: self._gps,
            ImuSample: self._imu,
            PressureSample: self._pressure,
            CtdSample: self._ctd,
            AltimeterSample: self._range,
            DvlSample: self._dvl,
            HeadingSample: self._heading,
            UsblSample: self._usbl,
        }

    def next_seq(self) -> int:
        """The next ROS 1 ``header.seq`` (one sequence over all the messages of a bag)."""
        self._seq += 1
        return self._seq

    def header(self, utc_ns: int, frame: str) -> Any:
        stamp = self._Time(sec=utc_ns // 1_000_000_000, nanosec=utc_ns % 1_000_000_000)
        if self.ros1:
            return self._Header(seq=self.next_seq(), stamp=stamp, frame_id=frame)
        return self._Header(stamp=stamp, frame_id=frame)

    def v3(self, x: float, y: float, z: float) -> Any:
        return self._V3(x=_f(x), y=_f(y), z=_f(z))

    def point(self, x: float, y: float, z: float) -> Any:
        return self._P(x=_f(x), y=_f(y), z=_f(z))

    def quat(self, q: tuple[float, float, float, float]) -> Any:
        return self._Q(x=q[0], y=q[1], z=q[2], w=q[3])

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        if self.ros1:
            return bytes(self.ts.serialize_ros1(msg, msgtype))
        return bytes(self.ts.serialize_cdr(msg, msgtype))

    # ------------------------------------------------------------------ samples
    def sample(self, frame: str, utc_ns: int, s: Any) -> list[tuple[str, str, Any]]:
        """[(topic suffix, msgtype, message)] for one sample; [] for a sample class without a mapping."""
        conv = self.converters.get(type(s))
        return conv(frame, utc_ns, s) if conv is not None else []

    def navsatfix(self, frame: str, utc_ns: int, lat: float, lon: float, *, alt: float, status: int,
                  cov: tuple[float, float, float] | None) -> Any:
        import numpy as np

        c = np.zeros(9)
        kind = 0
        if cov is not None and all(math.isfinite(v) for v in cov):
            c[0], c[4], c[8] = cov
            kind = 2
        st = self.T["sensor_msgs/msg/NavSatStatus"](status=status, service=1)
        return self.T["sensor_msgs/msg/NavSatFix"](
            header=self.header(utc_ns, frame), status=st, latitude=_f(lat), longitude=_f(lon), altitude=_f(alt),
            position_covariance=c, position_covariance_type=kind)

    def _gps(self, frame: str, utc_ns: int, s: GpsSample) -> list[tuple[str, str, Any]]:
        status = -1 if not s.valid else (2 if s.fix_quality in (2, 4, 5) else 0)
        cov = (s.sigma_lon_m**2, s.sigma_lat_m**2, s.sigma_alt_m**2)
        msg = self.navsatfix(frame, utc_ns, s.lat_deg, s.lon_deg, alt=s.alt_msl_m + s.geoid_sep_m, status=status,
                             cov=cov)
        return [("fix", "sensor_msgs/msg/NavSatFix", msg)]

    def _imu(self, frame: str, utc_ns: int, s: ImuSample) -> list[tuple[str, str, Any]]:
        import numpy as np

        q = quat_enu_flu(math.radians(s.roll_deg), math.radians(s.pitch_deg), math.radians(s.heading_true_deg))
        p, qr, r = s.rates_body_rad_s
        fx, fy, fz = s.specific_force_body_m_s2
        msg = self.T["sensor_msgs/msg/Imu"](
            header=self.header(utc_ns, frame), orientation=self.quat(q), orientation_covariance=np.zeros(9),
            angular_velocity=self.v3(p, -qr, -r), angular_velocity_covariance=np.zeros(9),
            linear_acceleration=self.v3(fx, -fy, -fz), linear_acceleration_covariance=np.zeros(9))
        return [("imu", "sensor_msgs/msg/Imu", msg)]

    def _fluid(self, frame: str, utc_ns: int, absolute_dbar: float) -> Any:
        return self.T["sensor_msgs/msg/FluidPressure"](
            header=self.header(utc_ns, frame), fluid_pressure=_f(absolute_dbar * 1e4), variance=0.0)

    def _temp(self, frame: str, utc_ns: int, t_c: float) -> Any:
        return self.T["sensor_msgs/msg/Temperature"](header=self.header(utc_ns, frame), temperature=_f(t_c),
                                                     variance=0.0)

    def _pressure(self, frame: str, utc_ns: int, s: PressureSample) -> list[tuple[str, str, Any]]:
        out = [("pressure", "sensor_msgs/msg/FluidPressure", self._fluid(frame, utc_ns, s.absolute_dbar))]
        if math.isfinite(s.temperature_c):
            out.append(("temperature", "sensor_msgs/msg/Temperature", self._temp(frame, utc_ns, s.temperature_c)))
        return out

    def _ctd(self, frame: str, utc_ns: int, s: CtdSample) -> list[tuple[str, str, Any]]:
        return [("pressure", "sensor_msgs/msg/FluidPressure", self._fluid(frame, utc_ns, s.pressure_dbar + 10.1325)),
                ("temperature", "sensor_msgs/msg/Temperature", self._temp(frame, utc_ns, s.temperature_c))]

    def _range(self, frame: str, utc_ns: int, s: AltimeterSample) -> list[tuple[str, str, Any]]:
        rng = s.range_m if s.valid and math.isfinite(s.range_m) else math.inf
        msg = self.T["sensor_msgs/msg/Range"](
            header=self.header(utc_ns, frame), radiation_type=0, field_of_view=0.0, min_range=0.0,
            max_range=math.inf, range=_f(rng))
        return [("range", "sensor_msgs/msg/Range", msg)]

    def _dvl(self, frame: str, utc_ns: int, s: DvlSample) -> list[tuple[str, str, Any]]:
        import numpy as np

        mode, v = (1, s.bt_vel_ship) if s.bottom_valid else (2, s.wt_vel_ship)
        # ship frame starboard, forward, up -> x forward, y starboard, z down
        vx, vy, vz = v[1], v[0], -v[2]
        cov = np.array(s.covariance, dtype=float) if len(s.covariance) == 9 else np.full(9, -1.0)
        good = sum(1 for r in s.beam_ranges_m if math.isfinite(r))
        msg = self.T["marine_acoustic_msgs/msg/Dvl"](
            header=self.header(utc_ns, frame), velocity_mode=mode, dvl_type=0, velocity=self.v3(vx, vy, vz),
            velocity_covar=cov, altitude=_f(s.altitude_m), course_gnd=math.atan2(vy, vx),
            speed_gnd=math.hypot(vx, vy), num_good_beams=good, sound_speed=np.float32(s.sound_speed_m_s),
            beam_ranges_valid=good > 0, beam_velocities_valid=s.bottom_valid,
            beam_unit_vec=[self.v3(0.0, 0.0, 0.0) for _ in range(4)],
            range=np.array(s.beam_ranges_m, dtype=float), range_covar=np.full(4, -1.0, dtype=np.float32),
            beam_quality=np.zeros(4, dtype=np.float32), beam_velocity=np.array(s.bt_vel_beam, dtype=np.float32),
            beam_velocity_covar=np.full(4, -1.0, dtype=np.float32))
        return [("dvl", "marine_acoustic_msgs/msg/Dvl", msg)]

    def _heading(self, frame: str, utc_ns: int, s: HeadingSample) -> list[tuple[str, str, Any]]:
        msg = self.T["hil_bridge_msgs/msg/Heading"](
            header=self.header(utc_ns, frame), heading_true_deg=_f(s.heading_true_deg),
            heading_mag_deg=_f(s.heading_mag_deg), deviation_deg=_f(s.deviation_deg),
            variation_deg=_f(s.variation_deg))
        return [("heading", "hil_bridge_msgs/msg/Heading", msg)]

    def _usbl(self, frame: str, utc_ns: int, s: UsblSample) -> list[tuple[str, str, Any]]:
        msg = self.T["hil_bridge_msgs/msg/UsblFix"](
            header=self.header(utc_ns, frame), target_id=int(s.target_id), valid=bool(s.valid),
            slant_range_m=_f(s.slant_range_m), bearing_deg=_f(s.bearing_deg), elevation_deg=_f(s.elevation_deg),
            relative_ned=self.point(*s.relative_ned_m), relative_xyz=self.point(*s.relative_xyz_m),
            latitude=_f(s.lat_deg), longitude=_f(s.lon_deg), depth_m=_f(s.depth_m), accuracy_m=_f(s.accuracy_m),
            vessel_latitude=_f(s.vessel_lat_deg), vessel_longitude=_f(s.vessel_lon_deg),
            vessel_heading_deg=_f(s.vessel_heading_deg), propagation_time_s=_f(s.propagation_time_s),
            rssi_db=_f(s.rssi_db))
        return [("usbl", "hil_bridge_msgs/msg/UsblFix", msg)]

    # ------------------------------------------------------------------ the bridge's own
    def raw(self, utc_ns: int, port: str, direction: int, *, seq: int, sim_ns: int, wall_ns: int,
            data: bytes) -> Any:
        import numpy as np

        return self.T["hil_bridge_msgs/msg/RawBytes"](
            header=self.header(utc_ns, port), port=port, direction=direction, seq=seq, sim_ns=sim_ns, wall_ns=wall_ns,
            data=np.frombuffer(data, dtype=np.uint8))

    def can(self, utc_ns: int, port: str, direction: int, *, seq: int, sim_ns: int, wall_ns: int, can_id: int,
            ext: bool, data: bytes) -> Any:
        import numpy as np

        return self.T["hil_bridge_msgs/msg/CanFrame"](
            header=self.header(utc_ns, port), port=port, direction=direction, seq=seq, sim_ns=sim_ns, wall_ns=wall_ns,
            can_id=can_id, extended=ext, data=np.frombuffer(data, dtype=np.uint8))

    def actuators(self, utc_ns: int, vehicle: str, values: Sequence[float]) -> Any:
        pump, battery, rudder, thr = values
        return self.T["hil_bridge_msgs/msg/Actuators"](
            header=self.header(utc_ns, vehicle), vehicle=vehicle, pump_cc=_f(pump), battery_m=_f(battery),
            rudder_rad=_f(rudder), thruster=_f(thr))

    def event(self, utc_ns: int, kind: str, text: str) -> Any:
        return self.T["hil_bridge_msgs/msg/Event"](header=self.header(utc_ns, "run"), kind=kind, text=text)

    def string(self, text: str) -> Any:
        return self.T["std_msgs/msg/String"](data=text)

    def odometry(self, utc_ns: int, vehicle: str, eta: Any, nu: Any) -> Any:
        import numpy as np

        n, e, d, roll, pitch, yaw = (float(x) for x in eta[:6])
        u, v, w, p, q, r = (float(x) for x in nu[:6])
        pose = self.T["geometry_msgs/msg/Pose"](position=self.point(e, n, -d),
                                                orientation=self.quat(quat_enu_flu(roll, pitch, yaw)))
        twist = self.T["geometry_msgs/msg/Twist"](linear=self.v3(u, -v, -w), angular=self.v3(p, -q, -r))
        return self.T["nav_msgs/msg/Odometry"](
            header=self.header(utc_ns, "map"), child_frame_id=f"{vehicle}/base_link",
            pose=self.T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=self.T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
