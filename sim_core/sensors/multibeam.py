"""Multibeam echosounder: a fan of beams across the track, each ray-cast against the seabed.

Geometry. The fan lies in the body's y-z plane (across the track), beam ``k`` pointing at an
across-track angle ``theta_k`` from the transducer's vertical (positive to starboard): body
direction ``(0, sin theta, cos theta)``, tilted by ``mount_pitch_deg`` about the body y axis as the
DVL's head is. ``spacing = "equiangular"`` spaces the angles evenly over ``swath_deg``;
``"equidistant"`` spaces the beams' footprints evenly on a flat seabed (``tan theta`` linear).
Beam pointing follows the attitude: ``stabilisation = "none"`` steers the fan with the hull,
``"roll"`` (the EM default) steers against the roll so the fan stays about the vertical,
``"roll_pitch"`` also against the pitch. Each beam is cast with the batched ray-cast the altimeter
and DVL use (:func:`sim_core.sensors.raycast.raycast_many`: the tiled DEM's compiled exact cast).

Errors. The measured sounding is the transducer position plus the noisy range along the noisy
angle: range noise ``range_std_m + range_std_frac * range`` (1 sigma), pointing noise
``angle_std_deg``. A beam is lost outside ``[min_range_m, max_range_m]``, where the grazing angle on
the seabed (from the DEM's slope at the hit) is under ``min_grazing_deg``, and with a probability
that rises from 0 at ``edge_dropout_start`` of the half swath to ``edge_dropout_prob`` at its edge
(quadratically: the outer beams' weak, long echoes). The footprint is ``range * beamwidth``
along-track and ``range * beamwidth / cos(incidence)`` across; the reported uncertainties follow
from the range and angle noise (first-order propagation).

Timing. Pings are candidates on the ``rate_hz`` grid (the highest ping rate); a candidate is
pinged only when the previous ping's echoes are all in: its longest two-way travel time (that of
``max_range_m`` when no beam returned) plus ``processing_s``. So in deep water the ping rate drops
as a real swath sonar's does.

Sound speed. From the block's water column (temperature and salinity, TEOS-10 through gsw) or
``sound_speed_m_s`` without one. ``refraction = "snell"`` (the default) BENDS the rays through the
profile: Snell's law in ``refraction_layers`` horizontal layers (see :meth:`MultibeamSensor._refract`),
the sounding where the bent ray meets the seabed and its two-way travel time along that path; what
an EM does with its #SVP, so a reader that ray-traces the #SVP from the beam angle and the travel
time lands on the sounding. ``"straight"`` casts straight rays and integrates the profile's
slowness along them (``2 r <1/c>``, exact for a straight ray through horizontal layers): cheaper,
and off by the refraction (centimetres to decimetres at the outer beams over 100 m of coastal
water). Without a water column (uniform sound speed) the two are the same and nothing bends.
The noise is applied to the range from the transducer to the echo and to the angle of that chord
within the fan's plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.errors import ProfileError
from sim_core.samples import MultibeamSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times, rotation_body_to_ned
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig, check_positive, check_probability
from sim_core.sensors.raycast import grid_depth_many, raycast_many

__all__ = ["MultibeamConfig", "MultibeamSensor", "beam_angles_deg", "slowness_table", "sound_speed_at"]

FloatArray = npt.NDArray[np.float64]
SPACINGS = ("equiangular", "equidistant")
STABILISATIONS = ("none", "roll", "roll_pitch")
REFRACTIONS = ("straight", "snell")
_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3
_N_COLUMNS = 39


@dataclass(frozen=True, slots=True)
class MultibeamConfig(SensorConfig):
    """A swath sonar (see the module docstring). ``rate_hz`` is the highest ping rate."""

    rate_hz: float = 2.0
    n_beams: int = 256
    swath_deg: float = 130.0
    spacing: str = "equiangular"
    min_range_m: float = 0.5
    max_range_m: float = 200.0
    range_std_m: float = 0.02
    range_std_frac: float = 0.0005
    angle_std_deg: float = 0.05
    tx_beamwidth_deg: float = 1.0
    rx_beamwidth_deg: float = 1.0
    edge_dropout_start: float = 0.85
    edge_dropout_prob: float = 0.5
    min_grazing_deg: float = 8.0
    stabilisation: str = "roll"
    mount_pitch_deg: float = 0.0
    offset_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sound_speed_m_s: float = 1500.0
    processing_s: float = 0.005
    svp_step_m: float = 10.0
    svp_max_depth_m: float = 500.0
    refraction: str = "snell"
    refraction_layers: int = 48

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        if not 1 <= self.n_beams <= 1024:
            raise ProfileError(source, "sensor.n_beams", "1 to 1024 beams (KMALL's MAX_NUM_BEAMS)", self.n_beams)
        if not 0.0 < self.swath_deg < 180.0:
            raise ProfileError(source, "sensor.swath_deg", "an angle in (0, 180) degrees", self.swath_deg)
        if self.spacing not in SPACINGS:
            raise ProfileError(source, "sensor.spacing", "one of " + ", ".join(SPACINGS), self.spacing)
        if self.refraction not in REFRACTIONS:
            raise ProfileError(source, "sensor.refraction", "one of " + ", ".join(REFRACTIONS), self.refraction)
        if not 4 <= self.refraction_layers <= 1000:
            raise ProfileError(source, "sensor.refraction_layers", "4 to 1000 layers", self.refraction_layers)
        if self.stabilisation not in STABILISATIONS:
            raise ProfileError(source, "sensor.stabilisation", "one of " + ", ".join(STABILISATIONS),
                               self.stabilisation)
        check_positive(source, "sensor.max_range_m", self.max_range_m)
        for k in ("min_range_m", "range_std_m", "range_std_frac", "angle_std_deg", "processing_s",
                  "min_grazing_deg"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)
        for k in ("tx_beamwidth_deg", "rx_beamwidth_deg", "sound_speed_m_s", "svp_step_m", "svp_max_depth_m"):
            check_positive(source, f"sensor.{k}", getattr(self, k))
        if not 0.0 <= self.edge_dropout_start < 1.0:
            raise ProfileError(source, "sensor.edge_dropout_start", "a fraction of the half swath in [0, 1)",
                               self.edge_dropout_start)
        check_probability(source, "sensor.edge_dropout_prob", self.edge_dropout_prob)
        if self.min_range_m >= self.max_range_m:
            raise ProfileError(source, "sensor.min_range_m", "less than max_range_m", self.min_range_m)


def beam_angles_deg(n_beams: int, swath_deg: float, spacing: str) -> FloatArray:
    """Across-track beam angles (deg, port negative) from port to starboard."""
    half = 0.5 * swath_deg
    if n_beams == 1:
        return np.zeros(1)
    u = np.linspace(-1.0, 1.0, n_beams)
    if spacing == "equidistant":
        return np.degrees(np.arctan(u * math.tan(math.radians(half))))
    return u * half


def sound_speed_at(water: Any, depth_m: FloatArray, lat_deg: float, lon_deg: float, default_m_s: float) -> FloatArray:
    """Sound speed (m/s) at depths from a water column (its ``sound_speed`` or TEOS-10 on its ``at``)."""
    d = np.asarray(depth_m, dtype=float)
    if water is None:
        return np.full(d.shape, default_m_s)
    own = getattr(water, "sound_speed", None)
    if own is not None:
        return np.asarray(own(d), dtype=float)
    import gsw

    t, sp = water.at(d)
    p = gsw.p_from_z(-d, lat_deg)
    sa = gsw.SA_from_SP(sp, p, lon_deg, lat_deg)
    return np.asarray(gsw.sound_speed(sa, gsw.CT_from_t(sa, t, p), p), dtype=float)


def slowness_table(water: Any, z_max_m: float, lat_deg: float, lon_deg: float, default_m_s: float, *,
                   n: int = 128) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(depths, sound speed, integral of 1/c from the surface) on ``n`` depths from 0 to ``z_max_m``."""
    z = np.linspace(0.0, max(z_max_m, 1.0), n)
    c = sound_speed_at(water, z, lat_deg, lon_deg, default_m_s)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (1.0 / c[1:] + 1.0 / c[:-1]) * np.diff(z))])
    return z, c, s


