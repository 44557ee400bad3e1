"""``hil-bridge map RUN_OUTPUT...``: the map a mission made, from its capture folder(s).

Grids the soundings of one or more capture folders (``run --capture DIR``: multibeam ``.kmall`` files,
DVL altitudes and altimeter ranges, placed on ``truth.csv``) into ``bathymetry.tif`` (mean depth per
cell) and ``coverage.tif`` (soundings per cell), GeoTIFFs in the UTM zone of the soundings, and
``map.png`` (coverage over the DEM with the track; the mapped depth), and prints the numbers
(``map.json``): coverage km2, sounding density, and the difference of the soundings to the DEM
truth (mean, std, 95th percentile of its magnitude). The DEM is the environment profile's
(``--env``, default the default mission's ``conception_bay``) or a DEM file (``--dem``).
A capture without soundings, or a DEM that does not cover the track, is a one-line error.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "grid a run's soundings into bathymetry and coverage GeoTIFFs and PNG maps, with coverage and DEM difference"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="+", metavar="RUN_OUTPUT", help="capture folder(s) of hil-bridge run --capture")
    p.add_argument("--env", default=None, help="environment profile (name or .toml) whose DEM is the truth "
                   "(default: conception_bay, the default mission's)")
    p.add_argument("--dem", default=None, help="a DEM file or tile directory as the truth instead of --env")
    p.add_argument("--cell-m", type=float, default=5.0, help="grid cell size in metres (default 5)")
    p.add_argument("--out", default=None, help="output folder (default: RUN_OUTPUT/map)")


def run(args: argparse.Namespace) -> int:
    from hil_bridge.environment.dem import DirectoryTileSource, open_profile_seabed, open_seabed, read_dem
    from hil_bridge.errors import ConfigError
    from hil_bridge.paths import PROFILES_DIR
    from hil_bridge.record.mapping import compare_to_dem, grid_soundings, read_capture, write_map
    from sim_core.environment.geodesy import LocalFrame
    from sim_core.environment.profile import load_environment

    if args.env and args.dem:
        raise ConfigError("--env and --dem: give one DEM truth, not both")
    folders = [Path(r) for r in args.runs]
    s = read_capture(folders)
    if args.dem:
        dem_path = Path(args.dem)
        if dem_path.is_dir():
            frame = DirectoryTileSource(dem_path).frame
        elif dem_path.is_file():
            frame = LocalFrame(*read_dem(dem_path).centre)
        else:
            raise ConfigError(f"--dem: no such DEM file or tile directory {dem_path}")
        seabed = open_seabed(dem_path, frame)
    else:
        name = args.env or "conception_bay"
        path = Path(name)
        if not path.is_file():
            path = PROFILES_DIR / "environments" / f"{name}.toml"
        if not path.is_file():
            raise ConfigError(f"--env: no environment profile {name!r}")
        env = load_environment(path)
        frame = env.frame()
        found = open_profile_seabed(env, frame)
        if found is None:
            raise ConfigError(f"{path}: the environment has no seabed to compare the map with (give --dem)")
        seabed = found
    g = grid_soundings(s, args.cell_m)
    diff = compare_to_dem(s, seabed, frame)
    out = Path(args.out) if args.out else folders[0] / "map"
    numbers = write_map(out, s, g, seabed, frame, diff)
    print(json.dumps(numbers, indent=2))
    return 0
