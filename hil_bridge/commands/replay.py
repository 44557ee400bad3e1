"""``hil-bridge replay BAG [RIG] [--realtime | --speed K | --max-speed | --lockstep]``: a recording back onto the wire.

* **Raw** (a bag the bridge recorded, or ``--capture`` ``.tap`` files: BAG is then the folder or a
  file of it): the bytes each port sent go out again on the rig's port of the same name, in the
  recorded order and spacing.
* **Decoded** (any other ROS 1 / ROS 2 bag, or ``--decoded``): sensor topics become samples that the
  rig's instrument profiles encode (``--map /fix=gps``; our own recordings map themselves).
* **Regression** (``--lockstep``, raw): the replay waits for the flight computer's answer to each
  ``$HBTIM`` tick, compares its commands with those recorded (``--tolerance``), prints the first
  divergence and the worst difference per field, and exits 1 beyond the tolerance. When the rig's
  flight computer is the loopback one, the replay starts it (``--fc-set heading_gain=0.8`` changes a
  mission parameter of it: a changed flight software).

The ports are opened as the rig says (ptys in ``--run-dir``); flight software opens them there.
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


def _port_urls(rig: Any) -> dict[str, str]:
    urls = {i.name: i.port for i in rig.instruments}
    if rig.flight_computer is not None:
        urls["flight_computer"] = rig.flight_computer.port
    return urls


class _Clock:
    """The replay's simulation time (what a --record bag is stamped with)."""

    def __init__(self) -> None:
        self.t_ns = 0

    def __call__(self) -> int:
        return self.t_ns


def _open_ports(rig: Any, names: list[str], args: argparse.Namespace, clock: _Clock, *, mode: str = "max",
                speed: float = 1.0) -> tuple[dict[str, Any], Any]:
    """The rig's ports of ``names`` (and the --record bag's hook). In the wall-paced modes the ptys pace their
    bytes at the reader's baud rate on a clock running ``speed`` times the wall clock, as in a run."""
    import time
    from datetime import UTC, datetime

    from hil_bridge.run.peer import RunContext
    from hil_bridge.timing import Mode
    from sim_core.environment.geodesy import LocalFrame

    urls = _port_urls(rig)
    args.run_dir.mkdir(parents=True, exist_ok=True)
    ctx = RunContext(mode=Mode.MAX, speed=1.0, period_ns=0, frame=LocalFrame(*_origin(rig)),
                     start_utc=datetime.now(UTC), t0_ns=0, run_dir=args.run_dir, seed=0, rig_name=rig.name,
                     sim_clock=clock, log=lambda s: print(s, file=sys.stderr))
    if mode in ("realtime", "speed"):
        k = speed if mode == "speed" else 1.0
        ctx.pacing_clock = lambda: int(time.monotonic_ns() * k)
    recorder = None
    if args.record is not None:
        from hil_bridge.record.bag import BagRecorder

        recorder = BagRecorder(args.record, "mcap", min_free_mb=1.0)
        recorder.open(ctx)
    return {n: ctx.open_port(n, urls[n]) for n in names if n in urls}, recorder