def _seabed_depth(view: BlockView, north: FloatArray, east: FloatArray) -> FloatArray:
    """Seabed depth at points, from the block's grid where it covers them, else the seabed itself."""
    out = np.full(north.shape, np.nan)
    if view.seabed_grid is not None:
        out = grid_depth_many(view.seabed_grid, north, east)
    miss = np.isnan(out)
    if miss.any() and view.seabed is not None:
        many = getattr(view.seabed, "depth_many", None)
        if many is not None:
            out[miss] = np.asarray(many(north[miss], east[miss]), dtype=float)
        else:
            out[miss] = [view.seabed.depth(float(a), float(b)) for a, b in zip(north[miss], east[miss], strict=True)]
    return out


def _mb(*row: Any) -> MultibeamSample:
    (t, utc, ping, lat, lon, tdep, hdg, pitch, roll, sog, cog, vn, ve, vd, rr, pr, yr, c_tx, rate,
     ang, ang_rx, valid, rng, twtt, x, y, z, dlat, dlon, fa, fx, uv, uh, inc, svd, svc, svt, svs, alt) = row
    return MultibeamSample(
        t, utc, ping, lat, lon, tdep, hdg, pitch, roll, sog, cog, (vn, ve, vd), (rr, pr, yr), c_tx, rate,
        tuple(ang), tuple(ang_rx), tuple(valid), tuple(rng), tuple(twtt), tuple(x), tuple(y), tuple(z),
        tuple(dlat), tuple(dlon), tuple(fa), tuple(fx), tuple(uv), tuple(uh), tuple(inc), tuple(svd), tuple(svc),
        tuple(svt), tuple(svs), alt,
    )


