"""The ``hil-bridge`` command line: a thin dispatcher over :mod:`hil_bridge.commands`.

User errors (bad profiles, bad arguments, bad input files) end in one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from hil_bridge import __version__
from hil_bridge.errors import HilBridgeError
from sim_core.errors import SimCoreError

__all__ = ["COMMANDS", "main"]

# name -> module under hil_bridge.commands; listed here so that --help never imports heavy code
COMMANDS: dict[str, str] = {
    "run": "hil_bridge.commands.run",
    "validate": "hil_bridge.commands.validate",
    "bench": "hil_bridge.commands.bench",
    "emit": "hil_bridge.commands.emit",
    "profiles": "hil_bridge.commands.profiles",
    "bag": "hil_bridge.commands.bag",
    "replay": "hil_bridge.commands.replay",
}


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hil-bridge",
        description="Hardware/software-in-the-loop bridge for underwater gliders.",
    )
    parser.add_argument("--version", action="version", version=f"hil-bridge {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            continue
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hil-bridge`` script; returns the process exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "_run"):
        parser.print_help()
        return 2
    try:
        return int(args._run(args))
    except (HilBridgeError, SimCoreError) as exc:
        print(f"hil-bridge {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hil-bridge {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
