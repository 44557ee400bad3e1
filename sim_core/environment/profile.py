"""Environment profiles: one TOML file naming the water, tide, seabed, and declination of a world.

Shipped example: ``device_profiles/environments/conception_bay.toml`` (the default mission). Every
table is optional; unknown keys are errors (a typo must not silently drop a current). Relative file
names are relative to the profile file. Errors are :class:`~sim_core.errors.ProfileError`:
``<file>: <table.key>: expected ..., got ...``.

::

    name = "conception-bay-south"
    start_utc = "2024-06-01T12:00:00Z"        # UTC of simulation time 0 (tides); required with a tide

    [origin]                                   # the world's local NED frame
    lat_deg = 47.5
    lon_deg = -53.0
    h0_m = 0.0

    [current]
    profile = "currents.csv"                   # three-header-line CSV, or
    # series = "series.csv"                    # the time-varying current series format
    offset_ned_m_s = [0.0, 0.0, 0.0]
    [current.noise]                            # first-order Gauss-Markov (GaussMarkov)
    sigma_m_s = [0.02, 0.02, 0.0]
    tau_s = 900.0
    limit_m_s = 0.15                           # optional
    dt_s = 1.0                                 # optional

    [tide]
    kind = "harmonic"                          # "harmonic", "predictions" or "none"
    lat_deg = 47.5                             # optional, default origin latitude
    mean_ne_m_s = [0.0, 0.0]                   # optional
    [[tide.constituent]]                       # ellipse form ...
    name = "M2"
    major_m_s = 0.05
    minor_m_s = 0.01
    theta_deg = 120.0
    g_deg = 210.0
    speed_deg_h = 28.9841042                   # optional cross-check
    [[tide.constituent]]                       # ... or component form
    name = "K1"
    north_amp_m_s = 0.01
    north_g_deg = 100.0
    east_amp_m_s = 0.005
    east_g_deg = 80.0
    # kind = "predictions": file = "predictions.csv", flood_dir_deg = 200.0, ebb_dir_deg = 20.0 (optional)

    [seabed]
    dem = "../bathymetry/conception_bay_shelf.nc"   # a DEM file or a tile directory (hil_bridge.environment.dem)
    spacing_m = 50.0                                # resampling of a DEM file (optional)
    tile_size_m = 1500.0
    overlap_m = 100.0
    max_tiles = 16

    [water]
    temperature_c = 2.0                        # a uniform column, or
    salinity_psu = 31.5
    # profile = "ts.csv"                       # depth_m,temperature_c,salinity_psu

    [magnetic]
    declination_deg = -17.0                    # a per-rig value, or
    # model = "dipole"                         # the IGRF dipole (rough: see magnetic.py)

    [ocean_model]                              # currents (and T/S) from ocean-model output, in space and time
    file = "@shared/data/real/ocean-models/x.nc"   # "@shared/": $HIL_BRIDGE_SHARED or the repository's
                                               # sibling shared/; other relative paths: beside this file
    time_policy = "error"                      # or "hold": the nearest field outside the file's times
    max_tiles = 32                             # tiles (of one time slice) held in memory
    tile_nodes = 48                            # tile size, model grid nodes a side
    seabed = true                              # the model's seabed depth h as a coarse DEM when there is
    seabed_spacing_m = 200.0                   # no [seabed] (opened by hil_bridge.environment.dem.open_profile_seabed)
    seabed_half_size_m = 20000.0
    water = true                               # the model's temperature and salinity for the water column

The seabed is only described here (sim_core opens no DEM files); ``hil_bridge.environment.dem.open_seabed``
opens it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from sim_core.environment.currents import (
    CurrentModel,
    GaussMarkov,
    StratifiedProfile,
    TimeVaryingProfile,
    read_current_csv,
    read_current_series,
)
from sim_core.environment.geodesy import LocalFrame
from sim_core.environment.magnetic import DeclinationModel, DipoleDeclination, FixedDeclination
from sim_core.environment.seawater import WaterColumn
from sim_core.environment.tides import (
    HarmonicTide,
    PredictionsTide,
    TidalConstituent,
    TideModel,
    read_predictions,
)
from sim_core.errors import ProfileError, known_key_hint

__all__ = ["EnvironmentProfile", "OceanModelSpec", "SeabedSpec", "load_environment"]

_TOP_KEYS = {"name", "start_utc", "origin", "current", "tide", "seabed", "water", "magnetic", "ocean_model"}


@dataclass(frozen=True)
class SeabedSpec:
    """Where the seabed comes from and how to tile it (opened by ``hil_bridge.environment.dem.open_seabed``)."""

    path: Path
    spacing_m: float | None = None
    tile_size_m: float = 1500.0
    overlap_m: float = 100.0
    max_tiles: int = 16


@dataclass(frozen=True)
class OceanModelSpec:
    """An ``[ocean_model]`` entry (opened by ``hil_bridge.environment.ocean_model``; the path is resolved there)."""

    file: str
    base_dir: Path
    time_policy: str = "error"
    max_tiles: int = 32
    tile_nodes: int = 48
    seabed: bool = True
    seabed_spacing_m: float = 200.0
    seabed_half_size_m: float = 20000.0
    water: bool = True


_OCEAN_KEYS = {"file", "time_policy", "max_tiles", "tile_nodes", "seabed", "seabed_spacing_m", "seabed_half_size_m",
               "water"}


class _Table:
    """Typed, strictly checked access to one TOML table."""

    def __init__(self, source: str, prefix: str, data: Any, allowed: set[str]) -> None:
        if not isinstance(data, dict):
            raise ProfileError(source, prefix, "a table", type(data).__name__)
        extra = sorted(set(data) - allowed)
        if extra:
            raise ProfileError(source, f"{prefix}.{extra[0]}" if prefix else extra[0],
                               known_key_hint(extra[0], allowed), extra[0])
        self.source = source
        self.prefix = prefix
        self.data = data

    def _name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def has(self, key: str) -> bool:
        return key in self.data

    def number(self, key: str, default: float | None = None, *, lo: float = -math.inf, hi: float = math.inf) -> float:
        v = self.data.get(key, default)
        if v is None:
            raise ProfileError(self.source, self._name(key), "a number")
        if isinstance(v, bool) or not isinstance(v, int | float) or not (lo <= float(v) <= hi):
            raise ProfileError(self.source, self._name(key), f"a number in [{lo}, {hi}]", v)
        return float(v)

    def vector(self, key: str, n: int, default: tuple[float, ...]) -> tuple[float, ...]:
        v = self.data.get(key, list(default))
        if isinstance(v, int | float) and not isinstance(v, bool):
            return tuple(float(v) for _ in range(n))
        if (not isinstance(v, list) or len(v) != n
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)):
            raise ProfileError(self.source, self._name(key), f"a number or a list of {n} numbers", v)
        return tuple(float(x) for x in v)

    def text(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        v = self.data.get(key, default)
        if not isinstance(v, str) or (choices is not None and v not in choices):
            raise ProfileError(self.source, self._name(key), f"one of {list(choices)}" if choices else "a string", v)
        return v

    def path(self, key: str, base: Path) -> Path:
        p = Path(self.text(key))
        return p if p.is_absolute() else base / p


@dataclass(frozen=True)
class EnvironmentProfile:
    """A validated environment profile (see the module docstring). Builders make the models."""

    source: str
    name: str
    start_utc: datetime | None
    origin: tuple[float, float, float]
    raw: dict[str, Any]
    base_dir: Path
    seabed: SeabedSpec | None
    ocean_model: OceanModelSpec | None = None

    def frame(self) -> LocalFrame:
        return LocalFrame(*self.origin)

    # ------------------------------------------------------------------ currents and tides
    def _table(self, key: str, allowed: set[str]) -> _Table | None:
        data = self.raw.get(key)
        return None if data is None else _Table(self.source, key, data, allowed)

    def tide_model(self, start_utc: datetime | None = None) -> TideModel | None:
        """The tide, or None. ``start_utc`` overrides the profile's."""
        t = self._table("tide", {"kind", "lat_deg", "mean_ne_m_s", "constituent", "file", "flood_dir_deg",
                                 "ebb_dir_deg"})
        if t is None:
            return None
        kind = t.text("kind", choices=("harmonic", "predictions", "none"))
        if kind == "none":
            return None
        start = start_utc or self.start_utc
        if start is None:
            raise ProfileError(self.source, "start_utc", "a UTC start time (e.g. 2024-06-01T12:00:00Z) with a tide")
        if kind == "predictions":
            events = read_predictions(t.path("file", self.base_dir))
            ebb = t.number("ebb_dir_deg") if t.has("ebb_dir_deg") else None
            return PredictionsTide(events, start, t.number("flood_dir_deg", lo=-360, hi=360), ebb)
        rows = t.data.get("constituent")
        if not isinstance(rows, list) or not rows:
            raise ProfileError(self.source, "tide.constituent", "one or more [[tide.constituent]] tables")
        cons = []
        for k, row in enumerate(rows):
            c = _Table(self.source, f"tide.constituent[{k}]", row,
                       {"name", "major_m_s", "minor_m_s", "theta_deg", "g_deg", "speed_deg_h", "north_amp_m_s",
                        "north_g_deg", "east_amp_m_s", "east_g_deg"})
            speed = c.number("speed_deg_h") if c.has("speed_deg_h") else None
            if c.has("major_m_s"):
                cons.append(TidalConstituent(
                    c.text("name"), c.number("major_m_s", lo=0, hi=5), c.number("minor_m_s", 0.0, lo=-5, hi=5),
                    c.number("theta_deg", 0.0), c.number("g_deg", 0.0), speed,
                ))
            else:
                cons.append(TidalConstituent.from_components(
                    c.text("name"), c.number("north_amp_m_s", 0.0, lo=0, hi=5), c.number("north_g_deg", 0.0),
                    c.number("east_amp_m_s", 0.0, lo=0, hi=5), c.number("east_g_deg", 0.0), speed,
                ))
        mean = t.vector("mean_ne_m_s", 2, (0.0, 0.0))
        return HarmonicTide(cons, start, t.number("lat_deg", self.origin[0], lo=-90, hi=90),
                            mean_ne_m_s=(mean[0], mean[1]), source=self.source)

    def current_model(self, rng: np.random.Generator, start_utc: datetime | None = None) -> CurrentModel:
        """Table + tide + noise + offset as the profile says; ``rng`` seeds the Gauss-Markov noise."""
        c = self._table("current", {"profile", "series", "offset_ned_m_s", "noise"})
        profile: StratifiedProfile | TimeVaryingProfile | None = None
        noise = None
        offset: tuple[float, ...] = (0.0, 0.0, 0.0)
        if c is not None:
            if c.has("profile") and c.has("series"):
                raise ProfileError(self.source, "current", "either profile or series, not both")
            if c.has("profile"):
                profile = read_current_csv(c.path("profile", self.base_dir))
            elif c.has("series"):
                profile = read_current_series(c.path("series", self.base_dir))
            offset = c.vector("offset_ned_m_s", 3, offset)
            if c.has("noise"):
                n = _Table(self.source, "current.noise", c.data["noise"], {"sigma_m_s", "tau_s", "limit_m_s", "dt_s"})
                noise = GaussMarkov(
                    n.vector("sigma_m_s", 3, (0.0, 0.0, 0.0)), n.number("tau_s", lo=1e-3), rng,
                    dt_s=n.number("dt_s", 1.0, lo=1e-3), limit_m_s=n.vector("limit_m_s", 3, (math.inf,) * 3),
                )
                if any(s < 0 for s in noise.sigma) or any(lim <= 0 for lim in noise.limit):
                    raise ProfileError(self.source, "current.noise", "sigma_m_s >= 0 and limit_m_s > 0")
        return CurrentModel(profile, tide=self.tide_model(start_utc), noise=noise, offset_ned_m_s=offset)

    def water_column(self) -> WaterColumn:
        """The temperature/salinity column (default: a uniform 4 degC, 32 column)."""
        w = self._table("water", {"temperature_c", "salinity_psu", "profile"})
        lat, lon = self.origin[0], self.origin[1]
        if w is None:
            return WaterColumn.constant(lat_deg=lat, lon_deg=lon)
        if w.has("profile"):
            return WaterColumn.read_csv(w.path("profile", self.base_dir), lat_deg=lat, lon_deg=lon)
        return WaterColumn.constant(w.number("temperature_c", 4.0, lo=-3, hi=40), w.number("salinity_psu", 32.0, lo=0,
                                    hi=42), lat, lon)

    def declination(self) -> DeclinationModel:
        """The declination model (default: zero)."""
        m = self._table("magnetic", {"declination_deg", "model"})
        if m is None:
            return FixedDeclination(0.0)
        if m.has("model"):
            m.text("model", choices=("dipole",))
            return DipoleDeclination()
        return FixedDeclination(m.number("declination_deg", 0.0, lo=-180, hi=180))


