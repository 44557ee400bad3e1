"""``hil-bridge run``: fly a rig (default: the loopback mission) and print its summary."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

HELP = "run a rig: instruments on their ports, the flight computer's commands back into the glider"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hil_bridge.run.registry import add_peer_arguments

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
    p.add_argument("--summary", metavar="FILE", help="write the summary JSON here too (written first, before plots)")
    p.add_argument("--plots", metavar="DIR", help="write depth, track and actuator PNGs here")
    p.add_argument("--capture", metavar="DIR", help="record every port's bytes and the time series here")
    p.add_argument("--run-dir", metavar="DIR", help="where the port symlinks go (default: a fresh temp folder, "
                   "removed after the run)")
    p.add_argument("--keep", action="store_true", help="keep the temporary run folder (fc.log, fc_status.json)")
    p.add_argument("--no-wait", action="store_true", help="bench rigs: start the clock at once instead of waiting "
                   "for the flight computer's first message")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--lockstep-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the flight computer in lockstep (default 10)")
    p.add_argument("--fc-reopen", metavar="PORT@T", help=argparse.SUPPRESS)
    add_peer_arguments(p)


def run(args: argparse.Namespace) -> int:
    from hil_bridge.compile import ensure_compiled
    from hil_bridge.errors import ConfigError
    from hil_bridge.outputs import check_output_dir, check_output_file
    from hil_bridge.rig import load_rig, parse_duration, parse_utc
    from hil_bridge.run.build import build_run
    from hil_bridge.run.loop import RunLoop
    from hil_bridge.run.options import RunOptions
    from hil_bridge.run.progress import rich_progress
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
    if mode is Mode.LOCKSTEP and (rig.flight_computer is None or not rig.flight_computer.profile.lockstep):
        raise ConfigError(f"{rig.source}: lockstep needs a [flight_computer] whose profile answers every tick")
    reopen = None
    if args.fc_reopen:
        port, _, at = args.fc_reopen.partition("@")
        reopen = {"port": port, "at_s": parse_duration(at, "--fc-reopen"), "for_s": 5.0}
    # every output is checked before anything is simulated: a bad path is one line now, not a lost run
    summary_path = check_output_file(args.summary, "--summary") if args.summary else None
    capture = check_output_dir(args.capture, "--capture") if args.capture else None
    plots = check_output_dir(args.plots, "--plots") if args.plots else None
    temporary = not args.run_dir
    run_dir = check_output_dir(args.run_dir, "--run-dir") if args.run_dir else Path(
        tempfile.mkdtemp(prefix="hil-bridge-"))
    opts = RunOptions(
        mode=mode,
        speed=args.speed or 1.0,
        duration_s=parse_duration(args.duration, "--duration") if args.duration else None,
        seed=args.seed,
        start_time=parse_utc(args.start_time, "--start-time") if args.start_time else None,
        run_dir=run_dir,
        capture_dir=capture,
        plots_dir=plots,
        progress=not args.no_progress,
        lockstep_timeout_s=args.lockstep_timeout,
        wait_for_fc=not args.no_wait,
        fc_reopen=reopen,
        extra=vars(args),
    )
    ensure_compiled(opts.log)
    try:
        built = build_run(rig, opts)
        duration = opts.duration_s if opts.duration_s is not None else rig.duration_s
        with rich_progress(round(duration * 1e9) if duration else None, opts.progress) as progress:
            loop = RunLoop(built.source, built.peers, built.context, duration_s=duration,
                           lockstep_timeout_s=opts.lockstep_timeout_s, summary_path=summary_path,
                           progress=progress, announce_wait=rig.has_external_hardware)
            ctx = built.context
            loop.on_open = lambda: _announce(rig, ctx.ports, opts.log, mode)
            summary = loop.run()
    finally:
        if temporary and not args.keep:
            shutil.rmtree(run_dir, ignore_errors=True)
    print(json.dumps(summary, indent=2))
    if summary.get("ended_by") in ("SIGINT", "SIGTERM"):  # the shell's convention: 128 + the signal
        return 130 if summary["ended_by"] == "SIGINT" else 143
    if summary.get("error"):
        print(f"hil-bridge run: {summary['error']}", file=sys.stderr)
        return 1
    return 0


def _announce(rig: object, ports: Mapping[str, object], log: object, mode: object) -> None:
    """At start: the port paths; for a bench rig (real flight software), the whole interface sheet."""
    from hil_bridge.rig import Rig
    from hil_bridge.run.sheet import rig_sheet

    assert isinstance(rig, Rig) and callable(log)
    addresses = {name: getattr(t, "address", str(t)) for name, t in ports.items()}
    log(f"rig {rig.name}: mode {getattr(mode, 'value', mode)}")
    if rig.has_external_hardware:
        log(rig_sheet(rig, addresses))
    else:
        for name, addr in addresses.items():
            log(f"  {name:16s} {addr}")
