"""The true state of the glider once per control cycle, kept cheaply and tabulated once at the end."""

from __future__ import annotations

import math
from dataclasses import astuple

import numpy as np

from hil_bridge.run.peer import CycleState
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import Seabed
from sim_core.rotations import body_to_ned
from sim_core.vehicles.base import ACTUATOR_FIELDS

__all__ = ["ACTUATOR_COLUMNS", "TRUTH_COLUMNS", "TruthLog", "actuator_csv_rows"]

NS = 1_000_000_000
TRUTH_COLUMNS = ("t_s", "lat_deg", "lon_deg", "north_m", "east_m", "depth_m", "roll_deg", "pitch_deg",
                 "heading_deg", "vn_m_s", "ve_m_s", "vd_m_s", "seabed_depth_m")
_ACTUATOR_CSV: tuple[tuple[str, float], ...] = (
    # (column of actuators.csv, factor from the SI value of the run): the units the actuator protocol and the
    # plots use (mm of battery travel, degrees of rudder, % of full thrust), named in every column
    ("t_s", 1.0),
    ("cmd_pump_cc", 1.0), ("cmd_battery_mm", 1000.0), ("cmd_rudder_deg", math.degrees(1.0)),
    ("cmd_thruster_pct", 100.0),
    ("achieved_pump_cc", 1.0), ("achieved_battery_mm", 1000.0), ("achieved_rudder_deg", math.degrees(1.0)),
    ("achieved_thrust_n", 1.0), ("achieved_thruster_w", 1.0),
)
ACTUATOR_COLUMNS = tuple(name for name, _ in _ACTUATOR_CSV)
"""actuators.csv: time, the setpoints in force (``cmd_*``) and what the actuators achieved (``achieved_*``)."""
assert len(ACTUATOR_COLUMNS) == 1 + 4 + len(ACTUATOR_FIELDS)


def actuator_csv_rows(rows: list[tuple[float, ...]]) -> list[list[float]]:
    """:attr:`TruthLog.actuator_rows` (SI: m, rad, fraction) in the units of :data:`ACTUATOR_COLUMNS`."""
    factors = [f for _, f in _ACTUATOR_CSV]
    return [[round(v * f, 9) for v, f in zip(r, factors, strict=True)] for r in rows]


class TruthLog:
    """Per cycle: the glider's state and actuators (appended as plain tuples: about a microsecond)."""

    def __init__(self) -> None:
        self._raw: list[tuple[float, ...]] = []
        self.actuator_rows: list[tuple[float, ...]] = []
        self._table: list[tuple[float, ...]] | None = None

    def add(self, state: CycleState) -> None:
        t = state.t_ns / NS
        self._raw.append((t, *state.eta.tolist(), *state.nu[:3].tolist()))
        self.actuator_rows.append((t, *astuple(state.setpoints), *state.actuators.tolist()))

    def rows(self, frame: LocalFrame, seabed: Seabed | None) -> list[tuple[float, ...]]:
        """:data:`TRUTH_COLUMNS` per cycle (lat/lon, NED velocity and the seabed computed here, once)."""
        if self._table is not None and len(self._table) == len(self._raw):
            return self._table
        raw = np.asarray(self._raw, dtype=float).reshape(-1, 10)
        t, n, e, d = raw[:, 0], raw[:, 1], raw[:, 2], raw[:, 3]
        phi, th, psi = raw[:, 4], raw[:, 5], raw[:, 6]
        vel = body_to_ned(raw[:, 4:7], raw[:, 7:10])
        vn, ve, vd = vel[:, 0], vel[:, 1], vel[:, 2]
        lat, lon, _ = frame.to_geodetic(n, e, np.zeros_like(n))
        if seabed is not None and len(n):
            sea = np.asarray(seabed.depth_many(n, e), dtype=np.float64)  # type: ignore[attr-defined]
        else:
            sea = np.full_like(n, math.nan)
        table = np.column_stack([t, lat, lon, n, e, d, np.degrees(phi), np.degrees(th), np.degrees(psi) % 360.0,
                                 vn, ve, vd, sea])
        self._table = [tuple(r) for r in table.tolist()]
        return self._table
