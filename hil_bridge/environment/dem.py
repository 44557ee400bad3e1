"""Digital elevation models on disk: GEBCO-layout NetCDF and GeoTIFF in, local-NED tiles out and back.

Reading
-------
* :func:`read_gebco_netcdf`: the GEBCO grid layout: 1-D ``lat`` and ``lon`` (degrees, WGS84) and
  ``elevation[lat, lon]`` (metres, NEGATIVE below sea level). ``_FillValue``/masked cells become nan.
* :func:`read_geotiff`: band 1 of a GeoTIFF in a geographic CRS (EPSG:4326 or any lat/lon CRS) with
  elevation as above (GEBCO's GeoTIFFs, most national DEMs exported as lat/lon). Projected CRSs are
  refused: re-project with ``gdalwarp -t_srs EPSG:4326`` first.
* :func:`read_dem` picks by suffix (``.nc``; ``.tif``/``.tiff``).

Each takes an optional ``bbox`` (lat min, lat max, lon min, lon max) and then reads only the nodes
around it, so a global GEBCO grid is cut without loading it.

All give a :class:`GeodeticDem`: ascending ``lat``/``lon`` node vectors and ``depth_m[lat, lon]``
(positive DOWN, so land has negative depth: the seabed above the sea surface, which a glider meets).

From geodetic to the local frame
--------------------------------
:func:`resample_to_local` resamples the DEM onto a regular north/east grid of a fixed
:class:`~sim_core.environment.geodesy.LocalFrame` (rigorous topocentric pyproj transform of every
node, once, then bilinear interpolation in lat/lon). Everything downstream
(:class:`~sim_core.environment.bathymetry.TiledBathymetry`) is then index arithmetic in that frame.
A seabed depth is depth below the local sea surface; vehicles' NED ``d`` is treated the same way
(flat sea surface within the DEM: the tangent plane departs from the sea surface by ``r^2 / 2R``,
7.8 m at 10 km, which this project does not model).

Tile directories (written by ``tools/cut_dem.py``, read by :class:`DirectoryTileSource`)
-----------------------------------------------------------------------------------------
::

    <dir>/index.json           {"format": "glider-dem-tiles/1",
                                "frame": {"lat0_deg": .., "lon0_deg": .., "h0_m": ..},
                                "grid": {"north0_m", "east0_m", "dn_m", "de_m", "ni", "nj",
                                         "tile_nodes", "overlap_nodes"},
                                "dtype": "float32" | "float64",
                                "source": "<what it was cut from>",
                                "tiles": {"<ti>_<tj>": "tile_<ti>_<tj>.npy", ...}}
    <dir>/tile_<ti>_<tj>.npy   depth (m, positive down, nan = no data) of the nodes the tiling
                               assigns to that tile (core plus overlap, see
                               :mod:`sim_core.environment.bathymetry`); tiles with no data are
                               not written (absent = no seabed)

The frame in the index is the local frame the tiles are in; a world must use the same origin
(:func:`open_seabed` checks it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError
from sim_core.environment.bathymetry import (
    DEFAULT_OVERLAP_M,
    DEFAULT_TILE_M,
    ArrayTileSource,
    TiledBathymetry,
    TileGrid,
)
from sim_core.environment.geodesy import LocalFrame
from sim_core.environment.profile import EnvironmentProfile

__all__ = [
    "TILES_FORMAT",
    "BBox",
    "DirectoryTileSource",
    "GeodeticDem",
    "LocalDem",
    "bbox_of_extent",
    "open_profile_seabed",
    "open_seabed",
    "read_dem",
    "read_gebco_netcdf",
    "read_geotiff",
    "resample_to_local",
    "write_gebco_netcdf",
    "write_tiles",
]

TILES_FORMAT = "glider-dem-tiles/1"
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GeodeticDem:
    """Depth (m, positive down, nan = no data) at nodes ``lat[i]``, ``lon[j]`` (deg WGS84, ascending)."""

    lat_deg: FloatArray
    lon_deg: FloatArray
    depth_m: FloatArray
    source: str = "<dem>"

    def __post_init__(self) -> None:
        if self.lat_deg.ndim != 1 or self.lon_deg.ndim != 1 or self.lat_deg.size < 2 or self.lon_deg.size < 2:
            raise ConfigError(f"{self.source}: lat/lon: expected 1-D coordinate vectors of at least 2 nodes")
        if self.depth_m.shape != (self.lat_deg.size, self.lon_deg.size):
            raise ConfigError(
                f"{self.source}: elevation: expected shape {(self.lat_deg.size, self.lon_deg.size)} [lat, lon], "
                f"got {self.depth_m.shape}"
            )
        if np.any(np.diff(self.lat_deg) <= 0) or np.any(np.diff(self.lon_deg) <= 0):
            raise ConfigError(f"{self.source}: lat/lon: expected strictly monotonic coordinates")

    @property
    def centre(self) -> tuple[float, float]:
        """(lat, lon) of the middle of the DEM."""
        return (0.5 * float(self.lat_deg[0] + self.lat_deg[-1]), 0.5 * float(self.lon_deg[0] + self.lon_deg[-1]))


@dataclass(frozen=True)
class LocalDem:
    """A DEM resampled onto a regular grid of ``frame``: nodes at ``north0 + i*dn``, ``east0 + j*de``."""

    frame: LocalFrame
    north0_m: float
    east0_m: float
    dn_m: float
    de_m: float
    depth_m: FloatArray
    source: str = "<dem>"

    def tile_source(self, tile_size_m: float = DEFAULT_TILE_M, overlap_m: float = DEFAULT_OVERLAP_M) -> ArrayTileSource:
        return ArrayTileSource(self.depth_m, self.north0_m, self.east0_m, self.dn_m, self.de_m,
                               tile_size_m=tile_size_m, overlap_m=overlap_m)


def _ascending(lat: FloatArray, lon: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    if lat.size > 1 and lat[1] < lat[0]:
        lat, z = lat[::-1], z[::-1, :]
    if lon.size > 1 and lon[1] < lon[0]:
        lon, z = lon[::-1], z[:, ::-1]
    return np.ascontiguousarray(lat), np.ascontiguousarray(lon), np.ascontiguousarray(z)


BBox = tuple[float, float, float, float]
"""(lat min, lat max, lon min, lon max), degrees."""


def _index_range(coord: FloatArray, lo: float, hi: float) -> tuple[int, int]:
    """Index range ``[a, b)`` of an ascending or descending coordinate covering ``[lo, hi]`` plus one node."""
    asc = coord.size < 2 or coord[1] > coord[0]
    c = coord if asc else coord[::-1]
    if hi < c[0] or lo > c[-1]:
        return (0, 0)  # no overlap
    a = max(int(np.searchsorted(c, lo, side="right")) - 2, 0)
    b = min(int(np.searchsorted(c, hi, side="left")) + 2, c.size)
    return (a, b) if asc else (coord.size - b, coord.size - a)


def read_gebco_netcdf(path: str | Path, bbox: BBox | None = None) -> GeodeticDem:
    """A GEBCO-layout NetCDF (``lat``, ``lon``, ``elevation`` negative below sea level).

    ``bbox`` reads only the nodes covering it (plus one node each side): a global GEBCO grid is
    never read whole.
    """
    with _hdf5_lock():  # HDF5 is not thread-safe: runs built in threads (dask workers) read one at a time
        return _read_gebco_netcdf(str(path), bbox)


def _hdf5_lock() -> Any:
    """The lock xarray's own netCDF4 reads take (the ocean models read through xarray)."""
    from xarray.backends.locks import HDF5_LOCK

    return HDF5_LOCK


