"""GNSS receiver: fixes only at the surface, after an acquisition delay from surfacing.

The antenna is out of the water while the vehicle is within ``max_depth_m`` of the surface. A
surfacing starts at the first state row at or above that depth; the receiver has a fix from
``acquisition_s`` after it until the vehicle dives again. While surfaced but still acquiring it
reports epochs without a fix (``fix_quality`` 0); below the surface it is silent (or, with
``report_submerged``, reports no-fix epochs too). UTC is the run's start time (an input, never the
wall clock) plus the simulation time.

Position error is white Gaussian per horizontal axis (``horizontal_std_m``, 1 sigma) plus a
constant bias; real receivers' errors are correlated over minutes, which matters little for a fix
that only resets dead reckoning.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.samples import GpsSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig, check_positive

__all__ = ["GpsConfig", "GpsFixes", "GpsSensor"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GpsConfig(SensorConfig):
    """A GNSS receiver on the vehicle's mast."""

    rate_hz: float = 1.0
    max_depth_m: float = 0.5
    acquisition_s: float = 30.0
    horizontal_std_m: float = 2.0
    horizontal_bias_n_m: float = 0.0
    horizontal_bias_e_m: float = 0.0
    vertical_std_m: float = 3.0
    speed_std_m_s: float = 0.05
    cog_min_speed_m_s: float = 0.2
    hdop: float = 1.0
    hdop_std: float = 0.1
    num_sats: int = 9
    fix_quality: int = 1
    report_submerged: bool = False

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        for k in ("max_depth_m", "acquisition_s", "horizontal_std_m", "vertical_std_m", "speed_std_m_s", "hdop_std"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)
        check_positive(source, "sensor.hdop", self.hdop)
        check_positive(source, "sensor.num_sats", self.num_sats)
        check_positive(source, "sensor.fix_quality", self.fix_quality)


@dataclass(frozen=True)
class GpsFixes:
    """The valid fixes of one block as arrays, for dead reckoning: instants and measured local NED."""

    t_ns: npt.NDArray[np.int64]
    north_m: FloatArray
    east_m: FloatArray


def _gps(  # noqa: PLR0917 (a SampleBatch factory takes one row's columns positionally)
    t: int, utc: int, lat: float, lon: float, alt: float, q: int, ns: int, hdop: float, sog: float, cog: float,
    var: float, sig: float,
) -> GpsSample:
    return GpsSample(
        t, utc, lat, lon, alt_msl_m=alt, fix_quality=q, num_sats=ns, hdop=hdop, sog_m_s=sog, cog_deg=cog,
        mag_var_deg=var, sigma_lat_m=sig, sigma_lon_m=sig,
    )


