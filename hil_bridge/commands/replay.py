"""``hil-bridge replay BAG [RIG] [--realtime | --speed K | --max-speed | --lockstep]``: a recording back onto the wire.

* **Raw** (a bag the bridge recorded, or ``--capture`` ``.tap`` files: BAG is then the folder or a
  file of it): the bytes each port sent go out again on the rig's port of the same name, in the
  recorded order and spacing.
* **Decoded** (any other ROS 1 / ROS 2 bag, or ``--decoded``): sensor topics become samples that the
  rig's instrument profiles encode (``--map /fix=gps``, else the rig's ``[replay] map``; our own
  recordings map themselves).
* **Regression** (``--lockstep``, raw): the replay waits for the flight computer's answer to each
  ``$HBTIM`` tick, compares its commands with those recorded (``--tolerance``), prints the first
  divergence and the worst difference per field, and exits 1 beyond the tolerance. When the rig's
  flight computer is the loopback one, the replay starts it (``--fc-set heading_gain=0.8`` changes a
  mission parameter of it: a changed flight software).

The ports are opened as the rig says (ptys in ``--run-dir``); flight software opens them there.
Every mode is a run of the one run loop (:mod:`hil_bridge.replay.build`): the recording is its sample
source, the ports are its peers, and the time mode paces it as it paces a run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

HELP = "replay a recorded bag or .tap captures onto the rig's ports (raw, decoded, or as a flight-software regression)"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", type=Path, metavar="BAG", help="a ROS 1/2 bag, or a folder (or file) of .tap captures")
    p.add_argument("rig", nargs="?", default="loopback", metavar="RIG", help="rig name or file (default loopback)")
    m = p.add_mutually_exclusive_group()
    m.add_argument("--realtime", action="store_const", dest="mode", const="realtime", help="recorded spacing")
    m.add_argument("--speed", type=float, metavar="K", help="K times the recorded speed")
    m.add_argument("--max-speed", action="store_const", dest="mode", const="max",
                   help="as fast as the readers take it (default)")
    m.add_argument("--lockstep", action="store_const", dest="mode", const="lockstep",
                   help="wait for the flight computer's answer to each tick and compare its commands")
    p.add_argument("--decoded", action="store_true", help="re-encode sensor topics even if the bag has raw bytes")
    p.add_argument("--map", action="append", default=[], metavar="TOPIC=INSTRUMENT",
                   help="feed TOPIC to the rig's instrument (decoded mode; repeatable)")
    p.add_argument("--tolerance", action="append", default=[], metavar="FIELD=VALUE",
                   help="allowed difference of a command field (pump_cc, battery_mm, rudder_deg, thruster_pct), "
                        "or one VALUE for all (default 1e-6)")
    p.add_argument("--fc-set", action="append", default=[], metavar="KEY=VALUE",
                   help="loopback flight computer: override a mission parameter (e.g. heading_gain=0.8)")
    p.add_argument("--no-fc", action="store_true", help="do not start the rig's loopback flight computer")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S", help="lockstep/flow wait limit (s)")
    p.add_argument("--run-dir", type=Path, default=Path("run"), help="where the ptys' symlinks go (default run)")
    p.add_argument("--wait-for-readers", type=float, default=20.0, metavar="S",
                   help="wait this long for every pty to be opened before replaying (default 20)")
    p.add_argument("--summary", type=Path, default=None, help="write the replay summary JSON here")
    p.add_argument("--record", type=Path, default=None, metavar="PATH",
                   help="record the replay's port traffic (both directions) as a bag (MCAP)")


def _is_taps(path: Path) -> list[Path] | None:
    if path.is_dir():
        taps = sorted(path.glob("*.tap"))
        return taps or None
    return [path] if path.suffix == ".tap" else None


def _fc_overrides(items: list[str]) -> dict[str, str]:
    from hil_bridge.errors import ConfigError

    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--fc-set {item!r}: expected KEY=VALUE (a mission parameter, e.g. heading_gain=0.8)")
        out[key] = value
    return out


def _raw(args: argparse.Namespace, rig: Any, opts: Any, tol: dict[str, float]) -> tuple[dict[str, Any], int]:
    from hil_bridge.replay.build import build_raw, run_replay
    from hil_bridge.replay.raw import raw_from_bag, raw_from_taps

    taps = _is_taps(args.bag)
    rec = raw_from_taps(taps) if taps else raw_from_bag(args.bag)
    built = build_raw(rig, rec, opts)
    if opts.mode.value == "lockstep" and rec.fc_port() is not None and not rec.ticks_in_lockstep():
        print("hil-bridge replay: warning: the recording's ticks are not lockstep ones: its flight computer may "
              "have read ahead of each tick, so a regression can differ (record with --lockstep)", file=sys.stderr)
    summary, report = run_replay(built, on_open=_announce, tolerance=tol)
    out = _common(summary, opts)
    assert built.raw is not None
    out["ports_not_in_rig"] = [n for n in rec.ports if n not in built.raw.urls]
    status = 0
    if report is not None:
        for line in report.lines():
            print(line)
        out["regression"] = summary["regression"]
        status = 0 if report.passed else 1
    return out, status


def _decoded(args: argparse.Namespace, rig: Any, opts: Any) -> tuple[dict[str, Any], int]:
    from hil_bridge.replay.build import build_decoded, run_replay
    from hil_bridge.replay.decoded import parse_map

    mapping, labels = parse_map(args.map), {}
    if not mapping and rig.replay_map:  # the rig's [replay] map; one on the command line replaces it
        mapping = dict(rig.replay_map)
        labels = dict.fromkeys(mapping, f"{rig.source}: replay.map")
    built = build_decoded(rig, args.bag, mapping, opts, labels)
    summary, _ = run_replay(built, on_open=_announce)
    out = _common(summary, opts)
    streams = summary.get("streams", {})
    out.update({"decoded": True, "bytes": {n: st["bytes"] for n, st in streams.items()},
                "dropped": sum(int(st["dropped_messages"]) for st in streams.values())})
    return out, 0


def _announce(ctx: Any) -> None:
    """The ports' paths, first on stdout, before the clock starts (flight software and readers open them)."""
    print(json.dumps({"ports": {n: p.address for n, p in ctx.ports.items()}}), flush=True)


