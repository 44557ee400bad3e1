"""The canned dive behind ``hil-bridge emit``: a glider that starts and ends at the surface in shallow water.

The dive: some minutes drifting at the surface, three yo-yos between a shallow and a deep turning
depth over a seabed about 40 m deep (so that a DVL holds bottom lock for most of it and an
altimeter sees the bottom near the lower turns), a climb to the surface and some more minutes there.

:func:`dive_truth` gives the true state on a fixed time grid (a :class:`DiveTruth` of arrays);
:func:`sample_at` turns one row of it into the measured sample of one kind, with seeded noise. The
trajectory is scripted kinematics (steady glides at a fixed glide angle, heading slowly wandering,
a uniform current); the sensor measurements follow the sensor's geometry (beam raycasts for a DVL and
an altimeter, TEOS-10 pressure, USBL from a vessel standing off the start point).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError
from sim_core.clock import NS_PER_S
from sim_core.environment.profile import EnvironmentProfile, load_environment
from sim_core.fields import PlaneSeabed
from sim_core.rotations import rotation_matrix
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

__all__ = ["DiveSpec", "DiveTruth", "dive_truth", "example_samples", "sample_at", "slant_range", "truth_row"]

FloatArray = npt.NDArray[np.float64]


SITE_ENVIRONMENT = "conception_bay"
"""The environment profile (``device_profiles/environments/``) whose place, start time and magnetic
declination the canned dive uses: the one source of truth shared with ``hil-bridge run``'s default rig."""


def _site() -> EnvironmentProfile:
    from hil_bridge.paths import PROFILES_DIR

    return load_environment(PROFILES_DIR / "environments" / f"{SITE_ENVIRONMENT}.toml")


def _site_start_utc_ns(env: EnvironmentProfile) -> int:
    if env.start_utc is None:
        raise ConfigError(f"{env.source}: start_utc: the canned dive needs the environment's start time")
    return round(env.start_utc.timestamp()) * NS_PER_S


@dataclass(frozen=True)
class DiveSpec:
    """The canned dive's parameters (distances m, speeds m/s, times s, angles deg)."""

    origin_lat_deg: float = field(default_factory=lambda: _site().origin[0])
    origin_lon_deg: float = field(default_factory=lambda: _site().origin[1])
    """Off Conception Bay South, Newfoundland, about 47 m deep on the shipped (synthetic) DEM: the origin
    of the default mission's environment (:data:`SITE_ENVIRONMENT`)."""
    start_utc_ns: int = field(default_factory=lambda: _site_start_utc_ns(_site()))
    """The environment's ``start_utc`` (2024-06-01T12:00:00Z): the time ``hil-bridge run`` starts at there."""
    surface_s: float = 180.0
    yos: int = 3
    top_m: float = 10.0
    bottom_m: float = 40.0
    vertical_speed_m_s: float = 0.12
    glide_deg: float = 25.0
    heading_deg: float = 45.0
    current_ne_m_s: tuple[float, float] = (0.05, 0.08)
    seabed_depth_m: float = 40.0
    seabed_slope_ne: tuple[float, float] = (0.004, 0.004)
    vessel_ne_m: tuple[float, float] = (-150.0, 200.0)
    """Where the USBL vessel holds station, relative to the dive's start."""
    vessel_draft_m: float = 2.0
    dt_s: float = 0.1
    declination_deg: float = field(
        default_factory=lambda: _site().declination().declination_deg(*_site().origin[:2]))
    """Magnetic declination (deg, + east): the environment's, so ``emit`` and ``run`` agree (-17.0 W)."""
    dem: str = "conception_bay_shelf.nc"
    """The DEM under ``device_profiles/bathymetry/`` flown over; empty: the plane seabed below."""
    vehicle: str = "slocum-hybrid"
    """The vehicle profile flown by :mod:`sim_core.vehicles` (kinematic mode); empty: scripted kinematics."""
    min_altitude_m: float = 8.0
    battery_m: float = 0.012
    """Battery offset while gliding (forward to dive, aft to climb): about 27 deg of pitch on a Slocum."""
    """The glider turns up at ``bottom_m`` or this far above the seabed, whichever comes first."""
    max_duration_s: float = 7200.0

    @property
    def seabed(self) -> PlaneSeabed:
        """The analytic seabed (used without a DEM): a gentle plane ``seabed_depth_m`` deep at the start."""
        return PlaneSeabed(self.seabed_depth_m, *self.seabed_slope_ne)

    def load_seabed(self) -> Any:
        """The DEM resampled onto the dive's local frame, or the plane when ``dem`` is empty or absent."""
        from hil_bridge.paths import PROFILES_DIR

        path = PROFILES_DIR / "bathymetry" / self.dem
        if not self.dem or not path.is_file():
            return self.seabed
        from hil_bridge.environment.dem import open_seabed
        from sim_core.environment.geodesy import LocalFrame

        return open_seabed(path, LocalFrame(self.origin_lat_deg, self.origin_lon_deg))

    def duration_s(self) -> float:
        """The scripted dive's whole length, surface minutes included (a flown dive ends when it ends)."""
        span = self.bottom_m - self.top_m
        legs = self.bottom_m + span * (2 * self.yos - 2) + self.bottom_m
        return 2 * self.surface_s + legs / self.vertical_speed_m_s


