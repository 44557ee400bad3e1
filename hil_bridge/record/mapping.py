"""The map a mission makes: soundings from a run's capture gridded into bathymetry and coverage rasters.

Soundings come from a capture folder (``hil-bridge run --capture DIR``):

* ``*.kmall``: every valid #MRZ sounding (position and depth below the waterline as the datagram
  gives them), read with this project's KMALL decoder;
* ``samples_<dvl>.csv`` (a DVL's samples: ``altitude_m``, the vertical distance to the seabed):
  one sounding each, below the vehicle's true position at the sample's time (``truth.csv``);
* ``samples_<altimeter>.csv`` (``range_m``, ``transducer_depth_m``): one sounding each, along the
  vehicle's body z axis from its true position and attitude (``truth.csv``; an altimeter mounted
  with a tilt is not described by the capture, so the beam is taken as untilted).

:func:`grid_soundings` bins them into square cells of a UTM grid (the zone of the soundings'
centre, WGS84): the bathymetry raster is the mean depth per cell, the coverage raster the count.
:func:`compare_to_dem` gives the difference of every sounding to the DEM truth (sounding minus DEM:
mean, standard deviation, 95th percentile of its magnitude). :func:`write_map` writes the GeoTIFFs
(rasterio, with the CRS), a PNG (coverage over the DEM with the track) and ``map.json``.
:func:`map_summary` (capture folders) and :func:`map_numbers` (soundings in hand) give the numbers
alone: the run summary's ``map`` when a multibeam flies (:mod:`hil_bridge.record.kmall`).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError

__all__ = ["Grid", "Soundings", "compare_to_dem", "grid_soundings", "kmall_soundings", "map_numbers", "map_summary",
           "read_capture", "write_map"]

FloatArray = npt.NDArray[np.float64]


@dataclass
class Soundings:
    """Soundings (lat, lon deg, depth m below the surface) by source, and the vehicle's track."""

    lat: FloatArray = field(default_factory=lambda: np.zeros(0))
    lon: FloatArray = field(default_factory=lambda: np.zeros(0))
    depth: FloatArray = field(default_factory=lambda: np.zeros(0))
    by_source: dict[str, int] = field(default_factory=dict)
    source: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Index into ``by_source``'s keys (in insertion order) of every sounding."""
    track_lat: FloatArray = field(default_factory=lambda: np.zeros(0))
    track_lon: FloatArray = field(default_factory=lambda: np.zeros(0))

    def add(self, source: str, lat: FloatArray, lon: FloatArray, depth: FloatArray) -> None:
        ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(depth)
        self.lat = np.concatenate([self.lat, lat[ok]])
        self.lon = np.concatenate([self.lon, lon[ok]])
        self.depth = np.concatenate([self.depth, depth[ok]])
        self.by_source[source] = self.by_source.get(source, 0) + int(ok.sum())
        k = list(self.by_source).index(source)
        self.source = np.concatenate([self.source, np.full(int(ok.sum()), k, dtype=np.int64)])

    def __len__(self) -> int:
        return int(self.depth.shape[0])


def _read_csv(path: Path) -> dict[str, FloatArray]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    out: dict[str, FloatArray] = {}
    for key in rows[0]:
        try:
            out[key] = np.array([float(r[key]) if r[key] not in ("", "True", "False") else
                                 (1.0 if r[key] == "True" else 0.0 if r[key] == "False" else math.nan)
                                 for r in rows])
        except ValueError:
            continue
    return out


def kmall_soundings(path: Path) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Latitude, longitude (deg) and depth below the surface (m) of every valid #MRZ sounding in a ``.kmall`` file."""
    from hil_bridge.codecs.kmall import DgmType, make_parser, soundings_geographic

    parser = make_parser()
    lats, lons, deps = [], [], []
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            for d in parser.feed(chunk):
                if d.kind == DgmType.MRZ:
                    lat, lon, depth, valid = soundings_geographic(d)
                    lats.append(lat[valid])
                    lons.append(lon[valid])
                    deps.append(depth[valid])
    if not lats:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return np.concatenate(lats), np.concatenate(lons), np.concatenate(deps)


