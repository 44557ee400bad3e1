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

__all__ = ["ACTUATOR_COLUMNS", "TRUTH_COLUMNS", "TruthLog"]

NS = 1_000_000_000
TRUTH_COLUMNS = ("t_s", "lat_deg", "lon_deg", "north_m", "east_m", "depth_m", "roll_deg", "pitch_deg",
                 "heading_deg", "vn_m_s", "ve_m_s", "vd_m_s", "seabed_depth_m")
ACTUATOR_COLUMNS = ("t_s", "cmd_pump_cc", "cmd_battery_m", "cmd_rudder_rad", "cmd_thruster",
                    *(f"achieved_{a}" for a in ACTUATOR_FIELDS))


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