@dataclass(frozen=True)
class DiveTruth:
    """The true state on the grid ``t_s`` (n rows): position, attitude, velocities (NED, body)."""

    spec: DiveSpec
    t_s: FloatArray
    ned_m: FloatArray
    """[n, 3] north, east, down."""
    lat_deg: FloatArray
    lon_deg: FloatArray
    rpy_rad: FloatArray
    """[n, 3] roll, pitch (nose-up), yaw (true heading)."""
    vel_ned_m_s: FloatArray
    vel_body_m_s: FloatArray
    current_ned_m_s: FloatArray
    seabed: Any = None
    """The seabed flown over (a :class:`sim_core.fields.Seabed`)."""

    def __post_init__(self) -> None:
        if self.seabed is None:
            object.__setattr__(self, "seabed", self.spec.seabed)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def index(self, t_s: float) -> int:
        """The row holding the state at ``t_s``: the last at or before it (zero-order hold, as the sensors)."""
        return int(min(max(math.floor(t_s / self.spec.dt_s + 1e-6), 0), len(self.t_s) - 1))

    def block_view(self) -> Any:
        """The whole dive as one :class:`sim_core.sensors.base.BlockView`, for the sensor models."""
        from sim_core.environment.geodesy import LocalFrame
        from sim_core.sensors.base import BlockView

        n = len(self.t_s)
        eta = np.column_stack([self.ned_m, self.rpy_rad])
        nu = np.column_stack([self.vel_body_m_s, np.zeros((n, 3))])
        t_ns = np.round(self.t_s * NS_PER_S).astype(np.int64)
        frame = LocalFrame(self.spec.origin_lat_deg, self.spec.origin_lon_deg)
        return BlockView("glider", t_ns, eta, nu, np.zeros((n, 6)), self.current_ned_m_s, frame,
                         utc0_ns=self.spec.start_utc_ns, seabed=self.seabed,
                         declination_deg=self.spec.declination_deg)

    def vessel_view(self) -> Any:
        """The USBL vessel holding station at ``spec.vessel_ne_m`` (heading north), seeing the glider."""
        glider = self.block_view()
        n = len(self.t_s)
        eta = np.zeros((n, 6))
        eta[:, 0], eta[:, 1] = self.spec.vessel_ne_m
        return type(glider)("vessel", glider.t_ns, eta, np.zeros((n, 6)), np.zeros((n, 6)), self.current_ned_m_s,
                            glider.frame, utc0_ns=glider.utc0_ns, seabed=glider.seabed,
                            declination_deg=glider.declination_deg, others={"glider": glider})