def read_capture(folders: list[Path]) -> Soundings:
    """Every sounding in the capture folders (see the module docstring); ConfigError for a bad folder."""
    s = Soundings()
    for folder in folders:
        if not folder.is_dir():
            raise ConfigError(f"{folder}: not a capture folder (hil-bridge run --capture DIR writes one)")
        truth_path = folder / "truth.csv"
        truth = _read_csv(truth_path) if truth_path.is_file() else {}
        if truth:
            s.track_lat = np.concatenate([s.track_lat, truth["lat_deg"]])
            s.track_lon = np.concatenate([s.track_lon, truth["lon_deg"]])
        for k in sorted(folder.glob("*.kmall")):
            s.add(f"multibeam:{k.name}", *kmall_soundings(k))
        for path in sorted(folder.glob("samples_*.csv")):
            cols = _read_csv(path)
            name = path.stem.removeprefix("samples_")
            if not cols or "t_ns" not in cols:
                continue
            dvl = "altitude_m" in cols and "bottom_valid" in cols
            if not dvl and not ("range_m" in cols and "transducer_depth_m" in cols):
                continue
            if not truth:
                raise ConfigError(f"{folder}: {path.name} has soundings but there is no truth.csv to place them")
            t = cols["t_ns"] / 1e9
            lat = np.interp(t, truth["t_s"], truth["lat_deg"])
            lon = np.interp(t, truth["t_s"], truth["lon_deg"])
            if dvl:
                s.add(name, lat, lon, cols["depth_m"] + cols["altitude_m"])
                continue
            # the altimeter's slant range along the body z axis (R_nb's third column, zyx Euler)
            r = cols["range_m"]
            phi = np.radians(np.interp(t, truth["t_s"], truth.get("roll_deg", np.zeros_like(truth["t_s"]))))
            th = np.radians(np.interp(t, truth["t_s"], truth.get("pitch_deg", np.zeros_like(truth["t_s"]))))
            hdg = np.unwrap(np.radians(truth.get("heading_deg", np.zeros_like(truth["t_s"]))))
            psi = np.interp(t, truth["t_s"], hdg)
            dn = r * (np.cos(psi) * np.sin(th) * np.cos(phi) + np.sin(psi) * np.sin(phi))
            de = r * (np.sin(psi) * np.sin(th) * np.cos(phi) - np.cos(psi) * np.sin(phi))
            dd = r * np.cos(th) * np.cos(phi)
            lat = lat + np.degrees(dn / 6_371_000.0)
            lon = lon + np.degrees(de / (6_371_000.0 * np.cos(np.radians(lat))))
            s.add(name, lat, lon, cols["transducer_depth_m"] + dd)
    if not len(s):
        names = ", ".join(str(f) for f in folders)
        raise ConfigError(f"{names}: no soundings (no .kmall, no DVL altitudes or altimeter ranges in the capture)")
    return s


@dataclass(frozen=True)
class Grid:
    """Square cells of ``cell_m`` in a UTM zone: ``mean_depth`` and ``count`` [rows, cols], row 0 at the north edge."""

    crs_epsg: int
    x0: float
    """West edge (m, easting)."""
    y1: float
    """North edge (m, northing)."""
    cell_m: float
    mean_depth: FloatArray
    count: npt.NDArray[np.int64]

    @property
    def covered_km2(self) -> float:
        return float(np.count_nonzero(self.count)) * self.cell_m**2 / 1e6

    def centres(self) -> tuple[FloatArray, FloatArray]:
        """Easting and northing of every cell centre [rows, cols]."""
        rows, cols = self.count.shape
        x = self.x0 + (np.arange(cols) + 0.5) * self.cell_m
        y = self.y1 - (np.arange(rows) + 0.5) * self.cell_m
        return np.meshgrid(x, y)


