"""The environment as the integrator sees it: a current profile and a seabed, handed in as data.

The 6-DOF kernel evaluates these itself at every sub-step (no Python callback per step), so they are
plain arrays:

* :class:`CurrentProfile`: north/east/down water velocity against depth, interpolated linearly and
  held constant beyond the ends, plus a uniform offset (tide, Gauss-Markov noise) that the caller
  refreshes between blocks of steps.
* :class:`SeabedGrid`: seabed depth on a regular local-NED grid around the vehicle, bilinear between
  nodes, nan outside (no seabed known: deep water).

The richer models (time-varying profiles, tides, tiled DEMs) live in :mod:`sim_core.environment`
and produce these objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

__all__ = [
    "CurrentProfile",
    "FlatSeabed",
    "PlaneSeabed",
    "Seabed",
    "SeabedGrid",
]

FloatArray = npt.NDArray[np.float64]


def _f64(a: object) -> FloatArray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


@dataclass(frozen=True)
class CurrentProfile:
    """Water velocity (m/s, NED) against depth (m, positive down, strictly ascending).

    ``offset_ned_m_s`` is added everywhere: the tidal and Gauss-Markov parts that do not vary with
    depth. A single row means a current uniform in depth.
    """

    depth_m: FloatArray
    north_m_s: FloatArray
    east_m_s: FloatArray
    down_m_s: FloatArray
    offset_ned_m_s: FloatArray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name in ("depth_m", "north_m_s", "east_m_s", "down_m_s", "offset_ned_m_s"):
            object.__setattr__(self, name, _f64(getattr(self, name)))
        n = self.depth_m.shape[0]
        if n < 1 or any(getattr(self, k).shape != (n,) for k in ("north_m_s", "east_m_s", "down_m_s")):
            raise ValueError("CurrentProfile: depth, north, east and down must be 1-D arrays of one length >= 1")
        if n > 1 and not np.all(np.diff(self.depth_m) > 0):
            raise ValueError("CurrentProfile: depth_m must be strictly ascending")
        if self.offset_ned_m_s.shape != (3,):
            raise ValueError("CurrentProfile: offset_ned_m_s must have 3 components")

    @classmethod
    def still(cls) -> CurrentProfile:
        """No current anywhere."""
        z = np.zeros(1)
        return cls(z, z, z, z)

    @classmethod
    def uniform(cls, north_m_s: float, east_m_s: float, down_m_s: float = 0.0) -> CurrentProfile:
        """The same current at every depth."""
        return cls(np.zeros(1), np.array([north_m_s]), np.array([east_m_s]), np.array([down_m_s]))

    def with_offset(self, offset_ned_m_s: npt.ArrayLike) -> CurrentProfile:
        """The same profile with a new uniform offset (tide, noise)."""
        return CurrentProfile(self.depth_m, self.north_m_s, self.east_m_s, self.down_m_s, _f64(offset_ned_m_s))

    def at(self, depth_m: float) -> tuple[float, float, float]:
        """The current (north, east, down) at one depth, offset included."""
        d = self.depth_m
        o = self.offset_ned_m_s
        return (
            float(np.interp(depth_m, d, self.north_m_s) + o[0]),
            float(np.interp(depth_m, d, self.east_m_s) + o[1]),
            float(np.interp(depth_m, d, self.down_m_s) + o[2]),
        )


@dataclass(frozen=True)
class SeabedGrid:
    """Seabed depth (m, positive down) at nodes ``north0 + i*dn``, ``east0 + j*de`` of a local grid.

    ``depth_m[i, j]``; nan where unknown. Queries outside the grid return nan (no seabed).
    """

    north0_m: float
    east0_m: float
    dn_m: float
    de_m: float
    depth_m: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "depth_m", _f64(self.depth_m))
        if self.depth_m.ndim != 2 or min(self.depth_m.shape) < 2:
            raise ValueError("SeabedGrid: depth_m must be a 2-D array of at least 2x2 nodes")
        if not (self.dn_m > 0 and self.de_m > 0):
            raise ValueError("SeabedGrid: dn_m and de_m must be positive")

    def depth(self, north_m: float, east_m: float) -> float:
        """Bilinear seabed depth at a point, nan outside the grid."""
        fi = (north_m - self.north0_m) / self.dn_m
        fj = (east_m - self.east0_m) / self.de_m
        ni, nj = self.depth_m.shape
        if not (0.0 <= fi <= ni - 1 and 0.0 <= fj <= nj - 1):
            return math.nan
        i = min(int(fi), ni - 2)
        j = min(int(fj), nj - 2)
        ti = fi - i
        tj = fj - j
        z = self.depth_m
        return float(
            (1 - ti) * ((1 - tj) * z[i, j] + tj * z[i, j + 1]) + ti * ((1 - tj) * z[i + 1, j] + tj * z[i + 1, j + 1])
        )


@runtime_checkable
class Seabed(Protocol):
    """Anything that can say how deep the water is and where a beam meets the bottom.

    Implemented by the analytic seabeds below and by the tiled DEM in
    :mod:`sim_core.environment.bathymetry`.
    """

    def depth(self, north_m: float, east_m: float) -> float:
        """Seabed depth (m, positive down) below a point; nan where unknown."""
        ...

    def raycast(
        self, origin_ned_m: npt.ArrayLike, direction_ned: npt.ArrayLike, max_range_m: float
    ) -> float:
        """Distance along a unit ``direction_ned`` from ``origin_ned_m`` to the seabed, nan if none within range."""
        ...

    def local_grid(self, north_m: float, east_m: float, half_size_m: float) -> SeabedGrid:
        """A grid around a point for the integrator's seabed-contact check."""
        ...