def _read_gebco_netcdf(name: str, bbox: BBox | None) -> GeodeticDem:
    import netCDF4

    try:
        ds = netCDF4.Dataset(name, "r")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{name}: file: expected a readable NetCDF file, got {exc}") from exc
    try:
        for var in ("lat", "lon", "elevation"):
            if var not in ds.variables:
                raise ConfigError(f"{name}: {var}: expected a variable named {var!r} (GEBCO layout), "
                                  f"got {sorted(ds.variables)}")
        lat = np.asarray(ds.variables["lat"][:], dtype=float)
        lon = np.asarray(ds.variables["lon"][:], dtype=float)
        elev = ds.variables["elevation"]
        if tuple(elev.dimensions) != (ds.variables["lat"].dimensions[0], ds.variables["lon"].dimensions[0]):
            raise ConfigError(f"{name}: elevation: expected dimensions (lat, lon), got {elev.dimensions}")
        i0, i1, j0, j1 = 0, lat.size, 0, lon.size
        if bbox is not None:
            i0, i1 = _index_range(lat, bbox[0], bbox[1])
            j0, j1 = _index_range(lon, bbox[2], bbox[3])
            if i1 - i0 < 2 or j1 - j0 < 2:
                raise ConfigError(f"{name}: lat/lon: expected the DEM to cover {bbox}, got lat "
                                  f"{lat.min()}..{lat.max()}, lon {lon.min()}..{lon.max()}")
        raw = elev[i0:i1, j0:j1]
        z: FloatArray = np.asarray(np.ma.filled(np.ma.asarray(raw, dtype=float), np.nan), dtype=float)
    finally:
        ds.close()
    lat, lon, z = _ascending(lat[i0:i1], lon[j0:j1], z)
    return GeodeticDem(lat, lon, -z, name)