def _parse_utc(source: str, value: object) -> datetime:
    if isinstance(value, datetime):
        when = value
    elif isinstance(value, str):
        try:
            when = datetime.fromisoformat(value.replace("Z", "+00:00"))
        except ValueError:
            raise ProfileError(source, "start_utc", "an ISO 8601 UTC time (2024-06-01T12:00:00Z)", value) from None
    else:
        raise ProfileError(source, "start_utc", "an ISO 8601 UTC time", value)
    if when.tzinfo is None:
        raise ProfileError(source, "start_utc", "a time with a UTC offset (end it with Z)", value)
    return when.astimezone(UTC)


def load_environment(path: str | Path) -> EnvironmentProfile:
    """Read and validate an environment profile (tables are checked now; files are read by the builders)."""
    p = Path(path)
    name = str(p)
    try:
        raw = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ProfileError(name, "file", "a readable TOML file", exc.strerror) from exc
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(name, "toml", "valid TOML", str(exc)) from exc
    top = _Table(name, "", raw, _TOP_KEYS)
    origin = (47.5, -53.0, 0.0)
    if "origin" in raw:
        o = _Table(name, "origin", raw["origin"], {"lat_deg", "lon_deg", "h0_m"})
        origin = (o.number("lat_deg", lo=-89.9, hi=89.9), o.number("lon_deg", lo=-180, hi=360), o.number("h0_m", 0.0))
    start = _parse_utc(name, raw["start_utc"]) if "start_utc" in raw else None
    seabed = None
    if "seabed" in raw:
        s = _Table(name, "seabed", raw["seabed"], {"dem", "spacing_m", "tile_size_m", "overlap_m", "max_tiles"})
        seabed = SeabedSpec(
            s.path("dem", p.parent),
            s.number("spacing_m", lo=0.01) if s.has("spacing_m") else None,
            s.number("tile_size_m", 1500.0, lo=1.0),
            s.number("overlap_m", 100.0, lo=0.0),
            int(s.number("max_tiles", 16, lo=1, hi=10_000)),
        )
    ocean = None
    if "ocean_model" in raw:
        o = _Table(name, "ocean_model", raw["ocean_model"], _OCEAN_KEYS)
        flags = {}
        for key in ("seabed", "water"):
            v = o.data.get(key, True)
            if not isinstance(v, bool):
                raise ProfileError(name, f"ocean_model.{key}", "true or false", v)
            flags[key] = v
        ocean = OceanModelSpec(
            o.text("file"), p.parent, o.text("time_policy", "error", ("error", "hold")),
            int(o.number("max_tiles", 32, lo=4, hi=10_000)), int(o.number("tile_nodes", 48, lo=4, hi=4096)),
            flags["seabed"], o.number("seabed_spacing_m", 200.0, lo=1.0),
            o.number("seabed_half_size_m", 20000.0, lo=10.0),
            flags["water"],
        )
    prof = EnvironmentProfile(name, top.text("name", p.stem), start, origin, raw, p.parent, seabed, ocean)
    # validate the tables that do not need files now, so a typo fails at load time
    for key, allowed in (("current", {"profile", "series", "offset_ned_m_s", "noise"}),
                         ("water", {"temperature_c", "salinity_psu", "profile"}),
                         ("magnetic", {"declination_deg", "model"})):
        if key in raw:
            _Table(name, key, raw[key], allowed)
    prof.declination()
    return prof