@dataclass(frozen=True)
class PlaneSeabed:
    """An inclined plane: depth = depth0 + slope_n * north + slope_e * east. For tests and simple rigs."""

    depth0_m: float
    slope_north: float = 0.0
    slope_east: float = 0.0

    def depth(self, north_m: float, east_m: float) -> float:
        return self.depth0_m + self.slope_north * north_m + self.slope_east * east_m

    def depth_many(self, north_m: npt.ArrayLike, east_m: npt.ArrayLike) -> FloatArray:
        """:meth:`depth` at many points at once (as the tiled DEM's, for a run's truth table)."""
        n, e = np.asarray(north_m, dtype=float), np.asarray(east_m, dtype=float)
        return _f64(self.depth0_m + self.slope_north * n + self.slope_east * e)

    def raycast(
        self, origin_ned_m: npt.ArrayLike, direction_ned: npt.ArrayLike, max_range_m: float
    ) -> float:
        o = np.asarray(origin_ned_m, dtype=float)
        d = np.asarray(direction_ned, dtype=float)
        # plane: z - sn*x - se*y - d0 = 0; normal n = (-sn, -se, 1)
        n = np.array([-self.slope_north, -self.slope_east, 1.0])
        denom = float(n @ d)
        gap = self.depth0_m - float(n @ o)  # positive when the origin is above the seabed
        if denom <= 0.0 or gap < 0.0:
            return math.nan
        r = gap / denom
        return r if r <= max_range_m else math.nan

    def local_grid(self, north_m: float, east_m: float, half_size_m: float) -> SeabedGrid:
        n = np.array([north_m - half_size_m, north_m + half_size_m])
        e = np.array([east_m - half_size_m, east_m + half_size_m])
        z = self.depth0_m + self.slope_north * n[:, None] + self.slope_east * e[None, :]
        return SeabedGrid(float(n[0]), float(e[0]), 2 * half_size_m, 2 * half_size_m, z)


def FlatSeabed(depth_m: float) -> PlaneSeabed:
    """A flat seabed at a constant depth."""
    return PlaneSeabed(depth_m)
