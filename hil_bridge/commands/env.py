"""``hil-bridge env sample``: the water the simulation would put at given places and times.

``hil-bridge env sample ENV_PROFILE_OR_FILE --points POINTS.csv [--out OUT.csv]``

``ENV_PROFILE_OR_FILE`` is an environment profile (a ``.toml`` path, or a name under
``device_profiles/environments/``) or an ocean-model NetCDF file itself. ``POINTS.csv`` has a header
with the columns ``lat_deg,lon_deg,depth_m,time`` (``time`` ISO 8601 UTC, e.g.
``2016-01-14T00:30:00Z``; other columns are ignored). The output (``--out``, default stdout) has
``lat_deg,lon_deg,depth_m,time,east_m_s,north_m_s,temperature_c,salinity``: the current and the water
a vehicle there would see, the same interpolation the run uses (ocean model: space, depth and time;
a profile without one: its current model and water column). ``temperature_c`` and ``salinity`` are
empty where the source has none (and on land, where the current is zero; a count goes to stderr).
What a pilot checks before trusting a forecast, and how the interpolation is tested from outside.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

HELP = "sample an environment profile or ocean-model file at points (env sample ENV --points POINTS.csv)"

__all__ = ["HELP", "add_arguments", "run", "sample_points"]

COLUMNS_IN = ("lat_deg", "lon_deg", "depth_m", "time")
COLUMNS_OUT = (*COLUMNS_IN, "east_m_s", "north_m_s", "temperature_c", "salinity")


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="env_command", metavar="SUBCOMMAND", required=True)
    s = sub.add_parser("sample", help="the current, temperature and salinity at points (CSV in, CSV out)")
    s.add_argument("source", metavar="ENV_PROFILE_OR_FILE", help="environment profile (.toml or name) or NetCDF file")
    s.add_argument("--points", required=True, metavar="POINTS.csv", help="lat_deg,lon_deg,depth_m,time (ISO 8601 UTC)")
    s.add_argument("--out", default="-", metavar="OUT.csv", help="where the CSV goes (default: stdout)")


def _parse_time(text: str, where: str) -> int:
    from hil_bridge.errors import ConfigError

    try:
        t = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise ConfigError(f"{where}: time: expected ISO 8601 UTC like 2016-01-14T00:30:00Z, got {text!r}") from None
    if t.tzinfo is None:
        raise ConfigError(f"{where}: time: expected a UTC time (end it with Z), got {text!r}")
    return round(t.astimezone(UTC).timestamp() * 1e6) * 1000


def read_points(path: str) -> list[tuple[float, float, float, int, list[str]]]:
    """(lat, lon, depth, UTC ns, the row's four input texts) per row; ConfigError naming the line."""
    from hil_bridge.errors import ConfigError

    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ConfigError(f"--points: cannot read {path}: {exc.strerror}") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise ConfigError(f"{path}: expected a header line {','.join(COLUMNS_IN)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS_IN if c not in header]
    if missing:
        raise ConfigError(f"{path}: line 1: expected the columns {','.join(COLUMNS_IN)}, missing {','.join(missing)}")
    idx = [header.index(c) for c in COLUMNS_IN]
    out = []
    for n, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        where = f"{path}: line {n}"
        if len(row) < len(header):
            raise ConfigError(f"{where}: expected {len(header)} fields, got {len(row)}")
        vals = [row[k].strip() for k in idx]
        try:
            lat, lon, dep = (float(v) for v in vals[:3])
        except ValueError:
            raise ConfigError(f"{where}: expected numbers in lat_deg,lon_deg,depth_m, got {vals[:3]}") from None
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(dep)) or abs(lat) > 90 or dep < 0:
            raise ConfigError(f"{where}: expected -90 <= lat_deg <= 90 and depth_m >= 0, got {vals[:3]}")
        out.append((lat, lon, dep, _parse_time(vals[3], where), vals))
    return out


def _resolve_env(source: str) -> tuple[Any, Any]:
    """(environment profile or None, ocean field or None) for the command's source argument."""
    from hil_bridge.environment.ocean_model import open_ocean_model, profile_ocean_field
    from hil_bridge.errors import ConfigError
    from hil_bridge.paths import PROFILES_DIR
    from sim_core.environment.ocean_field import OceanField
    from sim_core.environment.profile import load_environment

    p = Path(source)
    if p.suffix.lower() in (".nc", ".nc4", ".cdf", ".netcdf"):
        return None, OceanField(open_ocean_model(p))
    if not p.is_file() and p.suffix == "":
        p = PROFILES_DIR / "environments" / f"{source}.toml"
    if not p.is_file():
        raise ConfigError(f"{source}: no such environment profile or ocean-model file")
    env = load_environment(p)
    return env, profile_ocean_field(env)


def sample_points(source: str, points: list[tuple[float, float, float, int, list[str]]]) -> tuple[list[list[str]], int]:
    """The output rows for the points, and how many were on land."""
    import numpy as np

    env, field = _resolve_env(source)
    rows: list[list[str]] = []
    land = 0

    def fmt(v: float, d: int) -> str:
        return "" if not math.isfinite(v) else f"{v:.{d}f}"

    if field is not None:
        for lat, lon, dep, t, vals in points:
            s = field.sample(t, lat, lon, dep)
            land += int(s.land[0])
            rows.append([*vals, fmt(s.east_m_s[0], 5), fmt(s.north_m_s[0], 5), fmt(s.temperature_c[0], 4),
                         fmt(s.salinity[0], 4)])
        return rows, land
    # a profile without an ocean model: its current model (seeded 0) and water column, uniform in space
    start = env.start_utc
    t0 = int(start.timestamp()) * 1_000_000_000 if start is not None else 0
    model = env.current_model(np.random.default_rng(0))
    water = env.water_column()
    out: list[list[str]] = [[] for _ in points]
    # in time order (the current's noise process only runs forward), written back in the input's order
    for k in sorted(range(len(points)), key=lambda k: points[k][3]):
        _, _, dep, t, vals = points[k]
        n, e, _ = model.velocity_at(max(t - t0, 0), dep)
        temp, sal = water.at(dep)
        out[k] = [*vals, fmt(e, 5), fmt(n, 5), fmt(float(temp), 4), fmt(float(sal), 4)]
    return out, land


def run(args: argparse.Namespace) -> int:
    from hil_bridge.errors import ConfigError

    points = read_points(args.points)
    rows, land = sample_points(args.source, points)
    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(COLUMNS_OUT)
    w.writerows(rows)
    if args.out == "-":
        sys.stdout.write(text.getvalue())
    else:
        try:
            Path(args.out).write_text(text.getvalue(), encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"--out: cannot write {args.out}: {exc.strerror}") from None
    note = f"hil-bridge env sample: {len(rows)} points"
    if land:
        note += f", {land} on land (zero current, no temperature or salinity)"
    print(note + (f" -> {args.out}" if args.out != "-" else ""), file=sys.stderr)
    return 0
