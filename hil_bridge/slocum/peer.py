"""The Slocum flight computer as an in-process peer of the run loop (link kind ``slocum``).

It flies the mission file in the :class:`~hil_bridge.slocum.interpreter.Interpreter` from the sensor
samples it subscribes to (depth from the pressure sensor, pitch/heading from the compass, IMU or DVL
attitude, GPS fixes at the surface, the altimeter's range), once per control cycle (the profile's
``control_period_s``, 4 s as ``u_cycle_time``), and opens two ports of its own through
``ctx.open_port``:

* ``extctl`` (e.g. ``pty://ttyEXTCTL``, 9600 8N1 as the proglet's UART): the science computer's extctl
  proglet toward a real backseat (:mod:`hil_bridge.slocum.extctl_glider`); its files live in
  ``<run_dir>/slocum/science/{config,logs}`` (``extctl.ini`` and the files beside it are copied to
  ``config``);
* ``console`` (``pty://ttyCONSOLE`` or ``tcp://:2323?listen``): the pilot's GliderDOS console
  (:mod:`hil_bridge.slocum.console`).

Configured by the flight-computer profile's ``[slocum]`` table (:class:`SlocumSettings`) and the run flags
``--mission PATH.mi`` and ``--set u_var=value`` (repeatable), which this module adds to ``hil-bridge run``.
The interpreter answers each cycle synchronously, so in lockstep nothing holds the loop.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_bridge.errors import ConfigError
from hil_bridge.run.peer import ALL_SAMPLES, CycleState, Delivered, FlightComputer, Hold, Peer, RunContext
from hil_bridge.slocum.console import Console
from hil_bridge.slocum.enums import FIRMWARE_TABLES
from hil_bridge.slocum.extctl_glider import DirectoryFiles, ExtctlGlider, load_extctl_ini
from hil_bridge.slocum.interpreter import Inputs, Interpreter, SlocumConfig
from hil_bridge.slocum.mission import Mission, parse_mission
from hil_bridge.slocum.variables import parse_set
from hil_bridge.transports.base import Transport, Wrapper
from sim_core.samples import AltimeterSample, DvlSample, GpsSample, HeadingSample, ImuSample, PressureSample
from sim_core.vehicles.base import ActuatorSetpoints

if TYPE_CHECKING:
    from hil_bridge.links.profile import FlightComputerProfile
    from hil_bridge.rig import FlightComputerSpec, Start
    from hil_bridge.run.registry import RunSpec

__all__ = ["SlocumFlightComputer", "SlocumSettings", "add_arguments", "make_link", "make_peers", "mission_position",
           "place"]

NS = 1_000_000_000
GOODBYE_WAIT_S = 15.0
"""Wall seconds the end of a run waits for a backseat or pilot, port still open, to read the goodbye."""

log = logging.getLogger(__name__)

_FLOATS = {"battpos_trim_in", "surface_battpos_in", "battery_m_per_in", "battery_limit_m", "pump_limit_cc",
           "thruster_full_w", "attack_deg", "rudder_limit_rad", "pitch_settle_s", "hover_for_s", "roll_fin_gain",
           "roll_fin_igain", "battroll_roll_ratio"}
_STRS = {"mission", "firmware", "extctl_port", "extctl_ini", "extctl_flow", "console_port", "vehicle_name",
         "stack_idle"}
_BOOLS = {"stay_in_gliderdos", "ma_wins"}
_HOME = {"home_lat_deg": (-90.0, 90.0), "home_lon_deg": (-180.0, 360.0)}


@dataclass(frozen=True)
class SlocumSettings:
    """The ``[slocum]`` table of a flight-computer profile, with the run's flags applied."""

    config: SlocumConfig
    mission: Path | None = None
    extctl_port: str | None = None
    extctl_ini: Path | None = None
    extctl_flow: str = "auto"
    console_port: str | None = None
    sets: Mapping[str, float] = field(default_factory=dict)
    home: tuple[float, float] | None = None
    """Where a run starts whose mission names no lat/lon (LMC waypoints, a waypoint the backseat sends)."""

    @classmethod
    def from_table(cls, table: Mapping[str, Any], src: str, base: Path, *, mission: str | None = None,
                   sets: Sequence[str] = ()) -> SlocumSettings:
        """Validate ``table`` (errors name ``src`` and ``slocum.<key>``); ``mission``/``sets`` are the run flags."""
        cfg: dict[str, Any] = {}
        out: dict[str, Any] = {}
        for k, v in table.items():
            where = f"{src}: slocum.{k}"
            if k in _HOME:
                lo, hi = _HOME[k]
                if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
                    raise ConfigError(f"{where}: expected a number in [{lo:g}, {hi:g}] deg, got {v!r}")
                out[k] = float(v)
            elif k in _FLOATS:
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise ConfigError(f"{where}: expected a finite number, got {v!r}")
                cfg[k] = float(v)
            elif k in _BOOLS:
                if not isinstance(v, bool):
                    raise ConfigError(f"{where}: expected true or false, got {v!r}")
                cfg[k] = v
            elif k in _STRS:
                if not isinstance(v, str) or not v:
                    raise ConfigError(f"{where}: expected a non-empty string, got {v!r}")
                if k in ("firmware", "stack_idle", "vehicle_name"):
                    cfg[k] = v
                else:
                    out[k] = v
            else:
                known = ", ".join(sorted(_FLOATS | _STRS | _BOOLS | set(_HOME)))
                raise ConfigError(f"{where}: no such key (one of {known})")
        if cfg.get("firmware", "mit-sim") not in FIRMWARE_TABLES:
            raise ConfigError(f"{src}: slocum.firmware: expected one of {', '.join(FIRMWARE_TABLES)}")
        if cfg.get("stack_idle", "any") not in ("any", "pump_and_pitch"):
            raise ConfigError(f"{src}: slocum.stack_idle: expected 'any' or 'pump_and_pitch'")
        flow = out.get("extctl_flow", "auto")
        if flow not in ("auto", "plain", "go"):
            raise ConfigError(f"{src}: slocum.extctl_flow: expected 'auto', 'plain' or 'go', got {flow!r}")

        def path(p: str | None) -> Path | None:
            if p is None:
                return None
            q = Path(p).expanduser()
            return q if q.is_absolute() else (base / q)

        if ("home_lat_deg" in out) != ("home_lon_deg" in out):
            raise ConfigError(f"{src}: slocum.home_lat_deg: expected both home_lat_deg and home_lon_deg")
        home = (out["home_lat_deg"], out["home_lon_deg"]) if "home_lat_deg" in out else None
        mi = Path(mission).expanduser() if mission else path(out.get("mission"))
        parsed_sets = dict(parse_set(s) for s in sets)
        return cls(SlocumConfig(**cfg), mi, out.get("extctl_port"), path(out.get("extctl_ini")), flow,
                   out.get("console_port"), parsed_sets, home)


