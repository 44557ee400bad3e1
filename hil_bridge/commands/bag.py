"""``hil-bridge bag recover PATH [--out OUT]`` and ``hil-bridge bag info PATH``: the bags the bridge records."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "recover a bag left by a killed run (rewrites it complete), or list a bag's topics"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = sub.add_parser("recover", help="read every whole message of a killed MCAP/SQLite3 bag into a complete bag")
    r.add_argument("path", type=Path, metavar="PATH", help="the rosbag2 directory (or .mcap file)")
    r.add_argument("--out", type=Path, default=None, help="where to write the bag (default PATH-recovered)")
    i = sub.add_parser("info", help="topics, types and message counts of a bag (any ROS 1 / ROS 2 bag)")
    i.add_argument("path", type=Path, metavar="PATH")


def run(args: argparse.Namespace) -> int:
    if args.action == "recover":
        from hil_bridge.record.bag import recover

        rec = recover(args.path, args.out)
        print(f"{rec.out}: {rec.messages} messages on {len(rec.topics)} topics")
        if rec.stopped:
            print(f"{args.path}: {rec.stopped}")
        return 0
    from hil_bridge.replay.bagread import open_bag

    with open_bag(args.path) as bag:
        for topic, (msgtype, n) in sorted(bag.topics().items()):
            print(f"{topic}\t{msgtype}\t{n}")
    return 0
