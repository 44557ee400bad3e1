"""Fit the glider model's physical parameters to a dive record (scipy least squares, bounded).

What is fitted, and why (the parameters a Slocum's flight is sensitive to and a record can tell apart):

6-DOF (:data:`SIX_DOF`):
* ``geometry.hull_volume_m3`` V_g: with the mass fixed at the profile's (only W - B matters to the
  flight; mass and volume cannot be told apart by a record, so the volume carries the mass offset),
  it sets the net buoyancy at each pumped volume, hence the glide speed: the largest effect on w.
* ``geometry.compressibility_per_pa``: the buoyancy change with depth (hull against seawater);
  with the in-situ density from the CTD the stratification is not folded into it.
* ``hull.cd0``: parasite drag, the speed for a given net buoyancy.
* ``hull.cl1``: hull lift slope, the attack angle and so the glide path for a given pitch.
* ``geometry.battery_zero_m``: the flight computer's battery zero against the trim point (a Slocum's
  zero is not its trim point: the record's pitch at zero battery is not zero).
* ``geometry.ballast_x0_m``: the ballast's lever arm, the pump-to-pitch gain.
* ``geometry.z_cg_m``: the CG below the CB, the pitch stiffness (pitch per battery travel).
* ``hull.cm1`` and ``wings.x_m``: the hydrodynamic pitch moments, which grow with the dynamic
  pressure (the pitch of a fast climb and a slow dive differ at the same battery and pump lever):
  the hull's (Graver form, not negative, see :func:`bounds`) and the wings' lift at their position
  (a Slocum's wings sit on the aft hull), which also gives the pitch damping.
* ``geometry.thermal_expansion_per_k``: the hull's volume change with the water temperature (a
  warm surface layer over cold water makes the hull lighter near the surface): with the in-situ
  density it is the part of the buoyancy change with depth that follows the thermocline, not the
  pressure. The reference temperature is the fit window's median CTD temperature and the profile's
  nominal density its mean in-situ density (set before the fit, so that V_g is the volume in the
  record's typical water and a model without a water table flies like the record's mean water).
Not fitted: inertia, added mass and damping (the record holds quasi-steady glides: they only shape
the few seconds after an inflection, which the comparison leaves out), induced drag (correlated with
cl1 over a record's narrow range of attack angles), lateral CG (roll is not compared).

Kinematic (:data:`KINEMATIC`): the pitch map (battery, pump, offset: linear least squares on the
compared samples) with its first-order lag (``kinematic.pitch_time_constant_s``: the lag whose
least-squares map fits best, a 1-D search; a real glider's pitch trails its battery by its rotational
dynamics, and on the amadeus record the lag took the held-out pitch RMS from 2.45 to about 2.0 deg),
then ``kinematic.cd0`` on w, with the
hull volume and compressibility of the 6-DOF fit (one hull; both fitted too when only the kinematic
model is calibrated). The lift slope is left as fitted to the 6-DOF glides: on the amadeus record its
formal uncertainty was a thousand times its value (the glide path hardly depends on it at these
pitches), so a record cannot tell it.

Bounds are physical (:func:`bounds`): a neutral point inside the pump's range, the pump inside the
hull, positive drag, lift and stiffness, a battery zero within the battery's travel, compressibility
0..3e-9 /Pa. A fit that ends on a bound is reported as bounded, by name.

Residuals are w (weight 1 cm/s) and pitch (weight 1.5 deg) on the compared samples; uncertainties
are the formal 1-sigma of the Jacobian at the optimum, inflated by sqrt(n / n_eff) for the
residuals' lag-1 autocorrelation (consecutive samples of one glide are not independent).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hil_bridge.calibrate.records import DiveRecord, measured_w, selection_mask
from hil_bridge.calibrate.replay import Replay, replay, water_table
from hil_bridge.errors import ConfigError
from sim_core.vehicles import VehicleProfile

__all__ = [
    "KINEMATIC",
    "SIX_DOF",
    "FitResult",
    "FittedParam",
    "bounds",
    "fit_kinematic_record",
    "fit_six_dof",
    "nominal_water",
]

FloatArray = npt.NDArray[np.float64]

SIX_DOF = (
    "geometry.hull_volume_m3",
    "geometry.compressibility_per_pa",
    "hull.cd0",
    "hull.cl1",
    "geometry.battery_zero_m",
    "geometry.ballast_x0_m",
    "geometry.z_cg_m",
    "hull.cm1",
    "geometry.thermal_expansion_per_k",
    "wings.x_m",
)
KINEMATIC = (
    "kinematic.pitch_per_battery_rad_m",
    "kinematic.pitch_per_pump_rad_cc",
    "kinematic.pitch_offset_rad",
    "kinematic.cd0",
)
# typical size of each parameter's effect: the optimiser works on (value - start) / scale
_SCALE = {
    "geometry.hull_volume_m3": 1e-4,
    "geometry.compressibility_per_pa": 1e-10,
    "hull.cd0": 0.1,
    "hull.cl1": 2.0,
    "geometry.battery_zero_m": 0.005,
    "geometry.ballast_x0_m": 0.1,
    "geometry.z_cg_m": 0.002,
    "hull.cm1": 0.5,
    "geometry.thermal_expansion_per_k": 2e-5,
    "wings.x_m": 0.1,
    "kinematic.cd0": 0.03,
    "kinematic.lift_slope": 1.0,
}
SIGMA_W = 0.01
SIGMA_PITCH = math.radians(1.5)


@dataclass(frozen=True)
class FittedParam:
    name: str
    value: float
    sigma: float
    start: float
    lower: float
    upper: float
    at_bound: bool


@dataclass
class FitResult:
    mode: str
    profile: VehicleProfile
    params: list[FittedParam]
    fit: Replay
    n_evaluations: int
    notes: list[str] = field(default_factory=list)


def _get(profile: VehicleProfile, name: str) -> float:
    sec, _, key = name.partition(".")
    if name == "geometry.hull_volume_m3":
        return profile.displaced_volume_m3
    return float(getattr(getattr(profile, sec), key))


def bounds(profile: VehicleProfile, rec: DiveRecord, name: str) -> tuple[float, float]:
    """Physical limits of a fitted parameter for this profile and record (see the module docstring)."""
    m = profile.mass
    mass = m.hull_kg + m.battery_kg + m.ballast_water_kg
    a = profile.actuators
    g = profile.geometry
    if name == "geometry.hull_volume_m3":
        # neutral somewhere inside the pump's range, in the lightest and densest water seen
        span = max(abs(a.pump_min_cc), abs(a.pump_max_cc), float(np.max(np.abs(rec.pump_cc)))) * 1e-6
        return mass / float(np.max(rec.ctd_rho)) - span, mass / float(np.min(rec.ctd_rho)) + span
    if name == "geometry.compressibility_per_pa":
        return 0.0, 3e-9
    if name == "geometry.thermal_expansion_per_k":
        # the whole displaced volume: aluminium 7e-5 /K, composite and plastic fairings about 2e-4 /K;
        # a vehicle cannot expand more than if it were all plastic, nor shrink when warmed
        return 0.0, 2e-4
    if name in ("hull.cd0", "kinematic.cd0"):
        return 1e-3, 5.0
    if name == "hull.cl1":
        return 0.0, 40.0
    if name == "hull.cm1":
        # at most a lifting surface of the wings' area at the tail, at the thin-aerofoil lift slope 2 pi,
        # on the hull's pi b^2 and length L: 2 pi S (L/2) / (pi b^2 L), +20 %; about 10.6 for a Slocum.
        # Not negative: the Graver form C_M = cm1 sin(a) cos(a) is the same for the flow from ahead and
        # from astern, so a stabilising (negative) value would stabilise flying tail first too, which a
        # glider with its fins aft cannot do (a fit that tried gave a spurious backward climb); the
        # direction-aware stabilising moment is the wings' (wings.x_m)
        g = profile.geometry
        w = profile.wings
        lim = 1.2 * 2.0 * math.pi * w.area_m2 * g.half_length_m / (math.pi * g.radius_m**2 * 2.0 * g.half_length_m)
        return 0.0, max(lim, 1.0)
    if name == "wings.x_m":
        return -profile.geometry.half_length_m, profile.geometry.half_length_m  # the wings are on the hull
    if name == "kinematic.lift_slope":
        return 0.5, 30.0
    if name == "geometry.battery_zero_m":
        travel = max(a.battery_max_m - a.battery_min_m, float(np.ptp(rec.battery_m)))
        return -travel, travel
    if name == "geometry.ballast_x0_m":
        return -g.half_length_m, g.half_length_m  # the pump is inside the hull
    if name == "geometry.z_cg_m":
        return 2e-4, 0.5 * g.radius_m
    return -math.inf, math.inf


def _n_eff_factor(r: FloatArray) -> float:
    """sqrt(n / n_eff) for lag-1 autocorrelated residuals (n_eff = n (1 - rho) / (1 + rho))."""
    if r.size < 3:
        return 1.0
    rc = r - r.mean()
    den = float(rc @ rc)
    rho = float(rc[1:] @ rc[:-1]) / den if den > 0.0 else 0.0
    rho = min(max(rho, 0.0), 0.95)
    return math.sqrt((1.0 + rho) / (1.0 - rho))


MIN_SAMPLES = 30


def _enough(rec: DiveRecord, window: tuple[float, float], wm: FloatArray, mask: npt.NDArray[np.bool_]) -> None:
    n = int((mask & np.isfinite(wm) & (rec.t_s >= window[0]) & (rec.t_s <= window[1])).sum())
    if n < MIN_SAMPLES:
        raise ConfigError(
            f"{rec.source}: the fit window {window[0]:.0f}..{window[1]:.0f} holds {n} comparable samples "
            f"(deeper than 3 m, gliding, pump settled), a fit needs {MIN_SAMPLES}: widen --fit-window"
        )


def _least_squares(
    profile: VehicleProfile,
    rec: DiveRecord,
    names: tuple[str, ...],
    residuals: Callable[[VehicleProfile], FloatArray],
    start: dict[str, float] | None = None,
) -> tuple[VehicleProfile, list[FittedParam], int, list[str]]:
    from scipy.optimize import least_squares

    x0 = np.array([(start or {}).get(n, _get(profile, n)) for n in names])
    sc = np.array([_SCALE[n] for n in names])
    lo = np.array([bounds(profile, rec, n)[0] for n in names])
    hi = np.array([bounds(profile, rec, n)[1] for n in names])
    notes = []
    for i, n in enumerate(names):
        if not lo[i] <= x0[i] <= hi[i]:
            notes.append(f"{n}: start {x0[i]:.6g} outside the physical range {lo[i]:.6g}..{hi[i]:.6g}, clipped")
            x0[i] = min(max(x0[i], lo[i] + 1e-3 * (hi[i] - lo[i])), hi[i] - 1e-3 * (hi[i] - lo[i]))
    count = [0]

    def prof(z: FloatArray) -> VehicleProfile:
        return profile.with_params({n: float(v) for n, v in zip(names, x0 + z * sc, strict=True)})

    def fun(z: FloatArray) -> FloatArray:
        count[0] += 1
        return residuals(prof(z))

    sol = least_squares(
        fun, np.zeros(len(names)), bounds=((lo - x0) / sc, (hi - x0) / sc), diff_step=1e-3, x_scale=1.0,
        xtol=1e-6, ftol=1e-6, max_nfev=60 * len(names),
    )
    r = sol.fun
    dof = max(1, r.size - len(names))
    s2 = float(r @ r) / dof
    J = sol.jac
    try:
        cov = np.linalg.inv(J.T @ J) * s2
        sig = np.sqrt(np.maximum(np.diag(cov), 0.0)) * sc * _n_eff_factor(r)
    except np.linalg.LinAlgError:
        sig = np.full(len(names), math.nan)
    out = []
    val = x0 + sol.x * sc
    for i, n in enumerate(names):
        tol = 1e-4 * (hi[i] - lo[i]) if math.isfinite(hi[i] - lo[i]) else 0.0
        at = bool(val[i] <= lo[i] + tol or val[i] >= hi[i] - tol or sol.active_mask[i] != 0)
        if at:
            notes.append(
                f"{n}: bounded at {val[i]:.6g} (physical range {lo[i]:.6g}..{hi[i]:.6g}): the data pushes past it"
            )
        out.append(FittedParam(n, float(val[i]), float(sig[i]), float(x0[i]), float(lo[i]), float(hi[i]), at))
    return prof(sol.x), out, count[0], notes


def _initial_pitch(profile: VehicleProfile, rec: DiveRecord, sel: npt.NDArray[np.bool_]) -> dict[str, float]:
    """Pitch-lever start from the static moment balance tan(theta) = -x_cg / z_cg on the compared
    samples (x_cg linear in battery and pump, see sim_core.vehicles._kernels.mass_props)."""
    m = profile.mass
    g = profile.geometry
    mass = m.hull_kg + m.battery_kg + m.ballast_water_kg
    A = np.column_stack([rec.battery_m[sel], rec.pump_cc[sel], np.ones(int(sel.sum()))])
    a, b, c = np.linalg.lstsq(A, np.tan(rec.pitch_rad[sel]), rcond=None)[0]
    if not a < 0.0:
        return {}
    z_cg = -m.battery_kg / (mass * a)
    area = math.pi * g.ballast_radius_m**2
    rho = profile.environment.rho_kg_m3
    x_w0 = (b * mass * z_cg / 1e-6 + g.ballast_centroid_factor * m.ballast_water_kg / area) / rho
    return {"geometry.z_cg_m": z_cg, "geometry.battery_zero_m": c / a, "geometry.ballast_x0_m": x_w0}


def nominal_water(profile: VehicleProfile, rec: DiveRecord, window: tuple[float, float]) -> VehicleProfile:
    """The profile with the window's mean in-situ density as its nominal density and the median CTD
    temperature as the hull's reference temperature (rounded to 0.01)."""
    sel = (rec.ctd_t_s >= window[0]) & (rec.ctd_t_s <= window[1]) & (rec.ctd_depth_m > 1.0)
    if sel.sum() < 10:
        sel = rec.ctd_depth_m > 1.0
    return profile.with_params(
        {
            "environment.rho_kg_m3": round(float(np.mean(rec.ctd_rho[sel])), 2),
            "geometry.reference_temperature_c": round(float(np.median(rec.ctd_temp_c[sel])), 2),
        }
    )