def _start_loopback(rig: Any, ports: dict[str, Any], run_dir: Path, overrides: list[str]) -> Any:
    import dataclasses
    import subprocess

    from hil_bridge.errors import ConfigError

    fc = rig.flight_computer
    mission = dataclasses.asdict(rig.mission)
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or key not in mission:
            raise ConfigError(f"--fc-set {item!r}: expected KEY=VALUE with KEY one of {', '.join(sorted(mission))}")
        mission[key] = type(mission[key])(json.loads(value)) if not isinstance(mission[key], tuple) else mission[key]
    cfg_ports = []
    for spec in rig.instruments:
        if spec.name in ports:
            prof = spec.profile
            cfg_ports.append({"name": spec.name, "path": ports[spec.name].address, "protocol": prof.protocol,
                              "options": dict(prof.raw_options), "kind": prof.sensor_kind,
                              "baud": getattr(prof.link, "baud", 115200)})
    config = {"link": ports["flight_computer"].address, "ports": cfg_ports, "mission": mission,
              "origin": list(_origin(rig)), "status": str(run_dir / "fc_status.json"),
              "fc_profile": str(fc.profile.source), "lockstep": True, "reopen": None}
    cfg = run_dir / "fc_config.json"
    cfg.write_text(json.dumps(config, indent=1))
    log = (run_dir / "fc.log").open("wb")
    return subprocess.Popen([sys.executable, "-m", "hil_bridge.loopback.process", str(cfg)], stdout=log,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def _wait_readers(ports: dict[str, Any], seconds: float) -> list[str]:
    import time

    deadline = time.monotonic() + seconds
    while True:
        for p in ports.values():
            p.pump()
        absent = [n for n, p in ports.items() if p.scheme == "pty" and p.room() is None]
        if not absent or time.monotonic() > deadline:
            return absent
        time.sleep(0.02)


def _drain_out(ports: dict[str, Any], timeout_s: float) -> None:
    """Let paced output reach the readers before the ports close (bounded by ``timeout_s``)."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for p in ports.values():
            p.pump()
        if all(p.backlog() == 0 for p in ports.values()):
            return
        time.sleep(0.005)


def _raw(args: argparse.Namespace, rig: Any, mode: str, speed: float) -> tuple[dict[str, Any], int]:
    from hil_bridge.replay.raw import RawReplayer, raw_from_bag, raw_from_taps
    from hil_bridge.replay.regression import commands, compare, parse_tolerances

    taps = _is_taps(args.bag)
    rec = raw_from_taps(taps) if taps else raw_from_bag(args.bag)
    tol = parse_tolerances(args.tolerance)
    names = [n for n in rec.ports if n in _port_urls(rig)]
    skipped = [n for n in rec.ports if n not in names]
    clock = _Clock()
    ports, recorder = _open_ports(rig, names, args, clock, mode=mode, speed=speed)
    proc = None
    try:
        fc_port = rec.fc_port()
        if mode == "lockstep" and rig.flight_computer is not None and rig.flight_computer.loopback and not args.no_fc:
            if fc_port is None or fc_port not in ports:
                from hil_bridge.errors import ConfigError

                raise ConfigError(f"{args.bag}: no flight-computer port with $HBTIM ticks to replay in lockstep")
            proc = _start_loopback(rig, ports, args.run_dir, args.fc_set)
        print(json.dumps({"ports": {n: p.address for n, p in ports.items()}}), flush=True)
        absent = _wait_readers(ports, args.wait_for_readers)
        if mode == "lockstep" and fc_port is not None and not rec.ticks_in_lockstep():
            print("hil-bridge replay: warning: the recording's ticks are not lockstep ones: its flight computer may "
                  "have read ahead of each tick, so a regression can differ (record with --lockstep)", file=sys.stderr)
        replayer = RawReplayer(rec, ports, mode=mode, speed=speed, timeout_s=args.timeout, clock=clock)
        result = replayer.run()
        summary: dict[str, Any] = {
            "mode": mode, "source": rec.source, "items": result.items, "bytes": result.bytes,
            "dropped": result.dropped, "per_port": result.per_port, "ticks": result.ticks,
            "sim_seconds": ((result.t_last_ns or 0) - (result.t_first_ns or 0)) / 1e9, "wall_seconds": result.wall_s,
            "ports_not_in_rig": skipped, "readers_absent": absent, "stopped": rec.stopped,
            "lateness_us": result.lateness_us()}
        status = 0
        if mode == "lockstep" and fc_port is not None:
            old = commands(rec.received_bytes(fc_port))
            new = commands(bytes(result.received.get(fc_port, b"")))
            report = compare(old, new, tol)
            for line in report.lines():
                print(line)
            summary["regression"] = {"passed": report.passed, "compared": report.compared,
                                     "missing": len(report.missing), "first_divergence": report.first,
                                     "worst": {f: w.diff for f, w in report.worst.items()}}
            status = 0 if report.passed else 1
        return summary, status
    finally:
        for p in ports.values():
            p.close()
        if recorder is not None:
            recorder.close()
        if proc is not None:
            proc.terminate()
            proc.wait(10)


def _decoded(args: argparse.Namespace, rig: Any, mode: str, speed: float) -> tuple[dict[str, Any], int]:
    import time

    from hil_bridge.instruments.stream import InstrumentStream
    from hil_bridge.replay.decoded import BagSampleSource, parse_map, rig_instruments

    src = BagSampleSource(args.bag, rig_instruments(rig), parse_map(args.map), lat_deg=_origin(rig)[0])
    names = sorted({r.instrument for r in src.routes})
    clock = _Clock()
    ports, recorder = _open_ports(rig, names, args, clock, mode=mode, speed=speed)
    specs = {i.name: i for i in rig.instruments}
    streams = {n: InstrumentStream(specs[n].profile) for n in names}
    sent = dict.fromkeys(names, 0)
    dropped = 0
    try:
        print(json.dumps({"ports": {n: p.address for n, p in ports.items()}}), flush=True)
        absent = _wait_readers(ports, args.wait_for_readers)
        w0 = time.monotonic_ns()
        period = 1_000_000_000
        while not src.finished:
            for t, _veh, inst, sample in src.advance(period).samples():
                clock.t_ns = t
                if mode in ("realtime", "speed"):
                    due = w0 + int(t / (speed if mode == "speed" else 1.0))
                    while (left := due - time.monotonic_ns()) > 0:
                        for p in ports.values():
                            p.pump()
                        time.sleep(min(left / 1e9, 0.01))
                port = ports[inst]
                for e in streams[inst].on_sample(t, {type(sample): sample}):
                    deadline = time.monotonic() + args.timeout
                    while (room := port.room()) is not None and room < len(e.data) and time.monotonic() < deadline:
                        port.pump()
                        time.sleep(0.0005)
                    if port.send(e.data):
                        sent[inst] += len(e.data)
                    else:
                        dropped += 1
                port.pump()
        _drain_out(ports, args.timeout)
        summary = {"mode": mode, "decoded": True, **src.summary()["replay"], "bytes": sent, "dropped": dropped,
                   "readers_absent": absent, "wall_seconds": (time.monotonic_ns() - w0) / 1e9}
        return summary, 0
    finally:
        for p in ports.values():
            p.close()
        if recorder is not None:
            recorder.close()


def run(args: argparse.Namespace) -> int:
    from hil_bridge.errors import ConfigError
    from hil_bridge.rig import load_rig

    rig = load_rig(args.rig)
    mode = args.mode or ("speed" if args.speed else "max")
    speed = float(args.speed or 1.0)
    if mode == "speed" and speed <= 0:
        raise ConfigError(f"--speed {args.speed}: expected a number > 0")
    raw = not args.decoded
    if raw and not _is_taps(args.bag):
        from hil_bridge.replay.bagread import open_bag

        with open_bag(args.bag) as bag:
            raw = any(mt == "hil_bridge_msgs/msg/RawBytes" for mt, _ in bag.topics().values())
    if mode == "lockstep" and not raw:
        raise ConfigError("--lockstep replays the raw bytes of a recording; this bag has none (decoded mode only)")
    summary, status = (_raw if raw else _decoded)(args, rig, mode, speed)
    text = json.dumps(summary, indent=2, default=str)
    if args.summary:
        args.summary.write_text(text + "\n")
    print(text)
    if summary.get("stopped"):
        print(f"hil-bridge replay: {summary['stopped']}", file=sys.stderr)
    return status


def _origin(rig: Any) -> tuple[float, float]:
    """The rig's start (lat, lon); a rig placed by its flight computer's mission needs one to be replayed."""
    start = rig.require_start("replay")
    return start.lat_deg, start.lon_deg
