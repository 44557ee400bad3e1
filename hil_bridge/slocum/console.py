"""A GliderDOS-like console: what a Slocum pilot reaches through the Freewave or Iridium link.

Pure: :meth:`Console.feed` takes the pilot's keys, every method returns the bytes the pilot's screen
gets (CR LF line ends, typed characters echoed). The link only works at the surface (or in GliderDOS,
where the glider sits at the surface): keys sent while the glider is under water are lost (counted),
as are the reports it would have printed.

At each surface dialog (and again every printout_cycle_time while the glider waits in it, as GliderDOS
does: masterdata's surface b_arg "How often to print dialog", 60 s) it prints the vehicle name, time,
dead-reckoned and GPS position, why it
surfaced, the mission name, the waypoint and the sensors of interest, then waits as the surface
behaviour's ``end_action`` says: ``^R`` resumes now, ``^C`` ends the mission (GliderDOS), no key until
``keystroke_wait_time`` resumes (end_action 1). Commands (at the dialog or the GliderDOS prompt):

``run X.mi``, ``loadmission X.mi`` (at the dialog: replaces the running mission from the next dive),
``sequence A.mi B.mi(2)``, ``exit`` / ``exit reset`` (GliderDOS: ends the run), ``callback N``
(stay N minutes more at the surface), ``put VAR VALUE``, ``get VAR``, ``report ++ VAR`` /
``report -- VAR`` / ``report clearall`` / ``report list``, ``where``, ``lastgps``, ``ls [DIR]``,
``type FILE`` (in the mission directory), ``u4stalk`` (a terminal on the backseat, through extctl).
"""

from __future__ import annotations

import datetime as _dt
import math
import re
from collections.abc import Callable
from pathlib import Path

from hil_bridge.errors import ConfigError
from hil_bridge.slocum.interpreter import Event, Interpreter, Mode
from hil_bridge.slocum.mission import MissionError

__all__ = ["Console"]

CTRL_C, CTRL_E, CTRL_R = 0x03, 0x05, 0x12
DIALOG_SENSORS = ("m_depth", "c_wpt_lat", "c_wpt_lon", "m_dist_to_wpt", "m_battery", "m_water_vx", "m_water_vy",
                  "u_mission_mode")
_SEQ = re.compile(r"(?P<name>[A-Za-z0-9_.-]+?)(?:\((?P<n>\d+)\))?$")


def _ddmm(v: float, pos: str, neg: str) -> str:
    return f"{abs(v):10.4f} {pos if v >= 0 else neg}" if math.isfinite(v) else "       nan  "


