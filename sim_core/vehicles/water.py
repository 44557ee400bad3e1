"""The water the glider's dynamics fly in: in-situ density and temperature against depth.

A :class:`WaterTable` is what the compiled kernels read (``wc`` in :mod:`sim_core.vehicles._kernels`):
rows of (depth m, in-situ density kg/m^3, temperature deg C) by ascending depth, linear between rows,
constant beyond the ends, looked up at the model's OWN depth at every derivative evaluation. It comes
from the project's TEOS-10 :class:`~sim_core.environment.seawater.WaterColumn`
(:meth:`WaterTable.from_water_column`) or from a measured cast (:meth:`WaterTable.from_cast`: a CTD's
depth, density and temperature, binned). Without one (:meth:`GliderBase.set_water` with ``None``) the
model uses the profile's constant ``environment.rho_kg_m3`` and is bit-for-bit the model without
a water column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim_core.errors import SimCoreError

__all__ = ["WaterTable"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class WaterTable:
    """In-situ density (kg/m^3) and temperature (deg C) against depth (m, positive down, ascending)."""

    depth_m: FloatArray
    rho_kg_m3: FloatArray
    temperature_c: FloatArray

    def __post_init__(self) -> None:
        for name in ("depth_m", "rho_kg_m3", "temperature_c"):
            object.__setattr__(self, name, np.ascontiguousarray(np.asarray(getattr(self, name), dtype=np.float64)))
        n = self.depth_m.shape[0]
        if self.depth_m.ndim != 1 or n < 1 or self.rho_kg_m3.shape != (n,) or self.temperature_c.shape != (n,):
            raise SimCoreError("WaterTable: depth, density and temperature must be 1-D columns of one length >= 1")
        if n > 1 and not np.all(np.diff(self.depth_m) > 0.0):
            raise SimCoreError("WaterTable: depths must be strictly ascending")
        if not (np.all(np.isfinite(self.rho_kg_m3)) and np.all((self.rho_kg_m3 > 900.0) & (self.rho_kg_m3 < 1100.0))):
            raise SimCoreError("WaterTable: densities must be finite and within 900..1100 kg/m^3")
        if not np.all(np.isfinite(self.temperature_c)):
            raise SimCoreError("WaterTable: temperatures must be finite")

    @classmethod
    def from_water_column(cls, column: object, max_depth_m: float | None = None, step_m: float = 1.0) -> WaterTable:
        """Sample a :class:`~sim_core.environment.seawater.WaterColumn` (TEOS-10 in-situ density) every
        ``step_m`` from the surface to ``max_depth_m`` (default: its deepest row, at least 10 m)."""
        depths = np.asarray(column.depth_m, dtype=np.float64)  # type: ignore[attr-defined]
        top = float(max_depth_m if max_depth_m is not None else max(10.0, float(depths[-1])))
        grid = np.arange(0.0, top + 0.5 * step_m, step_m)
        temp, _ = column.at(grid)  # type: ignore[attr-defined]
        rho = column.density(grid)  # type: ignore[attr-defined]
        return cls(grid, np.asarray(rho, dtype=float), np.asarray(temp, dtype=float))

    @classmethod
    def from_cast(
        cls, depth_m: npt.ArrayLike, rho_kg_m3: npt.ArrayLike, temperature_c: npt.ArrayLike, bin_m: float = 1.0
    ) -> WaterTable:
        """Median density and temperature per ``bin_m`` depth bin of a measured cast (any order, NaNs
        dropped); bins without a sample are left out (the table interpolates across them)."""
        z = np.asarray(depth_m, dtype=float)
        r = np.asarray(rho_kg_m3, dtype=float)
        t = np.asarray(temperature_c, dtype=float)
        ok = np.isfinite(z) & np.isfinite(r) & np.isfinite(t)
        z, r, t = z[ok], r[ok], t[ok]
        if z.size == 0:
            raise SimCoreError("WaterTable.from_cast: no finite (depth, density, temperature) sample")
        idx = np.floor(np.maximum(z, 0.0) / bin_m).astype(np.int64)
        rows = []
        for b in np.unique(idx):
            sel = idx == b
            rows.append(((b + 0.5) * bin_m, float(np.median(r[sel])), float(np.median(t[sel]))))
        a = np.array(rows)
        return cls(a[:, 0], a[:, 1], a[:, 2])

    def table(self) -> FloatArray:
        """The kernels' ``wc`` array [k, 3]."""
        return np.ascontiguousarray(np.column_stack([self.depth_m, self.rho_kg_m3, self.temperature_c]))

    def density_at(self, depth_m: npt.ArrayLike) -> FloatArray:
        """Density (kg/m^3) at the given depths, as the kernels interpolate it."""
        return np.interp(np.asarray(depth_m, dtype=np.float64), self.depth_m, self.rho_kg_m3).astype(np.float64)
