"""Magnetic declination: the angle from true north to magnetic north (deg, positive east).

Two models behind one protocol (``declination_deg(lat_deg, lon_deg) -> float``):

* :class:`FixedDeclination`: one value for the rig, read from a chart or NOAA's WMM calculator for
  the site and date. This is the one to use for anything that has to match a real compass.
* :class:`DipoleDeclination`: the centred (tilted) dipole of IGRF-13 at 2020.0 (g10 = -29404.8,
  g11 = -1450.9, h11 = 4652.5 nT; geomagnetic north pole at 80.59 N, 72.68 W). Declination is the
  initial great-circle bearing towards that pole. HONEST ACCURACY: the dipole is only the first
  degree of the field; errors of 10-20 deg are common. In Conception Bay (47.5 N, 53 W) it gives
  about -5.6 deg where the full models (WMM/IGRF) give roughly -17 deg. It exists so a world with no
  configured value still has a plausible, smoothly varying declination, not to be right.

Magnetic heading = true heading - declination (an easterly declination makes the compass read less).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

__all__ = ["DeclinationModel", "DipoleDeclination", "FixedDeclination", "magnetic_heading_deg"]

# IGRF-13, epoch 2020.0, degree-1 Gauss coefficients (nT).
_G10, _G11, _H11 = -29404.8, -1450.9, 4652.5


@runtime_checkable
class DeclinationModel(Protocol):
    """Anything that gives the declination (deg, positive east) at a place."""

    def declination_deg(self, lat_deg: float, lon_deg: float) -> float:
        """Declination at ``(lat_deg, lon_deg)``."""
        ...


@dataclass(frozen=True)
class FixedDeclination:
    """The same declination everywhere (a per-rig value)."""

    value_deg: float = 0.0

    def declination_deg(self, lat_deg: float, lon_deg: float) -> float:
        return self.value_deg


def _dipole_pole() -> tuple[float, float]:
    b0 = math.sqrt(_G10**2 + _G11**2 + _H11**2)
    lat = math.degrees(math.asin(-_G10 / b0))
    lon = math.degrees(math.atan2(-_H11, -_G11))
    return lat, lon


@dataclass(frozen=True)
class DipoleDeclination:
    """Declination of the IGRF-13 (2020) centred dipole. See the module docstring for its accuracy."""

    pole_lat_deg: float = _dipole_pole()[0]
    pole_lon_deg: float = _dipole_pole()[1]

    def declination_deg(self, lat_deg: float, lon_deg: float) -> float:
        p1 = math.radians(lat_deg)
        p2 = math.radians(self.pole_lat_deg)
        dl = math.radians(self.pole_lon_deg - lon_deg)
        y = math.sin(dl) * math.cos(p2)
        x = math.cos(p1) * math.sin(p2) - math.sin(p1) * math.cos(p2) * math.cos(dl)
        return math.degrees(math.atan2(y, x))


def magnetic_heading_deg(true_heading_deg: float, declination_deg: float) -> float:
    """Magnetic heading in [0, 360) from a true heading and the declination (both deg)."""
    return (true_heading_deg - declination_deg) % 360.0
