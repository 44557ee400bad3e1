"""The loopback flight computer process: ``python -m hil_bridge.loopback.process CONFIG.json``.

It behaves like flight software on a real glider computer: it opens the virtual serial ports by
their paths, sets their baud rates, parses the instrument bytes with the project's own parsers,
runs :class:`~hil_bridge.loopback.controller.Controller` once per control cycle and sends its
actuator commands back over the actuator link (the line protocol of
:mod:`hil_bridge.links.line_protocol`).

Time comes from the bridge: each ``$HBTIM`` tick on the link is a control cycle at that simulation
time. Before a tick the bridge sends ``$HBSYN,<t_ms>,<port>:<bytes>,...``: how many bytes it has put
on each instrument port so far (cumulative, less what it flushed as stale). The flight computer reads
each port until it has them (or a short wall-clock timeout passes, after which it takes the bridge's
count as its own: a port it reopened, bytes flushed as stale), so that in lockstep its decisions
depend only on the data, not on the order in which the kernel wakes the ports: two runs with one
seed decide alike.

When the mission is done it sends ``$HBEND,<t_ms>,done`` and exits; on the bridge's ``$HBEND`` (the
run is over), SIGTERM/SIGINT, or when the bridge closes the link it stops too. Either way it writes its
status JSON (mission events, per-stream message and decode-error counts, dead-reckoning errors at
GPS fixes) and exits 0.

The config JSON (written by the bridge)::

    {"link": "/run/ttyFC", "ports": [{"name": "gps", "path": "...", "protocol": "nmea0183",
      "options": {...}, "kind": "gps", "baud": 9600}, ...],
     "mission": {...Mission fields...}, "origin": [lat, lon], "status": "/run/fc_status.json",
     "fc_profile": "generic-line", "lockstep": true, "reopen": {"port": "gps", "at_s": 600, "for_s": 5}}
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import signal
import sys
import termios
import time
import tty
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.codecs.base import PushParser
from hil_bridge.codecs.nmea_framing import SentenceParser
from hil_bridge.codecs.registry import default_registry
from hil_bridge.errors import DecodeError
from hil_bridge.links.line_protocol import ActuatorCommand, EndOfRun, Hello, PortSync, TimeTick, decode_line, encode
from hil_bridge.links.profile import FlightComputerProfile, load_flight_computer
from hil_bridge.loopback.controller import Controller, Mission, Nav, Phase

__all__ = ["main"]

NAME = "hil-loopback-fc"
SYNC_TIMEOUT_S = 0.5
_BAUD_CONST = {int(name[1:]): getattr(termios, name) for name in dir(termios)
               if name.startswith("B") and name[1:].isdigit()}


@dataclass
class _Port:
    name: str
    path: str
    kind: str
    baud: int
    parser: PushParser[Any]
    fd: int = -1
    messages: int = 0
    bytes_in: int = 0
    sync_offset: int = 0
    """Bridge byte count minus ours, learnt when a count could not be met (reopen, stale flush)."""
    sync_timeouts: int = 0
    reopens: int = 0
    last_message_t_s: float = math.nan
    after_reopen: int = 0
    errors_before_flush: int = 0
    hangups: int = 0
    """Times the bridge closed the port under us (EIO or end of file: a USB adapter unplugged)."""
    hung_up: bool = False

    def open(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        # TCSANOW, not setraw's default TCSAFLUSH: what the bridge wrote before we opened is read (or flushed
        # by the bridge, which counts it), never silently discarded by us (byte conservation)
        tty.setraw(fd, termios.TCSANOW)
        attrs = termios.tcgetattr(fd)
        speed = _BAUD_CONST.get(self.baud, termios.B115200)
        attrs[4] = attrs[5] = speed
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
        self.fd = fd

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1
        self.parser.flush()  # a half sentence from before the close is not an error

    @property
    def decode_errors(self) -> int:
        return self.parser.stats.error_count


@dataclass
class FlightComputer:
    """The process's state: ports, link, controller, counters."""

    ports: dict[str, _Port]
    link_fd: int
    controller: Controller
    profile: FlightComputerProfile
    status_path: Path
    reopen: dict[str, Any] | None = None
    nav: Nav = field(default_factory=Nav)
    link_parser: SentenceParser = field(default_factory=lambda: SentenceParser(starts=b"$"))
    seq: int = 0
    ticks: int = 0
    commands: int = 0
    link_errors: int = 0
    stop: bool = False
    ended_by: str = ""
    _sync: dict[str, int] | None = None
    _reopen_state: str = "waiting"
    _reopen_until: float = 0.0

    # -------------------------------------------------------------------------------- input
    def on_message(self, port: _Port, msg: Any) -> None:
        port.messages += 1
        nav = self.nav
        kind = port.kind
        if kind == "gps":
            q = getattr(msg, "fix_quality", None)
            lat = getattr(msg, "lat_deg", math.nan)
            if q is not None and q > 0 and math.isfinite(lat):
                nav.gps = (lat, float(msg.lon_deg))
        elif kind == "dvl":
            var = getattr(msg, "variable", None)
            if var is not None:
                nav.heading_rad = math.radians(var.heading_deg)
                nav.pitch_rad = math.radians(var.pitch_deg)
                nav.roll_rad = math.radians(var.roll_deg)
            bt = getattr(msg, "bottom_track", None)
            if bt is not None:
                ve, vn = bt.velocity_m_s[0], bt.velocity_m_s[1]
                # PD0 bottom track in earth frame is the bottom moving past the DVL: negate it
                nav.bottom_vel_ne = (-vn, -ve) if math.isfinite(ve) and math.isfinite(vn) else None
                ranges = [r for r in bt.range_m if math.isfinite(r)]
                if ranges and not self.ports_have("altimeter"):
                    nav.altitude_m = min(ranges) * math.cos(math.radians(30.0))
        elif kind == "altimeter":
            r = getattr(msg, "range_m", math.nan)
            nav.altitude_m = r if getattr(msg, "valid", True) and math.isfinite(r) else math.nan
        elif kind == "pressure":
            depth = getattr(msg, "depth_m", None)
            if depth is None or not math.isfinite(depth):
                p = getattr(msg, "pressure_dbar", math.nan)
                depth = p / 1.0053 if math.isfinite(p) else None  # ~1.005 dbar per m in cold seawater
            if depth is not None:
                nav.depth_m = max(0.0, float(depth))

    def ports_have(self, kind: str) -> bool:
        return any(p.kind == kind for p in self.ports.values())

    def read_port(self, port: _Port) -> None:
        if port.fd < 0:
            return
        try:
            data = os.read(port.fd, 65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:  # the far end hung up: close, and reopen the path at the next cycle (as a driver would)
            port.close()
            port.hangups += 1
            port.hung_up = True
            return
        port.bytes_in += len(data)
        for msg in port.parser.feed(data):
            if port.reopens:
                port.after_reopen += 1
            self.on_message(port, msg)

    def read_link(self) -> None:
        try:
            data = os.read(self.link_fd, 65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.stop = True  # the bridge closed the link
            return
        if not data:
            self.stop = True
            return
        for s in self.link_parser.feed(data):
            try:
                msg = decode_line(s.raw)
            except DecodeError:
                self.link_errors += 1
                continue
            if isinstance(msg, PortSync):
                self._sync = dict(msg.counts)
            elif isinstance(msg, TimeTick):
                self.on_tick(msg)
            elif isinstance(msg, EndOfRun):
                # the bridge ends the run: read what is still in the ports, then report and exit
                self.ended_by = msg.reason
                self._linger()
                self.stop = True

    # -------------------------------------------------------------------------------- cycle
    def _await_sync(self) -> None:
        """Read the instrument ports until each has the bytes the bridge says it sent this cycle."""
        want = self._sync or {}
        self._sync = None
        deadline = time.monotonic() + SYNC_TIMEOUT_S
        while True:
            short = [p for name, p in self.ports.items()
                     if p.fd >= 0 and p.bytes_in + p.sync_offset < want.get(name, 0)]
            if not short:
                return
            left = deadline - time.monotonic()
            if left <= 0:
                break
            r, _, _ = select.select([p.fd for p in short], [], [], left)
            for p in short:
                if p.fd in r:
                    self.read_port(p)
        for p in short:  # what never came was flushed or lost: count from the bridge's figure on
            p.sync_timeouts += 1
            p.sync_offset = want[p.name] - p.bytes_in

    def on_tick(self, tick: TimeTick) -> None:
        self._await_sync()
        self.ticks += 1
        t_s = tick.t_ms / 1000.0
        self.nav.t_s = t_s
        self._maybe_reopen(t_s)
        self._reopen_hung_up()
        before = self.controller.phase
        sp = self.controller.update(self.nav)
        values = {fm.field: round(fm.to_link(getattr(sp, fm.setpoint)), 3) for fm in self.profile.mapping}
        cmd = ActuatorCommand(self.seq, tick.t_ms, **values)
        self.seq = (self.seq + 1) % 2**32
        self._write_link(encode(cmd))
        self.commands += 1
        if self.controller.phase is not before:
            self.write_status()
        if self.controller.phase is Phase.DONE:
            self._write_link(encode(EndOfRun(tick.t_ms, "done")))
            self._linger()
            self.stop = True

    def _linger(self, wall_s: float = 0.5) -> None:
        """The mission is over: read what the bridge still sends for a moment, so that nothing is left unread."""
        deadline = time.monotonic() + wall_s
        while (left := deadline - time.monotonic()) > 0:
            fds = [p.fd for p in self.ports.values() if p.fd >= 0]
            r, _, _ = select.select(fds, [], [], left)
            for p in self.ports.values():
                if p.fd in r:
                    self.read_port(p)

    def _maybe_reopen(self, t_s: float) -> None:
        r = self.reopen
        if r is None or self._reopen_state == "done":
            return
        port = self.ports[r["port"]]
        if self._reopen_state == "waiting" and t_s >= float(r["at_s"]):
            port.close()
            self._reopen_state = "closed"
            self._reopen_until = t_s + float(r.get("for_s", 5.0))
        elif self._reopen_state == "closed" and t_s >= self._reopen_until:
            port.open()
            port.reopens += 1
            self._reopen_state = "done"

    def _reopen_hung_up(self) -> None:
        """Reopen the ports the bridge hung up on, once their paths open again."""
        for p in self.ports.values():
            if p.hung_up and p.fd < 0:
                try:
                    p.open()
                except OSError:
                    continue
                p.hung_up = False
                p.reopens += 1

    def _write_link(self, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + 2.0
        while view and time.monotonic() < deadline:
            try:
                n = os.write(self.link_fd, view)
                view = view[n:]
            except BlockingIOError:
                select.select([], [self.link_fd], [], 0.05)
            except OSError:
                self.stop = True
                return

    # -------------------------------------------------------------------------------- status
    def status(self) -> dict[str, Any]:
        c = self.controller
        return {
            "name": NAME,
            "pid": os.getpid(),
            "phase": c.phase.value,
            "done": c.phase is Phase.DONE,
            "ticks": self.ticks,
            "t_s": self.nav.t_s,  # the simulated time of the last tick (the soak bench samples memory against it)
            "commands": self.commands,
            "link_errors": self.link_errors,
            "ended_by": self.ended_by,
            "waypoints_total": len(c.mission.waypoints),
            "waypoints_reached": [{"index": i, "t_s": t} for i, t in c.waypoints_reached],
            "surfacings": c.surfacings,
            "gps_fixes": c.gps_fixes_total,
            "dead_reckoning_error_at_fix_m": c.dr_error_at_fix_m,
            "dead_reckoning_before_fix": [list(x) for x in c.dr_before_fix],
            "current_estimate_ne_m_s": list(c.current_ne),
            "laps": c.laps,
            "gps_timeouts": len(c.gps_timeouts), "gps_timeout_t_s": c.gps_timeouts[:100],
            "early_climbs": len(c.early_climbs), "early_climbs_t_s": [x[0] for x in c.early_climbs[:100]],
            "streams": {
                name: {
                    "messages": p.messages, "bytes": p.bytes_in, "bytes_read": p.bytes_in,
                    "decode_errors": p.decode_errors, "hangups": p.hangups,
                    "dropped_bytes": p.parser.stats.bytes_dropped, "errors": dict(p.parser.stats.errors),
                    "reopens": p.reopens, "messages_after_reopen": p.after_reopen,
                    "sync_timeouts": p.sync_timeouts,
                }
                for name, p in self.ports.items()
            },
        }

    def write_status(self) -> None:
        tmp = self.status_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.status(), indent=1))
        tmp.replace(self.status_path)

    # -------------------------------------------------------------------------------- loop
    def run(self) -> None:
        self._write_link(encode(Hello(1, NAME, True)))
        while not self.stop:
            fds = [p.fd for p in self.ports.values() if p.fd >= 0]
            r, _, _ = select.select([self.link_fd, *fds], [], [], 0.5)
            for p in self.ports.values():
                if p.fd >= 0 and p.fd in r:
                    self.read_port(p)
            if self.link_fd in r:
                self.read_link()
        self.write_status()


def build(config: dict[str, Any]) -> FlightComputer:
    registry = default_registry()
    ports: dict[str, _Port] = {}
    for spec in config["ports"]:
        if not os.path.isabs(spec["path"]):
            continue  # a network or CAN instrument (udp host:port, vcan0): not a serial port this process reads
        codec = registry.get(spec["protocol"])
        options = codec.options_from_dict(spec.get("options", {}), f"<{spec['name']} options>")
        port = _Port(spec["name"], spec["path"], spec["kind"], int(spec.get("baud", 115200)),
                     codec.make_parser(options))
        port.open()
        ports[port.name] = port
    link_fd = os.open(config["link"], os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(link_fd)
    mission_raw = dict(config["mission"])
    mission_raw["waypoints"] = tuple(tuple(w) for w in mission_raw["waypoints"])
    mission = Mission(**mission_raw)
    lat0, lon0 = config["origin"]
    controller = Controller(mission, float(lat0), float(lon0))
    return FlightComputer(ports, link_fd, controller, load_flight_computer(config["fc_profile"]),
                          Path(config["status"]), config.get("reopen"))


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m hil_bridge.loopback.process CONFIG.json", file=sys.stderr)
        return 2
    config = json.loads(Path(args[0]).read_text())
    fc = build(config)

    def _stop(signum: int, frame: object) -> None:
        fc.stop = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        fc.run()
    finally:
        with contextlib.suppress(OSError):
            fc.write_status()
    return 0


if __name__ == "__main__":
    sys.exit(main())
