"""Ocean-model output (NetCDF, xarray's netCDF4 engine) as tiles for :mod:`sim_core.environment.ocean_field`.

Layouts recognised (by CF standard names first, then the usual variable names):

* CF z-level files on a regular **projected** grid (NorKyst-800m's ``*_ZDEPTHS_*`` files: 1-D ``X``/``Y``
  ``projection_{x,y}_coordinate`` and a ``grid_mapping`` with a ``proj4`` string or CF projection
  attributes). ``x_sea_water_velocity``/``y_sea_water_velocity`` are along the grid's axes and are
  rotated to east/north here, node by node, by the angle of the grid's x axis from east computed
  with pyproj from the grid's projection.
* CF z-level files on a regular **lat/lon** grid (HYCOM ``water_u``/``water_v``, CMEMS ``uo``/``vo``,
  both ``eastward_``/``northward_sea_water_velocity``: no rotation).
* **ROMS** native history files on s-levels (``s_rho``, ``Cs_r``, ``hc``, ``h``, ``zeta``,
  ``Vtransform``; ``u`` on ``xi_u``/``eta_u``, ``v`` on ``xi_v``/``eta_v`` averaged to rho points;
  ``angle`` rotates xi/eta to east/north; ``lat_rho``/``lon_rho`` curvilinear, indexed by linear
  interpolation over the nodes' triangulation). Level depths per column follow ROMS's
  ``Vtransform`` 1 or 2 (Shchepetkin & McWilliams; myroms.org wiki "Vertical S-coordinate").

The file is opened lazily; each tile of one time slice is read when first needed and at most
``max_tiles`` are kept (:class:`sim_core.environment.ocean_field.OceanField`), so memory is bounded
whatever the file's size. Masked (``_FillValue``) cells are land or below the seabed (nan).
Temperature is used as given (a model's potential temperature differs from the in-situ one by
under 0.05 degC above 500 m).

Paths in environment profiles: ``file = "@shared/..."`` is resolved against ``$HIL_BRIDGE_SHARED``
when set, else the ``shared/`` folder beside the repository (where this project keeps its real data);
any other relative path is relative to the profile file.
"""

from __future__ import annotations

import math
import os
import warnings
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError
from sim_core.environment.bathymetry import ArrayTileSource, TiledBathymetry
from sim_core.environment.geodesy import LocalFrame
from sim_core.environment.ocean_field import OceanCurrentSource, OceanField, OceanTile
from sim_core.environment.profile import EnvironmentProfile, OceanModelSpec

__all__ = [
    "SHARED_ENV",
    "XarrayOceanSource",
    "env_current_source",
    "grid_x_axis_angle_rad",
    "ocean_model_seabed",
    "open_ocean_model",
    "profile_ocean_field",
    "resolve_ocean_path",
]

FloatArray = npt.NDArray[np.float64]
SHARED_ENV = "HIL_BRIDGE_SHARED"
_R_EARTH = 6371000.0
_VELOCITY_PAIRS = (
    ("eastward_sea_water_velocity", "northward_sea_water_velocity", False),
    ("x_sea_water_velocity", "y_sea_water_velocity", True),
    ("sea_water_x_velocity", "sea_water_y_velocity", True),
)
_VELOCITY_NAMES = (("uo", "vo", False), ("water_u", "water_v", False), ("u", "v", True))
_TEMPERATURE = ("sea_water_potential_temperature", "sea_water_temperature", "sea_water_conservative_temperature")
_SALINITY = ("sea_water_salinity", "sea_water_practical_salinity", "sea_water_absolute_salinity")


def resolve_ocean_path(spec: OceanModelSpec) -> Path:
    """The file an ``[ocean_model]`` entry names (see the module docstring for ``@shared/``)."""
    text = spec.file
    if text.startswith("@shared/"):
        env = os.environ.get(SHARED_ENV)
        root = Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared"
        return root / text.removeprefix("@shared/")
    p = Path(text)
    return p if p.is_absolute() else spec.base_dir / p


def grid_x_axis_angle_rad(to_geo: Any, x: FloatArray, y: FloatArray, step_m: float = 10.0) -> FloatArray:
    """Angle (rad, counter-clockwise from east) of the grid's +x axis at projected points.

    ``to_geo`` transforms projected (x, y) to (lon, lat) degrees. The direction of a small step along
    +x, measured on the sphere (east = dlon cos(lat), north = dlat); the grid is conformal, so +y is
    90 degrees counter-clockwise from it.
    """
    lon0, lat0 = to_geo.transform(x, y)
    lon1, lat1 = to_geo.transform(x + step_m, y)
    de = np.radians(np.asarray(lon1) - np.asarray(lon0)) * np.cos(np.radians(lat0))
    dn = np.radians(np.asarray(lat1) - np.asarray(lat0))
    return np.arctan2(dn, de)