def _common(summary: dict[str, Any], opts: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"mode": opts.mode.value, **summary.get("replay", {})}
    for key in ("wall_seconds", "ended_by", "error", "readers_absent", "record", "output_errors"):
        if key in summary:
            out[key] = summary[key]
    out["loop"] = {k: summary.get(k) for k in ("sim_seconds", "rtf", "overruns", "flow_control_waits")}
    return out


def run(args: argparse.Namespace) -> int:
    from hil_bridge.errors import ConfigError
    from hil_bridge.replay.build import ReplayOptions
    from hil_bridge.replay.regression import parse_tolerances
    from hil_bridge.rig import load_rig
    from hil_bridge.timing import Mode

    rig = load_rig(args.rig)
    mode = Mode(args.mode or ("speed" if args.speed else "max"))
    speed = float(args.speed or 1.0)
    if mode is Mode.SPEED and speed <= 0:
        raise ConfigError(f"--speed {args.speed}: expected a number > 0")
    tol = parse_tolerances(args.tolerance)
    opts = ReplayOptions(mode=mode, speed=speed, run_dir=args.run_dir, timeout_s=args.timeout,
                         wait_for_readers_s=args.wait_for_readers, record=args.record,
                         fc_overrides=_fc_overrides(args.fc_set), start_fc=not args.no_fc,
                         log=lambda s: print(s, file=sys.stderr))
    raw = not args.decoded
    if raw and not _is_taps(args.bag):
        from hil_bridge.replay.bagread import open_bag

        with open_bag(args.bag) as bag:
            raw = any(mt == "hil_bridge_msgs/msg/RawBytes" for mt, _ in bag.topics().values())
    if mode is Mode.LOCKSTEP and not raw:
        raise ConfigError("--lockstep replays the raw bytes of a recording; this bag has none (decoded mode only)")
    summary, status = _raw(args, rig, opts, tol) if raw else _decoded(args, rig, opts)
    text = json.dumps(summary, indent=2, default=str)
    if args.summary:
        args.summary.write_text(text + "\n")
    print(text)
    if summary.get("stopped"):
        print(f"hil-bridge replay: {summary['stopped']}", file=sys.stderr)
    if summary.get("ended_by") in ("SIGINT", "SIGTERM"):
        return 130 if summary["ended_by"] == "SIGINT" else 143
    if summary.get("error"):
        print(f"hil-bridge replay: {summary['error']}", file=sys.stderr)
        return max(status, 1)
    return status