def read_geotiff(path: str | Path, bbox: BBox | None = None) -> GeodeticDem:
    """Band 1 of a geographic-CRS GeoTIFF, elevation negative below sea level; nodata becomes nan.

    ``bbox`` reads only a window covering it (plus one pixel each side).
    """
    import rasterio
    from rasterio.errors import RasterioIOError
    from rasterio.windows import Window

    name = str(path)
    try:
        ds = rasterio.open(name)
    except RasterioIOError as exc:
        raise ConfigError(f"{name}: file: expected a readable GeoTIFF, got {exc}") from exc
    with ds:
        if ds.crs is None or not ds.crs.is_geographic:
            raise ConfigError(f"{name}: crs: expected a geographic (lat/lon) CRS such as EPSG:4326, got {ds.crs}")
        t = ds.transform
        if abs(t.b) > 1e-12 or abs(t.d) > 1e-12:
            raise ConfigError(f"{name}: transform: expected a north-up grid without rotation, got {tuple(t)[:6]}")
        # pixel centres (GDAL's transform maps pixel CORNERS)
        lon = t.c + t.a * (np.arange(ds.width) + 0.5)
        lat = t.f + t.e * (np.arange(ds.height) + 0.5)
        r0, r1, c0, c1 = 0, ds.height, 0, ds.width
        if bbox is not None:
            r0, r1 = _index_range(np.asarray(lat, float), bbox[0], bbox[1])
            c0, c1 = _index_range(np.asarray(lon, float), bbox[2], bbox[3])
            if r1 - r0 < 2 or c1 - c0 < 2:
                raise ConfigError(f"{name}: bounds: expected the DEM to cover {bbox}, got {tuple(ds.bounds)}")
        z = ds.read(1, masked=True, window=Window(c0, r0, c1 - c0, r1 - r0)).astype(float)
        z = np.ma.filled(z, np.nan)
    lat, lon, z = _ascending(np.asarray(lat[r0:r1], float), np.asarray(lon[c0:c1], float), np.asarray(z, float))
    return GeodeticDem(lat, lon, -z, name)


