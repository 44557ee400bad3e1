"""``hil-bridge emit PROFILE``: the bytes one instrument would send during the canned dive, and the truth behind them.

The dive (:mod:`hil_bridge.emit.canned_dive`) starts and ends with some minutes at the surface, over water
about 40 m deep. The byte stream goes to ``--out`` (stdout by default); ``--truth FILE.csv`` writes one
row per message with its time and the true quantities it encodes. A polled instrument is polled with its
first poll command at its rate, and the stream is its replies. CAN profiles write candump log lines
(``.log``, ``.txt`` or stdout) or any python-can log format by the file's suffix (``.asc``, ``.blf``,
``.csv``, ``.trc``).
"""

from __future__ import annotations

import argparse
import os
import sys

HELP = "write the byte stream an instrument profile sends during the canned dive (and its truth as CSV)"

__all__ = ["HELP", "add_arguments", "parse_duration", "run"]

def parse_duration(text: str) -> float:
    """``60s``, ``10m``, ``2h``, ``1h30m``, ``1.5s`` to seconds (:mod:`hil_bridge.durations`: the syntax of
    every command); ConfigError (one line) otherwise."""
    from hil_bridge.durations import parse_duration as parse

    return parse(text, "--duration")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("profile", metavar="PROFILE", help="instrument profile name (see `profiles list`) or path")
    p.add_argument("--duration", default=None, help="how much of the dive to emit (60s, 10m, 2h; default: all)")
    p.add_argument("--out", default="-", help="where the bytes go (default: stdout)")
    p.add_argument("--truth", default=None, metavar="FILE.csv", help="write the true values behind each message")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")


def run(args: argparse.Namespace) -> int:
    from hil_bridge.emit.emitter import emit_dive

    duration = parse_duration(args.duration) if args.duration is not None else None
    try:
        report = emit_dive(args.profile, out=args.out, truth=args.truth, duration_s=duration, seed=args.seed)
    except BrokenPipeError:
        # the reader went away (`| head`): not an error of ours; keep Python from complaining at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    print(
        f"hil-bridge emit: {report.messages} messages, {report.bytes} bytes over {report.duration_s:.0f} s"
        + (f" -> {args.out}" if args.out != "-" else ""),
        file=sys.stderr,
    )
    return 0