def _utm_epsg(lat: float, lon: float) -> int:
    zone = int((lon + 180.0) // 6.0) % 60 + 1
    return (32600 if lat >= 0 else 32700) + zone


def grid_soundings(s: Soundings, cell_m: float = 5.0) -> Grid:
    """Bin the soundings into ``cell_m`` squares of the UTM zone at their centre."""
    from pyproj import Transformer

    if not cell_m > 0:
        raise ConfigError(f"--cell-m: expected a cell size > 0 m, got {cell_m}")
    epsg = _utm_epsg(float(np.median(s.lat)), float(np.median(s.lon)))
    tr = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    x, y = tr.transform(s.lon, s.lat)
    x, y = np.asarray(x), np.asarray(y)
    x0 = math.floor(x.min() / cell_m) * cell_m - cell_m
    y1 = math.ceil(y.max() / cell_m) * cell_m + cell_m
    cols = math.ceil((x.max() - x0) / cell_m) + 1
    rows = math.ceil((y1 - y.min()) / cell_m) + 1
    if rows * cols > 50_000_000:
        raise ConfigError(f"--cell-m {cell_m:g}: the map would be {rows} x {cols} cells; choose larger cells")
    c = np.clip(((x - x0) / cell_m).astype(np.int64), 0, cols - 1)
    r = np.clip(((y1 - y) / cell_m).astype(np.int64), 0, rows - 1)
    k = r * cols + c
    count = np.bincount(k, minlength=rows * cols)
    total = np.bincount(k, weights=s.depth, minlength=rows * cols)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return Grid(epsg, x0, y1, cell_m, mean.reshape(rows, cols), count.reshape(rows, cols).astype(np.int64))


def _dem_depth(seabed: Any, frame: Any, lat: FloatArray, lon: FloatArray) -> FloatArray:
    n, e, _ = frame.to_ned(lat, lon, 0.0)
    return np.asarray(seabed.depth_many(np.asarray(n), np.asarray(e)), dtype=float)


def compare_to_dem(s: Soundings, seabed: Any, frame: Any) -> dict[str, Any]:
    """Sounding minus DEM depth (m): mean, std, p95 of the magnitude, overall and ``by_source``.

    ConfigError when the DEM misses the track (more than 1 % of the soundings off it).
    """
    dem = _dem_depth(seabed, frame, s.lat, s.lon)
    inside = np.isfinite(dem)
    if inside.mean() < 0.99:
        raise ConfigError(f"the DEM does not cover the track: {100 * (1 - inside.mean()):.1f} % of the "
                          f"{len(s)} soundings are outside it (is this the run's environment?)")
    d = s.depth[inside] - dem[inside]
    src = s.source[inside]

    def stats(x: FloatArray) -> dict[str, Any]:
        return {"mean_m": round(float(x.mean()), 4), "std_m": round(float(x.std()), 4),
                "p95_abs_m": round(float(np.percentile(np.abs(x), 95)), 4), "soundings_compared": int(x.size)}

    out = stats(d)
    out["by_source"] = {name: stats(d[src == k]) for k, name in enumerate(s.by_source) if np.any(src == k)}
    return out


def _numbers(s: Soundings, g: Grid, diff: dict[str, Any]) -> dict[str, Any]:
    covered = g.covered_km2
    return {
        "soundings": len(s),
        "soundings_by_source": dict(s.by_source),
        "cell_m": g.cell_m,
        "crs": f"EPSG:{g.crs_epsg}",
        "coverage_km2": round(covered, 6),
        "sounding_density_per_m2": round(len(s) / (covered * 1e6), 4) if covered else 0.0,
        "soundings_per_covered_cell_median": float(np.median(g.count[g.count > 0])) if covered else 0.0,
        "difference_to_dem": diff,
    }


def write_map(out: Path, s: Soundings, g: Grid, seabed: Any, frame: Any,  # noqa: PLR0917
              diff: dict[str, Any]) -> dict[str, Any]:
    """``bathymetry.tif``, ``coverage.tif``, ``map.png``, ``map.json`` in ``out``; returns the numbers."""
    import rasterio
    from rasterio.transform import from_origin

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out: cannot create {out}: {exc.strerror}") from None
    rows, cols = g.count.shape
    transform = from_origin(g.x0, g.y1, g.cell_m, g.cell_m)
    common = {"driver": "GTiff", "height": rows, "width": cols, "count": 1, "crs": f"EPSG:{g.crs_epsg}",
              "transform": transform, "compress": "deflate"}
    with rasterio.open(out / "bathymetry.tif", "w", dtype="float32", nodata=np.nan, **common) as dst:
        dst.write(g.mean_depth.astype(np.float32), 1)
        dst.update_tags(1, units="m", positive="down", what="mean sounding depth per cell")
    with rasterio.open(out / "coverage.tif", "w", dtype="uint32", nodata=0, **common) as dst:
        dst.write(g.count.astype(np.uint32), 1)
        dst.update_tags(1, what="soundings per cell")
    numbers = _numbers(s, g, diff)
    _png(out / "map.png", s, g, seabed, frame)
    (out / "map.json").write_text(json.dumps(numbers, indent=2) + "\n")
    return numbers


def _png(path: Path, s: Soundings, g: Grid, seabed: Any, frame: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pyproj import Transformer

    rows, cols = g.count.shape
    # the DEM around the map, on the same cells (coarser if the map is large)
    step = max(1, max(rows, cols) // 400)
    xc, yc = g.centres()
    xc, yc = xc[::step, ::step], yc[::step, ::step]
    to_geo = Transformer.from_crs(f"EPSG:{g.crs_epsg}", "EPSG:4326", always_xy=True)
    lon, lat = to_geo.transform(xc.ravel(), yc.ravel())
    dem = _dem_depth(seabed, frame, np.asarray(lat), np.asarray(lon)).reshape(xc.shape)
    extent = (g.x0, g.x0 + cols * g.cell_m, g.y1 - rows * g.cell_m, g.y1)
    fig, ax = plt.subplots(1, 2, figsize=(13, 6), constrained_layout=True)
    for a, title in zip(ax, ("coverage (soundings per cell) over the DEM", "mapped depth (m)"), strict=True):
        im0 = a.imshow(dem, extent=extent, cmap="Greys", origin="upper")
        a.set_title(title)
        a.set_xlabel(f"easting (m, EPSG:{g.crs_epsg})")
        a.set_ylabel("northing (m)")
    fig.colorbar(im0, ax=ax[0], label="DEM depth (m)", shrink=0.6)
    cov = np.where(g.count > 0, g.count, np.nan)
    im1 = ax[0].imshow(cov, extent=extent, cmap="viridis", origin="upper", alpha=0.85)
    fig.colorbar(im1, ax=ax[0], label="soundings per cell", shrink=0.6)
    im2 = ax[1].imshow(g.mean_depth, extent=extent, cmap="viridis_r", origin="upper")
    fig.colorbar(im2, ax=ax[1], label="depth (m)", shrink=0.6)
    if s.track_lat.size:
        to_utm = Transformer.from_crs("EPSG:4326", f"EPSG:{g.crs_epsg}", always_xy=True)
        tx, ty = to_utm.transform(s.track_lon, s.track_lat)
        for a in ax:
            a.plot(tx, ty, "r-", lw=0.8, label="track")
            a.set_xlim(extent[0], extent[1])
            a.set_ylim(extent[2], extent[3])
        ax[0].legend(loc="upper right")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def map_numbers(s: Soundings, seabed: Any, frame: Any, *, cell_m: float = 5.0) -> dict[str, Any]:
    """The numbers of :func:`write_map` (coverage, density, difference to the DEM) without the files."""
    if not len(s):
        raise ConfigError("no soundings to map")
    g = grid_soundings(s, cell_m)
    return _numbers(s, g, compare_to_dem(s, seabed, frame))


def map_summary(folders: list[Path], seabed: Any, frame: Any, *, cell_m: float = 5.0,
                out: Path | None = None) -> dict[str, Any]:
    """The map's numbers for a run summary (and the files in ``out`` when given)."""
    s = read_capture(folders)
    g = grid_soundings(s, cell_m)
    diff = compare_to_dem(s, seabed, frame)
    if out is not None:
        return write_map(out, s, g, seabed, frame, diff)
    return _numbers(s, g, diff)