def _to_geodetic(spec: DiveSpec, north: FloatArray, east: FloatArray) -> tuple[FloatArray, FloatArray]:
    try:
        from sim_core.environment.geodesy import LocalFrame
    except ImportError:
        LocalFrame = None  # type: ignore[assignment,misc,unused-ignore]
    if LocalFrame is not None:
        frame = LocalFrame(spec.origin_lat_deg, spec.origin_lon_deg)
        lat, lon, _ = frame.to_geodetic(north, east, np.zeros_like(north))
        return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
    # WGS84 radii of curvature at the origin: exact enough within a few km
    a, e2 = 6378137.0, 6.69437999014e-3
    phi = math.radians(spec.origin_lat_deg)
    rn = a / math.sqrt(1 - e2 * math.sin(phi) ** 2)
    rm = rn * (1 - e2) / (1 - e2 * math.sin(phi) ** 2)
    return spec.origin_lat_deg + np.degrees(north / rm), spec.origin_lon_deg + np.degrees(east / (rn * math.cos(phi)))


def dive_truth(spec: DiveSpec | None = None, duration_s: float | None = None) -> DiveTruth:
    """The dive's truth on a ``spec.dt_s`` grid, for ``duration_s`` (default: the whole dive).

    Flown by the glider model of :mod:`sim_core.vehicles` (``spec.vehicle``, kinematic mode) when there
    is one; scripted kinematics otherwise.
    """
    spec = spec or DiveSpec()
    if spec.vehicle:
        try:
            from sim_core.vehicles import build_vehicle
        except ImportError:
            build_vehicle = None  # type: ignore[assignment,unused-ignore]
        if build_vehicle is not None:
            return flown_truth(spec, duration_s, spec.load_seabed())
    return scripted_truth(spec, duration_s)


