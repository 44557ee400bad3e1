"""Typed sensor samples: what the sensor models produce and what the codecs encode.

One frozen dataclass per kind of measurement. Units are in the field names (``_m``, ``_m_s``,
``_deg``, ``_dbar``, ...). ``t_ns`` is the simulation time of the measurement; ``utc_ns`` is the
UTC time it stands for (nanoseconds since the Unix epoch), which is what instruments print.

A value the instrument could not measure is ``math.nan`` (floats) and the matching ``*_valid`` flag is
False; codecs turn that into the wire format's own bad-value marker (empty NMEA field, -32768 in PD0,
``V`` status in PD6, ...). Samples carry measured values, noise and bias included: the truth lives in
:class:`VehicleTruth`.

The sign conventions are those of :mod:`sim_core` (NED, z down, pitch positive nose-up) unless a field
says otherwise; codecs convert to each wire format's own convention at the boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = [
    "NAN",
    "AltimeterSample",
    "CtdSample",
    "DvlSample",
    "GpsSample",
    "HeadingSample",
    "ImuSample",
    "MultibeamSample",
    "PressureSample",
    "UsblSample",
    "VehicleTruth",
]

NAN = math.nan

Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
_NAN3: Vec3 = (NAN, NAN, NAN)
_NAN4: Vec4 = (NAN, NAN, NAN, NAN)


@dataclass(frozen=True, slots=True)
class VehicleTruth:
    """The true state of one vehicle at one instant, as the simulation knows it.

    Positions are local NED metres about the world origin and geodetic WGS84; velocities over ground
    unless named ``_rel`` (relative to the water).
    """

    t_ns: int
    lat_deg: float
    lon_deg: float
    position_ned_m: Vec3
    """North, east, down (depth is the third component, positive down)."""
    attitude_rad: Vec3
    """Roll, pitch, yaw (zyx Euler; pitch positive nose-up, yaw true heading)."""
    velocity_body_m_s: Vec3
    """u, v, w over ground in the body frame."""
    velocity_rel_body_m_s: Vec3
    """u_r, v_r, w_r relative to the water, body frame."""
    velocity_ned_m_s: Vec3
    """Over-ground velocity in NED."""
    rates_body_rad_s: Vec3
    """p, q, r."""
    specific_force_body_m_s2: Vec3 = _NAN3
    """What an accelerometer measures: acceleration minus gravity, body frame."""
    current_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    """The water velocity at the vehicle."""
    pump_cc: float = 0.0
    """Achieved pumped volume, positive = more buoyant."""
    battery_m: float = 0.0
    """Achieved battery offset from its trim position, positive forward (nose-down moment)."""
    rudder_rad: float = 0.0
    """Achieved rudder angle, positive turns the nose to starboard."""
    thruster_n: float = 0.0
    """Achieved thrust along body x."""
    thruster_w: float = 0.0
    """Electrical power drawn by the thruster."""
    seabed_depth_m: float = NAN
    """Water depth below the vehicle's position (nan where no bathymetry is loaded)."""
    in_contact_with_seabed: bool = False


@dataclass(frozen=True, slots=True)
class GpsSample:
    """A GNSS receiver output epoch. ``fix_quality`` follows GGA (0 none, 1 GPS, 2 DGPS, 4 RTK fixed, ...).

    When there is no fix (``fix_quality == 0``) position fields may still hold the last fix; the
    codecs emit the sentence forms receivers send without a fix (status ``V``, empty fields).
    """

    t_ns: int
    utc_ns: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float = 0.0
    geoid_sep_m: float = 0.0
    fix_quality: int = 1
    num_sats: int = 8
    hdop: float = 1.0
    pdop: float = 1.6
    vdop: float = 1.2
    sog_m_s: float = 0.0
    cog_deg: float = NAN
    """Course over ground, degrees true in [0, 360); nan when not moving enough to tell."""
    mag_var_deg: float = NAN
    """Magnetic variation (declination), positive east."""
    sigma_lat_m: float = NAN
    sigma_lon_m: float = NAN
    sigma_alt_m: float = NAN
    rms_m: float = NAN
    sat_ids: tuple[int, ...] = ()
    """PRNs used in the fix, for GSA."""
    sigma_major_m: float = NAN
    """1-sigma semi-major axis of the horizontal error ellipse (GST); nan: derived from sigma_lat/lon."""
    sigma_minor_m: float = NAN
    """1-sigma semi-minor axis of the horizontal error ellipse (GST); nan: derived from sigma_lat/lon."""
    sigma_orientation_deg: float = NAN
    """Orientation of the semi-major axis, degrees from true north (GST); nan: derived."""

    @property
    def valid(self) -> bool:
        return self.fix_quality > 0


