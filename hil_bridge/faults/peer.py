"""The fault-injection peer of ``hil-bridge run``: ``--faults FILE.toml`` and a rig's ``[[fault]]`` tables.

In :meth:`FaultPeer.open` it installs, before any port opens, a sample hook (sample-level faults) and a
transport hook (byte- and link-level faults: one :mod:`~hil_bridge.faults.wire` wrapper per scripted fault
around the port it names). Every injection is an event with its simulation time: in the summary
(``faults``: per scripted window, what was injected, first and last time), in ``faults.csv`` in the
capture directory when the run has one, and in a recorded bag's ``/events`` (kind ``fault``). The run's
seed seeds every fault's random numbers.

Register it in :data:`hil_bridge.run.registry.PEER_MODULES` BEFORE the instrument ports and the link (its
hooks must be in place when they open), and after ``hil_bridge.record.capture`` if the capture's taps
are to record the damaged bytes (the wire) rather than what the bridge meant to send.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.faults.log import FaultEvent, FaultLog
from hil_bridge.faults.sample import SampleFaults, check_field, fault_rng
from hil_bridge.faults.script import FaultScript, load_fault_script
from hil_bridge.faults.wire import WIRE_FAULTS, WrongBaud
from hil_bridge.run.peer import Peer, RunContext
from hil_bridge.run.registry import RunSpec
from hil_bridge.timing import Mode
from hil_bridge.transports.base import Transport

__all__ = ["FC_PORT", "FaultPeer", "add_arguments", "make_peers", "rig_ports"]

FC_PORT = "flight_computer"
"""The name a fault script uses for the flight computer's link port (``on = "flight_computer"``); the
link peer opens it under this name."""
NS = 1_000_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--faults", metavar="FILE.toml", default=None,
                        help="inject the faults of this script (see `hil-bridge faults list`)")


def rig_ports(rig: Any) -> dict[str, tuple[str, str]]:
    """Name -> (sensor kind or ``flight_computer``, ``bytes`` or ``can``) of every port of ``rig``."""
    ports = {s.name: (s.profile.sensor_kind, "can" if s.profile.is_can else "bytes") for s in rig.instruments}
    fc = getattr(rig, "flight_computer", None)
    if fc is not None:
        ports[FC_PORT] = ("flight_computer", "can" if str(fc.profile.link) == "can" else "bytes")
    return ports


def _baud_rates(rig: Any) -> dict[str, int]:
    out = {}
    for s in rig.instruments:
        baud = getattr(s.profile.link, "baud", None)
        if isinstance(baud, int):
            out[s.name] = baud
    return out


def _script(spec: RunSpec) -> FaultScript:
    script: FaultScript = getattr(spec.rig, "faults", None) or FaultScript()
    path = spec.extra.get("faults") or spec.options.extra.get("faults")
    if path:
        script = script.merged(load_fault_script(path))
    return script


def make_peers(spec: RunSpec) -> list[Peer]:
    script = _script(spec)
    if not script:
        return []
    ports = rig_ports(spec.rig)
    script.check_targets(ports)
    for f in script.faults:
        check_field(f, ports[f.on][0], script.source)
    if spec.options.mode is Mode.LOCKSTEP:
        _check_lockstep(script)
    capture = spec.options.capture_dir
    return [FaultPeer(script, baud=_baud_rates(spec.rig), csv_path=Path(capture) / "faults.csv" if capture else None)]


def _check_lockstep(script: FaultScript) -> None:
    """In lockstep the clock waits for the flight computer's command of every cycle: a command delayed or lost
    on the link stops the run at the lockstep timeout, which tests nothing. Refused at start, in one line."""
    for f in script.faults:
        stalls = f.fault == "link_delay" or (f.fault == "link_drop" and f.text("direction") != "acks")
        if stalls:
            raise ConfigError(f"{script.source}: fault[{f.index}] ({f.fault} on {f.on}): in lockstep the clock "
                              "waits for every actuator command, so a delayed or lost one only stops the run; "
                              "inject it with --max-speed, --speed or realtime (link_drop of acks works in lockstep)")


class FaultPeer(Peer):
    """Installs the script's hooks and reports what they injected."""

    kind = "faults"

    def __init__(self, script: FaultScript, *, baud: Mapping[str, int] | None = None, csv_path: Path | None = None,
                 keep_events: bool = False) -> None:
        super().__init__("faults")
        self.script = script
        self.baud = dict(baud or {})
        self.log = FaultLog(script, keep=keep_events, csv_path=csv_path)
        self.t_end_s = 0.0
        self.wrapped: dict[str, list[str]] = {}

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        if ctx.event_sinks:  # a bag being recorded: every injection in /events too
            self.log.listeners.append(self._to_sinks)
        hook = SampleFaults(self.script, self.log, seed=ctx.seed, t0_ns=ctx.t0_ns)
        if hook:
            ctx.sample_hooks.append(hook)
        if any(f.level in ("byte", "link") for f in self.script.faults):
            ctx.transport_hooks.append(self.wrap)

    def _to_sinks(self, ev: FaultEvent) -> None:
        ctx = self.context
        text = f"{ev.on} {ev.fault} ({ev.level}, window {ev.window}) {ev.event}: {ev.detail}"
        for sink in ctx.event_sinks:
            sink("fault", text, ctx.t0_ns + ev.t_ns)

    def wrap(self, name: str, t: Transport[Any]) -> Transport[Any]:
        """The transport hook: ``t`` inside one wrapper per byte/link fault scripted on port ``name``."""
        ctx = self.context
        for f in self.script.on(name, ("byte", "link")):
            cls = WIRE_FAULTS[f.fault]
            w = cls(t, f, self.script, self.log, clock=ctx.sim_clock, t0_ns=ctx.t0_ns, rng=fault_rng(ctx.seed, f))
            if isinstance(w, WrongBaud) and name in self.baud:
                w.line_baud_default = float(self.baud[name])
            self.wrapped.setdefault(name, []).append(f.fault)
            t = w
        return t

    def on_end(self, t_ns: int, reason: str) -> None:
        self.t_end_s = (t_ns - self.context.t0_ns) / NS
        self.log.close()

    def summary(self) -> dict[str, Any]:
        return {"faults": self.log.summary(self.t_end_s)}

    def close(self) -> None:
        self.log.close()
