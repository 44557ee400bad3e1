#!/usr/bin/env python3
"""Cut a large DEM (GEBCO NetCDF or GeoTIFF) into local-NED tiles that the simulator loads on demand.

    python tools/cut_dem.py DEM OUT_DIR [--origin LAT,LON] [--spacing M] [--tile-size M] [--overlap M]
                            [--extent=NMIN,NMAX,EMIN,EMAX] [--float64]

The DEM is resampled onto a regular north/east grid of the local tangent frame at ``--origin``
(default: the DEM's centre; use the world's origin, since a world refuses tiles cut for another),
at ``--spacing`` metres (default: the DEM's own latitude spacing), over ``--extent`` (default the
whole DEM; with ``--origin`` and ``--extent`` only the part of the DEM around the extent is read, so
a global GEBCO grid can be cut without loading it), then cut into tiles of about
``--tile-size`` metres (default 1500) with ``--overlap`` metres (default 100) shared with each
neighbour (write ``--extent=-2000,3000,...`` with ``=`` when it starts with a minus sign). The
output format is described in :mod:`hil_bridge.environment.dem`. Prints one summary line;
errors are one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise argparse.ArgumentTypeError(f"{what}: expected {n} comma-separated numbers, got {text!r}")
    return vals


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors in one line (``cut_dem: ...``), exit status 2, like every other error of the tool."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"cut_dem: {message} (see --help)", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog="cut_dem.py", description=__doc__.splitlines()[1] if __doc__ else None)
    p.add_argument("dem", help="input DEM: GEBCO-layout NetCDF (.nc) or geographic GeoTIFF (.tif)")
    p.add_argument("out_dir", help="output tile directory (new or empty)")
    p.add_argument("--origin", type=lambda s: _floats(s, 2, "--origin"), help="LAT,LON of the local frame (deg)")
    p.add_argument("--spacing", type=float, help="grid spacing in metres (default: the DEM's own)")
    p.add_argument("--tile-size", type=float, default=1500.0, help="tile side in metres (default 1500)")
    p.add_argument("--overlap", type=float, default=100.0, help="overlap with each neighbour in metres (default 100)")
    p.add_argument("--extent", type=lambda s: _floats(s, 4, "--extent"),
                   help="NMIN,NMAX,EMIN,EMAX in metres of the local frame (default: the whole DEM)")
    p.add_argument("--float64", action="store_true", help="store float64 tiles (default float32)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from hil_bridge.environment.dem import bbox_of_extent, read_dem, resample_to_local, write_tiles
    from hil_bridge.errors import HilBridgeError
    from sim_core.environment.geodesy import LocalFrame
    from sim_core.errors import SimCoreError

    try:
        if args.tile_size <= 0 or args.overlap < 0 or (args.spacing is not None and args.spacing <= 0):
            raise ValueError("--tile-size and --spacing must be positive and --overlap >= 0")
        if args.extent is not None and args.origin is not None:
            # read only the part of a (possibly global) DEM that the extent needs
            lat0, lon0 = args.origin
            frame = LocalFrame(lat0, lon0, 0.0)
            dem = read_dem(args.dem, bbox_of_extent(frame, args.extent))
        else:
            dem = read_dem(args.dem)
            lat0, lon0 = args.origin if args.origin is not None else dem.centre
            frame = LocalFrame(lat0, lon0, 0.0)
        local = resample_to_local(dem, frame, args.spacing, args.extent)
        index = write_tiles(local, args.out_dir, tile_size_m=args.tile_size, overlap_m=args.overlap,
                            dtype="float64" if args.float64 else "float32")
    except (HilBridgeError, SimCoreError, ValueError) as exc:
        print(f"cut_dem: {exc}", file=sys.stderr)
        return 2
    g = index["grid"]
    print(
        f"cut_dem: {args.dem} -> {args.out_dir}: {len(index['tiles'])} tiles of {g['tile_nodes']} cells "
        f"({g['tile_nodes'] * g['dn_m']:.0f} m) + {g['overlap_nodes']} overlap, grid {g['ni']}x{g['nj']} at "
        f"{g['dn_m']:g} m, origin {lat0:.6f},{lon0:.6f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