class Console:
    """The console of one glider; ``root`` is its flight directory (``missions/``, ``mafiles/``)."""

    def __init__(self, fc: Interpreter, root: Path, *, vehicle: str = "sim",
                 terminal: Callable[[], bytes] | None = None) -> None:
        self.fc, self.root, self.vehicle = fc, root, vehicle
        self.terminal = terminal
        self._line = bytearray()
        self._out = bytearray()
        self.reported: list[str] = []
        self.lost_keys = 0
        self.commands: list[str] = []
        fc.listeners.append(self._event)

    # ------------------------------------------------------------------ link
    @property
    def comms(self) -> bool:
        return self.fc.mode is Mode.GLIDERDOS or self.fc.at_surface

    def _say(self, text: str) -> None:
        if self.comms:
            self._out += text.replace("\n", "\r\n").encode("latin-1", "replace")

    def output(self) -> bytes:
        """What is waiting for the pilot's screen."""
        out = bytes(self._out)
        self._out.clear()
        return out

    def prompt(self) -> None:
        if self.fc.mode is Mode.GLIDERDOS:
            self._say("GliderDOS I -3 >")

    # ------------------------------------------------------------------ events and cycles
    def _event(self, ev: Event) -> None:
        if ev.kind == "dialog":
            self._dialog(ev)
        elif ev.kind in ("mission", "abort", "error"):
            self._say(f"\n{self._time()} {ev.text}\n")
            if self.fc.mode is Mode.GLIDERDOS:
                self.prompt()

    def cycle(self) -> bytes:
        """Once per control cycle: the ``report ++`` variables (while the link is up)."""
        if self.reported and self.comms:
            self._say("".join(self._sensor_line(v) for v in self.reported))
        return self.output()

    def _time(self) -> str:
        t = _dt.datetime.fromtimestamp(self.fc.start_utc_s + self.fc.t_s, _dt.UTC)
        return t.strftime("%a %b %d %H:%M:%S %Y")

    def _sensor_line(self, name: str) -> str:
        return f"   sensor:{name}={self.fc.vars.get(name):g}\n"

    def _where(self) -> str:
        v = self.fc.vars
        fix = self.fc.fixes[-1] if self.fc.fixes else None
        age = f"{self.fc.t_s - fix[0]:.0f} secs ago" if fix else "never"
        return (f"DR  Location: {_ddmm(v.get('m_lat'), 'N', 'S')} {_ddmm(v.get('m_lon'), 'E', 'W')}\n"
                f"GPS Location: {_ddmm(v.get('m_gps_lat'), 'N', 'S')} {_ddmm(v.get('m_gps_lon'), 'E', 'W')} "
                f"measured {age}\n")

    def _dialog(self, ev: Event) -> None:
        fc = self.fc
        name = fc.mission.name.upper() + ".MI" if fc.mission else "?"
        wait = ev.data.get("wait_s", 0.0)
        text = (f"\nGlider {self.vehicle} at surface.\n"
                f"Because:{ev.data.get('because', '?')}\n"
                f"MissionName:{name} MissionTime:{fc.t_s - fc.t_mission_start:.0f} secs\n"
                f"Vehicle Name: {self.vehicle}\nCurr Time: {self._time()} MT: {fc.t_s:8.0f}\n"
                + self._where()
                + f"Waypoint: ({fc.vars.get('c_wpt_lon'):.4f},{fc.vars.get('c_wpt_lat'):.4f}) "
                f"Range: {fc.vars.get('m_dist_to_wpt', math.nan):.0f}m\n"
                + "".join(self._sensor_line(s) for s in (*DIALOG_SENSORS, *self.reported)))
        if ev.data.get("end_action") in (1, 4, 5):
            text += (f"Hit Control-R to RESUME the mission, or Control-C to END the mission "
                     f"(resumes by itself in {wait:.0f} secs)\n")
        elif ev.data.get("end_action") == 3:
            text += (f"Drifting until {ev.data.get('end_wpt_dist', 0.0):.0f} m from the waypoint "
                     f"(now {fc.vars.get('m_dist_to_wpt', math.nan):.0f} m). "
                     "Hit Control-R to RESUME the mission now, or Control-C to END the mission\n")
        self._say(text)

    # ------------------------------------------------------------------ keys
    def feed(self, data: bytes) -> bytes:
        """The pilot's keys; the screen's answer."""
        if not self.comms:
            self.lost_keys += len(data)
            return b""
        for b in data:
            if b == CTRL_C:
                self._line.clear()
                self._say("^C\n" + self.fc.pilot_ctrl_c() + "\n")
                self.prompt()
            elif b == CTRL_E:
                self._line.clear()
                if self.fc.dialog is not None:
                    self.fc.quit_mission("^E by the pilot")
            elif b == CTRL_R:
                self._line.clear()
                self._say("^R\n" + self.fc.pilot_resume() + "\n")
            elif b in (0x08, 0x7F):
                if self._line:
                    self._line.pop()
                    self._say("\b \b")
            elif b in (0x0D, 0x0A):
                if b == 0x0A and not self._line:
                    continue
                cmd = self._line.decode("latin-1").strip()
                self._line.clear()
                self._say("\n")
                if cmd:
                    self._command(cmd)
                self.prompt()
            elif 0x20 <= b < 0x7F:
                self._line.append(b)
                self._say(chr(b))
        return self.output()

    # ------------------------------------------------------------------ commands
    def _mission_path(self, name: str) -> Path:
        p = Path(name)
        if p.suffix.lower() != ".mi":
            raise ConfigError(f"{name}: expected a mission file name X.mi")
        for cand in (self.root / "missions" / p.name, self.root / "missions" / p.name.lower(), self.root / p.name):
            if cand.is_file():
                return cand
        raise ConfigError(f"{name}: no such mission in {self.root / 'missions'}")

    def _command(self, cmd: str) -> None:
        self.commands.append(cmd)
        words = cmd.split()
        verb, args = words[0].lower(), words[1:]
        fc = self.fc
        try:
            if verb == "put" and len(args) == 2:
                fc.vars.set(args[0], float(args[1]))
                self._say(self._sensor_line(args[0].lower()))
            elif verb == "get" and len(args) == 1:
                self._say(self._sensor_line(args[0].lower()))
            elif verb == "report" and args:
                self._report(args)
            elif verb == "where":
                self._say(self._where())
            elif verb == "lastgps":
                fix = fc.fixes[-1] if fc.fixes else None
                self._say("no GPS fix yet\n" if fix is None else
                          f"GPS Location: {_ddmm(fc.vars.get('m_gps_lat'), 'N', 'S')} "
                          f"{_ddmm(fc.vars.get('m_gps_lon'), 'E', 'W')} measured {fc.t_s - fix[0]:.0f} secs ago\n")
            elif verb == "callback" and len(args) == 1:
                self._say(fc.callback(float(args[0])) + "\n")
            elif verb in ("run", "loadmission") and len(args) == 1:
                m = fc.load(self._mission_path(args[0]))
                if verb == "run" and fc.mode is not Mode.GLIDERDOS:
                    self._say("run: a mission is running (^C it first, or loadmission)\n")
                elif verb == "loadmission" and fc.mode is Mode.GLIDERDOS:
                    fc.loaded = m
                    self._say(f"{args[0]} loaded\n")
                else:
                    fc.start_mission(m)
            elif verb == "sequence" and args:
                self._sequence(args)
            elif verb == "exit":
                if fc.mode is not Mode.GLIDERDOS:
                    self._say("exit: end the mission first (^C)\n")
                else:
                    fc.ended = "exit reset" if args[:1] == ["reset"] else "exit"
                    self._say("Exiting GliderDOS\n")
            elif verb == "ls":
                d = self.root / (args[0] if args else "")
                names = sorted(p.name + ("/" if p.is_dir() else "") for p in d.iterdir()) if d.is_dir() else []
                self._say("".join(f"{n}\n" for n in names) or f"{d.name}: no such directory\n")
            elif verb == "type" and len(args) == 1:
                p = next((q for q in (self.root / args[0], *(self.root / s / args[0] for s in ("missions", "mafiles")))
                          if q.is_file()), None)
                self._say(p.read_text(encoding="latin-1") + "\n" if p else f"{args[0]}: no such file\n")
            elif verb == "u4stalk":
                if self.terminal is None:
                    self._say("u4stalk: no backseat on extctl\n")
                else:
                    self.terminal()
                    self._say("asked the backseat for a terminal ($TT)\n")
            else:
                self._say(f"{cmd}: unknown command or wrong arguments\n")
        except (ConfigError, MissionError, ValueError, OSError) as exc:
            self._say(f"{verb}: {exc}\n")

    def _report(self, args: list[str]) -> None:
        if args[0] == "++" and len(args) == 2:
            if args[1].lower() not in self.reported:
                self.reported.append(args[1].lower())
        elif args[0] == "--" and len(args) == 2:
            self.reported = [r for r in self.reported if r != args[1].lower()]
        elif args[0] == "clearall":
            self.reported.clear()
        elif args[0] != "list":
            raise ValueError("report: ++ VAR, -- VAR, clearall or list")
        self._say("report: " + (" ".join(self.reported) or "(nothing)") + "\n")

    def _sequence(self, args: list[str]) -> None:
        names: list[str] = []
        for a in args:
            m = _SEQ.match(a)
            if m is None:
                raise ValueError(f"sequence: {a!r} is not X.mi or X.mi(N)")
            path = self._mission_path(m.group("name"))
            self.fc.load(path)  # refuse the whole sequence if one file does not parse
            names += [str(path)] * int(m.group("n") or 1)
        if self.fc.mode is Mode.GLIDERDOS:
            self.fc.sequence = names[1:]
            self.fc.run_file(names[0])
        else:
            self.fc.sequence = names
            self._say("sequence: runs after the current mission\n")