def mission_position(mission: Mission, sets: Mapping[str, float] | None = None) -> tuple[float, float] | None:
    """Where a mission is (lat, lon deg): its first lat/lon waypoint (goto_list .ma, goto_wpt in DDMM,
    u_mission_param a/b set by its sensor lines or by ``sets``, the run's --set), or None. For a rig
    that names no place."""
    from hil_bridge.links.extctl import ddmm_to_deg

    sensors = {**{k: a.value for k, a in mission.sensors.items()}, **(sets or {})}
    for b in mission.behaviors:
        if b.waypoints:
            x, y = b.waypoints[0]
            return ddmm_to_deg(y), ddmm_to_deg(x)
        for k in range(int(b.get("num_waypoints", 0)) if b.name == "goto_list" else 0):
            if int(b.get(f"wpt_units_{k}", 0)) == 2:
                return ddmm_to_deg(b.get(f"wpt_y_{k}", 0.0)), ddmm_to_deg(b.get(f"wpt_x_{k}", 0.0))
        if b.name == "goto_wpt" and int(b.get("wpt_units", 0)) == 2:
            x, y = b.get("wpt_x", 0.0), b.get("wpt_y", 0.0)
            x = sensors.get(f"u_mission_param_{chr(97 + int(x) - 1_000_000)}", x) if x >= 1_000_000 else x
            y = sensors.get(f"u_mission_param_{chr(97 + int(y) - 1_000_000)}", y) if y >= 1_000_000 else y
            if abs(x) < 18000 and abs(y) < 9000 and (x or y):
                return ddmm_to_deg(y), ddmm_to_deg(x)
    return None