def _find(ds: Any, names: tuple[str, ...], dims_like: tuple[Any, ...] | None = None) -> str | None:
    for v in ds.data_vars:
        if ds[v].attrs.get("standard_name") in names and (dims_like is None or ds[v].dims == dims_like):
            return str(v)
    return None


class XarrayOceanSource:
    """An ocean-model file as an :class:`~sim_core.environment.ocean_field.OceanSource` (see the module docstring)."""

    def __init__(self, path: str | Path, *, tile_nodes: int = 48) -> None:
        import xarray as xr

        self.path = Path(path)
        self.name = self.path.name
        self.tile_nodes = int(tile_nodes)
        try:
            self.ds = xr.open_dataset(self.path, engine="netcdf4")
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{self.path}: cannot open as NetCDF: {exc}") from None
        ds = self.ds
        if "s_rho" in ds.dims and "xi_u" in ds.dims and "angle" in ds:
            self._init_roms()
        else:
            self._init_cf()

    # ------------------------------------------------------------------ layouts
    def _init_cf(self) -> None:
        from pyproj import CRS, Transformer

        ds = self.ds
        u_name = v_name = None
        rotate = False
        for su, sv, rot in _VELOCITY_PAIRS:
            u_name, v_name = _find(ds, (su,)), _find(ds, (sv,))
            if u_name and v_name:
                rotate = rot
                break
        else:
            for nu, nv, rot in _VELOCITY_NAMES:
                if nu in ds and nv in ds:
                    u_name, v_name, rotate = nu, nv, rot
                    break
        if not u_name or not v_name:
            raise ConfigError(f"{self.path}: no sea-water velocity variables (CF standard names "
                              "eastward_/northward_ or x_/y_sea_water_velocity, or uo/vo, water_u/water_v)")
        u = ds[u_name]
        if u.ndim != 4:
            raise ConfigError(f"{self.path}: {u_name}: expected dimensions (time, depth, y, x), got {u.dims}")
        tdim, zdim, ydim, xdim = (str(d) for d in u.dims)
        self.u_name, self.v_name, self.dims = u_name, v_name, (tdim, zdim, ydim, xdim)
        self.t_name = _find(ds, _TEMPERATURE, u.dims)
        self.s_name = _find(ds, _SALINITY, u.dims)
        self.has_ts = self.t_name is not None and self.s_name is not None
        self.times_utc_ns = self._times(ds[tdim])
        z = np.asarray(ds[zdim].values, dtype=float)
        if ds[zdim].attrs.get("positive", "down") == "up" or (z.size > 1 and np.all(z <= 0) and z.min() < 0):
            z = -z
        self._z_order = np.argsort(z)
        self.levels_m = z[self._z_order]
        xs = np.asarray(ds[xdim].values, dtype=float)
        ys = np.asarray(ds[ydim].values, dtype=float)
        self.shape = (ys.size, xs.size)
        for name, c in (("x", xs), ("y", ys)):
            d = np.diff(c)
            if c.size < 2 or np.any(np.abs(d - d[0]) > 1e-6 * max(abs(d[0]), 1e-12)):
                raise ConfigError(f"{self.path}: {name} coordinate: expected a regular grid")
        self._x0, self._dx, self._y0, self._dy = xs[0], xs[1] - xs[0], ys[0], ys[1] - ys[0]
        self._xs, self._ys = xs, ys
        units = str(ds[xdim].attrs.get("units", ""))
        projected = ds[xdim].attrs.get("standard_name") == "projection_x_coordinate" or units in ("m", "km")
        self._to_grid = self._to_geo = None
        self._rotate = rotate
        if projected:
            gm = u.attrs.get("grid_mapping") or u.encoding.get("grid_mapping")
            if not gm or gm not in ds.variables:
                raise ConfigError(f"{self.path}: {u_name}: a projected grid needs a grid_mapping variable")
            attrs = dict(ds[gm].attrs)
            try:
                crs = CRS.from_proj4(attrs["proj4"]) if "proj4" in attrs else CRS.from_cf(attrs)
            except Exception as exc:  # pyproj's CRSError and friends: the file's projection is unusable
                raise ConfigError(f"{self.path}: {gm}: cannot build the projection: {exc}") from None
            scale = 1000.0 if units == "km" else 1.0
            self._scale = scale
            self._to_grid = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
            self._to_geo = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        elif rotate:
            raise ConfigError(f"{self.path}: {u_name} is grid-relative but the grid has no projection to rotate by")

    def _init_roms(self) -> None:
        from scipy.interpolate import LinearNDInterpolator

        ds = self.ds
        self.layout = "roms"
        self.u_name, self.v_name = "u", "v"
        tdim = "ocean_time" if "ocean_time" in ds.dims else str(ds["u"].dims[0])
        self.times_utc_ns = self._times(ds[tdim])
        self.dims = (tdim, "s_rho", "eta_rho", "xi_rho")
        self.t_name = "temp" if "temp" in ds else None
        self.s_name = "salt" if "salt" in ds else None
        self.has_ts = self.t_name is not None and self.s_name is not None
        lat = np.asarray(ds["lat_rho"].values, dtype=float)
        lon = np.asarray(ds["lon_rho"].values, dtype=float)
        self.shape = lat.shape
        self._h = np.asarray(ds["h"].values, dtype=float)
        self._angle = np.asarray(ds["angle"].values, dtype=float)
        self._mask = np.asarray(ds["mask_rho"].values, dtype=float) > 0.5 if "mask_rho" in ds else None
        self._cs = np.asarray(ds["Cs_r"].values, dtype=float)
        self._s = np.asarray(ds["s_rho"].values, dtype=float)
        self._hc = float(ds["hc"].values)
        self._vt = int(ds["Vtransform"].values) if "Vtransform" in ds else 1
        hmax = float(np.nanmax(self._h))
        self.levels_m = np.sort(-self._z_levels(np.array([hmax]), np.zeros(1))[:, 0])
        c_lat, c_lon = float(lat.mean()), float(lon.mean())
        self._frame = LocalFrame(c_lat, c_lon)
        n, e, _ = self._frame.to_ned(lat.ravel(), lon.ravel(), 0.0)
        jj, ii = np.mgrid[0 : lat.shape[0], 0 : lat.shape[1]]
        self._interp = LinearNDInterpolator(np.column_stack([n, e]), np.column_stack([jj.ravel(), ii.ravel()]))
        self._rotate = False

    def _z_levels(self, h: FloatArray, zeta: FloatArray) -> FloatArray:
        """z (m, negative down) of the rho levels [nz, ...] for seabed depths h and surface zeta (ROMS Vtransform)."""
        s = self._s.reshape(-1, *([1] * h.ndim))
        cs = self._cs.reshape(-1, *([1] * h.ndim))
        if self._vt == 2:
            z0 = (self._hc * s + h * cs) / (self._hc + h)
            return np.asarray(zeta + (zeta + h) * z0)
        z0 = self._hc * s + (h - self._hc) * cs
        return np.asarray(z0 + zeta * (1.0 + z0 / h))

    @staticmethod
    def _times(var: Any) -> npt.NDArray[np.int64]:
        vals = np.asarray(var.values)
        if not np.issubdtype(vals.dtype, np.datetime64):
            raise ConfigError(f"time variable {var.name!r}: expected CF time units (seconds since ...)")
        t = vals.astype("datetime64[ns]").astype(np.int64)
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ConfigError(f"time variable {var.name!r}: expected strictly increasing times")
        return t

    # ------------------------------------------------------------------ OceanSource
    def index(self, lat_deg: FloatArray, lon_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        if getattr(self, "layout", "") == "roms":
            n, e, _ = self._frame.to_ned(lat, lon, 0.0)
            ji = self._interp(np.column_stack([np.atleast_1d(n), np.atleast_1d(e)]))
            return ji[:, 0], ji[:, 1]
        if self._to_grid is not None:
            if lat.size == 1:  # one point a block: PROJ's scalar path costs a fraction of its array path
                xs, ys = self._to_grid.transform(float(lon.ravel()[0]), float(lat.ravel()[0]))
                x, y = np.full(lat.shape, xs), np.full(lat.shape, ys)
            else:
                x, y = self._to_grid.transform(lon, lat)
            x = np.asarray(x) / self._scale
            y = np.asarray(y) / self._scale
        else:
            x = np.where(lon < self._xs.min(), lon + 360.0, lon)
            x = np.where(x > self._xs.max(), x - 360.0, x)
            y = lat
        fi = (x - self._x0) / self._dx
        fj = (y - self._y0) / self._dy
        ny, nx = self.shape
        ok = (fi >= 0) & (fi <= nx - 1) & (fj >= 0) & (fj <= ny - 1)
        return np.where(ok, fj, np.nan), np.where(ok, fi, np.nan)

    def _slab(self, name: str, k: int, js: slice, is_: slice) -> FloatArray:
        tdim, _, ydim, xdim = self.dims
        a = self.ds[name].isel({tdim: k, ydim: js, xdim: is_}).values
        return np.asarray(a, dtype=float)

    def load(self, tj: int, ti: int, k: int) -> OceanTile:
        tn = self.tile_nodes
        ny, nx = self.shape
        j0, i0 = tj * tn, ti * tn
        js, is_ = slice(j0, min(ny, j0 + tn + 1)), slice(i0, min(nx, i0 + tn + 1))
        if getattr(self, "layout", "") == "roms":
            return self._load_roms(k, js, is_)
        order = self._z_order
        u = self._slab(self.u_name, k, js, is_)[order]
        v = self._slab(self.v_name, k, js, is_)[order]
        if self._rotate and self._to_geo is not None:
            xg, yg = np.meshgrid(self._xs[is_] * self._scale, self._ys[js] * self._scale)
            a = grid_x_axis_angle_rad(self._to_geo, xg, yg)
            ca, sa = np.cos(a), np.sin(a)
            u, v = u * ca - v * sa, u * sa + v * ca
        t = self._slab(self.t_name, k, js, is_)[order] if self.has_ts and self.t_name else None
        s = self._slab(self.s_name, k, js, is_)[order] if self.has_ts and self.s_name else None
        return OceanTile(j0, i0, self.levels_m, u, v, t, s)

    def _load_roms(self, k: int, js: slice, is_: slice) -> OceanTile:
        ds = self.ds
        tdim = self.dims[0]
        j0, j1, i0, i1 = js.start, js.stop, is_.start, is_.stop
        # u at xi_u (between rho i-1 and i), v at eta_v: average to the rho nodes, edges held
        ua = np.asarray(ds["u"].isel({tdim: k, "eta_u": slice(j0, j1),
                                      "xi_u": slice(max(i0 - 1, 0), i1)}).values, dtype=float)
        va = np.asarray(ds["v"].isel({tdim: k, "eta_v": slice(max(j0 - 1, 0), j1),
                                      "xi_v": slice(i0, i1)}).values, dtype=float)
        nxu = ds.sizes["xi_u"]
        nyv = ds.sizes["eta_v"]
        cols = np.arange(i0, i1)
        lo_u = np.clip(cols - 1, 0, nxu - 1) - max(i0 - 1, 0)
        hi_u = np.clip(cols, 0, nxu - 1) - max(i0 - 1, 0)
        u = 0.5 * (ua[:, :, lo_u] + ua[:, :, hi_u])
        rows = np.arange(j0, j1)
        lo_v = np.clip(rows - 1, 0, nyv - 1) - max(j0 - 1, 0)
        hi_v = np.clip(rows, 0, nyv - 1) - max(j0 - 1, 0)
        v = 0.5 * (va[:, lo_v, :] + va[:, hi_v, :])
        ang = self._angle[js, is_]
        ca, sa = np.cos(ang), np.sin(ang)
        ue, vn = u * ca - v * sa, u * sa + v * ca
        zeta = np.asarray(ds["zeta"].isel({tdim: k, "eta_rho": js, "xi_rho": is_}).values, dtype=float) \
            if "zeta" in ds else np.zeros(ang.shape)
        zeta = np.where(np.isfinite(zeta), zeta, 0.0)
        depth = -self._z_levels(self._h[js, is_], zeta)
        order = np.argsort(depth[:, 0, 0])
        t = s = None
        if self.has_ts:
            t = np.asarray(ds["temp"].isel({tdim: k, "eta_rho": js, "xi_rho": is_}).values, dtype=float)[order]
            s = np.asarray(ds["salt"].isel({tdim: k, "eta_rho": js, "xi_rho": is_}).values, dtype=float)[order]
        ue, vn = ue[order], vn[order]
        if self._mask is not None:
            dry = ~self._mask[js, is_]
            for a in (ue, vn, t, s):
                if a is not None:
                    a[:, dry] = np.nan
        return OceanTile(j0, i0, depth[order], ue, vn, t, s)

    def seabed_depth(self, lat_deg: FloatArray, lon_deg: FloatArray, land_depth_m: float = -5.0) -> FloatArray:
        """The model's own seabed depth ``h`` at points (bilinear), ``land_depth_m`` on land nodes."""
        if getattr(self, "layout", "") == "roms":
            h = self._h.copy()
            if self._mask is not None:
                h[~self._mask] = land_depth_m
        else:
            if "h" not in self.ds:
                raise ConfigError(f"{self.path}: no seabed depth variable h")
            h = np.asarray(self.ds["h"].values, dtype=float)
            tdim, zdim = self.dims[0], self.dims[1]
            wet = np.isfinite(np.asarray(self.ds[self.u_name].isel({tdim: 0, zdim: int(self._z_order[0])}).values))
            h = np.where(wet & np.isfinite(h), h, land_depth_m)
        fj, fi = self.index(lat_deg, lon_deg)
        ny, nx = self.shape
        ok = np.isfinite(fj) & np.isfinite(fi)
        j = np.clip(np.where(ok, fj, 0).astype(int), 0, ny - 2)
        i = np.clip(np.where(ok, fi, 0).astype(int), 0, nx - 2)
        tj, ti = np.where(ok, fj, 0) - j, np.where(ok, fi, 0) - i
        d = ((1 - tj) * ((1 - ti) * h[j, i] + ti * h[j, i + 1]) + tj * ((1 - ti) * h[j + 1, i] + ti * h[j + 1, i + 1]))
        return np.where(ok, d, np.nan)

    def close(self) -> None:
        self.ds.close()


def open_ocean_model(path: str | Path, *, tile_nodes: int = 48) -> XarrayOceanSource:
    """Open an ocean-model file lazily; ConfigError (one line) when it cannot be used."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"ocean model {p}: no such file")
    return XarrayOceanSource(p, tile_nodes=tile_nodes)


def profile_ocean_field(env: EnvironmentProfile) -> OceanField | None:
    """The :class:`OceanField` of an environment profile's ``[ocean_model]`` (None without one)."""
    spec = env.ocean_model
    if spec is None:
        return None
    src = open_ocean_model(resolve_ocean_path(spec), tile_nodes=spec.tile_nodes)
    return OceanField(src, max_tiles=spec.max_tiles, time_policy=spec.time_policy)


def env_current_source(env: EnvironmentProfile, rng: np.random.Generator, start_utc: datetime | None = None, *,
                       frame: LocalFrame | None = None, name: str = "vehicle", field: OceanField | None = None) -> Any:
    """What a vehicle of the world flies in: the ocean model's current if the profile has one, else its CurrentModel.

    The ocean-model source gives each vehicle the current under its own position every block (the
    world asks through ``profile_near``); a profile's ``[current]`` table is ignored beside it.
    """
    fld = field if field is not None else profile_ocean_field(env)
    if fld is None:
        return env.current_model(rng, start_utc)
    start = start_utc or env.start_utc
    if start is None:
        raise ConfigError(f"{env.source}: start_utc: expected a UTC start time with an ocean model")
    if env.raw.get("current") is not None:
        warnings.warn(f"{env.source}: [current] is ignored: the ocean model gives the current", stacklevel=2)
    use_water = env.ocean_model.water if env.ocean_model is not None else True
    return OceanCurrentSource(fld, frame or env.frame(), int(start.timestamp()) * 1_000_000_000, name=name,
                              water=use_water)


def ocean_model_seabed(source: XarrayOceanSource, frame: LocalFrame, *, spacing_m: float = 200.0,
                       half_size_m: float = 20000.0, max_tiles: int = 16) -> TiledBathymetry:
    """The model's seabed depth ``h`` resampled onto a local grid around ``frame``'s origin (a coarse DEM)."""
    n = max(2, math.ceil(2 * half_size_m / spacing_m) + 1)
    ax = -half_size_m + spacing_m * np.arange(n)
    nn, ee = np.meshgrid(ax, ax, indexing="ij")
    lat, lon, _ = frame.to_geodetic(nn.ravel(), ee.ravel(), 0.0)
    depth = source.seabed_depth(np.asarray(lat), np.asarray(lon)).reshape(n, n)
    if np.isnan(depth).all():
        raise ConfigError(f"{source.path}: the ocean model does not cover {half_size_m:g} m around the origin")
    return TiledBathymetry(ArrayTileSource(depth, -half_size_m, -half_size_m, spacing_m, spacing_m), max_tiles)
