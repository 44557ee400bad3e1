"""``hil-bridge faults list`` (every fault the bridge injects, its parameters and what a flight computer
should do about it) and ``hil-bridge faults check FILE.toml [--rig RIG]`` (validate a fault script)."""

from __future__ import annotations

import argparse
import textwrap

HELP = "list the faults the bridge can inject, or check a fault script"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="every fault: level, what it applies to, parameters, expected reaction")
    ls.add_argument("names", nargs="*", metavar="FAULT", help="only these faults")
    c = sub.add_parser("check", help="validate a fault script (against a rig's instruments with --rig)")
    c.add_argument("script", metavar="FILE.toml")
    c.add_argument("--rig", default=None, help="check the instrument names against this rig (name or path)")


def _describe(name: str, width: int = 100) -> list[str]:
    from hil_bridge.faults.catalog import FAULTS

    k = FAULTS[name]
    where = "any instrument" if k.level == "sample" and not k.sensors else (
        f"{' or '.join(k.sensors)} instruments" if k.sensors else
        "the flight computer's port" if k.level == "link" else f"{' or '.join(k.transport)} ports")
    out = [f"{k.name} ({k.level} level, {where})"]
    wrap = textwrap.TextWrapper(width=width, initial_indent="    ", subsequent_indent="    ")
    out += wrap.wrap(k.help)
    for pname, p in k.params.items():
        rng = f"one of {', '.join(p.choices)}" if p.choices else (
            f"{p.lo:g}..{p.hi:g}{' ' + p.unit if p.unit else ''}" if p.lo is not None and p.hi is not None else "")
        default = f"default {p.default!r}" if isinstance(p.default, str) else f"default {p.default:g}"
        out += textwrap.wrap(f"{pname} = {p.help} ({rng}; {default})" if rng else f"{pname} = {p.help} ({default})",
                             width=width, initial_indent="    ", subsequent_indent="        ")
    if k.reaction:
        out += wrap.wrap(f"expected of a flight computer: {k.reaction}")
    return out


def run(args: argparse.Namespace) -> int:
    from hil_bridge.errors import ConfigError, unknown_key_message
    from hil_bridge.faults.catalog import FAULTS

    if args.action == "list":
        names = list(args.names) or list(FAULTS)
        for n in names:
            if n not in FAULTS:
                raise ConfigError(f"{n!r}: {unknown_key_message(n, FAULTS).replace('key', 'fault')}")
        print("[[fault]] tables: at, for, on, fault, and the parameters below (format: hil_bridge/faults/script.py)\n")
        for n in names:
            print("\n".join(_describe(n)))
            print()
        return 0

    from hil_bridge.faults.script import load_fault_script

    script = load_fault_script(args.script)
    if args.rig:
        from hil_bridge.faults.peer import rig_ports
        from hil_bridge.faults.sample import check_field
        from hil_bridge.rig import load_rig

        ports = rig_ports(load_rig(args.rig))
        script.check_targets(ports)
        for f in script.faults:
            check_field(f, ports[f.on][0], script.source)
    rep = f", repeating every {script.repeat_s:g} s" if script.repeat_s else ""
    print(f"{args.script}: {len(script.faults)} fault(s) OK{rep}")
    return 0