class SlocumFlightComputer(FlightComputer):
    """The in-process Slocum flight computer (see the module docstring)."""

    kind = "slocum"
    subscriptions = ALL_SAMPLES

    def __init__(self, name: str, settings: SlocumSettings, profile: FlightComputerProfile | None = None) -> None:
        super().__init__(name)
        if profile is not None:  # the cycle is the profile's control period (u_cycle_time)
            settings = dataclasses.replace(
                settings, config=dataclasses.replace(settings.config, cycle_s=profile.control_period_s))
        self.settings = settings
        self.profile = profile
        if settings.mission is None:
            raise ConfigError(f"{name}: the slocum flight computer needs a mission (--mission PATH.mi or "
                              "slocum.mission in its profile)")
        self.mission = parse_mission(settings.mission, ma_wins=settings.config.ma_wins)
        self.fc: Interpreter | None = None
        self.inputs = Inputs(t_s=0.0, depth_m=0.0)
        self._sp = ActuatorSetpoints()
        self._acked: int | None = None
        self.extctl: ExtctlGlider | None = None
        self.console: Console | None = None
        self._ext_port: Transport[Any] | None = None
        self._con_port: Transport[Any] | None = None
        self.cycle_ns: list[int] = []
        self._ext_out = bytearray()
        self._con_out = bytearray()

    # ------------------------------------------------------------------ FlightComputer
    @property
    def setpoints(self) -> ActuatorSetpoints:
        return self._sp

    @property
    def acked_ns(self) -> int | None:
        return self._acked

    @property
    def interpreter(self) -> Interpreter:
        if self.fc is None:
            raise RuntimeError(f"{self.name}: not open")
        return self.fc

    # ------------------------------------------------------------------ Peer
    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        s = self.settings
        # a mission that cannot be flown (an unknown behaviour, a code not in the firmware table) stops the
        # run here, in one line; the real start waits for the first cycle's GPS fix (the LMC origin)
        Interpreter(self.mission, lat0_deg=ctx.frame.lat0_deg, lon0_deg=ctx.frame.lon0_deg, config=s.config,
                    overrides=s.sets)
        self.fc = Interpreter(None, lat0_deg=ctx.frame.lat0_deg, lon0_deg=ctx.frame.lon0_deg, config=s.config,
                              overrides=s.sets, start_utc_s=ctx.start_utc.timestamp(), t0_s=0.0)
        self._started = False
        root = ctx.run_dir / "slocum"
        if s.extctl_port:
            if s.extctl_ini is None:
                raise ConfigError(f"{self.name}: slocum.extctl_port needs slocum.extctl_ini")
            cfg, dialect = load_extctl_ini(s.extctl_ini)
            conf = root / "science" / "config"
            conf.mkdir(parents=True, exist_ok=True)
            for f in s.extctl_ini.parent.iterdir():  # extctl.ini and the backseat's own files (backse00.ini)
                if f.is_file() and f.suffix.lower() != ".md" and f.stat().st_size < 1_000_000:
                    shutil.copyfile(f, conf / f.name.lower())
            flow = s.extctl_flow if s.extctl_flow != "auto" else ("go" if dialect == "teledyne" else "plain")
            self.extctl = ExtctlGlider(cfg, self.fc.vars, DirectoryFiles(root / "science"), flow=flow)
            self._ext_port = ctx.open_port("extctl", s.extctl_port)
            self._send_ext(self.extctl.start())
        if s.console_port:
            self.console = Console(self.fc, self.mission.path.parent.parent
                                   if (self.mission.path.parent.parent / "mafiles").is_dir()
                                   else self.mission.path.parent, vehicle=s.config.vehicle_name,
                                   terminal=self._ask_terminal if self.extctl else None)
            self._con_port = ctx.open_port("console", s.console_port)

    def _ask_terminal(self) -> bytes:
        assert self.extctl is not None
        out = self.extctl.request_terminal()
        self._send_ext(out)
        return out

    def _send_ext(self, data: bytes) -> None:
        self._ext_out += data
        self._flush(self._ext_port, self._ext_out)

    def _send_con(self, data: bytes) -> None:
        self._con_out += data
        self._flush(self._con_port, self._con_out)

    @staticmethod
    def _flush(port: Transport[Any] | None, out: bytearray) -> None:
        """Write what the port has room for (a backseat reading slowly must not lose a file's chunks);
        the rest waits, and :meth:`holds` asks the loop to wait for the reader. While nobody has the
        port open the bytes wait (START reaches a backseat that connects late) without holding the loop."""
        if port is None or not out:
            return
        port.pump()  # also reads who has the port open
        if not _listening(port):
            return
        room = port.room()
        n = len(out) if room is None else min(len(out), max(room, 0))
        if n <= 0:
            return
        cut = out.rfind(b"\n", 0, n) + 1 if n < len(out) else n  # whole lines only
        if cut > 0 and port.send(bytes(out[:cut])):
            del out[:cut]

    def holds(self, t_ns: int) -> Hold | None:
        if self._ext_out and self._ext_port is not None and _listening(self._ext_port):
            return Hold("flow", f"extctl: {len(self._ext_out)} bytes wait for the backseat to read")
        return None

    def release(self, hold: Hold) -> None:
        """The backseat did not read for the loop's flow limit: its pending lines are dropped (counted)."""
        if self._ext_out and self._ext_port is not None:
            self._ext_port.drop(len(self._ext_out), "backseat not reading")
            self._ext_out.clear()

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        inp = self.inputs
        for d in items:
            if d.vehicle != "glider":
                continue
            s = d.sample
            if isinstance(s, PressureSample):
                inp.depth_m = s.depth_m
            elif isinstance(s, ImuSample):
                inp.pitch_rad, inp.roll_rad = math.radians(s.pitch_deg), math.radians(s.roll_deg)
                inp.heading_rad = math.radians(s.heading_true_deg)
            elif isinstance(s, HeadingSample):
                inp.heading_rad = math.radians(s.heading_true_deg)
            elif isinstance(s, DvlSample):
                inp.pitch_rad, inp.roll_rad = math.radians(s.pitch_deg), math.radians(s.roll_deg)
                inp.heading_rad = math.radians(s.heading_deg)
                if math.isfinite(s.altitude_m):
                    inp.altitude_m = s.altitude_m
            elif isinstance(s, AltimeterSample):
                inp.altitude_m = s.range_m if s.valid else math.nan
            elif isinstance(s, GpsSample) and s.fix_quality > 0:
                inp.gps = (s.lat_deg, s.lon_deg)

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        fc = self.interpreter
        self.inputs.t_s = (t_ns - self.context.t0_ns) / NS
        if not self._started:
            self._started = True
            fc.t_s = self.inputs.t_s
            if self.inputs.gps is not None:  # the glider is where its GPS says, not at the frame's origin
                fc.lat, fc.lon = self.inputs.gps
            fc.start_mission(self.mission)
        self._sp = fc.cycle(self.inputs)
        self.inputs.gps = None
        self._acked = t_ns
        # no backseat on the port, or one that is not reading: it gets the newest values later
        if (self.extctl is not None and len(self._ext_out) < 2048 and self._ext_port is not None
                and _listening(self._ext_port)):
            self._send_ext(self.extctl.cycle())
        if self.console is not None:
            self._send_con(self.console.cycle())
        if fc.ended is not None and self.ended is None:
            self.ended = fc.ended

    def service(self, t_ns: int) -> None:
        for p in (self._ext_port, self._con_port):
            if p is not None:
                p.pump()  # paced output (realtime, --speed) goes out on its schedule, not with the next write
        if self._ext_port is not None and self.extctl is not None:
            while (data := self._ext_port.recv()) is not None:
                self._send_ext(self.extctl.feed(data))
                if self.extctl.terminal_rx and self.console is not None:
                    self._send_con(bytes(self.extctl.terminal_rx))
                    self.extctl.terminal_rx.clear()
            self._flush(self._ext_port, self._ext_out)
        if self._con_port is not None and self.console is not None:
            while (data := self._con_port.recv()) is not None:
                if self.extctl is not None and self.extctl.terminal:
                    # u4stalk: the pilot types into the backseat's terminal; ^C leaves it
                    keys, ctrl_c, rest = data.partition(b"\x03")
                    self._send_ext(keys)
                    if not ctrl_c:
                        continue
                    self.extctl.end_terminal()
                    self._send_con(b"\r\n[u4stalk: back to the glider]\r\n")
                    data = rest
                self._send_con(self.console.feed(data))
            self._send_con(self.console.output())
        if self.fc is not None and self.fc.ended is not None and self.ended is None:
            self.ended = self.fc.ended

    def waitables(self) -> list[int]:
        return [fd for p in (self._ext_port, self._con_port) if p is not None and (fd := p.fileno()) is not None]

    def on_end(self, t_ns: int, reason: str) -> None:
        for p in (self._ext_port, self._con_port):
            if p is not None:
                p.set_pacing(None)  # the run's clock stops here: what is left goes out now, unpaced
        if self.extctl is not None and self.extctl.running:
            self._send_ext(self.extctl.stop())
        if self.console is not None:
            self._send_con(f"\r\nrun ended: {reason}\r\n".encode())
        # let the backseat and the pilot read the goodbye ($BY) before the ports close: as long as a
        # reader holds the port open and has not read it all, up to GOODBYE_WAIT_S of wall time (a
        # backseat computer starved by a loaded host can stall for seconds; one that reads ends it now)
        guard = time.monotonic() + GOODBYE_WAIT_S
        for p, out in ((self._ext_port, self._ext_out), (self._con_port, self._con_out)):
            while p is not None and _listening(p) and time.monotonic() < guard:
                self._flush(p, out)
                if not out and p.backlog() == 0:
                    break
                time.sleep(0.01)
            if p is not None and _listening(p) and (out or p.backlog()):
                log.warning("%s: the reader left %d bytes of the goodbye unread in %.0f s; closing",
                            p.url, len(out) + p.backlog(), GOODBYE_WAIT_S)

    def summary(self) -> dict[str, Any]:
        if self.fc is None:
            return {}
        fc = self.fc
        out: dict[str, Any] = {
            "mission": fc.mission.name if fc.mission else None,
            "mode": fc.mode.value,
            "ended": fc.ended,
            "surfacings": [{"t_s": t, "because": b} for t, b in fc.surfacings],
            "inflections": len(fc.inflections),
            "waypoints_hit": len(fc.waypoints_hit),
            "science_switches": len(fc.science_log),
        }
        if self.extctl is not None:
            out["extctl"] = self.extctl.stats.as_dict()
        if self.console is not None:
            out["console"] = {"commands": list(self.console.commands), "lost_keys": self.console.lost_keys}
        return {"slocum": out}

    def close(self) -> None:
        for p in (self._ext_port, self._con_port):
            if p is not None:
                p.close()


