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
    "record": "hil_bridge.benchmarks.record",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object and nothing else on stdout")
    p.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    p.add_argument(
        "--only", action="append", choices=sorted(AREAS), help="run only this area (repeatable)"
    )


def run(args: argparse.Namespace) -> int:
    result: dict[str, Any] = {"python": platform.python_version(), "machine": platform.machine()}
    for area, modname in AREAS.items():
        if args.only and area not in args.only:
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
            for key, value in figures.items():
                print(f"{key:40s} {json.dumps(value)}")
    if args.json:
        print(json.dumps(result, sort_keys=True))
    return 0
