"""What every sensor model shares: the block of vehicle states it samples, scheduling and noise.

The world advances each vehicle one block at a time into a :class:`~sim_core.vehicles.base.Trajectory`
and hands every sensor a :class:`BlockView` of it. Row 0 of the view is the state at the START of
the block (the last row of the previous block, or the initial state), rows 1..n the steps of the
block, so a sample instant anywhere in ``[t_start, t_end]`` has a row at or before it. Sensors hold
the state of that row (zero-order hold on the step grid: instants on the grid, the default, see
the exact state).

A sensor computes all its due instants in one go with numpy and returns a
:class:`~sim_core.sensors.batch.SampleBatch`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from sim_core.fields import Seabed, SeabedGrid
from sim_core.rotations import rotation_body_to_ned
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig

__all__ = [
    "GRAVITY_M_S2",
    "BlockView",
    "Geodesy",
    "Rows",
    "Sensor",
    "Times",
    "WaterProfile",
    "noisy",
    "rotation_body_to_ned",
    "wrap_deg",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Times = npt.NDArray[np.int64]
"""Sample instants, integer ns."""
Rows = npt.NDArray[np.intp]
"""Row indices into a :class:`BlockView`."""
C = TypeVar("C", bound=SensorConfig)
T = TypeVar("T")

GRAVITY_M_S2 = 9.80665
"""Standard gravity, used for the accelerometer's gravity term (a per-latitude value is not worth it here)."""


class Geodesy(Protocol):
    """Local NED metres to WGS84 (implemented by ``sim_core.environment.geodesy.LocalFrame``)."""

    def to_geodetic(self, north_m: Any, east_m: Any, down_m: Any) -> tuple[Any, Any, Any]:
        """(lat deg, lon deg, ellipsoidal height m), vectorised."""
        ...


class WaterProfile(Protocol):
    """Temperature and salinity against depth (``sim_core.environment.seawater.WaterColumn``)."""

    def at(self, depth_m: Any) -> tuple[Any, Any]:
        """(temperature deg C, practical salinity) at the depths, arrays."""
        ...


_NO_ROWS: Rows = np.zeros(0, dtype=np.intp)
_NO_TIMES: IntArray = np.zeros(0, dtype=np.int64)
_SCALAR_GEODESY_MAX = 8
"""Up to this many points, :meth:`BlockView.geodetic` converts them one by one (faster than pyproj's arrays)."""


