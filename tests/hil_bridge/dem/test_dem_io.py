"""DEM files: GEBCO NetCDF and GeoTIFF readers, resampling to the local frame, tile directories, cut_dem."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.environment.dem import (
    DirectoryTileSource,
    GeodeticDem,
    open_seabed,
    read_dem,
    read_gebco_netcdf,
    read_geotiff,
    resample_to_local,
    write_gebco_netcdf,
    write_tiles,
)
from hil_bridge.errors import ConfigError
from hil_bridge.paths import PROFILES_DIR
from sim_core.environment.bathymetry import TiledBathymetry
from sim_core.environment.geodesy import LocalFrame

REPO = Path(__file__).resolve().parents[3]
SHIPPED = PROFILES_DIR / "bathymetry" / "conception_bay_shelf.nc"
LAT = np.linspace(47.45, 47.55, 41)
LON = np.linspace(-53.08, -52.92, 49)


def _linear_elevation(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    # linear in lat and lon: bilinear interpolation reproduces it exactly anywhere
    return -(50.0 + 900.0 * (lat - 47.45) + 300.0 * (lon + 53.08))


def _write_nc(path: Path, *, descending: bool = False) -> None:
    lat = LAT[::-1] if descending else LAT
    z = _linear_elevation(lat[:, None], LON[None, :])
    z[0, 0] = np.nan  # one no-data node
    write_gebco_netcdf(path, lat, LON, z)


def _write_tif(path: Path, crs: str = "EPSG:4326") -> None:
    import rasterio
    from affine import Affine

    step_lat = LAT[1] - LAT[0]
    step_lon = LON[1] - LON[0]
    # north-up: row 0 is the northernmost; the transform maps pixel corners, nodes are pixel centres
    z = _linear_elevation(LAT[::-1, None], LON[None, :]).astype(np.float32)
    z[-1, 0] = -9999.0  # nodata at the south-west node
    t = Affine(step_lon, 0.0, LON[0] - step_lon / 2, 0.0, -step_lat, LAT[-1] + step_lat / 2)
    with rasterio.open(path, "w", driver="GTiff", height=z.shape[0], width=z.shape[1], count=1, dtype="float32",
                       crs=crs, transform=t, nodata=-9999.0) as ds:
        ds.write(z, 1)


def test_gebco_netcdf_reads_depth_positive_down(tmp_path: Path) -> None:
    for desc in (False, True):
        p = tmp_path / f"g{desc}.nc"
        _write_nc(p, descending=desc)
        dem = read_gebco_netcdf(p)
        assert np.allclose(dem.lat_deg, LAT) and np.allclose(dem.lon_deg, LON)  # ascending either way
        want = -_linear_elevation(LAT[:, None], LON[None, :])
        ok = ~np.isnan(dem.depth_m)
        # float32 storage: 1e-4 m at ~100 m depth
        assert np.max(np.abs(dem.depth_m[ok] - want[ok])) < 1e-4
        assert np.sum(~ok) == 1


def test_netcdf_reads_from_many_threads_at_once_agree(tmp_path: Path) -> None:
    # campaign runs are built in a dask worker's threads; HDF5 is not thread-safe, so reads take a lock
    # (xarray's, which the ocean models' reads take too): without it concurrent reads can crash the process
    from concurrent.futures import ThreadPoolExecutor

    p = tmp_path / "g.nc"
    _write_nc(p)
    with ThreadPoolExecutor(max_workers=6) as pool:
        dems = list(pool.map(lambda _: read_gebco_netcdf(p), range(24)))
    first = dems[0].depth_m
    assert all(np.array_equal(d.depth_m, first, equal_nan=True) for d in dems)
    assert np.sum(np.isnan(first)) == 1


def test_geotiff_reads_the_same_nodes(tmp_path: Path) -> None:
    p = tmp_path / "g.tif"
    _write_tif(p)
    dem = read_geotiff(p)
    assert np.allclose(dem.lat_deg, LAT, atol=1e-9) and np.allclose(dem.lon_deg, LON, atol=1e-9)
    want = -_linear_elevation(LAT[:, None], LON[None, :])
    assert math.isnan(dem.depth_m[0, 0])  # nodata
    assert np.nanmax(np.abs(dem.depth_m - want)) < 1e-4
    assert read_dem(p).depth_m.shape == dem.depth_m.shape


def test_bad_dem_files_are_one_line_config_errors(tmp_path: Path) -> None:
    import netCDF4

    bad = tmp_path / "nolat.nc"
    with netCDF4.Dataset(bad, "w") as ds:
        ds.createDimension("y", 2)
        ds.createDimension("x", 2)
        ds.createVariable("y", "f8", ("y",))[:] = [0, 1]
        ds.createVariable("elevation", "f4", ("y", "x"))[:] = np.zeros((2, 2))
    cases = [
        (bad, "nolat.nc: lat"),
        (tmp_path / "missing.nc", "missing.nc: file"),
        (tmp_path / "x.xyz", "x.xyz"),
    ]
    (tmp_path / "x.xyz").write_text("1 2 3\n")
    (tmp_path / "junk.nc").write_text("not netcdf")
    cases.append((tmp_path / "junk.nc", "junk.nc: file"))
    utm = tmp_path / "utm.tif"
    _write_tif(utm, crs="EPSG:32622")
    cases.append((utm, "utm.tif: crs"))
    for path, field in cases:
        with pytest.raises(ConfigError) as ei:
            read_dem(path)
        msg = str(ei.value)
        assert "\n" not in msg and field in msg, msg


def test_resampled_grid_is_exact_for_a_linear_dem_and_has_the_origin_as_a_node(tmp_path: Path) -> None:
    p = tmp_path / "g.nc"
    write_gebco_netcdf(p, LAT, LON, _linear_elevation(LAT[:, None], LON[None, :]))
    frame = LocalFrame(47.5, -53.0)
    local = resample_to_local(read_dem(p), frame, 40.0)
    assert local.north0_m % 40.0 == pytest.approx(0.0, abs=1e-6) or local.north0_m % 40.0 == pytest.approx(40.0)
    ni, nj = local.depth_m.shape
    rng = np.random.default_rng(0)
    i = rng.integers(0, ni, 300)
    j = rng.integers(0, nj, 300)
    lat, lon, _ = frame.to_geodetic(local.north0_m + i * 40.0, local.east0_m + j * 40.0, 0.0)
    want = -_linear_elevation(lat, lon)
    assert not np.any(np.isnan(local.depth_m[i, j]))  # the default extent lies inside the footprint
    assert np.max(np.abs(local.depth_m[i, j] - want)) < 1e-4  # float32 source values


def test_tiles_round_trip_and_missing_tiles_are_no_seabed(tmp_path: Path) -> None:
    p = tmp_path / "g.nc"
    write_gebco_netcdf(p, LAT, LON, _linear_elevation(LAT[:, None], LON[None, :]))
    frame = LocalFrame(47.5, -53.0)
    local = resample_to_local(read_dem(p), frame, 50.0)
    z = local.depth_m.copy()
    z[:40, :40] = np.nan  # a no-data corner: its tile is not written
    local = type(local)(frame, local.north0_m, local.east0_m, 50.0, 50.0, z, "test")
    index = write_tiles(local, tmp_path / "tiles", tile_size_m=1000.0, overlap_m=100.0, dtype="float64")
    assert "0_0" not in index["tiles"] and len(index["tiles"]) > 10
    src = DirectoryTileSource(tmp_path / "tiles")
    b = TiledBathymetry(src, max_tiles=4)
    ii, jj = np.meshgrid(np.arange(z.shape[0]), np.arange(z.shape[1]), indexing="ij")
    got = b.depth_many(local.north0_m + ii * 50.0, local.east0_m + jj * 50.0)
    assert np.array_equal(np.isnan(got), np.isnan(z))
    assert np.array_equal(got[~np.isnan(z)], z[~np.isnan(z)])  # float64 tiles: bit-exact
    # writing over an existing tile directory is refused
    with pytest.raises(ConfigError, match="holds tiles already"):
        write_tiles(local, tmp_path / "tiles")


def test_bad_tile_directories_are_config_errors(tmp_path: Path) -> None:
    d = tmp_path / "t"
    d.mkdir()
    with pytest.raises(ConfigError, match=r"index\.json: file"):
        DirectoryTileSource(d)
    (d / "index.json").write_text("{not json")
    with pytest.raises(ConfigError, match=r"index\.json: json"):
        DirectoryTileSource(d)
    (d / "index.json").write_text(json.dumps({"format": "other/1"}))
    with pytest.raises(ConfigError, match=r"index\.json: format"):
        DirectoryTileSource(d)
    frame = LocalFrame(47.5, -53.0)
    good = tmp_path / "good"
    z = np.full((60, 60), 50.0)
    from hil_bridge.environment.dem import LocalDem

    write_tiles(LocalDem(frame, 0.0, 0.0, 50.0, 50.0, z), good, tile_size_m=1000.0)
    idx = json.loads((good / "index.json").read_text())
    del idx["grid"]["ni"]
    (good / "index.json").write_text(json.dumps(idx))
    with pytest.raises(ConfigError, match=r"index\.json: grid"):
        DirectoryTileSource(good)
    # a tile whose shape disagrees with the index
    idx["grid"]["ni"] = 60
    (good / "index.json").write_text(json.dumps(idx))
    np.save(good / "tile_0_0.npy", np.zeros((3, 3)))
    with pytest.raises(ConfigError, match=r"tile_0_0\.npy: shape"):
        TiledBathymetry(DirectoryTileSource(good)).depth(10.0, 10.0)
    # tiles cut for another origin are refused by a world at this one
    with pytest.raises(ConfigError, match="frame"):
        open_seabed(good, LocalFrame(47.6, -53.0))


def test_cut_dem_subprocess_tiles_read_back_to_the_source_depths(tmp_path: Path) -> None:
    out = tmp_path / "tiles"
    r = subprocess.run(
        [sys.executable, str(REPO / "tools" / "cut_dem.py"), str(SHIPPED), str(out), "--origin", "47.5,-53.0",
         "--spacing", "100", "--tile-size", "1500", "--overlap", "100"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("cut_dem: ") and len(r.stdout.strip().splitlines()) == 1
    index = json.loads((out / "index.json").read_text())
    assert index["grid"]["tile_nodes"] == 15 and index["grid"]["overlap_nodes"] == 1
    frame = LocalFrame(47.5, -53.0)
    tiled = open_seabed(out, frame, max_tiles=4)
    ref = resample_to_local(read_dem(SHIPPED), frame, 100.0)  # the same resampling, kept whole in memory
    ii, jj = np.meshgrid(np.arange(ref.depth_m.shape[0]), np.arange(ref.depth_m.shape[1]), indexing="ij")
    got = tiled.depth_many(ref.north0_m + ii * 100.0, ref.east0_m + jj * 100.0)
    # float32 tiles of depths up to ~200 m: exact after rounding to float32, within 3e-5 m of the source
    assert np.array_equal(got, ref.depth_m.astype(np.float32).astype(np.float64))
    assert np.nanmax(np.abs(got - ref.depth_m)) < 3e-5
    # and at the geodetic DEM's own nodes the tiles agree with the DEM (bilinear of a smooth shelf, 100 m cells)
    dem = read_dem(SHIPPED)
    la, lo = np.meshgrid(dem.lat_deg[60:200:7], dem.lon_deg[60:300:7], indexing="ij")
    n, e, _ = frame.to_ned(la.ravel(), lo.ravel())
    diff = tiled.depth_many(n, e) - dem.depth_m[60:200:7, 60:300:7].ravel()
    assert np.nanpercentile(np.abs(diff), 95) < 1.0  # metres; mounds are 400 m across, cells 100 m


def test_cut_dem_errors_are_one_line(tmp_path: Path) -> None:
    for args, needle in [
        ([str(tmp_path / "none.nc"), str(tmp_path / "o")], "none.nc: file"),
        ([str(SHIPPED), str(tmp_path / "o"), "--origin", "47.5"], "--origin"),
        ([str(SHIPPED), str(tmp_path / "o"), "--spacing", "-3"], "--spacing"),
    ]:
        r = subprocess.run([sys.executable, str(REPO / "tools" / "cut_dem.py"), *args],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2
        assert len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


def test_shipped_dem_is_small_and_has_a_shelf_for_the_dvl() -> None:
    assert SHIPPED.stat().st_size < 1_000_000
    frame = LocalFrame(47.5, -53.0)
    b = open_seabed(SHIPPED, frame, spacing_m=100.0)
    assert 20.0 < b.depth(0.0, 0.0) < 60.0
    # a 6 km x 10 km box around the origin (a canned dive's footprint): nearly all shallower than 60 m
    n, e = np.meshgrid(np.arange(-2500.0, 2500.0, 100.0), np.arange(-5000.0, 5000.0, 100.0), indexing="ij")
    d = b.depth_many(n, e)
    assert np.mean((d > 5.0) & (d < 60.0)) > 0.9
    # and deep water elsewhere: the bay floor to the north reaches ~200 m
    assert b.depth(12_000.0, 0.0) > 150.0


def test_shipped_dem_is_reproduced_by_its_script(tmp_path: Path) -> None:
    out = tmp_path / "again.nc"
    r = subprocess.run([sys.executable, str(REPO / "tools" / "make_demo_dem.py"), str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    a = read_gebco_netcdf(out)
    b = read_gebco_netcdf(SHIPPED)
    assert np.array_equal(a.depth_m, b.depth_m) and np.array_equal(a.lat_deg, b.lat_deg)


def test_geodetic_dem_validates_shapes() -> None:
    with pytest.raises(ConfigError, match="elevation"):
        GeodeticDem(LAT, LON, np.zeros((3, 3)), "x.nc")


def test_bbox_reads_only_the_covering_nodes(tmp_path: Path) -> None:
    nc = tmp_path / "g.nc"
    tif = tmp_path / "g.tif"
    _write_nc(nc, descending=True)
    _write_tif(tif)
    bbox = (47.48, 47.51, -53.02, -52.97)
    for path in (nc, tif):
        full = read_dem(path)
        part = read_dem(path, bbox)
        # covers the box with at most a node or two to spare on each side, and is a slice of the full read
        assert part.lat_deg[0] <= bbox[0] and part.lat_deg[-1] >= bbox[1]
        assert part.lon_deg[0] <= bbox[2] and part.lon_deg[-1] >= bbox[3]
        assert part.lat_deg.size < full.lat_deg.size / 2 and part.lon_deg.size < full.lon_deg.size / 2
        i0 = int(np.argmin(np.abs(full.lat_deg - part.lat_deg[0])))
        j0 = int(np.argmin(np.abs(full.lon_deg - part.lon_deg[0])))
        sl = full.depth_m[i0 : i0 + part.lat_deg.size, j0 : j0 + part.lon_deg.size]
        assert np.array_equal(sl, part.depth_m, equal_nan=True)
    with pytest.raises(ConfigError, match="cover"):
        read_dem(nc, (10.0, 11.0, 0.0, 1.0))


def test_cut_dem_with_extent_reads_a_window_and_matches_the_in_memory_resampling(tmp_path: Path) -> None:
    out = tmp_path / "part"
    r = subprocess.run(
        [sys.executable, str(REPO / "tools" / "cut_dem.py"), str(SHIPPED), str(out), "--origin", "47.5,-53.0",
         "--spacing", "50", "--extent=-2000,3000,-4000,4000", "--float64"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    frame = LocalFrame(47.5, -53.0)
    ref = resample_to_local(read_dem(SHIPPED), frame, 50.0, (-2000.0, 3000.0, -4000.0, 4000.0))
    tiled = open_seabed(out, frame)
    assert tiled.grid.ni == ref.depth_m.shape[0] and tiled.grid.nj == ref.depth_m.shape[1]
    rng = np.random.default_rng(3)
    n = rng.uniform(-2000.0, 3000.0, 2000)
    e = rng.uniform(-4000.0, 4000.0, 2000)
    want = TiledBathymetry(ref.tile_source()).depth_many(n, e)
    # the windowed read interpolates the same DEM nodes: identical depths (float64 tiles)
    assert np.max(np.abs(tiled.depth_many(n, e) - want)) < 1e-9


def test_ray_casts_agree_between_tile_directory_and_memory(tmp_path: Path) -> None:
    frame = LocalFrame(47.5, -53.0)
    local = resample_to_local(read_dem(SHIPPED), frame, 50.0, (-3000.0, 3000.0, -3000.0, 3000.0))
    write_tiles(local, tmp_path / "t", dtype="float64")
    on_disk = open_seabed(tmp_path / "t", frame, max_tiles=2)  # fewer tiles than a beam batch touches
    in_memory = TiledBathymetry(local.tile_source())
    rng = np.random.default_rng(5)
    o = np.column_stack([rng.uniform(-2500, 2500, 400), rng.uniform(-2500, 2500, 400), rng.uniform(0, 20, 400)])
    d = np.column_stack([rng.normal(0, 0.5, 400), rng.normal(0, 0.5, 400), np.ones(400)])
    d /= np.linalg.norm(d, axis=1)[:, None]
    a = on_disk.raycast_many(o, d, 200.0)
    b = in_memory.raycast_many(o, d, 200.0)
    assert np.sum(~np.isnan(a)) > 300
    assert np.array_equal(a, b, equal_nan=True)