def _listening(port: Transport[Any]) -> bool:
    """Whether someone has the port's other end open (a pty's reader; other transports: while open)."""
    inner: Any = port
    while isinstance(inner, Wrapper):
        inner = inner.inner
    return bool(port.is_open and getattr(inner, "peer_open", True))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``hil-bridge run`` flags of the slocum flight computer."""
    g = parser.add_argument_group("Slocum flight computer (link kind slocum)")
    g.add_argument("--mission", metavar="PATH.mi", help="the Slocum mission file to fly (its .ma files in "
                   "../mafiles or beside it)")
    g.add_argument("--set", dest="slocum_set", action="append", default=[], metavar="u_var=value",
                   help="set a Slocum variable before the mission starts (repeatable; wins over sensor: lines)")


def make_peers(spec: RunSpec) -> list[Peer]:
    """None: this module is in PEER_MODULES only for its run flags; the peer comes from :func:`make_link`.
    The flags without a slocum flight computer are a one-line error."""
    extra = {**spec.options.extra, **spec.extra}
    fc = spec.rig.flight_computer
    if (extra.get("mission") or extra.get("slocum_set")) and (fc is None or fc.profile.link.value != "slocum"):
        raise ConfigError("--mission and --set need a rig whose flight computer has link = \"slocum\" "
                          "(e.g. hil-bridge run slocum)")
    return []


def _settings(spec: RunSpec, fc: FlightComputerSpec) -> SlocumSettings:
    extra = {**spec.options.extra, **spec.extra}
    table = dict(fc.profile.settings)
    if fc.port and fc.port != "none":  # the rig's flight_computer.port is the extctl UART
        table["extctl_port"] = fc.port
    settings = SlocumSettings.from_table(
        table, fc.profile.source, Path(fc.profile.source).parent,
        mission=extra.get("mission"), sets=extra.get("slocum_set") or (),
    )
    return settings


IN_PROCESS = True
"""This flight computer runs inside the bridge (no flight software outside waits for the glider)."""


def make_link(spec: RunSpec, fc: FlightComputerSpec) -> FlightComputer:
    """The slocum flight computer of a run: the profile's [slocum] table plus --mission and --set."""
    return SlocumFlightComputer("slocum", _settings(spec, fc), fc.profile)


def place(spec: RunSpec) -> Start:
    """Where a rig that names no start begins (hil_bridge.run.build.placed): at the surface at its
    mission's position (:func:`mission_position`, with --set), else at the profile's ``slocum.home_*``;
    heading 0. A mission with neither is a one-line error."""
    from hil_bridge.rig import Start

    fc = spec.rig.flight_computer
    assert fc is not None
    s = _settings(spec, fc)
    if s.mission is None:
        raise ConfigError(f"{spec.rig.source}: the slocum flight computer needs a mission (--mission PATH.mi or "
                          "slocum.mission in its profile)")
    pos = mission_position(parse_mission(s.mission, ma_wins=s.config.ma_wins), s.sets) or s.home
    if pos is None:
        raise ConfigError(f"{s.mission}: names no lat/lon waypoint: give the rig a [vehicle].start, --set "
                          "u_mission_param_a/b, or slocum.home_lat_deg/home_lon_deg in the profile")
    return Start(pos[0], pos[1], 0.3, 0.0)
