"""Seawater properties (TEOS-10 through ``gsw``) and a simple temperature/salinity water column.

Conventions: depth positive down (m); ``gsw`` wants height ``z`` negative below the sea surface, so
``pressure_dbar(depth)`` calls ``gsw.p_from_z(-depth, lat)``. Pressure is sea pressure in dbar
(absolute minus 10.1325 dbar), as CTDs report it. Temperature is in-situ ITS-90 deg C, salinity is
practical salinity (PSS-78) as a CTD reports it; Absolute Salinity and Conservative Temperature are
derived inside (they need longitude and latitude).

Known values (used by the tests): ``C_from_SP(35, 15, 0)`` = 42.914 mS/cm (the PSS-78 definition),
``p_from_z(-1000, 45)`` = 1010.64 dbar.

:class:`WaterColumn` holds temperature and salinity against depth (linear between rows, constant
beyond the ends) and precomputes nothing: every method is a vectorised gsw ufunc call, about 2-10 us
per call whatever the array length, so sensor models should pass whole blocks.

Profile CSV (``WaterColumn.read_csv``): optional ``#`` comment lines, then a header line
``depth_m,temperature_c,salinity_psu``, then rows by strictly ascending depth.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import gsw
import numpy as np
import numpy.typing as npt

from sim_core.errors import ProfileError

__all__ = ["WaterColumn", "depth_from_pressure", "pressure_dbar"]

FloatArray = npt.NDArray[np.float64]


def pressure_dbar(depth_m: npt.ArrayLike, lat_deg: float) -> FloatArray:
    """Sea pressure (dbar) at a depth (m, positive down) and latitude (deg), TEOS-10."""
    return np.asarray(gsw.p_from_z(-np.asarray(depth_m, dtype=float), lat_deg), dtype=float)


def depth_from_pressure(p_dbar: npt.ArrayLike, lat_deg: float) -> FloatArray:
    """Depth (m, positive down) from sea pressure (dbar) and latitude (deg), TEOS-10."""
    return -np.asarray(gsw.z_from_p(np.asarray(p_dbar, dtype=float), lat_deg), dtype=float)


@dataclass(frozen=True)
class WaterColumn:
    """Temperature (deg C) and practical salinity against depth (m), at a place (lat, lon deg).

    One row means a uniform column. ``source`` names where the rows came from, for error messages.
    """

    depth_m: FloatArray
    temperature_c: FloatArray
    salinity_psu: FloatArray
    lat_deg: float = 47.5
    lon_deg: float = -53.0
    source: str = "<water column>"

    def __post_init__(self) -> None:
        for name in ("depth_m", "temperature_c", "salinity_psu"):
            object.__setattr__(self, name, np.ascontiguousarray(np.asarray(getattr(self, name), dtype=float)))
        n = self.depth_m.shape[0]
        if self.depth_m.ndim != 1 or n < 1 or self.temperature_c.shape != (n,) or self.salinity_psu.shape != (n,):
            raise ProfileError(self.source, "rows", "depth, temperature and salinity columns of one length >= 1")
        if n > 1 and not np.all(np.diff(self.depth_m) > 0):
            raise ProfileError(self.source, "depth_m", "strictly ascending depths")
        t = self.temperature_c
        if not (np.all(np.isfinite(t)) and np.all((t > -3) & (t < 40))):
            raise ProfileError(self.source, "temperature_c", "finite values in -3..40 deg C")
        if not np.all((self.salinity_psu >= 0) & (self.salinity_psu < 42)):
            raise ProfileError(self.source, "salinity_psu", "values in 0..42")

    @classmethod
    def constant(cls, temperature_c: float = 4.0, salinity_psu: float = 32.0, lat_deg: float = 47.5,
                 lon_deg: float = -53.0) -> WaterColumn:
        """A uniform column (the defaults are typical of Conception Bay in spring)."""
        return cls(np.zeros(1), np.array([temperature_c]), np.array([salinity_psu]), lat_deg, lon_deg, "<constant>")

    @classmethod
    def read_csv(cls, source: str | Path, *, text: str | None = None, lat_deg: float = 47.5,
                 lon_deg: float = -53.0) -> WaterColumn:
        """Read a profile CSV from ``source`` (a path), or from ``text`` with ``source`` naming it."""
        name = str(source)
        if text is None:
            try:
                text = Path(source).read_text()
            except OSError as exc:
                raise ProfileError(name, "file", "a readable file", exc.strerror) from exc
        text = text.removeprefix("\ufeff")  # spreadsheet exports often start with a byte-order mark
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        if not lines or [h.strip() for h in lines[0].split(",")] != ["depth_m", "temperature_c", "salinity_psu"]:
            raise ProfileError(name, "header", "'depth_m,temperature_c,salinity_psu'", lines[0] if lines else "")
        try:
            rows = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
        except ValueError as exc:
            raise ProfileError(name, "rows", "three numbers per row", str(exc).splitlines()[0]) from exc
        if rows.shape[0] < 1 or rows.shape[1] != 3:
            raise ProfileError(name, "rows", "at least one row of three numbers", rows.shape)
        return cls(rows[:, 0], rows[:, 1], rows[:, 2], lat_deg, lon_deg, name)

    def at(self, depth_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(temperature deg C, practical salinity) at depths, linear between rows."""
        d = np.asarray(depth_m, dtype=float)
        return (np.interp(d, self.depth_m, self.temperature_c), np.interp(d, self.depth_m, self.salinity_psu))

    def _sa_ct_p(self, depth_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        t, sp = self.at(depth_m)
        p = pressure_dbar(depth_m, self.lat_deg)
        sa = gsw.SA_from_SP(sp, p, self.lon_deg, self.lat_deg)
        return sa, gsw.CT_from_t(sa, t, p), p

    def pressure_dbar(self, depth_m: npt.ArrayLike) -> FloatArray:
        """Sea pressure (dbar) at depths at this column's latitude."""
        return pressure_dbar(depth_m, self.lat_deg)

    def density(self, depth_m: npt.ArrayLike) -> FloatArray:
        """In-situ density (kg/m^3) at depths."""
        sa, ct, p = self._sa_ct_p(depth_m)
        return np.asarray(gsw.rho(sa, ct, p), dtype=float)

    def sound_speed(self, depth_m: npt.ArrayLike) -> FloatArray:
        """Speed of sound (m/s) at depths."""
        sa, ct, p = self._sa_ct_p(depth_m)
        return np.asarray(gsw.sound_speed(sa, ct, p), dtype=float)

    def conductivity(self, depth_m: npt.ArrayLike) -> FloatArray:
        """Electrical conductivity (mS/cm) a CTD would measure at depths (PSS-78 inverse)."""
        t, sp = self.at(depth_m)
        return np.asarray(gsw.C_from_SP(sp, t, pressure_dbar(depth_m, self.lat_deg)), dtype=float)