def read_dem(path: str | Path, bbox: BBox | None = None) -> GeodeticDem:
    """GEBCO NetCDF (``.nc``) or GeoTIFF (``.tif``, ``.tiff``) by suffix, optionally only around ``bbox``."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: file: expected an existing DEM file")
    suffix = p.suffix.lower()
    if suffix in (".nc", ".nc4", ".netcdf"):
        return read_gebco_netcdf(p, bbox)
    if suffix in (".tif", ".tiff", ".gtiff"):
        return read_geotiff(p, bbox)
    raise ConfigError(f"{p}: suffix: expected .nc (GEBCO NetCDF) or .tif/.tiff (GeoTIFF), got {suffix!r}")


def write_gebco_netcdf(path: str | Path, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike,
                       elevation_m: npt.ArrayLike, *, title: str = "", history: str = "") -> None:
    """Write a small GEBCO-layout NetCDF (for the shipped demo DEM and tests); int16-free, float32."""
    import netCDF4

    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    z = np.asarray(elevation_m, dtype=float)
    with netCDF4.Dataset(str(path), "w", format="NETCDF4") as ds:
        ds.createDimension("lat", lat.size)
        ds.createDimension("lon", lon.size)
        vlat = ds.createVariable("lat", "f8", ("lat",))
        vlat.units = "degrees_north"
        vlat.standard_name = "latitude"
        vlon = ds.createVariable("lon", "f8", ("lon",))
        vlon.units = "degrees_east"
        vlon.standard_name = "longitude"
        ve = ds.createVariable("elevation", "f4", ("lat", "lon"), zlib=True, complevel=9, fill_value=np.float32(-32767))
        ve.units = "m"
        ve.long_name = "Elevation relative to sea level (negative below)"
        vlat[:] = lat
        vlon[:] = lon
        ve[:] = np.ma.masked_invalid(z)
        ds.Conventions = "CF-1.6"
        ds.title = title
        ds.history = history


def resample_to_local(
    dem: GeodeticDem, frame: LocalFrame, spacing_m: float | None = None,
    extent_m: tuple[float, float, float, float] | None = None,
) -> LocalDem:
    """Resample ``dem`` onto a regular grid of ``frame`` (see the module docstring).

    ``spacing_m`` defaults to the DEM's own latitude spacing in metres (rounded to 0.1 m);
    ``extent_m`` = (north min, north max, east min, east max) defaults to the largest box inside the
    DEM's footprint. Nodes fall on whole multiples of the spacing in the frame (the origin is a node).
    """
    from scipy.interpolate import RegularGridInterpolator

    mn, _me = frame.metres_per_degree()
    if spacing_m is None:
        spacing_m = max(round(float(np.median(np.diff(dem.lat_deg))) * mn, 1), 0.1)
    if not (spacing_m > 0 and math.isfinite(spacing_m)):
        raise ConfigError(f"{dem.source}: spacing_m: expected a positive spacing, got {spacing_m}")
    if extent_m is None:
        # the footprint's edges in the local frame: take the box inside all four
        la, lo = dem.lat_deg, dem.lon_deg
        s_n, _s_e, _ = frame.to_ned(np.full(lo.size, la[0]), lo)
        n_n, _n_e, _ = frame.to_ned(np.full(lo.size, la[-1]), lo)
        _w_n, w_e, _ = frame.to_ned(la, np.full(la.size, lo[0]))
        _e_n, e_e, _ = frame.to_ned(la, np.full(la.size, lo[-1]))
        extent_m = (float(s_n.max()), float(n_n.min()), float(w_e.max()), float(e_e.min()))
    n_lo, n_hi, e_lo, e_hi = extent_m
    # nodes on whole multiples of the spacing from the origin: the origin itself is a node if covered
    n_lo = math.ceil(n_lo / spacing_m - 1e-9) * spacing_m
    e_lo = math.ceil(e_lo / spacing_m - 1e-9) * spacing_m
    if not (n_hi > n_lo + spacing_m and e_hi > e_lo + spacing_m):
        raise ConfigError(f"{dem.source}: extent: expected a box larger than one cell, got {extent_m}")
    ni = math.floor((n_hi - n_lo) / spacing_m) + 1
    nj = math.floor((e_hi - e_lo) / spacing_m) + 1
    north = n_lo + spacing_m * np.arange(ni)
    east = e_lo + spacing_m * np.arange(nj)
    interp = RegularGridInterpolator((dem.lat_deg, dem.lon_deg), dem.depth_m, bounds_error=False, fill_value=np.nan)
    z = np.empty((ni, nj))
    rows = max(1, 262_144 // nj)  # about 256k nodes at a time: bounded temporaries for large grids
    for r0 in range(0, ni, rows):
        nn, ee = np.meshgrid(north[r0 : r0 + rows], east, indexing="ij")
        lat, lon, _ = frame.to_geodetic(nn.ravel(), ee.ravel(), np.zeros(nn.size))
        z[r0 : r0 + rows] = interp(np.column_stack([lat, lon])).reshape(nn.shape)
    return LocalDem(frame, float(north[0]), float(east[0]), float(spacing_m), float(spacing_m), z, dem.source)


def bbox_of_extent(frame: LocalFrame, extent_m: tuple[float, float, float, float], margin_m: float = 500.0) -> BBox:
    """The lat/lon box around a local-frame extent (north min, north max, east min, east max), with a margin."""
    n_lo, n_hi, e_lo, e_hi = extent_m
    n = np.linspace(n_lo - margin_m, n_hi + margin_m, 21)
    e = np.linspace(e_lo - margin_m, e_hi + margin_m, 21)
    edge_n = np.concatenate([n, n, np.full(21, n[0]), np.full(21, n[-1])])
    edge_e = np.concatenate([np.full(21, e[0]), np.full(21, e[-1]), e, e])
    lat, lon, _ = frame.to_geodetic(edge_n, edge_e, 0.0)
    return (float(lat.min()), float(lat.max()), float(lon.min()), float(lon.max()))


def write_tiles(local: LocalDem, out_dir: str | Path, *, tile_size_m: float = DEFAULT_TILE_M,
                overlap_m: float = DEFAULT_OVERLAP_M, dtype: str = "float32") -> dict[str, Any]:
    """Cut ``local`` into a tile directory (format in the module docstring); returns the index written."""
    if dtype not in ("float32", "float64"):
        raise ConfigError(f"dtype: expected float32 or float64, got {dtype!r}")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: directory: expected a writable directory, got {exc.strerror}") from exc
    if (out / "index.json").exists() or any(out.glob("tile_*.npy")):
        raise ConfigError(f"{out}: directory: expected an empty or new directory (it holds tiles already)")
    src = local.tile_source(tile_size_m, overlap_m)
    g = src.grid
    tiles: dict[str, str] = {}
    nti, ntj = g.n_tiles
    for ti in range(nti):
        for tj in range(ntj):
            arr = src.load(ti, tj)
            if arr is None:
                continue
            fname = f"tile_{ti}_{tj}.npy"
            np.save(out / fname, arr.astype(dtype))
            tiles[f"{ti}_{tj}"] = fname
    index = {
        "format": TILES_FORMAT,
        "frame": {"lat0_deg": local.frame.lat0_deg, "lon0_deg": local.frame.lon0_deg, "h0_m": local.frame.h0_m},
        "grid": {"north0_m": g.north0_m, "east0_m": g.east0_m, "dn_m": g.dn_m, "de_m": g.de_m, "ni": g.ni,
                 "nj": g.nj, "tile_nodes": g.tile_nodes, "overlap_nodes": g.overlap_nodes},
        "dtype": dtype,
        "source": local.source,
        "tiles": tiles,
    }
    (out / "index.json").write_text(json.dumps(index, indent=1) + "\n")
    return index


class DirectoryTileSource:
    """Tiles from a directory written by :func:`write_tiles` / ``tools/cut_dem.py``, read one at a time."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        ipath = self.directory / "index.json"
        name = str(ipath)
        try:
            index = json.loads(ipath.read_text())
        except OSError as exc:
            raise ConfigError(f"{name}: file: expected a tile index (cut one with tools/cut_dem.py), "
                              f"got {exc.strerror}") from exc
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{name}: json: expected valid JSON, got {exc.msg} at line {exc.lineno}") from exc
        if not isinstance(index, dict) or index.get("format") != TILES_FORMAT:
            got = index.get("format") if isinstance(index, dict) else type(index).__name__
            raise ConfigError(f"{name}: format: expected {TILES_FORMAT!r}, got {got!r}")
        try:
            fr = index["frame"]
            self.frame = LocalFrame(float(fr["lat0_deg"]), float(fr["lon0_deg"]), float(fr.get("h0_m", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{name}: frame: expected lat0_deg, lon0_deg (and h0_m), got {exc}") from exc
        try:
            gd = index["grid"]
            self._grid = TileGrid(
                float(gd["north0_m"]), float(gd["east0_m"]), float(gd["dn_m"]), float(gd["de_m"]), int(gd["ni"]),
                int(gd["nj"]), int(gd["tile_nodes"]), int(gd["overlap_nodes"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{name}: grid: expected north0_m, east0_m, dn_m, de_m, ni, nj, tile_nodes, "
                              f"overlap_nodes, got {exc}") from exc
        tiles = index.get("tiles")
        if not isinstance(tiles, dict):
            raise ConfigError(f"{name}: tiles: expected an object of '<ti>_<tj>': file name")
        self.tiles: dict[str, str] = {str(k): str(v) for k, v in tiles.items()}
        self.source = str(index.get("source", ""))
        self.loads = 0

    @property
    def grid(self) -> TileGrid:
        return self._grid

    def load(self, ti: int, tj: int) -> FloatArray | None:
        fname = self.tiles.get(f"{ti}_{tj}")
        if fname is None:
            return None
        path = self.directory / fname
        try:
            arr = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{path}: file: expected a readable .npy tile, got {exc}") from exc
        r0, r1 = self._grid.tile_rows(ti)
        c0, c1 = self._grid.tile_cols(tj)
        if arr.shape != (r1 - r0, c1 - c0):
            raise ConfigError(f"{path}: shape: expected {(r1 - r0, c1 - c0)} from the index, got {arr.shape}")
        self.loads += 1
        return np.asarray(arr, dtype=np.float64)


def open_seabed(
    path: str | Path, frame: LocalFrame, *, max_tiles: int = 16, spacing_m: float | None = None,
    tile_size_m: float = DEFAULT_TILE_M, overlap_m: float = DEFAULT_OVERLAP_M, origin_tolerance_m: float = 0.01,
) -> TiledBathymetry:
    """A seabed for a world in ``frame``: from a tile directory (its frame must match), or a DEM file.

    A DEM file is resampled in memory onto ``frame`` (fine for DEMs of a few hundred km^2; cut larger
    ones into a tile directory with ``tools/cut_dem.py --origin`` at the world's origin).
    """
    p = Path(path)
    if p.is_dir():
        src = DirectoryTileSource(p)
        n, e, d = frame.ned_of(src.frame.lat0_deg, src.frame.lon0_deg, src.frame.h0_m)
        if math.hypot(n, e) > origin_tolerance_m or abs(d) > origin_tolerance_m:
            raise ConfigError(
                f"{p / 'index.json'}: frame: expected the world's origin ({frame.lat0_deg}, {frame.lon0_deg}), got "
                f"({src.frame.lat0_deg}, {src.frame.lon0_deg}); cut the tiles again with --origin"
            )
        return TiledBathymetry(src, max_tiles)
    local = resample_to_local(read_dem(p), frame, spacing_m)
    return TiledBathymetry(local.tile_source(tile_size_m, overlap_m), max_tiles)


def open_profile_seabed(profile: EnvironmentProfile, frame: LocalFrame | None = None) -> TiledBathymetry | None:
    """The seabed an environment profile names (None if it names none), in ``frame`` (default: its origin).

    Without a ``[seabed]`` but with an ``[ocean_model]`` (``seabed = true``), the model's depth ``h``.
    """
    spec = profile.seabed
    if spec is None:
        ocean = profile.ocean_model
        if ocean is None or not ocean.seabed:
            return None
        # no finer DEM: the ocean model's own seabed depth h (issue 13)
        from hil_bridge.environment.ocean_model import ocean_model_seabed, open_ocean_model, resolve_ocean_path

        src = open_ocean_model(resolve_ocean_path(ocean), tile_nodes=ocean.tile_nodes)
        return ocean_model_seabed(src, frame or profile.frame(), spacing_m=ocean.seabed_spacing_m,
                                  half_size_m=ocean.seabed_half_size_m)
    return open_seabed(spec.path, frame or profile.frame(), max_tiles=spec.max_tiles, spacing_m=spec.spacing_m,
                       tile_size_m=spec.tile_size_m, overlap_m=spec.overlap_m)
