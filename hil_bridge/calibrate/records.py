"""Slocum dive records (``.dbd``/``.ebd``, ``.sbd``/``.tbd``, ...) read with dbdreader into SI arrays.

dbdreader (Merckelbach, GPL-3.0-or-later, https://github.com/smerckel/dbdreader) decodes the binary
files; the sensor-list caches (``.cac``) that compressed headers refer to are looked up in
``cache_dir``. Conventions of the record (see ``../shared/data/real/README.md``): ``m_battpos`` in
inches, positive forward (nose down), as the simulator's ``battery_m`` once in metres;
``m_ballast_pumped`` in cc, positive more buoyant, as ``pump_cc``; ``m_pitch`` rad positive nose up,
as the model's theta; ``m_fin`` rad, positive turns the nose to starboard as ``rudder_rad`` (on
amadeus the fin and the heading rate correlate at +0.49); ``sci_water_pressure`` in bar,
``sci_water_cond`` in S/m, ``sci_water_temp`` deg C.

The in-situ density comes from the CTD by TEOS-10 (gsw): practical salinity from conductivity
(``SP_from_C``, mS/cm), Absolute Salinity and Conservative Temperature at the record's position,
``gsw.rho``. Measured vertical speed (:func:`measured_w`) is the slope of a least-squares line through
the CTD depth in a centred window (20 s), at each flight-computer time.

Every problem with an input is one line naming the file and what is missing (:class:`RecordError`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError

__all__ = [
    "CTD_SENSORS",
    "ENG_SENSORS",
    "DiveRecord",
    "RecordError",
    "measured_w",
    "parse_window",
    "read_records",
    "selection_mask",
]

FloatArray = npt.NDArray[np.float64]
INCH_M = 0.0254

ENG_SENSORS = ("m_depth", "m_pitch", "m_battpos", "m_ballast_pumped")
"""Flight-computer sensors a calibration cannot do without (m_fin, m_roll, m_heading are optional)."""
CTD_SENSORS = ("sci_water_pressure", "sci_water_temp", "sci_water_cond")
ENG_SUFFIXES = {".dbd", ".sbd", ".mbd", ".dcd", ".scd", ".mcd"}
SCI_SUFFIXES = {".ebd", ".tbd", ".nbd", ".ecd", ".tcd", ".ncd"}


class RecordError(ConfigError):
    """A dive record cannot be used (one line naming the file and what is wrong or missing)."""


@dataclass(frozen=True)
class DiveRecord:
    """One glider's record, on the flight computer's time base (``t_s``, unix seconds = m_present_time).

    Flight computer: ``depth_m`` (m_depth), ``pitch_rad`` (nose up +), ``roll_rad``, ``heading_rad``,
    ``battery_m`` (forward +), ``pump_cc`` (buoyant +), ``fin_rad``. CTD, on its own time base
    ``ctd_t_s``: ``ctd_depth_m`` (TEOS-10 from the pressure), ``ctd_temp_c``, ``ctd_sp`` (practical
    salinity), ``ctd_rho`` (in-situ density kg/m^3). ``lat_deg``/``lon_deg``: the record's median position.
    """

    source: str
    t_s: FloatArray
    depth_m: FloatArray
    pitch_rad: FloatArray
    roll_rad: FloatArray
    heading_rad: FloatArray
    battery_m: FloatArray
    pump_cc: FloatArray
    fin_rad: FloatArray
    ctd_t_s: FloatArray
    ctd_depth_m: FloatArray
    ctd_temp_c: FloatArray
    ctd_sp: FloatArray
    ctd_rho: FloatArray
    lat_deg: float
    lon_deg: float

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def ctd_depth_at(self, t_s: npt.ArrayLike) -> FloatArray:
        """CTD depth interpolated to the given times."""
        return np.interp(np.asarray(t_s, dtype=np.float64), self.ctd_t_s, self.ctd_depth_m).astype(np.float64)


def parse_window(text: str | None, t0: float, t1: float, what: str = "--window") -> tuple[float, float]:
    """``A:B`` as fractions of the record (``0:0.5``) or unix times (``1406221416:1406223600``) ->
    (start, end) unix seconds. Values <= 1 are fractions; both must be of one kind."""
    if text is None or text == "":
        return t0, t1
    parts = text.split(":")
    if len(parts) != 2:
        raise ConfigError(f"{what}: expected A:B (fractions such as 0:0.5 or unix times), got {text!r}")
    try:
        a, b = float(parts[0] or 0.0), float(parts[1] or 1.0)
    except ValueError:
        raise ConfigError(f"{what}: expected two numbers A:B, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or not a < b:
        raise ConfigError(f"{what}: expected A < B, got {text!r}")
    if 0.0 <= a <= 1.0 and 0.0 <= b <= 1.0:
        return t0 + a * (t1 - t0), t0 + b * (t1 - t0)
    if a <= 1.0 or b <= 1.0:
        raise ConfigError(f"{what}: mix of a fraction and a time in {text!r}")
    if b <= t0 or a >= t1:
        raise ConfigError(f"{what}: {text!r} lies outside the record ({t0:.0f}..{t1:.0f})")
    return max(a, t0), min(b, t1)


def _check_file(path: Path, cache_dir: str | None) -> Any:
    """Open one file with dbdreader, or one line saying why not."""
    import dbdreader

    if not path.exists():
        raise RecordError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise RecordError(f"{path}: the file is empty")
    try:
        return dbdreader.DBD(str(path), cacheDir=cache_dir)
    except dbdreader.DbdError as exc:
        data = getattr(exc, "data", None)
        missing = getattr(data, "missing_cache_files", None) if data is not None else None
        if missing or exc.value == dbdreader.DBD_ERROR_CACHE_NOT_FOUND:
            names = ", ".join(f"{m}.cac" for m in (missing or [])) or "its sensor-list cache"
            where = cache_dir or "the default cache folder"
            raise RecordError(f"{path}: sensor-list cache {names} not found in {where} (give --cache DIR)") from None
        if exc.value == getattr(dbdreader, "DBD_ERROR_CACHEDIR_NOT_FOUND", -1):
            raise RecordError(f"{path}: cache folder {cache_dir} not found (--cache DIR)") from None
        raise RecordError(f"{path}: not a readable Slocum record ({exc})") from None
    except (OSError, ValueError, UnicodeDecodeError, IndexError, KeyError, EOFError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RecordError(f"{path}: corrupt or not a Slocum record ({msg})") from None


def _get(dbd: Any, name: str, path: Path) -> tuple[FloatArray, FloatArray]:
    import dbdreader

    try:
        t, v = dbd.get(name)
    except dbdreader.DbdError:
        return np.zeros(0), np.zeros(0)
    except (ValueError, IndexError, OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{path}: corrupt data while reading {name} ({exc})") from None
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    ok = np.isfinite(t) & np.isfinite(v)
    return t[ok], v[ok]


def _latlon(v: FloatArray) -> float:
    """Median position in decimal degrees (Slocum's raw DDMM.MM form converted when seen)."""
    v = v[np.isfinite(v) & (np.abs(v) > 0.0) & (np.abs(v) < 18000.0)]
    if v.size == 0:
        return math.nan
    m = float(np.median(v))
    if abs(m) > 180.0:  # DDMM.MMMM
        d = math.trunc(m / 100.0)
        m = d + (m - 100.0 * d) / 60.0
    return m


def read_records(paths: Sequence[str | Path], cache_dir: str | Path | None = None) -> DiveRecord:
    """Read flight-computer and science files (any mix, one glider) into one :class:`DiveRecord`."""
    import gsw

    if not paths:
        raise RecordError("no record files given")
    cache = str(cache_dir) if cache_dir is not None else None
    if cache is not None and not Path(cache).is_dir():
        raise RecordError(f"{cache}: cache folder not found (--cache DIR)")
    eng: dict[str, list[tuple[FloatArray, FloatArray]]] = {}
    sci: dict[str, list[tuple[FloatArray, FloatArray]]] = {}
    eng_files: list[Path] = []
    sci_files: list[Path] = []
    opt = ("m_fin", "m_roll", "m_heading", "m_lat", "m_lon", "m_gps_lat", "m_gps_lon")
    for raw in sorted({str(p) for p in paths}):
        path = Path(raw)
        suffix = path.suffix.lower()
        if suffix not in ENG_SUFFIXES | SCI_SUFFIXES:
            raise RecordError(f"{path}: not a Slocum record name (.dbd/.ebd, .sbd/.tbd, ...)")
        dbd = _check_file(path, cache)
        try:
            names = set(dbd.parameterNames)
            if suffix in ENG_SUFFIXES:
                eng_files.append(path)
                for n in (*ENG_SENSORS, *opt):
                    if n in names:
                        eng.setdefault(n, []).append(_get(dbd, n, path))
            else:
                sci_files.append(path)
                for n in CTD_SENSORS:
                    if n in names:
                        sci.setdefault(n, []).append(_get(dbd, n, path))
        finally:
            dbd.close()
    first = str(eng_files[0] if eng_files else sci_files[0])
    if not eng_files:
        raise RecordError(f"{first}: no flight-computer file (.dbd/.sbd) among the records: no actuators")
    for n in ENG_SENSORS:
        if not eng.get(n) or sum(a[0].size for a in eng[n]) < 2:
            which = ", ".join(str(p) for p in eng_files)
            raise RecordError(f"{which}: no {n} samples (a calibration needs {', '.join(ENG_SENSORS)})")
    if not sci_files:
        raise RecordError(f"{first}: no science file (.ebd/.tbd) beside it: no CTD ({', '.join(CTD_SENSORS)})")
    for n in CTD_SENSORS:
        if not sci.get(n) or sum(a[0].size for a in sci[n]) < 2:
            which = ", ".join(str(p) for p in sci_files)
            raise RecordError(f"{which}: no {n} samples (the CTD gives the depth and the water's density)")

    def cat(d: dict[str, list[tuple[FloatArray, FloatArray]]], n: str) -> tuple[FloatArray, FloatArray]:
        t = np.concatenate([a[0] for a in d.get(n, [])]) if d.get(n) else np.zeros(0)
        v = np.concatenate([a[1] for a in d.get(n, [])]) if d.get(n) else np.zeros(0)
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.concatenate([[True], np.diff(t) > 0.0]) if t.size else np.zeros(0, dtype=bool)
        return t[keep], v[keep]

    t_s, depth = cat(eng, "m_depth")

    def on_t(n: str, default: float = 0.0) -> FloatArray:
        t, v = cat(eng, n)
        if t.size == 0:
            return np.full(t_s.shape, default)
        return np.asarray(np.interp(t_s, t, v), dtype=float)

    pitch = on_t("m_pitch")
    battery = on_t("m_battpos") * INCH_M
    pump = on_t("m_ballast_pumped")
    fin = on_t("m_fin")
    roll = on_t("m_roll")
    heading = on_t("m_heading")
    lat = _latlon(np.concatenate([cat(eng, "m_gps_lat")[1], cat(eng, "m_lat")[1]]))
    lon = _latlon(np.concatenate([cat(eng, "m_gps_lon")[1], cat(eng, "m_lon")[1]]))
    lat = 45.0 if not math.isfinite(lat) else lat
    lon = 0.0 if not math.isfinite(lon) else lon

    tp, p_bar = cat(sci, "sci_water_pressure")
    temp = np.interp(tp, *cat(sci, "sci_water_temp"))
    cond = np.interp(tp, *cat(sci, "sci_water_cond"))
    # the science computer writes zeros before its CTD has a sample; a real CTD in water reads > 1 S/m
    # (brackish water and above) and a pressure >= 0
    ok = (cond > 0.5) & (p_bar >= -0.05) & (temp > -3.0) & (temp < 40.0)
    if ok.sum() < 10:
        raise RecordError(f"{sci_files[0]}: fewer than 10 valid CTD samples (conductivity > 0.5 S/m)")
    tp, p_dbar, temp, cond = tp[ok], p_bar[ok] * 10.0, temp[ok], cond[ok]
    sp = np.asarray(gsw.SP_from_C(cond * 10.0, temp, p_dbar), dtype=float)
    sa = gsw.SA_from_SP(sp, p_dbar, lon, lat)
    ct = gsw.CT_from_t(sa, temp, p_dbar)
    rho = np.asarray(gsw.rho(sa, ct, p_dbar), dtype=float)
    ctd_depth = -np.asarray(gsw.z_from_p(p_dbar, lat), dtype=float)
    good = np.isfinite(rho) & np.isfinite(ctd_depth)
    src = ", ".join(str(p) for p in [*eng_files, *sci_files])
    return DiveRecord(
        source=src,
        t_s=t_s,
        depth_m=depth,
        pitch_rad=pitch,
        roll_rad=roll,
        heading_rad=heading,
        battery_m=battery,
        pump_cc=pump,
        fin_rad=fin,
        ctd_t_s=tp[good],
        ctd_depth_m=ctd_depth[good],
        ctd_temp_c=temp[good],
        ctd_sp=sp[good],
        ctd_rho=rho[good],
        lat_deg=lat,
        lon_deg=lon,
    )


def measured_w(rec: DiveRecord, half_window_s: float = 10.0) -> FloatArray:
    """Vertical speed (m/s, positive UP) at each flight-computer time: minus the slope of the
    least-squares line through the CTD depth samples within +-``half_window_s`` (NaN with fewer than 3)."""
    t = rec.ctd_t_s
    z = rec.ctd_depth_m
    lo = np.searchsorted(t, rec.t_s - half_window_s, side="left")
    hi = np.searchsorted(t, rec.t_s + half_window_s, side="right")
    # prefix sums of the centred times make every window's slope O(1)
    tc = t - t[0]
    c1 = np.concatenate([[0.0], np.cumsum(tc)])
    c2 = np.concatenate([[0.0], np.cumsum(tc * tc)])
    cz = np.concatenate([[0.0], np.cumsum(z)])
    ctz = np.concatenate([[0.0], np.cumsum(tc * z)])
    n = (hi - lo).astype(float)
    st = c1[hi] - c1[lo]
    stt = c2[hi] - c2[lo]
    sz = cz[hi] - cz[lo]
    stz = ctz[hi] - ctz[lo]
    den = n * stt - st * st
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (n * stz - st * sz) / den
    slope[(n < 3) | ~(den > 0.0)] = np.nan
    return np.asarray(-slope, dtype=float)


def selection_mask(
    rec: DiveRecord,
    *,
    min_depth_m: float = 3.0,
    min_pitch_deg: float = 10.0,
    min_pump_cc: float = 100.0,
    after_pump_s: float = 30.0,
    pump_moving_cc_s: float = 0.5,
) -> npt.NDArray[np.bool_]:
    """The samples a comparison uses (gliderflight's usual selection, Merckelbach et al. 2019): deeper
    than 3 m (CTD depth), |pitch| >= 10 deg, |pumped volume| >= 100 cc, and not within 30 s after the
    pump moved (moving: faster than ``pump_moving_cc_s`` between consecutive samples)."""
    depth = rec.ctd_depth_at(rec.t_s)
    ok = (depth > min_depth_m) & (np.abs(rec.pitch_rad) >= math.radians(min_pitch_deg))
    ok &= np.abs(rec.pump_cc) >= min_pump_cc
    dt = np.diff(rec.t_s)
    rate = np.abs(np.diff(rec.pump_cc)) / np.where(dt > 0.0, dt, np.inf)
    moving_t = rec.t_s[1:][rate > pump_moving_cc_s]
    if moving_t.size:
        idx = np.searchsorted(moving_t, rec.t_s, side="right") - 1
        last = np.where(idx >= 0, moving_t[np.maximum(idx, 0)], -np.inf)
        # the interval between the samples either side of a move counts as moving
        ok &= ~((rec.t_s - last) < after_pump_s)
    return np.asarray(ok, dtype=bool)
