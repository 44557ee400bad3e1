"""``hil-bridge rig show NAME`` and ``hil-bridge rig list``: a rig's interface control sheet, the shipped rigs."""

from __future__ import annotations

import argparse

HELP = "show a rig's interface control sheet (ports, protocols, polls, actuator limits) or list the rigs"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    s = sub.add_parser("show", help="print what is on each port of the rig and what its flight computer may command")
    s.add_argument("rig", help="rig name in device_profiles/rigs/ or a path")
    sub.add_parser("list", help="list the shipped rigs with their description")


def run(args: argparse.Namespace) -> int:
    from hil_bridge.errors import ConfigError
    from hil_bridge.rig import load_rig, shipped_rigs
    from hil_bridge.run.sheet import rig_sheet

    if args.action == "list":
        for path in shipped_rigs():
            try:
                rig = load_rig(path)
            except ConfigError as exc:
                print(f"{path.stem:16s} INVALID   {exc}")
                continue
            print(f"{rig.name:16s} {rig.mode.value:9s} {rig.description}")
        return 0
    print(rig_sheet(load_rig(args.rig)))
    return 0
