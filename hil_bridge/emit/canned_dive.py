"""The canned dive behind ``hil-bridge emit``: a glider that starts and ends at the surface in shallow water.

The dive: some minutes drifting at the surface, three yo-yos between a shallow and a deep turning
depth over a seabed about 40 m deep (so that a DVL holds bottom lock for most of it and an
altimeter sees the bottom near the lower turns), a climb to the surface and some more minutes there.

:func:`dive_truth` gives the true state on a fixed time grid (a :class:`DiveTruth` of arrays), flown
by the sim_core glider (or scripted kinematics: steady glides at a fixed glide angle); the sensors
that measure it are sim_core's own (:mod:`sim_core.sensors`, through :class:`DiveTruth.block_view`),
the same models ``hil-bridge run`` uses: the canned dive has no sensor models of its own.
"""

from __future__ import annotations

import math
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
    DvlSample,
)

__all__ = ["DiveSpec", "DiveTruth", "dive_truth", "example_samples", "slant_range", "truth_row"]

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
    from sim_core.environment.geodesy import LocalFrame

    frame = LocalFrame(spec.origin_lat_deg, spec.origin_lon_deg)
    lat, lon, _ = frame.to_geodetic(north, east, np.zeros_like(north))
    return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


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


def _beam_dirs_body(beam_angle_deg: float) -> FloatArray:
    """Unit vectors of the four Janus beams in the body frame (down-looking, beam 3 forward): the true
    geometry the emit tests compare a DVL's ranges with.

    RDI numbering: beam 1 to port, 2 to starboard (instrument X from 1 to 2), 3 forward, 4 aft.
    """
    s, c = math.sin(math.radians(beam_angle_deg)), math.cos(math.radians(beam_angle_deg))
    return np.array([[0.0, -s, c], [0.0, s, c], [s, 0.0, c], [-s, 0.0, c]])


def slant_range(truth: DiveTruth, k: int, dir_body: FloatArray, max_range: float) -> float:
    """Distance from the vehicle at row ``k`` along a body-frame unit direction to the seabed (nan: none)."""
    roll, pitch, yaw = truth.rpy_rad[k]
    d = rotation_matrix(roll, pitch, yaw) @ dir_body
    return float(truth.seabed.raycast(truth.ned_m[k], d, max_range))


def example_samples(seed: int = 0) -> dict[type, Any]:
    """One representative sample of every kind, for benchmarks and fuzz corpora, from sim_core's sensors.

    Each kind's :mod:`sim_core.sensors` model (its default config, 1 Hz) measures the scripted dive:
    the GPS sample is the last surface fix, the others come from mid-dive, the DVL's in bottom lock. The
    sensor models do not profile water currents, so the DVL sample is given 20 water-profile cells
    (the water past the instrument, from its own water-track velocity): a codec fixture for the PD0
    cell tables, not a sensor model.
    """
    from dataclasses import replace

    from hil_bridge.emit.emitter import sensor_samples
    from sim_core.sensors import SENSOR_KINDS

    spec = DiveSpec(dt_s=0.5)
    truth = scripted_truth(spec)  # cheap and independent of the vehicle model
    rng = np.random.default_rng(seed)
    mid = round((spec.surface_s + 300.0) * NS_PER_S)
    out: dict[type, Any] = {}
    for kind, entry in SENSOR_KINDS.items():
        if kind in ("truth", "multibeam"):
            continue
        got = sensor_samples(kind, entry.config.from_dict({"rate_hz": 1.0}, "example"), truth, rng) or {}
        if kind == "gps":
            pick = [x for t, x in sorted(got.items()) if getattr(x, "fix_quality", 0) > 0][-1:]
        elif kind == "dvl":
            pick = [x for t, x in sorted(got.items()) if t >= mid and x.bottom_valid][:1]
        else:
            pick = [x for t, x in sorted(got.items()) if t >= mid][:1]
        if not pick:
            raise ConfigError(f"the canned dive gave no example {kind} sample")
        out[type(pick[0])] = pick[0]
    dvl = out[DvlSample]
    wt = dvl.wt_vel_earth if all(math.isfinite(v) for v in dvl.wt_vel_earth[:3]) else dvl.bt_vel_earth
    cells = tuple((-wt[0] + 0.01 * i, -wt[1], -wt[2], 0.0) for i in range(20))
    out[DvlSample] = replace(dvl, cell_frame="earth", cell_velocities=cells)
    out.update(_multibeam_example(truth, truth.index(spec.surface_s + 300.0), rng))  # one 256-beam ping
    return out


def _multibeam_example(truth: DiveTruth, k: int, rng: np.random.Generator) -> dict[type, Any]:
    """One ping of the sim_core multibeam model (defaults: 256 beams over 130 deg) at row ``k``."""
    from sim_core.sensors.multibeam import MultibeamConfig, MultibeamSensor

    view = truth.block_view()
    sensor = MultibeamSensor("multibeam", MultibeamConfig(), rng)
    t = view.t_ns[k : k + 1]
    batch = sensor.measure(view, t, view.rows_at(t))
    return {type(batch[0]): batch[0]} if len(batch) else {}
