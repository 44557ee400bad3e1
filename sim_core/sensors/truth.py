"""The truth as a 'sensor': :class:`~sim_core.samples.VehicleTruth` at a configured rate, noise-free."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from sim_core.samples import VehicleTruth
from sim_core.sensors.base import BlockView, Rows, Sensor, Times
from sim_core.sensors.batch import SampleBatch, slot_builder
from sim_core.sensors.config import SensorConfig
from sim_core.sensors.inertial import specific_force_body

__all__ = ["TruthConfig", "TruthSensor", "truth_rows"]


@dataclass(frozen=True, slots=True)
class TruthConfig(SensorConfig):
    """How often the world records the truth."""

    rate_hz: float = 1.0


_new_truth = slot_builder(VehicleTruth)


def _truth(  # noqa: PLR0917 (a SampleBatch factory takes one row's columns positionally)
    t: int, lat: float, lon: float, n: float, e: float, d: float, r: float, p: float, y: float,
    u: float, v: float, w: float, ur: float, vr: float, wr: float, vn: float, ve: float, vd: float,
    pp: float, q: float, rr: float, fx: float, fy: float, fz: float, cn: float, ce: float, cd: float,
    pump: float, batt: float, rud: float, thr: float, thw: float, seabed: float, contact: bool,
) -> VehicleTruth:
    return _new_truth(
        t, lat, lon, (n, e, d), (r, p, y), (u, v, w), (ur, vr, wr), (vn, ve, vd), (pp, q, rr), (fx, fy, fz),
        (cn, ce, cd), pump, batt, rud, thr, thw, seabed, contact,
    )


def truth_rows(view: BlockView, t_ns: Times, rows: Rows) -> list[npt.NDArray[np.generic]]:
    """The columns of :class:`VehicleTruth` for the given rows (factory order of ``_truth``)."""
    m = rows.shape[0]
    eta, nu = view.eta[rows], view.nu[rows]
    r_nb = view.rotation(rows)
    cur = view.current_ned[rows]
    v_ned = np.einsum("kij,kj->ki", r_nb, nu[:, 0:3])
    v_rel = nu[:, 0:3] - np.einsum("kji,kj->ki", r_nb, cur)
    f = specific_force_body(eta, nu, view.nu_dot[rows])
    lat, lon = view.geodetic(eta[:, 0], eta[:, 1])
    act = view.actuators[rows] if view.actuators is not None else np.zeros((m, 5))
    contact = view.contact[rows] if view.contact is not None else np.zeros(m, dtype=bool)
    seabed = view.seabed
    if seabed is None:
        depth = np.full(m, np.nan)
    else:
        many = getattr(seabed, "depth_many", None)
        if many is not None:
            depth = np.asarray(many(eta[:, 0], eta[:, 1]), dtype=float)
        else:
            depth = np.array([seabed.depth(float(a), float(b)) for a, b in eta[:, 0:2]])
    return [
        t_ns, lat, lon, *eta.T, *nu[:, 0:3].T, *v_rel.T, *v_ned.T, *nu[:, 3:6].T, *f.T, *cur.T, *act.T, depth, contact,
    ]


class TruthSensor(Sensor[TruthConfig, VehicleTruth]):
    """Noise-free :class:`VehicleTruth` records."""

    kind: ClassVar[str] = "truth"

    def measure(
        self, view: BlockView, t_ns: Times, rows: Rows
    ) -> SampleBatch[VehicleTruth]:
        return SampleBatch(view.vehicle, self.name, t_ns, t_ns, truth_rows(view, t_ns, rows), _truth)