@dataclass(frozen=True, slots=True)
class HeadingSample:
    """A compass or gyro heading (HDT, HDG, HDM, PGN 127250)."""

    t_ns: int
    heading_true_deg: float
    heading_mag_deg: float
    deviation_deg: float = 0.0
    variation_deg: float = 0.0
    """Magnetic variation, positive east: true = magnetic + variation."""


@dataclass(frozen=True, slots=True)
class ImuSample:
    """An attitude and heading reference output: attitude, body rates, specific force, heading."""

    t_ns: int
    roll_deg: float
    pitch_deg: float
    """Positive nose-up."""
    heading_true_deg: float
    heading_mag_deg: float
    rates_body_rad_s: Vec3
    specific_force_body_m_s2: Vec3


@dataclass(frozen=True, slots=True)
class PressureSample:
    """A pressure or depth sensor reading.

    ``pressure_dbar`` is sea pressure (absolute minus one standard atmosphere, TEOS-10's ``p``);
    absolute pressure is ``pressure_dbar + atmosphere_dbar``.
    """

    t_ns: int
    pressure_dbar: float
    depth_m: float
    temperature_c: float = NAN
    atmosphere_dbar: float = 10.1325

    @property
    def absolute_dbar(self) -> float:
        return self.pressure_dbar + self.atmosphere_dbar


@dataclass(frozen=True, slots=True)
class CtdSample:
    """A CTD line: conductivity, temperature, pressure (and the salinity it implies)."""

    t_ns: int
    conductivity_s_m: float
    temperature_c: float
    pressure_dbar: float
    salinity_psu: float = NAN
    sound_speed_m_s: float = NAN


@dataclass(frozen=True, slots=True)
class AltimeterSample:
    """A slant range along the altimeter's beam to the seabed (or depth below a sounder's transducer).

    ``range_m`` is nan when there is no return (beyond the maximum range, under the minimum, or no
    seabed in the beam); then ``valid`` is False.
    """

    t_ns: int
    range_m: float
    valid: bool = True
    transducer_depth_m: float = NAN
    """Depth of the transducer below the surface, for DPT offsets and PRVAT-style lines."""
    pressure_dbar: float = NAN


@dataclass(frozen=True, slots=True)
class DvlSample:
    """One 4-beam Janus DVL ensemble.

    Velocities are the VEHICLE's motion relative to the bottom (bottom track) or to the water
    (water track), in metres per second, with nan for bad values; the PD0 codec negates bottom-track
    velocities on the wire, as the instrument reports the bottom moving past it.

    * ``*_beam``: along beams 1-4 (positive towards the transducer's face, RDI convention).
    * ``*_instrument``: X (beam 1 to 2), Y (beam 4 to 3), Z (towards the transducer face), error.
    * ``*_ship``: starboard, forward, up, error.
    * ``*_earth``: east, north, up, error.

    ``cell_velocities`` holds the water-profile cells in the frame named by ``cell_frame``
    (``"beam"``, ``"instrument"``, ``"ship"`` or ``"earth"``), four values each as above.
    """

    t_ns: int
    utc_ns: int
    ensemble: int
    bottom_valid: bool
    beam_ranges_m: Vec4 = _NAN4
    """Slant range along each beam to the seabed, nan where a beam has no bottom."""
    bt_vel_beam: Vec4 = _NAN4
    bt_vel_instrument: Vec4 = _NAN4
    bt_vel_ship: Vec4 = _NAN4
    bt_vel_earth: Vec4 = _NAN4
    water_valid: bool = False
    wt_vel_instrument: Vec4 = _NAN4
    wt_vel_ship: Vec4 = _NAN4
    wt_vel_earth: Vec4 = _NAN4
    cell_frame: str = "earth"
    cell_velocities: tuple[Vec4, ...] = ()
    heading_deg: float = 0.0
    pitch_deg: float = 0.0
    """Positive nose-up (the instrument's own tilt sign is a profile option of the codec)."""
    roll_deg: float = 0.0
    """Positive starboard down."""
    depth_m: float = 0.0
    temperature_c: float = NAN
    salinity_psu: float = 35.0
    sound_speed_m_s: float = 1500.0
    pressure_dbar: float = NAN
    altitude_m: float = NAN
    """Vertical distance to the seabed below the instrument, from the beam ranges."""
    time_since_bottom_s: float = NAN
    distance_made_good_earth_m: Vec3 = _NAN3
    """Integrated bottom-track displacement E, N, U since the instrument started (PD5, PD6 :BD)."""
    fom_m_s: float = NAN
    """Figure of merit (velocity uncertainty) for DVLs that report one."""
    covariance: tuple[float, ...] = field(default=())
    """Row-major 3x3 velocity covariance (m^2/s^2) for DVLs that report one."""