def fit_six_dof(profile: VehicleProfile, rec: DiveRecord, window: tuple[float, float]) -> FitResult:
    """Fit :data:`SIX_DOF` on ``window`` of ``rec`` (pitch levers first, then everything together)."""
    wm = measured_w(rec)
    mask = selection_mask(rec)
    _enough(rec, window, wm, mask)
    water = water_table(rec, *window)
    profile = nominal_water(profile, rec, window)
    rho = profile.environment.rho_kg_m3
    m = profile.mass
    start = {"geometry.hull_volume_m3": (m.hull_kg + m.battery_kg + m.ballast_water_kg) / rho}
    win = (rec.t_s >= window[0]) & (rec.t_s <= window[1])
    start.update(_initial_pitch(profile, rec, mask & win & np.isfinite(wm)))

    def res(p: VehicleProfile, pitch_only: bool = False) -> FloatArray:
        rp = replay(p, rec, "6dof", window, water=water, w_meas=wm, mask=mask)
        k = rp.mask
        rpitch = (rp.model_pitch_rad[k] - rp.pitch_rad[k]) / SIGMA_PITCH
        if pitch_only:
            return rpitch
        return np.concatenate([(rp.model_w_m_s[k] - rp.w_m_s[k]) / SIGMA_W, rpitch])

    levers = ("geometry.battery_zero_m", "geometry.ballast_x0_m", "geometry.z_cg_m")
    base = profile.with_params({"geometry.hull_volume_m3": start["geometry.hull_volume_m3"]})
    p1, _, n1, notes1 = _least_squares(base, rec, levers, lambda p: res(p, True), start)
    p2, params, n2, notes2 = _least_squares(p1, rec, SIX_DOF, res)
    fit = replay(p2, rec, "6dof", window, water=water, w_meas=wm, mask=mask)
    return FitResult("6dof", p2, params, fit, n1 + n2, [n for n in notes1 if "bounded" not in n] + notes2)


