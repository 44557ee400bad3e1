"""Geodetic (WGS84 lat/lon/height) to a local NED frame and back, through pyproj's topocentric pipeline.

The local frame is the tangent frame at ``(lat0, lon0, h0)``: x north, y east, z down, in metres,
exactly as :mod:`sim_core` defines its inertial frame. The conversion is the rigorous one (geodetic
-> ECEF -> rotated topocentric, PROJ ``cart`` + ``topocentric``), so distances are true metres at any
range: never Web-Mercator metres, which are stretched by ``1/cos(lat)`` (47 % at 47.5 N; a defect of
the published simulator).

``down`` is measured from the tangent PLANE, not the ellipsoid: a point on the sea surface 10 km away
has ``d`` about +7.8 m (the Earth curves away). This project treats a vehicle's NED ``d`` as its depth
below the local sea surface (a flat sea within the rig's area, as the DEM tiles do); converting
``(n, e, depth)`` to lat/lon that way errs horizontally by about ``(r^2 / 2R) (r / R)``: 1 cm at 10 km,
10 cm at 20 km. :meth:`LocalFrame.to_geodetic` is the way to get a true height above the ellipsoid.

Scalar calls cost a few microseconds each (pyproj overhead); convert blocks with the array methods.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pyproj

__all__ = ["WGS84_A_M", "LocalFrame"]

WGS84_A_M = 6378137.0
"""WGS84 semi-major axis (m)."""

FloatArray = npt.NDArray[np.float64]


class LocalFrame:
    """A local NED frame tangent to the WGS84 ellipsoid at ``(lat0_deg, lon0_deg, h0_m)``.

    ``to_ned``/``to_geodetic`` take and return arrays (any matching shapes); ``ned_of``/``geodetic_of``
    take and return plain floats.
    """

    __slots__ = ("_t", "h0_m", "lat0_deg", "lon0_deg")

    def __init__(self, lat0_deg: float, lon0_deg: float, h0_m: float = 0.0) -> None:
        if not (-90.0 < lat0_deg < 90.0 and -180.0 <= lon0_deg <= 360.0 and math.isfinite(h0_m)):
            raise ValueError(f"LocalFrame: origin out of range: lat {lat0_deg}, lon {lon0_deg}, h {h0_m}")
        self.lat0_deg = float(lat0_deg)
        self.lon0_deg = float(lon0_deg)
        self.h0_m = float(h0_m)
        pipeline = (
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            "+step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +ellps=WGS84 +lat_0={self.lat0_deg!r} +lon_0={self.lon0_deg!r} "
            f"+h_0={self.h0_m!r}"
        )
        self._t = pyproj.Transformer.from_pipeline(pipeline)

    def __repr__(self) -> str:
        return f"LocalFrame({self.lat0_deg}, {self.lon0_deg}, {self.h0_m})"

    def to_ned(
        self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, h_m: npt.ArrayLike = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Geodetic (deg, deg, m above the ellipsoid) to local (north, east, down) metres, arrays."""
        lat, lon, h = np.broadcast_arrays(
            np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float), np.asarray(h_m, dtype=float)
        )
        e, n, u = self._t.transform(lon, lat, h)
        return np.asarray(n, dtype=float), np.asarray(e, dtype=float), -np.asarray(u, dtype=float)

    def to_geodetic(
        self, north_m: npt.ArrayLike, east_m: npt.ArrayLike, down_m: npt.ArrayLike = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Local (north, east, down) metres to geodetic (lat deg, lon deg, h m above the ellipsoid), arrays."""
        n, e, d = np.broadcast_arrays(
            np.asarray(north_m, dtype=float), np.asarray(east_m, dtype=float), np.asarray(down_m, dtype=float)
        )
        lon, lat, h = self._t.transform(e, n, -d, direction="INVERSE")
        return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float), np.asarray(h, dtype=float)

    def ned_of(self, lat_deg: float, lon_deg: float, h_m: float = 0.0) -> tuple[float, float, float]:
        """Scalar :meth:`to_ned`."""
        e, n, u = self._t.transform(float(lon_deg), float(lat_deg), float(h_m))
        return float(n), float(e), -float(u)

    def geodetic_of(self, north_m: float, east_m: float, down_m: float = 0.0) -> tuple[float, float, float]:
        """Scalar :meth:`to_geodetic`."""
        lon, lat, h = self._t.transform(float(east_m), float(north_m), -float(down_m), direction="INVERSE")
        return float(lat), float(lon), float(h)

    def metres_per_degree(self) -> tuple[float, float]:
        """(north m per degree of latitude, east m per degree of longitude) at the origin, WGS84.

        For cheap tangent-plane work inside a few km (an error of order ``r**2 / R``: 0.16 m at 1 km,
        4 m at 5 km); use the pyproj methods beyond that.
        """
        f = 1.0 / 298.257223563
        e2 = f * (2.0 - f)
        s = math.sin(math.radians(self.lat0_deg))
        w = math.sqrt(1.0 - e2 * s * s)
        m_merid = WGS84_A_M * (1.0 - e2) / w**3  # meridian radius of curvature
        n_prime = WGS84_A_M / w  # prime-vertical radius of curvature
        h = self.h0_m
        return (
            math.radians(1.0) * (m_merid + h),
            math.radians(1.0) * (n_prime + h) * math.cos(math.radians(self.lat0_deg)),
        )
