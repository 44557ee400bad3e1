"""USBL: fixes of the gliders from a transceiver under the surface vessel.

At each ping the transceiver (at ``draft_m`` below the vessel) measures every target whose
acoustic path exists: within ``max_range_m``, the target below ``min_target_depth_m`` (a
transponder in air does not answer) and the straight path above the seabed (checked at
``path_points`` points; refraction is ignored). The fix error is Gaussian on each of north, east
and down with 1-sigma ``sigma_m = sigma_base_m + sigma_range_fraction * slant_range`` (the
``accuracy_m`` the sample reports), zero mean; slant range, bearing, elevation and the target's
lat/lon all follow from the one noisy relative position, so they agree with each other as a real
USBL's outputs do. A fix is delivered after the two-way travel time plus ``latency_s``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.samples import UsblSample
from sim_core.sensors.base import BlockView, Rows, Sensor, Times
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig, check_positive
from sim_core.sensors.raycast import segment_clear

__all__ = ["UsblConfig", "UsblSensor"]


@dataclass(frozen=True, slots=True)
class UsblConfig(SensorConfig):
    """A USBL transceiver on the vessel."""

    rate_hz: float = 0.1
    max_range_m: float = 4000.0
    min_target_depth_m: float = 0.5
    draft_m: float = 2.0
    sigma_base_m: float = 0.1
    sigma_range_fraction: float = 0.005
    sound_speed_m_s: float = 1500.0
    path_points: int = 16
    report_lost: bool = False

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        check_positive(source, "sensor.max_range_m", self.max_range_m)
        check_positive(source, "sensor.sound_speed_m_s", self.sound_speed_m_s)
        check_positive(source, "sensor.path_points", self.path_points)
        for k in ("sigma_base_m", "sigma_range_fraction", "draft_m", "min_target_depth_m"):
            check_positive(source, f"sensor.{k}", getattr(self, k), allow_zero=True)


def _usbl(  # noqa: PLR0917 (a SampleBatch factory takes one row's columns positionally)
    t: int, utc: int, tid: int, valid: bool, slant: float, bearing: float, elev: float,
    rn: float, re: float, rd: float, x: float, y: float, z: float, lat: float, lon: float, depth: float,
    acc: float, vlat: float, vlon: float, vhdg: float, prop: float,
) -> UsblSample:
    return UsblSample(
        t, utc, tid, valid, slant, bearing, elev, (rn, re, rd), (x, y, z), lat, lon, depth, acc,
        vessel_lat_deg=vlat, vessel_lon_deg=vlon, vessel_heading_deg=vhdg, propagation_time_s=prop,
    )


class UsblSensor(Sensor[UsblConfig, UsblSample]):
    """USBL on the vehicle it is attached to (the vessel); ``targets`` maps vehicle name to transponder id."""

    kind: ClassVar[str] = "usbl"

    def __init__(
        self, name: str, config: UsblConfig, rng: np.random.Generator, targets: Mapping[str, int] | None = None
    ) -> None:
        super().__init__(name, config, rng)
        self.targets = dict(targets or {})

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[UsblSample]:
        c, g = self.config, self.rng
        parts: list[list[npt.NDArray[np.float64] | npt.NDArray[np.int64] | npt.NDArray[np.bool_]]] = []
        vessel = view.eta[rows]
        xdcr = vessel[:, 0:3].copy()
        xdcr[:, 2] += c.draft_m
        for target, tid in sorted(self.targets.items(), key=lambda kv: kv[1]):
            other = view.others.get(target)
            if other is None or t_ns.shape[0] == 0:
                continue
            pos = other.eta[other.rows_at(t_ns), 0:3]
            rel = pos - xdcr
            slant_true = np.linalg.norm(rel, axis=1)
            ok = (slant_true <= c.max_range_m) & (pos[:, 2] >= c.min_target_depth_m)
            ok &= segment_clear(view.seabed, xdcr, pos, c.path_points, grid=view.seabed_grid)
            m = t_ns.shape[0]
            sigma = c.sigma_base_m + c.sigma_range_fraction * slant_true
            meas = rel + sigma[:, None] * g.standard_normal((m, 3))
            keep = np.ones(m, dtype=bool) if c.report_lost else ok
            t, meas, sigma, ok_k, xd, ves = t_ns[keep], meas[keep], sigma[keep], ok[keep], xdcr[keep], vessel[keep]
            k = t.shape[0]
            slant = np.linalg.norm(meas, axis=1)
            bearing = np.mod(np.degrees(np.arctan2(meas[:, 1], meas[:, 0])), 360.0)
            elev = np.degrees(np.arctan2(meas[:, 2], np.hypot(meas[:, 0], meas[:, 1])))
            psi = ves[:, 5]
            x = meas[:, 0] * np.cos(psi) + meas[:, 1] * np.sin(psi)
            y = -meas[:, 0] * np.sin(psi) + meas[:, 1] * np.cos(psi)
            lat2, lon2 = view.geodetic(np.concatenate([xd[:, 0] + meas[:, 0], ves[:, 0]]),
                                       np.concatenate([xd[:, 1] + meas[:, 1], ves[:, 1]]))
            lat, lon, vlat, vlon = lat2[:k], lon2[:k], lat2[k:], lon2[k:]
            prop = slant / c.sound_speed_m_s
            nan = np.full(k, np.nan)

            def good(a: npt.NDArray[np.float64], ok_k: npt.NDArray[np.bool_] = ok_k, nan: npt.NDArray[np.float64] = nan
                     ) -> npt.NDArray[np.float64]:
                return np.where(ok_k, a, nan)

            parts.append([
                t, t + view.utc0_ns, np.full(k, tid), ok_k, good(slant), good(bearing), good(elev),
                good(meas[:, 0]), good(meas[:, 1]), good(meas[:, 2]), good(x), good(y), good(meas[:, 2]),
                good(lat), good(lon), good(xd[:, 2] + meas[:, 2]), sigma, vlat, vlon,
                np.mod(np.degrees(psi), 360.0), good(prop),
            ])
        if not parts:
            return SampleBatch.empty(view.vehicle, self.name, _usbl, 21)
        cols = [np.concatenate([p[i] for p in parts]) for i in range(21)]
        t_all = np.asarray(cols[0], dtype=np.int64)
        prop_all = np.nan_to_num(np.asarray(cols[20], dtype=float), nan=0.0)
        deliver = self.deliver(t_all) + np.round(2e9 * prop_all).astype(np.int64)
        order = np.argsort(deliver, kind="stable")
        return SampleBatch(view.vehicle, self.name, t_all[order], deliver[order], [col[order] for col in cols], _usbl)