def fit_kinematic_record(
    profile: VehicleProfile, rec: DiveRecord, window: tuple[float, float], *, with_hull: bool = False
) -> FitResult:
    """Fit :data:`KINEMATIC` on ``window`` (the hull volume and compressibility too if ``with_hull``)."""
    wm = measured_w(rec)
    mask = selection_mask(rec)
    _enough(rec, window, wm, mask)
    water = water_table(rec, *window)
    if with_hull:
        profile = nominal_water(profile, rec, window)
    win = (rec.t_s >= window[0]) & (rec.t_s <= window[1])
    sel = mask & win & np.isfinite(wm)
    tau, tau_sigma, tau_bounded = _pitch_lag(rec, sel)
    A = _lagged_design(rec, tau)[sel]
    coef, *_ = np.linalg.lstsq(A, rec.pitch_rad[sel], rcond=None)
    resid = rec.pitch_rad[sel] - A @ coef
    cov = np.linalg.inv(A.T @ A) * float(resid @ resid) / max(1, sel.sum() - 4)
    psig = np.sqrt(np.diag(cov)) * _n_eff_factor(resid)
    pitch_params = [
        FittedParam(n, float(v), float(s), _get(profile, n), -math.inf, math.inf, False)
        for n, v, s in zip(KINEMATIC[:3], coef, psig, strict=True)
    ]
    pitch_params.append(FittedParam(PITCH_LAG, tau, tau_sigma, _get(profile, PITCH_LAG), 0.0, _TAU_MAX_S, tau_bounded))
    p = profile.with_params({PITCH_LAG: tau, **{n: float(v) for n, v in zip(KINEMATIC[:3], coef, strict=True)}})
    names: tuple[str, ...] = KINEMATIC[3:]
    start: dict[str, float] = {}
    if with_hull:
        names = ("geometry.hull_volume_m3", "geometry.compressibility_per_pa", *names)
        m = profile.mass
        start["geometry.hull_volume_m3"] = (m.hull_kg + m.battery_kg + m.ballast_water_kg) / p.environment.rho_kg_m3

    def res(q: VehicleProfile) -> FloatArray:
        rp = replay(q, rec, "kinematic", window, water=water, w_meas=wm, mask=mask)
        k = rp.mask
        return (rp.model_w_m_s[k] - rp.w_m_s[k]) / SIGMA_W

    p2, params, n, notes = _least_squares(p, rec, names, res, start)
    if tau_bounded:
        notes = [f"kinematic: {PITCH_LAG}: bounded at {tau:g} s (range 0..{_TAU_MAX_S:g}): the data pushes past it",
                 *notes]
    fit = replay(p2, rec, "kinematic", window, water=water, w_meas=wm, mask=mask)
    return FitResult("kinematic", p2, pitch_params + params, fit, n, notes)