def scripted_truth(spec: DiveSpec | None = None, duration_s: float | None = None) -> DiveTruth:
    """The scripted dive (steady glides at ``glide_deg``, no vehicle model) on a ``spec.dt_s`` grid."""
    spec = spec or DiveSpec()
    total = spec.duration_s()
    dur = total if duration_s is None else duration_s
    n = math.floor(dur / spec.dt_s) + 1
    t: FloatArray = np.arange(n, dtype=np.float64) * spec.dt_s
    w = spec.vertical_speed_m_s
    tan_g = math.tan(math.radians(spec.glide_deg))

    # vertical plan: down to bottom, then (yos-1) times up to top and down to bottom, then up to 0
    targets = [spec.bottom_m] + [spec.top_m, spec.bottom_m] * (spec.yos - 1) + [0.0]
    depth = np.zeros(n)
    wz = np.zeros(n)
    d = 0.0
    leg = 0
    for k in range(n):
        tk = t[k]
        if tk >= spec.surface_s and leg < len(targets):
            goal = targets[leg]
            step = w * spec.dt_s
            if abs(goal - d) <= step:
                d = goal
                leg += 1
                wz[k] = 0.0
            else:
                wz[k] = math.copysign(w, goal - d)
                d += wz[k] * spec.dt_s
        depth[k] = d

    diving = np.abs(wz) > 0
    pitch = np.where(diving, -np.sign(wz) * math.radians(spec.glide_deg), 0.0)
    yaw = np.radians(spec.heading_deg + 10.0 * np.sin(2 * math.pi * t / 600.0)) % (2 * math.pi)
    roll = np.radians(1.0 * np.sin(2 * math.pi * t / 37.0))
    u_h = np.where(diving, w / tan_g, 0.0)  # horizontal speed through the water
    cn, ce = spec.current_ne_m_s
    vn = u_h * np.cos(yaw) + cn
    ve = u_h * np.sin(yaw) + ce
    vel_ned = np.column_stack([vn, ve, wz])
    north = np.concatenate([[0.0], np.cumsum(vn[:-1]) * spec.dt_s])
    east = np.concatenate([[0.0], np.cumsum(ve[:-1]) * spec.dt_s])
    ned = np.column_stack([north, east, depth])
    vel_body = np.empty_like(vel_ned)
    for k in range(n):
        vel_body[k] = rotation_matrix(roll[k], pitch[k], yaw[k]).T @ vel_ned[k]
    lat, lon = _to_geodetic(spec, north, east)
    current = np.tile([cn, ce, 0.0], (n, 1))
    return DiveTruth(spec, t, ned, lat, lon, np.column_stack([roll, pitch, yaw]), vel_ned, vel_body, current)


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def flown_truth(spec: DiveSpec | None = None, duration_s: float | None = None, seabed: Any = None) -> DiveTruth:
    """The dive flown by ``spec.vehicle`` in kinematic mode under a simple dive controller.

    The controller is what a glider's flight computer does on a yo: full buoyancy and the battery
    centred at the surface; pump down and battery forward to dive, to ``bottom_m`` or
    ``min_altitude_m`` above the seabed; pump up and battery aft to ``top_m``; after ``yos`` yos a
    climb to the surface and ``surface_s`` there. Heading is held at ``heading_deg`` by a proportional
    rudder. Setpoints are revised every second; the vehicle steps at ``spec.dt_s``.
    """
    from sim_core.fields import CurrentProfile
    from sim_core.vehicles import build_vehicle
    from sim_core.vehicles.base import ActuatorSetpoints, Trajectory
    from sim_core.vehicles.glider import InitialState

    spec = spec or DiveSpec()
    seabed = seabed if seabed is not None else spec.seabed
    initial = InitialState(heading_rad=math.radians(spec.heading_deg))
    veh: Any = build_vehicle(spec.vehicle, mode="kinematic", dt_s=spec.dt_s, initial=initial)
    lim_pump = float(veh.profile.actuators.pump_max_cc) if hasattr(veh.profile, "actuators") else 233.0
    lim_batt = float(veh.profile.actuators.battery_max_m) if hasattr(veh.profile, "actuators") else 0.0254
    current = CurrentProfile.uniform(*spec.current_ne_m_s)
    block = max(1, round(1.0 / spec.dt_s))
    end_s = spec.max_duration_s if duration_s is None else duration_s
    cap = math.floor(end_s / spec.dt_s) + block + 1
    out = Trajectory(cap)
    legs = [spec.bottom_m] + [spec.top_m, spec.bottom_m] * (spec.yos - 1) + [0.0]
    leg = 0
    surfaced_at: float | None = None
    eta0 = veh.eta
    nu0 = veh.nu
    hdg = math.radians(spec.heading_deg)
    while out.length + block <= cap:
        t = veh.t_ns / 1e9
        eta = veh.eta
        depth = float(eta[2])
        if t >= spec.surface_s and leg < len(legs):
            down = leg % 2 == 0 and leg < len(legs) - 1
            floor_m = float(seabed.depth(eta[0], eta[1])) - spec.min_altitude_m
            goal = min(legs[leg], floor_m) if down else legs[leg]
            if (down and depth >= goal) or (not down and depth <= max(goal, 0.3)):
                leg += 1
                if leg == len(legs):
                    surfaced_at = t
        diving = spec.surface_s <= t and leg < len(legs)
        if diving:
            down = leg % 2 == 0 and leg < len(legs) - 1
            rudder = max(-0.45, min(0.45, 1.5 * _wrap_pi(hdg - float(eta[5]))))
            batt = min(spec.battery_m, lim_batt)
            sp = ActuatorSetpoints(pump_cc=-lim_pump if down else lim_pump,
                                   battery_m=batt if down else -batt, rudder_rad=rudder)
        else:
            sp = ActuatorSetpoints(pump_cc=lim_pump, battery_m=0.0)
        if surfaced_at is not None and t >= surfaced_at + spec.surface_s and duration_s is None:
            break
        veh.set_setpoints(sp)
        veh.set_environment(current, seabed.local_grid(float(eta[0]), float(eta[1]), 100.0))
        veh.advance(block, out)
    n = out.length
    t_s = np.concatenate([[0.0], out.t_ns[:n] / NS_PER_S])
    eta_all = np.vstack([eta0, out.eta[:n]])
    nu_all = np.vstack([nu0, out.nu[:n]])
    if duration_s is not None:
        keep = t_s <= duration_s + 1e-9
        t_s, eta_all, nu_all = t_s[keep], eta_all[keep], nu_all[keep]
    m = len(t_s)
    vel_ned = np.empty((m, 3))
    for k in range(m):
        vel_ned[k] = rotation_matrix(*eta_all[k, 3:6]) @ nu_all[k, :3]
    cur = np.vstack([[*spec.current_ne_m_s, 0.0], out.current_ned[:n]])[:m]
    ned = eta_all[:, :3].copy()
    lat, lon = _to_geodetic(spec, ned[:, 0], ned[:, 1])
    rpy = eta_all[:, 3:6].copy()
    rpy[:, 2] %= 2 * math.pi
    return DiveTruth(spec, t_s, ned, lat, lon, rpy, vel_ned, nu_all[:, :3].copy(), cur, seabed)


