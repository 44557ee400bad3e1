"""``hil-bridge bench``: run the benchmarks and print their figures (one JSON object with --json)."""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import sys
from typing import Any

HELP = "run the speed and memory benchmarks and print their figures"

# area -> module under hil_bridge.benchmarks, each with run(quick: bool) -> dict
AREAS: dict[str, str] = {
    "model": "hil_bridge.benchmarks.model",
    "sensors": "hil_bridge.benchmarks.sensors",
    "codecs": "hil_bridge.benchmarks.codecs",
    "realtime": "hil_bridge.benchmarks.realtime",
    "loopback": "hil_bridge.benchmarks.loopback",
    "calibrate": "hil_bridge.benchmarks.calibrate",
    "soak": "hil_bridge.benchmarks.soak",
    "mapping": "hil_bridge.benchmarks.mapping",  # issue 13: multibeam cost, ocean-model currents
    "links": "hil_bridge.benchmarks.links",
    "slocum": "hil_bridge.benchmarks.slocum",
    "record": "hil_bridge.benchmarks.record",
    "campaign": "hil_bridge.benchmarks.campaign",  # issue 15: fleet kernel, campaigns on dask
}
DEFAULT_OFF = frozenset({"soak"})
"""Areas that run only when asked for with --only (the soak flies a simulated week)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object and nothing else on stdout")
    p.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    p.add_argument(
        "--only", action="append", choices=sorted(AREAS), help="run only this area (repeatable)"
    )


def _cell(v: object) -> str:
    return f"{v:.3f}" if isinstance(v, float) else json.dumps(v)


def format_figures(figures: dict[str, Any], width: int = 80) -> list[str]:
    """Human-readable figures: ``name value`` lines; a mapping of rows (``codec_us``: message -> encode,
    parse) as a table with one row per entry; any other long mapping one entry per line."""
    out: list[str] = []
    for key, value in figures.items():
        flat = json.dumps(value)
        if isinstance(value, dict) and value and all(isinstance(v, dict) for v in value.values()):
            cols = sorted({c for v in value.values() for c in v})
            name_w = max(len(str(k)) for k in value) + 2
            col_w = max(10, *(len(c) + 2 for c in cols))
            out.append(f"{key}:")
            out.append(f"  {'':{name_w}s}" + "".join(f"{c:>{col_w}s}" for c in cols))
            for k, row in value.items():
                out.append(f"  {k:{name_w}s}" + "".join(f"{_cell(row.get(c, '')) if c in row else '-':>{col_w}s}"
                                                        for c in cols))
        elif isinstance(value, dict) and len(f"{key:40s} {flat}") > width:
            out.append(f"{key}:")
            out.extend(f"  {k:38s} {json.dumps(v)}" for k, v in value.items())
        else:
            out.append(f"{key:40s} {flat}")
    return out


def run(args: argparse.Namespace) -> int:
    result: dict[str, Any] = {"python": platform.python_version(), "machine": platform.machine()}
    for area, modname in AREAS.items():
        if (args.only and area not in args.only) or (not args.only and area in DEFAULT_OFF):
            continue
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            continue
        if not args.json:
            print(f"[bench] {area} ...", file=sys.stderr, flush=True)
        figures = mod.run(quick=bool(args.quick))
        result.update(figures)
        if not args.json:
            for line in format_figures(figures):
                print(line)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    return 0
