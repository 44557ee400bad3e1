"""Dead reckoning as a glider's flight computer does it, reported beside the truth.

At each update (every ``1 / rate_hz`` s) the depth rate over the last interval and the pitch give
the horizontal speed through an ASSUMED angle of attack: the flight path angle (positive up) is
``gamma = pitch - attack * sign(depth rate)`` (in ``sim_core``'s convention the path is steeper
than the pitch by the attack angle, diving and climbing alike), and

    U = |depth rate| / tan(|gamma|),

taken as 0 when ``|gamma|`` is under ``min_glide_deg`` or the pitch disagrees with the depth rate
(a glider at the surface or stalled). Heading (true, with an optional compass bias) splits U into
north and east; positions integrate from the last GPS fix, which resets them. The current is what
it cannot see, so its error grows with the current.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_core.sensors.base import BlockView
from sim_core.sensors.batch import SampleBatch, slot_builder
from sim_core.sensors.config import SensorConfig, check_positive
from sim_core.sensors.gps import GpsFixes

__all__ = ["DeadReckoner", "DeadReckoningConfig", "DeadReckoningSample"]


@dataclass(frozen=True, slots=True)
class DeadReckoningSample:
    """The flight computer's dead-reckoned position beside the true one (local NED m and WGS84)."""

    t_ns: int
    lat_deg: float
    lon_deg: float
    north_m: float
    east_m: float
    true_lat_deg: float
    true_lon_deg: float
    true_north_m: float
    true_east_m: float
    speed_m_s: float
    """Estimated horizontal speed through the water."""

    @property
    def error_m(self) -> float:
        """Horizontal distance between the dead-reckoned and the true position."""
        return float(np.hypot(self.north_m - self.true_north_m, self.east_m - self.true_east_m))


_new_dr = slot_builder(DeadReckoningSample)


@dataclass(frozen=True, slots=True)
class DeadReckoningConfig(SensorConfig):
    """The dead-reckoning update rate and the flight model's assumptions."""

    rate_hz: float = 1.0
    attack_angle_deg: float = 3.0
    min_glide_deg: float = 5.0
    max_speed_m_s: float = 2.0
    heading_bias_deg: float = 0.0

    def validate(self, source: str = "<sensor>") -> None:
        SensorConfig.validate(self, source)
        check_positive(source, "sensor.attack_angle_deg", self.attack_angle_deg, allow_zero=True)
        check_positive(source, "sensor.min_glide_deg", self.min_glide_deg, allow_zero=True)
        check_positive(source, "sensor.max_speed_m_s", self.max_speed_m_s)


class DeadReckoner:
    """Dead reckoning on one glider, fed each block's states and GPS fixes."""

    def __init__(self, name: str, config: DeadReckoningConfig) -> None:
        self.name = name
        self.config = config
        self._next_ns: int | None = None
        self._pos = np.zeros(2)
        self._prev_t_ns: int | None = None
        self._prev_depth = 0.0
        self._cfg = np.array([
            np.radians(config.attack_angle_deg), np.radians(config.min_glide_deg), config.max_speed_m_s,
            np.radians(config.heading_bias_deg),
        ])

    def start(self, t0_ns: int, north_m: float, east_m: float, depth_m: float) -> None:
        """Begin at a known position (the launch point) at ``t0_ns``."""
        self._next_ns = t0_ns + round(self.config.phase_s * 1e9)
        self._pos = np.array([north_m, east_m], dtype=float)
        self._prev_t_ns = t0_ns
        self._prev_depth = depth_m

    def update(self, view: BlockView, fixes: GpsFixes) -> SampleBatch[DeadReckoningSample]:
        """Dead-reckoned positions at the update instants of this block."""
        c = self.config
        if self._next_ns is None or self._prev_t_ns is None:
            raise RuntimeError("DeadReckoner used before start()")
        period = c.period_ns
        end = view.t_end_ns
        if self._next_ns > end:
            return SampleBatch.empty(view.vehicle, self.name, DeadReckoningSample, 10)
        n = (end - self._next_ns) // period + 1
        t = self._next_ns + period * np.arange(n, dtype=np.int64)
        self._next_ns += int(n) * period
        from sim_core.sensors._kernels import dead_reckon

        rows = view.rows_at(t)
        eta = view.eta[rows]
        state = np.array([self._pos[0], self._pos[1], self._prev_depth])
        north, east, speed = dead_reckon(
            t, np.ascontiguousarray(eta[:, 2]), np.ascontiguousarray(eta[:, 4]), np.ascontiguousarray(eta[:, 5]),
            fixes.t_ns, fixes.north_m, fixes.east_m, state, self._prev_t_ns, self._cfg,
        )
        self._pos = state[:2].copy()
        self._prev_t_ns = int(t[-1])
        self._prev_depth = float(state[2])
        # one geodesy call for both tracks (each call has a fixed cost of tens of microseconds)
        lat2, lon2 = view.geodetic(np.concatenate([north, eta[:, 0]]), np.concatenate([east, eta[:, 1]]))
        m = north.shape[0]
        lat, lon, tlat, tlon = lat2[:m], lon2[:m], lat2[m:], lon2[m:]
        cols = [t, lat, lon, north, east, tlat, tlon, eta[:, 0], eta[:, 1], speed]
        return SampleBatch(view.vehicle, self.name, t, t, cols, _new_dr)