# ---------------------------------------------------------------- measurements


def _beam_dirs_body(beam_angle_deg: float) -> FloatArray:
    """Unit vectors of the four Janus beams in the body frame (down-looking, beam 3 forward).

    RDI numbering: beam 1 to port, 2 to starboard (instrument X from 1 to 2), 3 forward, 4 aft.
    """
    s, c = math.sin(math.radians(beam_angle_deg)), math.cos(math.radians(beam_angle_deg))
    return np.array([[0.0, -s, c], [0.0, s, c], [s, 0.0, c], [-s, 0.0, c]])


def _nan4() -> tuple[float, float, float, float]:
    return (math.nan, math.nan, math.nan, math.nan)


def _f(cfg: Mapping[str, Any], key: str, default: float) -> float:
    v = cfg.get(key, default)
    return float(v)


def truth_row(truth: DiveTruth, k: int) -> dict[str, float]:
    """The true quantities at row ``k`` that any instrument may encode (the truth CSV's columns)."""
    spec = truth.spec
    n, e, d = truth.ned_m[k]
    roll, pitch, yaw = truth.rpy_rad[k]
    vn, ve, vd = truth.vel_ned_m_s[k]
    u, v, w = truth.vel_body_m_s[k]
    seabed = truth.seabed.depth(n, e)
    vessel_n, vessel_e = spec.vessel_ne_m
    rel = np.array([n - vessel_n, e - vessel_e, d - spec.vessel_draft_m])
    return {
        "t_s": float(truth.t_s[k]),
        "lat_deg": float(truth.lat_deg[k]),
        "lon_deg": float(truth.lon_deg[k]),
        "north_m": float(n),
        "east_m": float(e),
        "depth_m": float(d),
        "heading_deg": math.degrees(yaw) % 360.0,
        "pitch_deg": math.degrees(pitch),
        "roll_deg": math.degrees(roll),
        "vel_north_m_s": float(vn),
        "vel_east_m_s": float(ve),
        "vel_down_m_s": float(vd),
        "vel_fwd_m_s": float(u),
        "vel_stbd_m_s": float(v),
        "vel_body_down_m_s": float(w),
        "sog_m_s": math.hypot(vn, ve),
        "cog_deg": math.degrees(math.atan2(ve, vn)) % 360.0,
        "seabed_depth_m": float(seabed),
        "altitude_m": float(seabed - d),
        "usbl_range_m": float(np.linalg.norm(rel)),
        "usbl_bearing_deg": math.degrees(math.atan2(rel[1], rel[0])) % 360.0,
    }


