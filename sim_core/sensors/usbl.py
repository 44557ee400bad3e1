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

from sim_core.fields import SeabedGrid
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
        c = config
        self._cfg = np.array([c.max_range_m, c.min_target_depth_m, c.sigma_base_m, c.sigma_range_fraction,
                              c.sound_speed_m_s])
        self._grid_key: SeabedGrid | None = None
        self._grid: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None

    def _grid_arrays(self, view: BlockView) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The block's seabed grid as the kernel takes it (kept while the world keeps the same grid)."""
        sg = view.seabed_grid
        if self._grid_key is not sg or self._grid is None:
            if sg is not None:
                self._grid = (sg.depth_m, np.array([sg.north0_m, sg.east0_m, sg.dn_m, sg.de_m, 1.0]))
            else:
                self._grid = (np.zeros((2, 2)), np.zeros(5))
            self._grid_key = sg
        return self._grid

    def measure(self, view: BlockView, t_ns: Times, rows: Rows) -> SampleBatch[UsblSample]:
        from sim_core.sensors._kernels import usbl_fixes

        c, g = self.config, self.rng
        m = t_ns.shape[0]
        if m == 0 or not self.targets:
            return SampleBatch.empty(view.vehicle, self.name, _usbl, 21)
        parts: list[list[npt.NDArray[np.generic]]] = []
        vessel = view.eta[rows]
        xdcr = np.ascontiguousarray(vessel[:, 0:3])
        xdcr[:, 2] += c.draft_m
        psi = np.ascontiguousarray(vessel[:, 5])
        sg = view.seabed_grid
        gz, grid = self._grid_arrays(view)
        for target, tid in sorted(self.targets.items(), key=lambda kv: kv[1]):  # in transponder order
            other = view.others.get(target)
            if other is None:
                continue
            pos = np.ascontiguousarray(other.eta[other.rows_at(t_ns), 0:3])
            out, code = usbl_fixes(xdcr, pos, g.standard_normal((m, 3)), psi, self._cfg, gz, grid, c.path_points)
            ok = code == 1
            if view.seabed is not None and (sg is None or (code == 2).any()):
                # paths the block's grid does not cover: check them against the whole seabed
                check = code == 2 if sg is not None else ok
                ok[check] = segment_clear(view.seabed, xdcr[check], pos[check], c.path_points)
            if c.report_lost or ok.all():
                k, t, ok_k, xd, ves = m, t_ns, ok, xdcr, vessel  # every ping kept: no indexing
            else:
                if not ok.any():
                    continue
                k = int(np.count_nonzero(ok))
                t, out, ok_k, xd, ves = t_ns[ok], out[:, ok], ok[ok], xdcr[ok], vessel[ok]
            lat2, lon2 = view.geodetic(np.concatenate([xd[:, 0] + out[3], ves[:, 0]]),
                                       np.concatenate([xd[:, 1] + out[4], ves[:, 1]]))
            cols = [
                t, t + view.utc0_ns, np.full(k, tid), ok_k, *out[0:8], out[5], lat2[:k], lon2[:k], out[8],
                out[9], lat2[k:], lon2[k:], np.mod(np.degrees(ves[:, 5]), 360.0), out[10],
            ]
            if not ok_k.all():  # lost pings: no measured values
                for i in (*range(4, 13), 13, 14, 15, 20):
                    cols[i] = np.where(ok_k, cols[i], np.nan)
            parts.append(cols)
        if not parts:
            return SampleBatch.empty(view.vehicle, self.name, _usbl, 21)
        if len(parts) == 1:
            cols = parts[0]
        else:
            cols = [np.concatenate([p[i] for p in parts]) for i in range(21)]
        t_all = np.asarray(cols[0], dtype=np.int64)
        prop_all = np.asarray(cols[20], dtype=float)
        lost = np.isnan(prop_all)
        if lost.any():  # lost pings deliver at the ping time plus latency
            prop_all = np.where(lost, 0.0, prop_all)
        deliver = self.deliver(t_all) + np.rint(2e9 * prop_all).astype(np.int64)
        if len(parts) > 1 or (deliver.shape[0] > 1 and (deliver[1:] < deliver[:-1]).any()):
            order = np.argsort(deliver, kind="stable")
            t_all, deliver, cols = t_all[order], deliver[order], [np.asarray(col)[order] for col in cols]
        return SampleBatch(view.vehicle, self.name, t_all, deliver, cols, _usbl)