@dataclass
class BlockView:
    """One vehicle's states over one block, as the sensors see them (arrays share the Trajectory's memory).

    ``t_ns`` int64[n+1]; ``eta``, ``nu``, ``nu_dot`` [n+1, 6]; ``current_ned`` [n+1, 3]. Row 0 is the
    state at the start of the block. ``seabed_grid`` is the local grid fetched for the block (for
    seabeds without a batched ray-cast); ``actuators`` [n+1, 5] and ``contact`` as in the Trajectory.
    ``water`` (optional) gives temperature and salinity for the CTD. ``others`` are the other
    vehicles' views over the same block (for the USBL on the vessel).
    """

    vehicle: str
    t_ns: IntArray
    eta: FloatArray
    nu: FloatArray
    nu_dot: FloatArray
    current_ned: FloatArray
    frame: Geodesy
    utc0_ns: int = 0
    seabed: Seabed | None = None
    seabed_grid: SeabedGrid | None = None
    actuators: FloatArray | None = None
    contact: npt.NDArray[np.bool_] | None = None
    declination_deg: float = 0.0
    water: WaterProfile | None = None
    others: Mapping[str, BlockView] = field(default_factory=dict)
    lat0_deg: float = math.nan
    """Latitude of row 0 (the world fills it; computed on demand otherwise), for gravity in TEOS-10."""
    lon0_deg: float = math.nan
    _r_nb: FloatArray | None = field(default=None, repr=False)

    def origin_geodetic(self) -> tuple[float, float]:
        """(lat, lon) of row 0's position."""
        if math.isnan(self.lat0_deg):
            lat, lon = self.geodetic(self.eta[:1, 0], self.eta[:1, 1])
            self.lat0_deg, self.lon0_deg = float(lat[0]), float(lon[0])
        return self.lat0_deg, self.lon0_deg

    def rotation(self, rows: npt.NDArray[np.intp]) -> FloatArray:
        """R_nb [m, 3, 3] at ``rows``, computed once for the whole block and shared by the sensors."""
        if self._r_nb is None:
            from sim_core.sensors._kernels import rotations  # numba, loaded on first use

            self._r_nb = rotations(self.eta[:, 3:6])
        return self._r_nb[rows]

    @property
    def t_start_ns(self) -> int:
        return int(self.t_ns[0])

    @property
    def t_end_ns(self) -> int:
        return int(self.t_ns[-1])

    def rows_at(self, t_ns: IntArray) -> npt.NDArray[np.intp]:
        """Row holding the state at each instant (the last row at or before it)."""
        if not t_ns.shape[0]:
            return _NO_ROWS
        rows = self.t_ns.searchsorted(t_ns, "right") - 1  # the method: no numpy dispatch wrapper
        return np.maximum(rows, 0)  # searchsorted - 1 is never past the last row

    def geodetic(self, north_m: FloatArray, east_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(lat, lon) degrees of local NED points at the surface."""
        m = north_m.shape[0]
        if m == 0:
            return np.zeros(0), np.zeros(0)
        one = getattr(self.frame, "geodetic_of", None)
        if one is not None and m <= _SCALAR_GEODESY_MAX:
            # pyproj's array path costs ~80 us a call in buffer handling, a scalar call ~9 us; both
            # run the same PROJ transform per point, so the values are identical (tested)
            pts = [one(n, e, 0.0) for n, e in zip(north_m.tolist(), east_m.tolist(), strict=True)]
            return np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
        lat, lon, _ = self.frame.to_geodetic(north_m, east_m, 0.0)
        return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def wrap_deg(a: FloatArray) -> FloatArray:
    """Angles in degrees wrapped to [0, 360)."""
    return np.mod(a, 360.0)


def noisy(
    values: FloatArray, std: float, bias: float, resolution: float, rng: np.random.Generator
) -> FloatArray:
    """``values`` + bias + white Gaussian noise of ``std``, rounded to ``resolution`` (0 = none)."""
    out = values + bias if bias else values.astype(float, copy=True)
    if std > 0:
        out = out + std * rng.standard_normal(values.shape)
    if resolution > 0:
        out = np.rint(out / resolution) * resolution  # np.round's own kernel, without its ~6 us wrapper
    return out


class Sensor(ABC, Generic[C, T]):
    """A sensor on one vehicle: a config, a seeded Generator and a schedule of sample instants.

    Subclasses implement :meth:`measure` over arrays; :meth:`sample_block` does the scheduling,
    dropouts and latency once for all of them.
    """

    kind: ClassVar[str]
    n_columns: ClassVar[int]

    def __init__(self, name: str, config: C, rng: np.random.Generator) -> None:
        self.name = name
        self.config = config
        self.rng = rng
        self._next_ns: int | None = None

    def start(self, t0_ns: int) -> None:
        """Schedule the first sample at ``t0_ns + phase``."""
        self._next_ns = t0_ns + round(self.config.phase_s * 1e9)

    def due(self, t_end_ns: int) -> IntArray:
        """Sample instants up to and including ``t_end_ns`` not yet taken (and mark them taken)."""
        if self._next_ns is None:
            raise RuntimeError(f"sensor {self.name!r} used before start()")
        nxt = self._next_ns
        if nxt > t_end_ns:
            return _NO_TIMES
        period = self.config.period_ns
        n = (t_end_ns - nxt) // period + 1
        self._next_ns = nxt + n * period
        if n == 1:  # the usual case in short blocks: no arange
            return np.array([nxt], dtype=np.int64)
        return nxt + period * np.arange(n, dtype=np.int64)

    @abstractmethod
    def measure(self, view: BlockView, t_ns: IntArray, rows: npt.NDArray[np.intp]) -> SampleBatch[T]:
        """Samples at the instants ``t_ns`` (states at ``rows`` of ``view``), sorted by delivery time."""

    def sample_block(self, view: BlockView) -> SampleBatch[T]:
        """Every sample due in ``view``'s block, after dropouts."""
        t = self.due(view.t_end_ns)
        if self.config.dropout_prob > 0 and t.shape[0]:
            t = t[self.rng.random(t.shape[0]) >= self.config.dropout_prob]
        return self.measure(view, t, view.rows_at(t))

    def deliver(self, t_ns: IntArray) -> IntArray:
        """Delivery instants: measurement plus the configured latency."""
        return t_ns + round(self.config.latency_s * 1e9)
