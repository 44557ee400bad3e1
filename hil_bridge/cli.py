"""The ``hil-bridge`` command line: a thin dispatcher over :mod:`hil_bridge.commands`.

User errors (bad profiles, bad arguments, bad input files) end in one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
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
    "rig": "hil_bridge.commands.rig",
    "calibrate": "hil_bridge.commands.calibrate",
    "flight-replay": "hil_bridge.commands.flight_replay",
    "faults": "hil_bridge.commands.faults",
    "env": "hil_bridge.commands.env",  # issue 13: env sample
    "map": "hil_bridge.commands.map",  # issue 13: the map a mission makes
    "bag": "hil_bridge.commands.bag",
    "replay": "hil_bridge.commands.replay",
    "campaign": "hil_bridge.commands.campaign",  # issue 15: Monte-Carlo campaigns on dask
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


_NEGATIVE = re.compile(r"^-[\d.]")
_DURATION_OPTIONS = frozenset({"--duration"})


def _attach_negative_values(argv: Sequence[str]) -> list[str]:
    """``--duration -5m`` -> ``--duration=-5m``: argparse takes ``-5m`` for an option and says "expected
    one argument"; attached, the value reaches the duration parser, which says what is wrong with it."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in _DURATION_OPTIONS and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hil-bridge`` script; returns the process exit status."""
    parser = _build_parser()
    args = parser.parse_args(_attach_negative_values(sys.argv[1:] if argv is None else argv))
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
    except BrokenPipeError:
        # the reader went away (`hil-bridge profiles list | head`): not an error of ours. Point stdout at
        # /dev/null so that the interpreter's flush at exit does not raise again (Python docs, "Note on
        # SIGPIPE" in the signal module)
        _quiet_stdout()
        return 0


def _quiet_stdout() -> None:
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    finally:
        os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
