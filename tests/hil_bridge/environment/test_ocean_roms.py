"""A ROMS native history file (s-levels, staggered u/v, curvilinear grid with ``angle``), written here by hand.

No real ROMS native file is in the shared data (the NorKyst subset is interpolated to z-levels), so
this test writes a small one with netCDF4 following ROMS's own conventions (Vtransform 2,
Shchepetkin 2010 stretching values given directly as Cs_r) with fields whose interpolation is known
exactly: a uniform current along the grid's axes (rotated to east/north by ``angle``) and a
temperature linear in depth.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.environment.ocean_model import open_ocean_model
from sim_core.environment.geodesy import LocalFrame
from sim_core.environment.ocean_field import OceanField

ANGLE = math.radians(30.0)  # the xi axis 30 deg counter-clockwise from east


def _write_roms(path: Path) -> None:
    import netCDF4

    ny, nx, nz = 7, 9, 5
    frame = LocalFrame(60.0, 5.0)
    jj, ii = np.mgrid[0:ny, 0:nx].astype(float)
    # a grid of 500 m cells whose xi axis is rotated by ANGLE
    east = 500.0 * (ii * math.cos(ANGLE) - jj * math.sin(ANGLE))
    north = 500.0 * (ii * math.sin(ANGLE) + jj * math.cos(ANGLE))
    lat, lon, _ = frame.to_geodetic(north, east, 0.0)
    with netCDF4.Dataset(path, "w") as ds:
        for name, n in (("ocean_time", 2), ("s_rho", nz), ("eta_rho", ny), ("xi_rho", nx), ("eta_u", ny),
                        ("xi_u", nx - 1), ("eta_v", ny - 1), ("xi_v", nx)):
            ds.createDimension(name, n)
        t = ds.createVariable("ocean_time", "f8", ("ocean_time",))
        t.units = "seconds since 2020-01-01 00:00:00"
        t[:] = [0.0, 3600.0]
        for name, val in (("hc", 20.0), ("Vtransform", 2)):
            v = ds.createVariable(name, "f8" if name == "hc" else "i4", ())
            v[...] = val
        s = ds.createVariable("s_rho", "f8", ("s_rho",))
        s[:] = (np.arange(nz) - nz + 0.5) / nz
        cs = ds.createVariable("Cs_r", "f8", ("s_rho",))
        cs[:] = -((np.arange(nz)[::-1] + 0.5) / nz) ** 1.5
        for name, val in (("lat_rho", np.asarray(lat)), ("lon_rho", np.asarray(lon)),
                          ("angle", np.full((ny, nx), ANGLE)), ("h", 100.0 + 10.0 * ii),
                          ("mask_rho", np.where(ii >= nx - 2, 0.0, 1.0))):
            v = ds.createVariable(name, "f8", ("eta_rho", "xi_rho"))
            v[:] = val
        u = ds.createVariable("u", "f4", ("ocean_time", "s_rho", "eta_u", "xi_u"))
        u[:] = np.stack([np.full((nz, ny, nx - 1), 0.2), np.full((nz, ny, nx - 1), 0.4)])
        v = ds.createVariable("v", "f4", ("ocean_time", "s_rho", "eta_v", "xi_v"))
        v[:] = np.full((2, nz, ny - 1, nx), -0.1)
        zeta = ds.createVariable("zeta", "f4", ("ocean_time", "eta_rho", "xi_rho"))
        zeta[:] = 0.0
        # temperature linear in depth: needs the level depths, computed as ROMS does (Vtransform 2)
        h = 100.0 + 10.0 * ii
        z0 = (20.0 * s[:][:, None, None] + h[None] * cs[:][:, None, None]) / (20.0 + h)
        depth = -(100.0 + 10.0 * ii)[None] * z0
        temp = ds.createVariable("temp", "f4", ("ocean_time", "s_rho", "eta_rho", "xi_rho"))
        temp[:] = np.stack([12.0 - 0.05 * depth, 12.0 - 0.05 * depth])
        salt = ds.createVariable("salt", "f4", ("ocean_time", "s_rho", "eta_rho", "xi_rho"))
        salt[:] = 35.0


def test_roms_s_levels_staggered_and_rotated(tmp_path: Path) -> None:
    path = tmp_path / "roms_his.nc"
    _write_roms(path)
    src = open_ocean_model(path, tile_nodes=4)
    assert src.shape == (7, 9) and src.has_ts
    field = OceanField(src)
    frame = LocalFrame(60.0, 5.0)
    # the middle of cell (2..3, 3..4) in grid coordinates, at 30 m, half way between the two fields
    gi, gj = 3.5, 2.5
    e = 500.0 * (gi * math.cos(ANGLE) - gj * math.sin(ANGLE))
    n = 500.0 * (gi * math.sin(ANGLE) + gj * math.cos(ANGLE))
    lat, lon, _ = frame.geodetic_of(n, e, 0.0)
    fj, fi = src.index(np.array([lat]), np.array([lon]))
    assert (fj[0], fi[0]) == pytest.approx((gj, gi), abs=1e-3)
    t_mid = int(src.times_utc_ns[0]) + 1800 * 10**9
    s = field.sample(t_mid, lat, lon, 30.0)
    u, v = 0.3, -0.1  # along xi (mean of the two fields) and eta
    assert s.east_m_s[0] == pytest.approx(u * math.cos(ANGLE) - v * math.sin(ANGLE), abs=1e-5)
    assert s.north_m_s[0] == pytest.approx(u * math.sin(ANGLE) + v * math.cos(ANGLE), abs=1e-5)
    # linear in depth at every column, so linear between the s-levels: exact wherever 30 m lies
    assert s.temperature_c[0] == pytest.approx(12.0 - 0.05 * 30.0, abs=1e-4)
    # the masked columns (the last two) are land; their neighbours see the wet side's water
    gi = 8.0
    e = 500.0 * (gi * math.cos(ANGLE) - gj * math.sin(ANGLE))
    n = 500.0 * (gi * math.sin(ANGLE) + gj * math.cos(ANGLE))
    lat, lon, _ = frame.geodetic_of(n, e, 0.0)
    land = field.sample(t_mid, lat, lon, 10.0)
    assert land.land[0] and land.east_m_s[0] == 0.0
