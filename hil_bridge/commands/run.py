"""``hil-bridge run``: fly a rig (default: the loopback mission) and print its summary."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "run a rig: instruments on their ports, the flight computer's commands back into the glider"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("rig", nargs="?", default="loopback", help="rig name in device_profiles/rigs/ or a path "
                   "(default: loopback)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--realtime", action="store_true", help="wall-locked real time")
    g.add_argument("--speed", type=float, metavar="K", help="K times real time")
    g.add_argument("--max-speed", action="store_true", help="as fast as the flight computer reads")
    g.add_argument("--lockstep", action="store_true", help="wait for the flight computer's command every cycle")
    p.add_argument("--duration", metavar="D", help="simulated duration (90s, 10m, 2h); default: until the mission ends")
    p.add_argument("--seed", type=int, help="random seed (default: the rig's)")
    p.add_argument("--start-time", metavar="ISO8601", help="UTC at simulation time 0, e.g. 2024-06-01T12:00:00Z")
    p.add_argument("--summary", metavar="FILE", help="write the summary JSON here too")
    p.add_argument("--plots", metavar="DIR", help="write depth, track and actuator PNGs here")
    p.add_argument("--capture", metavar="DIR", help="record every port's bytes and the time series here")
    p.add_argument("--run-dir", metavar="DIR", help="where the port symlinks go (default: a fresh temp folder)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--lockstep-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the flight computer in lockstep (default 10)")
    p.add_argument("--fc-reopen", metavar="PORT@T", help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    import tempfile

    from hil_bridge.errors import ConfigError
    from hil_bridge.rig import load_rig, parse_duration, parse_utc
    from hil_bridge.runner import Bridge, RunOptions
    from hil_bridge.timing import Mode

    rig = load_rig(args.rig)
    if args.realtime:
        mode = Mode.REALTIME
    elif args.speed is not None:
        if not args.speed > 0:
            raise ConfigError(f"--speed: expected a positive factor, got {args.speed}")
        mode = Mode.SPEED
    elif args.max_speed:
        mode = Mode.MAX
    elif args.lockstep:
        mode = Mode.LOCKSTEP
    else:
        mode = rig.mode
    reopen = None
    if args.fc_reopen:
        port, _, at = args.fc_reopen.partition("@")
        reopen = {"port": port, "at_s": parse_duration(at, "--fc-reopen"), "for_s": 5.0}
    run_dir = Path(args.run_dir) if args.run_dir else Path(tempfile.mkdtemp(prefix="hil-bridge-"))
    opts = RunOptions(
        mode=mode,
        speed=args.speed or 1.0,
        duration_s=parse_duration(args.duration, "--duration") if args.duration else None,
        seed=args.seed,
        start_time=parse_utc(args.start_time, "--start-time") if args.start_time else None,
        run_dir=run_dir,
        capture_dir=Path(args.capture) if args.capture else None,
        plots_dir=Path(args.plots) if args.plots else None,
        progress=not args.no_progress,
        lockstep_timeout_s=args.lockstep_timeout,
        fc_reopen=reopen,
    )
    summary = Bridge(rig, opts).run()
    text = json.dumps(summary, indent=2)
    print(text)
    if args.summary:
        Path(args.summary).write_text(text + "\n")
    if summary.get("error"):
        print(f"hil-bridge run: {summary['error']}", file=sys.stderr)
        return 1
    return 0