class GpsSensor(Sensor[GpsConfig, GpsSample]):
    """GPS fixes at the surface; :attr:`last_fixes` holds the block's valid fixes as arrays."""

    kind: ClassVar[str] = "gps"

    def __init__(self, name: str, config: GpsConfig, rng: np.random.Generator) -> None:
        super().__init__(name, config, rng)
        self._surfaced_since_ns: int | None = None
        empty = np.zeros(0)
        self._no_fixes = GpsFixes(np.zeros(0, dtype=np.int64), empty, empty)
        self.last_fixes = self._no_fixes
        self._acquisition_ns = round(config.acquisition_s * 1e9)

    def _surfacing_times(self, view: BlockView) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.int64]]:
        """Per row: antenna out of the water, and since when (the start of that surfacing)."""
        up = view.eta[:, 2] <= self.config.max_depth_m
        if not up.any():  # submerged all block (the usual case): nothing to track
            self._surfaced_since_ns = None
            return up, np.zeros(up.shape[0], dtype=np.int64)
        n = up.shape[0]
        if up.all():  # at the surface all block (a station-keeping or waiting glider): one surfacing
            if self._surfaced_since_ns is None:
                self._surfaced_since_ns = int(view.t_ns[0])
            return up, np.full(n, self._surfaced_since_ns, dtype=np.int64)
        starts = up.copy()
        starts[1:] &= ~up[:-1]
        idx = np.maximum.accumulate(np.where(starts, np.arange(n), 0))
        since = view.t_ns[idx].copy()
        if up[0] and self._surfaced_since_ns is not None:
            # the surfacing carried over from the previous block started earlier than row 0
            since[idx == 0] = self._surfaced_since_ns
        self._surfaced_since_ns = int(since[-1]) if up[-1] else None
        return up, since

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[GpsSample]:
        c = self.config
        up_rows, since_rows = self._surfacing_times(view)
        up = up_rows[rows]
        if not c.report_submerged:
            if not up.any():  # submerged all block: the receiver is silent (the usual case)
                self.last_fixes = self._no_fixes
                return SampleBatch.empty(view.vehicle, self.name, _gps, 12)
            if not up.all():
                t_ns, rows, up = t_ns[up], rows[up], up[up]
        m = t_ns.shape[0]
        if m == 0:
            self.last_fixes = self._no_fixes
            return SampleBatch.empty(view.vehicle, self.name, _gps, 12)
        # one draw for the six noise terms: the same stream as six draws of m in this order
        z = self.rng.standard_normal((6, m))
        decl = np.full(m, view.declination_deg)
        fix = up & (t_ns - since_rows[rows] >= self._acquisition_ns) if up.any() else up  # all false below
        if not fix.any():  # submerged or still acquiring: epochs without a fix, no geometry needed
            self.last_fixes = self._no_fixes
            nan, zero = np.full(m, np.nan), np.zeros(m, dtype=np.int64)
            cols = [t_ns, t_ns + view.utc0_ns, nan, nan, nan, zero, zero, nan, nan, nan, decl, nan]
            return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, _gps)
        eta, nu = view.eta[rows], view.nu[rows]
        n_meas = eta[:, 0] + c.horizontal_bias_n_m + c.horizontal_std_m * z[0]
        e_meas = eta[:, 1] + c.horizontal_bias_e_m + c.horizontal_std_m * z[1]
        v_ned = np.einsum("kij,kj->ki", view.rotation(rows), nu[:, 0:3])
        vn = v_ned[:, 0] + c.speed_std_m_s * z[2]
        ve = v_ned[:, 1] + c.speed_std_m_s * z[3]
        sog = np.hypot(vn, ve)
        cog = np.mod(np.degrees(np.arctan2(ve, vn)), 360.0)
        slow = sog < c.cog_min_speed_m_s
        if slow.any():  # no course over ground when too slow
            cog[slow] = np.nan
        alt = -eta[:, 2] + c.vertical_std_m * z[4]
        # np.round(x, 1) is exactly rint(x * 10) / 10 (numpy's own algorithm), without its wrapper
        hdop = np.rint(np.maximum(0.5, c.hdop + c.hdop_std * z[5]) * 10.0) / 10.0
        if fix.all():  # the usual case at the surface: no masking, only the fixes converted
            lat, lon = view.geodetic(n_meas, e_meas)
            q, ns = np.full(m, c.fix_quality), np.full(m, c.num_sats)
            sig = np.full(m, c.horizontal_std_m)
        else:
            lat, lon = np.full(m, np.nan), np.full(m, np.nan)
            lat[fix], lon[fix] = view.geodetic(n_meas[fix], e_meas[fix])
            alt, hdop, sog, cog = (np.where(fix, a, np.nan) for a in (alt, hdop, sog, cog))
            q, ns = np.where(fix, c.fix_quality, 0), np.where(fix, c.num_sats, 0)
            sig = np.where(fix, c.horizontal_std_m, np.nan)
        cols = [t_ns, t_ns + view.utc0_ns, lat, lon, alt, q, ns, hdop, sog, cog, decl, sig]
        self.last_fixes = GpsFixes(t_ns[fix], n_meas[fix], e_meas[fix])
        return SampleBatch(view.vehicle, self.name, t_ns, self.deliver(t_ns), cols, _gps)