class MultibeamSensor(Sensor[MultibeamConfig, MultibeamSample]):
    """Pings of ``n_beams`` soundings, ping rate limited by the two-way travel time."""

    kind: ClassVar[str] = "multibeam"

    def __init__(self, name: str, config: MultibeamConfig, rng: np.random.Generator) -> None:
        super().__init__(name, config, rng)
        self._theta_deg = beam_angles_deg(config.n_beams, config.swath_deg, config.spacing)
        p = math.radians(config.mount_pitch_deg)
        # Fossen's R_y: the head's attitude in the body, as the DVL's mount_pitch_deg
        self._mount = np.array([[math.cos(p), 0.0, math.sin(p)], [0.0, 1.0, 0.0], [-math.sin(p), 0.0, math.cos(p)]])
        self._beams_body = self._body_dirs(np.radians(self._theta_deg))
        self._lever = np.asarray(config.offset_body_m, dtype=float)
        self._ready_ns: int | None = None
        self._ping = 0
        half = 0.5 * config.swath_deg
        frac = np.abs(self._theta_deg) / half if half > 0 else np.zeros_like(self._theta_deg)
        ramp = np.clip((frac - config.edge_dropout_start) / (1.0 - config.edge_dropout_start), 0.0, 1.0)
        self._edge_p = config.edge_dropout_prob * ramp**2
        self._svp_depths = np.arange(0.0, config.svp_max_depth_m + 0.5 * config.svp_step_m, config.svp_step_m)

    def _body_dirs(self, theta_rad: FloatArray) -> FloatArray:
        """Unit beam directions in the body frame for across angles (any shape, last axis added)."""
        d = np.stack([np.zeros_like(theta_rad), np.sin(theta_rad), np.cos(theta_rad)], axis=-1)
        return np.asarray(d @ self._mount.T)

    @staticmethod
    def _slopes(view: BlockView, hn: FloatArray, he: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Seabed slope (d depth / d north, / d east) at points: the block's grid, else central differences."""
        gn = np.full(hn.shape, np.nan)
        ge = np.full(hn.shape, np.nan)
        g = view.seabed_grid
        if g is not None:
            from sim_core.sensors._multibeam_kernels import grid_gradient

            ok = np.isfinite(hn)
            gn, ge = grid_gradient(g.depth_m, g.north0_m, g.east0_m, g.dn_m, g.de_m, np.where(ok, hn, np.inf),
                                   np.where(ok, he, np.inf))
        miss = np.isnan(gn) & np.isfinite(hn)
        if miss.any() and view.seabed is not None:
            h = 1.0
            n0, e0 = hn[miss], he[miss]
            dz = _seabed_depth(view, np.concatenate([n0 + h, n0 - h, n0, n0]),
                               np.concatenate([e0, e0, e0 + h, e0 - h])).reshape(4, -1)
            gn[miss] = (dz[0] - dz[1]) / (2 * h)
            ge[miss] = (dz[2] - dz[3]) / (2 * h)
        return gn, ge

    def _refract(self, view: BlockView, origin: FloatArray, dirs: FloatArray, hit: FloatArray, zt: FloatArray,  # noqa: PLR0917
                 ct: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Snell's law through horizontal layers: (hit [m, nb, 3], chord range, direction at the seabed, one-way time).

        The ray keeps its azimuth and its ray parameter ``p = sin(theta) / c``; in each of
        ``refraction_layers`` layers (sound speed at the layer's middle) it runs straight, so the
        horizontal distance to depth z is ``sum dz tan(theta_i)`` and the time ``sum dz / (c_i cos
        theta_i)``. The seabed is found by casting the chord from the transducer to the refracted path's
        point at the last hit's depth, three times from the straight ray's hit (exact on a flat seabed
        after one; on a slope the curved path and its chord meet the seabed within the path's sagitta).
        A ray that turns back before the seabed (``p c >= 1``) has no return.
        """
        c = self.config
        m, nb = dirs.shape[0], dirs.shape[1]
        n_l = c.refraction_layers
        zl = np.linspace(0.0, float(zt[-1]), n_l + 1)
        cl = np.interp(0.5 * (zl[1:] + zl[:-1]), zt, ct)
        z0 = origin[:, 2][:, None]
        hz = np.hypot(dirs[..., 0], dirs[..., 1])
        safe = np.where(hz > 1e-12, hz, 1.0)
        hu = np.where(hz[..., None] > 1e-12, dirs[..., :2] / safe[..., None], np.array([1.0, 0.0]))
        p = hz / np.interp(z0, zt, ct)  # [m, nb]
        s = p[..., None] * cl  # sin(theta) in each layer
        turns = s >= 1.0
        cos_l = np.sqrt(np.clip(1.0 - s**2, 1e-12, None))
        tan_l = s / cos_l

        # distance and time from the surface to every layer boundary, per ray, once
        dzl = np.diff(zl)
        zero = np.zeros((m, nb, 1))
        cum_x = np.concatenate([zero, np.cumsum(dzl * tan_l, axis=-1)], axis=-1)
        slow_l = 1.0 / (cos_l * cl)
        cum_t = np.concatenate([zero, np.cumsum(dzl * slow_l, axis=-1)], axis=-1)
        z_turn = np.where(turns.any(axis=-1), zl[np.argmax(turns, axis=-1)], np.inf)

        def from_surface(zq: FloatArray) -> tuple[FloatArray, FloatArray]:
            k = np.clip(np.searchsorted(zl, zq, side="right") - 1, 0, n_l - 1)[..., None]
            frac = zq - zl[k[..., 0]]  # beyond the table's last boundary: its last layer goes on
            x = np.take_along_axis(cum_x, k, -1)[..., 0] + frac * np.take_along_axis(tan_l, k, -1)[..., 0]
            t = np.take_along_axis(cum_t, k, -1)[..., 0] + frac * np.take_along_axis(slow_l, k, -1)[..., 0]
            return x, t

        x0, t0 = from_surface(np.broadcast_to(z0, (m, nb)))

        def trace(zq: FloatArray) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
            x, t = from_surface(zq)
            return x - x0, t - t0, zq > z_turn

        o_rep = np.repeat(origin, nb, axis=0)
        zs = hit[..., 2]
        for _ in range(3):
            zq = np.where(np.isfinite(zs), zs, z0)
            x, _, _ = trace(zq)
            pts = np.concatenate([origin[:, None, :2] + x[..., None] * hu, zq[..., None]], axis=-1)
            chord = pts - origin[:, None, :]
            rc = np.linalg.norm(chord, axis=-1)
            u = chord / np.where(rc > 0, rc, 1.0)[..., None]
            r = raycast_many(view.seabed, o_rep, u.reshape(-1, 3), 1.5 * c.max_range_m,
                             view.seabed_grid).reshape(m, nb)
            zs = np.where(np.isfinite(zs), origin[:, None, 2] + r * u[..., 2], np.nan)
        zq = np.where(np.isfinite(zs), zs, z0)
        x, t, blocked = trace(zq)
        hit = np.concatenate([origin[:, None, :2] + x[..., None] * hu, zq[..., None]], axis=-1)
        lost = ~np.isfinite(zs) | blocked
        hit[lost] = np.nan
        r_chord = np.linalg.norm(hit - origin[:, None, :], axis=-1)
        t = np.where(lost, np.nan, t)
        sh = np.clip(p * np.interp(zq, zt, ct), 0.0, 1.0)
        d_hit = np.concatenate([sh[..., None] * hu, np.sqrt(1.0 - sh**2)[..., None]], axis=-1)
        return hit, r_chord, d_hit, t

    def sample_block(self, view: BlockView) -> SampleBatch[MultibeamSample]:
        """Every ping the travel time allows among the block's candidates, after dropouts."""
        t = self.due(view.t_end_ns)
        return self.measure(view, t, view.rows_at(t))

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[MultibeamSample]:
        c = self.config
        g = self.rng
        m = t_ns.shape[0]
        if m == 0:
            return SampleBatch.empty(view.vehicle, self.name, _mb, _N_COLUMNS)
        nb = c.n_beams
        eta = view.eta[rows]
        r_true_att = rotation_body_to_ned(eta[:, 3:6])
        att = eta[:, 3:6].copy()
        if c.stabilisation in ("roll", "roll_pitch"):
            att[:, 0] = 0.0
        if c.stabilisation == "roll_pitch":
            att[:, 1] = 0.0
        r_beam = rotation_body_to_ned(att)
        origin = eta[:, 0:3] + r_true_att @ self._lever
        dirs = np.matmul(self._beams_body[None, :, :], r_beam.transpose(0, 2, 1))  # [m, nb, 3]
        o_rep = np.repeat(origin, nb, axis=0)
        r_true = raycast_many(view.seabed, o_rep, dirs.reshape(-1, 3), c.max_range_m, view.seabed_grid).reshape(m, nb)
        hit = origin[:, None, :] + r_true[..., None] * dirs
        lat0, lon0 = view.origin_geodetic()
        z_max = float(np.nanmax(hit[..., 2])) if np.isfinite(hit[..., 2]).any() else float(origin[:, 2].max())
        z_max = max(z_max, float(origin[:, 2].max()) + c.max_range_m * 0.1) + 1.0
        zt, ct, st = slowness_table(view.water, z_max, lat0, lon0, c.sound_speed_m_s)
        c_tx = np.interp(origin[:, 2], zt, ct)
        z0 = origin[:, 2:3]
        bends = c.refraction == "snell" and float(ct.max() - ct.min()) > 1e-9
        if bends:
            hit, r_true, dirs_hit, t_path = self._refract(view, origin, dirs, hit, zt, ct)
            with np.errstate(invalid="ignore", divide="ignore"):
                chord = (hit - origin[:, None, :]) / r_true[..., None]
        else:
            # straight rays: the profile's mean slowness between the two depths, times the range
            z1 = np.where(np.isfinite(hit[..., 2]), hit[..., 2], 0.0)
            dzz = z1 - z0
            with np.errstate(invalid="ignore", divide="ignore"):
                slow = np.where(np.abs(dzz) > 1e-6, (np.interp(z1, zt, st) - np.interp(z0, zt, st)) / dzz,
                                1.0 / c_tx[:, None])
            t_path = r_true * slow
            chord = dirs_hit = dirs

        # which candidates ping: each waits for the previous ping's longest echo
        finite_any = np.isfinite(t_path).any(axis=1)
        listen = np.where(finite_any, np.nanmax(np.where(np.isfinite(t_path), t_path, -1.0), axis=1),
                          c.max_range_m / c_tx)
        wait_s = 2.0 * listen + c.processing_s
        keep = np.zeros(m, dtype=bool)
        rate = np.zeros(m)
        ready = self._ready_ns if self._ready_ns is not None else int(t_ns[0])
        period_s = 1.0 / c.rate_hz
        for k, tk in enumerate(t_ns.tolist()):
            if tk >= ready:
                keep[k] = True
                wk = float(wait_s[k])
                ready = tk + max(round(wk * 1e9), 1)
                rate[k] = 1.0 / max(period_s, wk)
        self._ready_ns = ready
        if c.dropout_prob > 0:
            keep &= g.random(m) >= c.dropout_prob
        if not keep.all():
            idx = np.nonzero(keep)[0]
            t_ns, rows, eta, origin, dirs, r_true, hit, c_tx, rate = (
                t_ns[idx], rows[idx], eta[idx], origin[idx], dirs[idx], r_true[idx], hit[idx], c_tx[idx], rate[idx])
            chord, dirs_hit, t_path, z0 = chord[idx], dirs_hit[idx], t_path[idx], z0[idx]
            r_true_att, r_beam = r_true_att[idx], r_beam[idx]
            m = t_ns.shape[0]
            if m == 0:
                return SampleBatch.empty(view.vehicle, self.name, _mb, _N_COLUMNS)

        # incidence on the seabed from the DEM's slope at each hit
        dzdn, dzde = self._slopes(view, hit[..., 0].ravel(), hit[..., 1].ravel())
        dzdn = np.where(np.isfinite(dzdn), dzdn, 0.0).reshape(m, nb)
        dzde = np.where(np.isfinite(dzde), dzde, 0.0).reshape(m, nb)
        nrm = np.stack([-dzdn, -dzde, np.ones_like(dzdn)], axis=-1)
        nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
        cos_inc = np.clip(np.abs(np.sum(nrm * dirs_hit, axis=-1)), 0.0, 1.0)
        incidence = np.degrees(np.arccos(cos_inc))

        # the measurement: the range from the transducer to the echo, noisy, along the chord to it turned
        # in the fan's plane by the pointing noise
        noise = g.standard_normal((2, m, nb))
        sig_r = c.range_std_m + c.range_std_frac * np.where(np.isfinite(r_true), r_true, 0.0)
        r_meas = r_true + sig_r * noise[0]
        theta = np.broadcast_to(self._theta_deg, (m, nb))
        delta = np.radians(c.angle_std_deg) * noise[1]
        theta_meas = theta + np.degrees(delta)
        fan_x = r_beam @ (self._mount @ np.array([1.0, 0.0, 0.0]))  # the fan plane's normal, [m, 3]
        side = np.cross(chord, fan_x[:, None, :])  # +theta direction within the fan plane
        with np.errstate(invalid="ignore", divide="ignore"):
            side /= np.linalg.norm(side, axis=-1, keepdims=True)
        dirs_meas = np.cos(delta)[..., None] * chord + np.sin(delta)[..., None] * side
        snd = origin[:, None, :] + r_meas[..., None] * dirs_meas
        edge_drop = g.random((m, nb)) < self._edge_p
        valid = (np.isfinite(r_true) & (r_true >= c.min_range_m) & (r_true <= c.max_range_m)
                 & (90.0 - incidence >= c.min_grazing_deg) & ~edge_drop)

        # two-way travel time: the path's, scaled by the range noise
        with np.errstate(invalid="ignore", divide="ignore"):
            twtt = 2.0 * t_path * r_meas / r_true

        psi = eta[:, 5:6]
        cp, sp = np.cos(psi), np.sin(psi)
        dn = snd[..., 0] - origin[:, 0:1]
        de = snd[..., 1] - origin[:, 1:2]
        x = dn * cp + de * sp
        y = -dn * sp + de * cp
        z = snd[..., 2] - z0
        lat, lon = view.geodetic(origin[:, 0], origin[:, 1])
        sl = np.sin(np.radians(lat))[:, None]
        w = np.sqrt(1.0 - _WGS84_E2 * sl**2)
        r_mer = _WGS84_A * (1.0 - _WGS84_E2) / w**3
        r_pv = _WGS84_A / w
        dlat = np.degrees(dn / r_mer)
        dlon = np.degrees(de / (r_pv * np.cos(np.radians(lat))[:, None]))
        fa = r_meas * math.radians(c.tx_beamwidth_deg)
        fx = r_meas * math.radians(c.rx_beamwidth_deg) / np.maximum(cos_inc, 0.1)
        th = np.radians(theta_meas)
        sa = math.radians(c.angle_std_deg)
        uv = np.sqrt((sig_r * np.cos(th)) ** 2 + (r_meas * sa * np.sin(th)) ** 2)
        uh = np.sqrt((sig_r * np.sin(th)) ** 2 + (r_meas * sa * np.cos(th)) ** 2)
        bad = ~valid
        per_beam = [r_meas, twtt, x, y, z, dlat, dlon, fa, fx, uv, uh]
        for a in per_beam:
            a[bad] = np.nan
        incidence = np.where(np.isfinite(r_true), incidence, np.nan)
        ang_rx = theta_meas - (np.degrees(eta[:, 3:4]) if c.stabilisation != "none" else 0.0)
        ay = np.where(valid, np.abs(y), np.inf)
        nad = np.argmin(ay, axis=1)
        alt = np.where(np.isfinite(ay[np.arange(m), nad]), z[np.arange(m), nad], np.nan)

        # the profile the ping used, for #SVP: the same depths every block (batches concatenate)
        svd = self._svp_depths
        svc = sound_speed_at(view.water, svd, lat0, lon0, c.sound_speed_m_s)
        if view.water is not None:
            svt, svs = (np.asarray(v, dtype=float) for v in view.water.at(svd))
        else:
            svt, svs = np.full(svd.shape, np.nan), np.full(svd.shape, np.nan)

        v_ned = np.einsum("mij,mj->mi", r_true_att, view.nu[rows, 0:3])
        sog = np.hypot(v_ned[:, 0], v_ned[:, 1])
        cog = np.mod(np.degrees(np.arctan2(v_ned[:, 1], v_ned[:, 0])), 360.0)
        rates = np.degrees(view.nu[rows, 3:6])
        pings = self._ping + 1 + np.arange(m)
        self._ping += m

        def rep(a: FloatArray) -> FloatArray:
            return np.broadcast_to(a, (m, a.shape[0]))

        cols: list[Any] = [
            t_ns, t_ns + view.utc0_ns, pings, lat, lon, origin[:, 2], np.mod(np.degrees(eta[:, 5]), 360.0),
            np.degrees(eta[:, 4]), np.degrees(eta[:, 3]), sog, cog, v_ned[:, 0], v_ned[:, 1], v_ned[:, 2],
            rates[:, 0], rates[:, 1], rates[:, 2], c_tx, rate, theta_meas, ang_rx, valid, *per_beam, incidence,
            rep(svd), rep(svc), rep(svt), rep(svs), alt,
        ]
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, _mb)
