"""``hil-bridge profiles check [PATH...]`` and ``hil-bridge profiles list``: validate and list instrument profiles."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "check instrument profiles (every shipped one by default) or list them"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    c = sub.add_parser("check", help="validate profiles; exit 1 listing every error, one line each")
    c.add_argument("paths", nargs="*", metavar="PATH",
                   help="profile files, names or folders (default: every shipped instrument profile)")
    sub.add_parser("list", help="list the shipped instrument profiles with their protocol and link")


def _expand(items: list[str]) -> list[Path]:
    from hil_bridge.instruments import shipped_instrument_paths
    from hil_bridge.paths import resolve_profile

    if not items:
        return shipped_instrument_paths()
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            out.extend(sorted(p.rglob("*.toml")))
        else:
            out.append(resolve_profile(item, "instruments"))
    return out


def run(args: argparse.Namespace) -> int:
    from hil_bridge.instruments import (
        CanLink,
        InstrumentProfileError,
        NetworkLink,
        SerialLink,
        load_instrument,
        shipped_instrument_paths,
    )

    if args.action == "list":
        for path in shipped_instrument_paths():
            try:
                prof = load_instrument(path)
            except InstrumentProfileError as exc:
                print(f"{path.stem:24s} INVALID ({len(exc.errors)} errors)")
                continue
            link = prof.link
            if isinstance(link, SerialLink):
                where = f"{link.baud} {link.framing}"
            elif isinstance(link, CanLink):
                where = f"CAN {link.bitrate // 1000} kbit/s"
            else:
                assert isinstance(link, NetworkLink)
                where = f"{link.transport}:{link.port}"
            mode = "polled" if prof.polled else f"{prof.rate_hz:g} Hz"
            msgs = ",".join(m.name for m in prof.messages)
            print(f"{prof.name:24s} {prof.manufacturer} {prof.model} | {prof.protocol} {msgs} | {mode} | {where}")
        return 0

    paths = _expand(list(args.paths))
    errors: list[str] = []
    for path in paths:
        try:
            load_instrument(path)
        except InstrumentProfileError as exc:
            errors.extend(exc.errors)
    for line in errors:
        print(line)
    if errors:
        print(f"{len(errors)} error(s) in {len(paths)} profile(s)", file=sys.stderr)
        return 1
    print(f"{len(paths)} profile(s) OK")
    return 0