PITCH_LAG = "kinematic.pitch_time_constant_s"
_TAU_MAX_S = 60.0
_TAU_GRID_S = tuple(float(t) for t in range(0, 61))


def _lagged_design(rec: DiveRecord, tau_s: float) -> FloatArray:
    """Columns (battery, pump, 1) of the whole record, the actuators passed through the kinematic
    model's first-order pitch lag (the map is linear: lagging its inputs lags its output). Run over
    the record's own sample times from its first sample; the model's resets from the measured pitch
    at each dive and climb start differ from this only within the first few time constants after an
    inflection, which the selection leaves out (30 s after the pump moved)."""
    cols = np.column_stack([rec.battery_m, rec.pump_cc, np.ones(rec.t_s.size)])
    if tau_s <= 0.0:
        return cols
    out = cols.copy()
    a = 1.0 - np.exp(-np.diff(rec.t_s, prepend=rec.t_s[0]) / tau_s)
    for i in range(1, out.shape[0]):
        out[i] = out[i - 1] + a[i] * (cols[i] - out[i - 1])
    return out


def _pitch_lag(rec: DiveRecord, sel: npt.NDArray[np.bool_]) -> tuple[float, float, bool]:
    """The pitch lag (s) whose linear map fits the selected samples best: a 1 s grid over 0..60 s,
    refined by a parabola through the best point and its neighbours; 1-sigma from the parabola's
    curvature (sum of squares rises by s^2 at one sigma; s^2 inflated for autocorrelation). Returns
    (tau, sigma, at_bound)."""
    y = rec.pitch_rad[sel]

    def ssr(tau: float) -> tuple[float, FloatArray]:
        A = _lagged_design(rec, tau)[sel]
        c, *_ = np.linalg.lstsq(A, y, rcond=None)
        r = y - A @ c
        return float(r @ r), r

    vals = [ssr(t)[0] for t in _TAU_GRID_S]
    k = int(np.argmin(vals))
    if k in (0, len(vals) - 1):
        return _TAU_GRID_S[k], math.nan, k == len(vals) - 1
    y0, y1, y2 = vals[k - 1], vals[k], vals[k + 1]
    h = _TAU_GRID_S[k + 1] - _TAU_GRID_S[k]
    curv = (y0 - 2.0 * y1 + y2) / (h * h)
    tau = _TAU_GRID_S[k] + (0.5 * h * (y0 - y2) / (y0 - 2.0 * y1 + y2) if curv > 0.0 else 0.0)
    smin, r = ssr(tau)
    s2 = smin / max(1, y.size - 4) * _n_eff_factor(r) ** 2
    sigma = math.sqrt(2.0 * s2 / curv) if curv > 0.0 else math.nan
    return float(tau), float(sigma), False