@dataclass(frozen=True, slots=True)
class UsblSample:
    """A USBL fix of one transponder from a transceiver on a surface vessel.

    Relative positions are from the transceiver to the target: ``relative_ned_m`` in the earth
    frame, ``relative_xyz_m`` in the transceiver (vessel) frame x forward, y starboard, z down.
    """

    t_ns: int
    utc_ns: int
    target_id: int
    valid: bool
    slant_range_m: float
    bearing_deg: float
    """True bearing from the transceiver to the target, [0, 360)."""
    elevation_deg: float
    """Angle below the horizontal (positive down)."""
    relative_ned_m: Vec3
    relative_xyz_m: Vec3
    lat_deg: float
    lon_deg: float
    depth_m: float
    accuracy_m: float
    """Expected 1-sigma horizontal accuracy of this fix."""
    vessel_lat_deg: float = NAN
    vessel_lon_deg: float = NAN
    vessel_heading_deg: float = 0.0
    propagation_time_s: float = NAN
    rssi_db: float = NAN


@dataclass(frozen=True, slots=True)
class MultibeamSample:
    """One multibeam ping: the vessel's (or glider's) state at transmit and one sounding per beam.

    Per-beam tuples run from port to starboard (beam 0 the outermost port beam). Sounding positions
    are relative to the vehicle's reference point at the transmit instant, in the surface coordinate
    system Kongsberg uses (x forward along the horizontal projection of the heading, y starboard,
    z down), metres; ``delta_lat_deg``/``delta_lon_deg`` are the same offsets in degrees. A beam
    without a detection has ``valid`` False and nan range, travel time and position. The seabed depth
    of a sounding below the sea surface is ``z_m + transducer_depth_m``.
    """

    t_ns: int
    utc_ns: int
    ping: int
    lat_deg: float
    lon_deg: float
    transducer_depth_m: float
    """Depth of the transducer (the reference point) below the sea surface."""
    heading_deg: float
    pitch_deg: float
    """Positive nose-up (sim_core's convention; KMALL's #SKM pitch is positive bow up as well)."""
    roll_deg: float
    """Positive starboard down."""
    sog_m_s: float
    cog_deg: float
    vel_ned_m_s: Vec3
    rates_deg_s: Vec3
    """Roll, pitch and yaw rates."""
    sound_speed_tx_m_s: float
    """Sound speed at the transducer, as used for beam steering."""
    ping_rate_hz: float
    """The ping rate the two-way travel time allowed for this ping (1 / time to the next ping)."""
    beam_angle_deg: tuple[float, ...]
    """Across-track pointing angle of each beam re the vertical (positive starboard), as steered."""
    beam_angle_re_rx_deg: tuple[float, ...]
    """The same angle re the receive array (differs by the roll when the swath is roll-stabilised)."""
    valid: tuple[bool, ...]
    range_m: tuple[float, ...]
    """Measured slant range (noise included)."""
    two_way_travel_time_s: tuple[float, ...]
    x_m: tuple[float, ...]
    y_m: tuple[float, ...]
    z_m: tuple[float, ...]
    delta_lat_deg: tuple[float, ...]
    delta_lon_deg: tuple[float, ...]
    footprint_along_m: tuple[float, ...]
    footprint_across_m: tuple[float, ...]
    uncertainty_ver_m: tuple[float, ...]
    uncertainty_hor_m: tuple[float, ...]
    incidence_deg: tuple[float, ...]
    """Angle between the ray and the seabed normal (0 = normal incidence, 90 = grazing)."""
    svp_depth_m: tuple[float, ...] = ()
    """The sound-speed profile the ping used (depths positive down), for #SVP."""
    svp_sound_speed_m_s: tuple[float, ...] = ()
    svp_temperature_c: tuple[float, ...] = ()
    svp_salinity: tuple[float, ...] = ()
    altitude_m: float = NAN
    """Vertical distance from the transducer to the seabed below it (nadir), nan without a nadir return."""

    @property
    def n_beams(self) -> int:
        return len(self.valid)

    @property
    def n_valid(self) -> int:
        return sum(1 for v in self.valid if v)