def sample_at(
    kind: str, truth: DiveTruth, k: int, rng: np.random.Generator, cfg: Mapping[str, Any], *, ensemble: int = 0
) -> Any:
    """The measured sample of sensor ``kind`` at truth row ``k`` (None when the sensor gives nothing).

    ``cfg`` is the profile's ``[sensor]`` table: ``noise_*`` standard deviations, ``max_range_m``,
    ``min_range_m``, ``beam_angle_deg``, ``cells``, ``bias_*``, ``dropout_prob`` (probability per sample).
    """
    spec = truth.spec
    tr = truth_row(truth, k)
    t_ns = round(tr["t_s"] * NS_PER_S)
    utc_ns = spec.start_utc_ns + t_ns
    if rng.random() < _f(cfg, "dropout_prob", 0.0):
        return None
    if kind == "gps":
        # an antenna under water sees no satellites: a fix only at the surface
        if tr["depth_m"] > _f(cfg, "max_fix_depth_m", 0.3):
            return GpsSample(t_ns, utc_ns, math.nan, math.nan, fix_quality=0, num_sats=0, hdop=99.99,
                             pdop=99.99, vdop=99.99, sog_m_s=math.nan)
        sig = _f(cfg, "noise_m", 1.5)
        lat0 = math.radians(tr["lat_deg"])
        dn, de = rng.normal(0.0, sig, 2)
        lat = tr["lat_deg"] + math.degrees(dn / 6.3568e6)
        lon = tr["lon_deg"] + math.degrees(de / (6.3781e6 * math.cos(lat0)))
        sog = max(0.0, tr["sog_m_s"] + float(rng.normal(0.0, _f(cfg, "noise_speed_m_s", 0.02))))
        return GpsSample(t_ns, utc_ns, lat, lon, alt_msl_m=float(rng.normal(0.0, 2 * sig)), geoid_sep_m=-32.1,
                         fix_quality=1, num_sats=12, hdop=0.8, pdop=1.4, vdop=1.1, sog_m_s=sog,
                         cog_deg=tr["cog_deg"], mag_var_deg=spec.declination_deg, sigma_lat_m=sig, sigma_lon_m=sig,
                         sigma_alt_m=2 * sig, rms_m=sig, sat_ids=(2, 5, 7, 9, 13, 15, 18, 21, 24, 26, 29, 30))
    if kind == "compass":
        hdg = (tr["heading_deg"] + float(rng.normal(_f(cfg, "bias_deg", 0.0), _f(cfg, "noise_deg", 0.3)))) % 360.0
        var = _f(cfg, "variation_deg", spec.declination_deg)
        return HeadingSample(t_ns, hdg, (hdg - var) % 360.0, 0.0, var)
    if kind == "imu":
        hdg = (tr["heading_deg"] + float(rng.normal(0.0, _f(cfg, "noise_deg", 0.3)))) % 360.0
        return ImuSample(t_ns, tr["roll_deg"], tr["pitch_deg"], hdg, (hdg - spec.declination_deg) % 360.0,
                         (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    p_true = _pressure_dbar(tr["depth_m"], tr["lat_deg"])
    temp = 14.0 - 0.12 * tr["depth_m"]
    if kind == "pressure":
        p = p_true + float(rng.normal(_f(cfg, "bias_dbar", 0.0), _f(cfg, "noise_dbar", 0.01)))
        return PressureSample(t_ns, p, _depth_m(p, tr["lat_deg"]), temperature_c=temp)
    if kind == "ctd":
        p = p_true + float(rng.normal(0.0, _f(cfg, "noise_dbar", 0.01)))
        return CtdSample(t_ns, _conductivity(temp, p), temp + float(rng.normal(0.0, 0.002)), p, 33.5,
                         1495.0 + 0.016 * tr["depth_m"])
    if kind == "altimeter":
        r = slant_range(truth, k, np.array([0.0, 0.0, 1.0]), _f(cfg, "max_range_m", 50.0))
        if math.isnan(r) or r < _f(cfg, "min_range_m", 0.3):
            return AltimeterSample(t_ns, math.nan, False, transducer_depth_m=tr["depth_m"], pressure_dbar=p_true)
        r += float(rng.normal(0.0, _f(cfg, "noise_m", 0.02)))
        return AltimeterSample(t_ns, r, True, transducer_depth_m=tr["depth_m"], pressure_dbar=p_true)
    if kind == "dvl":
        return _dvl(spec, truth, k, rng, cfg, tr=tr, t_ns=t_ns, utc_ns=utc_ns, ensemble=ensemble, p_true=p_true,
                    temp=temp)
    if kind == "usbl":
        return _usbl(spec, rng, cfg, tr, t_ns=t_ns, utc_ns=utc_ns)
    raise ValueError(f"no sensor of kind {kind!r}")


def _pressure_dbar(depth_m: float, lat_deg: float) -> float:
    import gsw

    return float(gsw.p_from_z(-depth_m, lat_deg))


def _depth_m(p_dbar: float, lat_deg: float) -> float:
    import gsw

    return float(-gsw.z_from_p(p_dbar, lat_deg))


def _conductivity(temp_c: float, p_dbar: float) -> float:
    import gsw

    return float(gsw.C_from_SP(33.5, temp_c, p_dbar)) / 10.0  # mS/cm to S/m


def slant_range(truth: DiveTruth, k: int, dir_body: FloatArray, max_range: float) -> float:
    """Distance from the vehicle at row ``k`` along a body-frame unit direction to the seabed (nan: none)."""
    roll, pitch, yaw = truth.rpy_rad[k]
    d = rotation_matrix(roll, pitch, yaw) @ dir_body
    return float(truth.seabed.raycast(truth.ned_m[k], d, max_range))


def _dvl(spec: DiveSpec, truth: DiveTruth, k: int, rng: np.random.Generator, cfg: Mapping[str, Any], *,
         tr: Mapping[str, float], t_ns: int, utc_ns: int, ensemble: int, p_true: float, temp: float) -> DvlSample:
    angle = _f(cfg, "beam_angle_deg", 30.0)
    max_range = _f(cfg, "max_range_m", 80.0)
    ranges = tuple(slant_range(truth, k, b, max_range) for b in _beam_dirs_body(angle))
    sig = _f(cfg, "noise_m_s", 0.003)
    ncells = int(cfg.get("cells", 20))
    u, v, w = (tr["vel_fwd_m_s"], tr["vel_stbd_m_s"], tr["vel_body_down_m_s"])
    noise = rng.normal(0.0, sig, 3)
    ship = (float(v + noise[1]), float(u + noise[0]), float(-w + noise[2]), float(rng.normal(0.0, sig)))
    earth_v = rotation_matrix(*truth.rpy_rad[k]) @ np.array([u + noise[0], v + noise[1], w + noise[2]])
    earth = (float(earth_v[1]), float(earth_v[0]), float(-earth_v[2]), ship[3])
    cur = truth.current_ned_m_s[k]
    # water track: the vehicle through the water
    wt_earth = (float(tr["vel_east_m_s"] - cur[1]), float(tr["vel_north_m_s"] - cur[0]), -tr["vel_down_m_s"], 0.0)
    # the water moving past the instrument, per cell, in earth frame (uniform current)
    cells = tuple(
        (float(cur[1] - tr["vel_east_m_s"] + rng.normal(0.0, 4 * sig)),
         float(cur[0] - tr["vel_north_m_s"] + rng.normal(0.0, 4 * sig)),
         float(tr["vel_down_m_s"] + rng.normal(0.0, 4 * sig)), 0.0)
        for _ in range(ncells)
    )
    s, c = math.sin(math.radians(angle)), math.cos(math.radians(angle))
    x, y, z = ship[0], ship[1], ship[2]
    # the inverse of RDI's beam-to-instrument transform with a zero error velocity
    beam = (z * c + x * s, z * c - x * s, z * c - y * s, z * c + y * s)
    lock = all(not math.isnan(r) for r in ranges) and tr["depth_m"] >= _f(cfg, "min_depth_m", 0.5)
    nan4 = _nan4()
    alt = float(np.mean(ranges)) * c if lock else math.nan
    return DvlSample(
        t_ns, utc_ns, ensemble, lock,
        beam_ranges_m=ranges if lock else nan4,  # type: ignore[arg-type]
        bt_vel_beam=beam if lock else nan4,
        bt_vel_instrument=ship if lock else nan4,
        bt_vel_ship=ship if lock else nan4,
        bt_vel_earth=earth if lock else nan4,
        water_valid=True, wt_vel_instrument=nan4, wt_vel_ship=nan4, wt_vel_earth=wt_earth,
        cell_frame="earth", cell_velocities=cells,
        heading_deg=tr["heading_deg"], pitch_deg=tr["pitch_deg"], roll_deg=tr["roll_deg"],
        depth_m=tr["depth_m"], temperature_c=temp, salinity_psu=33.5, sound_speed_m_s=1495.0,
        pressure_dbar=p_true, altitude_m=alt, time_since_bottom_s=0.0 if lock else math.nan,
        fom_m_s=sig if lock else math.nan,
        covariance=tuple(float(x) for x in np.diag([sig**2] * 3).ravel()) if lock else (),
    )


def _usbl(spec: DiveSpec, rng: np.random.Generator, cfg: Mapping[str, Any], tr: Mapping[str, float], *,
          t_ns: int, utc_ns: int) -> UsblSample:
    vessel_n, vessel_e = spec.vessel_ne_m
    rel = np.array([tr["north_m"] - vessel_n, tr["east_m"] - vessel_e, tr["depth_m"] - spec.vessel_draft_m])
    rng_m = float(np.linalg.norm(rel))
    acc = max(0.1, _f(cfg, "accuracy_fraction", 0.005) * rng_m)
    meas = rel + rng.normal(0.0, acc / math.sqrt(2), 3)
    r = float(np.linalg.norm(meas))
    horiz = math.hypot(meas[0], meas[1])
    lat0 = math.radians(tr["lat_deg"])
    dn, de = meas[0] - rel[0], meas[1] - rel[1]
    lat = tr["lat_deg"] + math.degrees(dn / 6.3568e6)
    lon = tr["lon_deg"] + math.degrees(de / (6.3781e6 * math.cos(lat0)))
    vlat = tr["lat_deg"] - math.degrees(rel[0] / 6.3568e6)
    vlon = tr["lon_deg"] - math.degrees(rel[1] / (6.3781e6 * math.cos(lat0)))
    ned = (float(meas[0]), float(meas[1]), float(meas[2]))
    return UsblSample(
        t_ns, utc_ns, int(cfg.get("target_id", 1)), True, r,
        math.degrees(math.atan2(meas[1], meas[0])) % 360.0, math.degrees(math.atan2(meas[2], horiz)),
        ned, ned, lat, lon, float(meas[2]) + spec.vessel_draft_m, acc,
        vessel_lat_deg=vlat, vessel_lon_deg=vlon, vessel_heading_deg=0.0,
        propagation_time_s=r / 1500.0, rssi_db=-60.0,
    )


def example_samples(seed: int = 0) -> dict[type, Any]:
    """One representative sample of every kind, for benchmarks and fuzz corpora.

    The GPS sample is a surface fix; the others come from mid-dive, with the DVL in bottom lock and
    20 water-profile cells.
    """
    spec = DiveSpec(dt_s=0.5)
    truth = scripted_truth(spec)  # cheap and independent of the vehicle model
    rng = np.random.default_rng(seed)
    mid = truth.index(spec.surface_s + 300.0)
    surface = truth.index(spec.surface_s / 2)
    out: dict[type, Any] = {}
    for kind in ("gps", "compass", "imu", "pressure", "ctd", "altimeter", "dvl", "usbl"):
        s = sample_at(kind, truth, surface if kind == "gps" else mid, rng, {}, ensemble=42)
        out[type(s)] = s
    out.update(_multibeam_example(truth, mid, rng))  # issue 13: one 256-beam ping, mid-dive
    return out


def _multibeam_example(truth: DiveTruth, k: int, rng: np.random.Generator) -> dict[type, Any]:
    """One ping of the sim_core multibeam model (defaults: 256 beams over 130 deg) at row ``k``."""
    from sim_core.sensors.multibeam import MultibeamConfig, MultibeamSensor

    view = truth.block_view()
    sensor = MultibeamSensor("multibeam", MultibeamConfig(), rng)
    t = view.t_ns[k : k + 1]
    batch = sensor.measure(view, t, view.rows_at(t))
    return {type(batch[0]): batch[0]} if len(batch) else {}
