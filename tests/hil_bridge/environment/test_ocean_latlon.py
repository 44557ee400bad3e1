"""A CF file on a regular lat/lon grid in the CMEMS layout (``uo``/``vo``, ``thetao``/``so``, longitudes 0-360).

Written here with xarray (no such file is in the shared data): east/north velocities need no rotation,
a query at a negative longitude finds the 0-360 grid, and bilinear values between nodes are checked by hand.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_bridge.environment.ocean_model import open_ocean_model
from sim_core.environment.ocean_field import OceanField


def _write(path: Path) -> None:
    import pandas as pd
    import xarray as xr

    lat = np.arange(40.0, 42.01, 0.25)
    lon = np.arange(350.0, 352.01, 0.25)  # 10 W to 8 W as 0-360
    depth = np.array([0.5, 10.0, 50.0])
    time = pd.date_range("2024-03-01", periods=2, freq="6h")
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    u = np.stack([np.stack([la - 40.0 + k + 0.1 * d for d in range(3)]) for k in range(2)])  # depends on lat
    v = np.stack([np.stack([(lo - 350.0) * 0.5 + 0.0 * d for d in range(3)]) for _ in range(2)])
    u[:, 2, :2, :2] = np.nan  # a deep hole: below the seabed in one corner
    ds = xr.Dataset(
        {"uo": (("time", "depth", "latitude", "longitude"), u.astype("f4"),
                {"standard_name": "eastward_sea_water_velocity", "units": "m s-1"}),
         "vo": (("time", "depth", "latitude", "longitude"), v.astype("f4"),
                {"standard_name": "northward_sea_water_velocity", "units": "m s-1"}),
         "thetao": (("time", "depth", "latitude", "longitude"), np.full(u.shape, 12.5, "f4"),
                    {"standard_name": "sea_water_potential_temperature"}),
         "so": (("time", "depth", "latitude", "longitude"), np.full(u.shape, 36.0, "f4"),
                {"standard_name": "sea_water_salinity"})},
        coords={"time": time, "depth": ("depth", depth, {"positive": "down", "units": "m"}),
                "latitude": ("latitude", lat, {"units": "degrees_north"}),
                "longitude": ("longitude", lon, {"units": "degrees_east"})},
    )
    ds.to_netcdf(path, engine="netcdf4")


def test_latlon_cf_grid(tmp_path: Path) -> None:
    path = tmp_path / "cmems.nc"
    _write(path)
    src = open_ocean_model(path, tile_nodes=4)
    field = OceanField(src)
    t0 = int(src.times_utc_ns[0])
    # a node, at a level: exact (u = lat - 40 + 0.1 * level, v = (lon - 350) / 2)
    s = field.sample(t0, 41.0, -9.0, 10.0)
    assert s.east_m_s[0] == pytest.approx(1.0 + 0.1, abs=1e-6) and s.north_m_s[0] == pytest.approx(0.5, abs=1e-6)
    assert s.temperature_c[0] == pytest.approx(12.5) and s.salinity[0] == pytest.approx(36.0)
    # between nodes, between levels (5.25 m: half way from 0.5 to 10) and between fields (3 h: half way)
    s = field.sample(t0 + 3 * 3600 * 10**9, 41.1, -8.9, 5.25)
    assert s.east_m_s[0] == pytest.approx(1.1 + 0.5 + 0.05, abs=1e-5)
    assert s.north_m_s[0] == pytest.approx(0.55, abs=1e-5)
    # under the deepest wet level of the hole's columns the level above holds
    s = field.sample(t0, 40.0, -10.0, 50.0)
    assert s.east_m_s[0] == pytest.approx(0.0 + 0.1, abs=1e-6)
    # off the grid: land-like, zero current
    s = field.sample(t0, 45.0, -9.0, 1.0)
    assert s.land[0] and s.east_m_s[0] == 0.0
