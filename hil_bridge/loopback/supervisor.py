"""The loopback flight computer as a peer of the run loop: its process, and the score of its mission.

With ``loopback = true`` in the rig's ``[flight_computer]``, :class:`LoopbackSupervisor` writes the
process's config (the ports the other peers opened, the mission), starts
``python -m hil_bridge.loopback.process`` and holds the clock until the process has opened every port
(its hello arrives on the link, which the link peer waits for). During the run it watches the process:
when it exits having finished its mission the run ends; a process that dies mid-mission ends a lockstep
run with an error, while in the other modes the glider flies on under the watchdog's failsafe.

Its :meth:`~LoopbackSupervisor.summary` scores the mission against the truth: waypoints reached with
their true miss distance, surfacings and GPS fixes, the flight computer's dead-reckoning error at each
fix, and each stream's decode counts as the flight computer saw them.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import signal
import subprocess
import sys
import time
from array import array
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, ClassVar

import numpy as np

from hil_bridge.errors import HilBridgeError
from hil_bridge.run.peer import CycleState, Peer, RunContext
from hil_bridge.timing import Mode

if TYPE_CHECKING:
    from hil_bridge.mission import Mission
    from hil_bridge.rig import Rig
    from hil_bridge.run.registry import RunSpec

__all__ = ["LoopbackSupervisor", "TrueTrack", "make_peers"]

NS = 1_000_000_000
START_TIMEOUT_S = 20.0
DRAIN_S = 2.0
EXIT_WAIT_S = 3.0
LINK_PORT = "flight_computer"
TRACK_FILE = "truth_track.f64"
"""In the run folder: the true track, rows of three native float64 (t_s, north_m, east_m), one per cycle."""
TRACK_BLOCK = 4096
"""Rows buffered in memory before they are appended to TRACK_FILE (96 kB)."""


class LoopbackSupervisor(Peer):
    """Starts, watches and scores the loopback flight-computer process (see the module docstring)."""

    kind: ClassVar[str] = "loopback"

    def __init__(self, rig: Rig, mission: Mission, reopen: dict[str, Any] | None) -> None:
        super().__init__("loopback")
        self.rig = rig
        self.mission = mission
        self.reopen = reopen
        self.proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None
        self._deadline = 0.0
        self._gone_logged = False
        self.track: TrueTrack | None = None
        """The true track for scoring, streamed to TRACK_FILE in the run folder (see :class:`TrueTrack`)."""

    @property
    def status_path(self) -> Path:
        return self.context.run_dir / "fc_status.json"

    @property
    def track_path(self) -> Path:
        return self.context.run_dir / TRACK_FILE

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        fc = self.rig.flight_computer
        assert fc is not None
        ports = []
        for spec in self.rig.instruments:
            p = spec.profile
            ports.append({"name": spec.name, "path": ctx.ports[spec.name].address, "protocol": p.protocol,
                          "options": dict(p.raw_options), "kind": p.sensor_kind,
                          "baud": getattr(p.link, "baud", 115200)})
        config = {
            "link": ctx.ports[LINK_PORT].address if LINK_PORT in ctx.ports else "",
            "ports": ports, "mission": dataclasses.asdict(self.mission),
            "origin": [ctx.frame.lat0_deg, ctx.frame.lon0_deg], "status": str(self.status_path),
            "fc_profile": str(fc.profile.source), "lockstep": ctx.mode is Mode.LOCKSTEP, "reopen": self.reopen,
        }
        cfg_path = ctx.run_dir / "fc_config.json"
        cfg_path.write_text(json.dumps(config, indent=1))
        with contextlib.suppress(FileNotFoundError):
            self.status_path.unlink()
        self._log = open(ctx.run_dir / "fc.log", "wb")  # noqa: SIM115 (lives as long as the process)
        self.track = TrueTrack(self.track_path)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hil_bridge.loopback.process", str(cfg_path)],
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        )
        self._deadline = time.monotonic() + START_TIMEOUT_S

    def ready(self) -> bool:
        """Once the process has every port open (the link peer waits for its hello)."""
        assert self.proc is not None
        if self.proc.poll() is not None:
            log = self.context.run_dir / "fc.log"
            raise HilBridgeError(f"the loopback flight computer exited at start (see {log})")
        if time.monotonic() > self._deadline:
            raise HilBridgeError(f"the loopback flight computer did not open its ports within {START_TIMEOUT_S:g} s")
        return all(bool(t.status().get("peer_open", True)) for t in self.context.ports.values())

    def service(self, t_ns: int) -> None:
        if self.proc is None or self.ended is not None or self.proc.poll() is None:
            return
        if self._status().get("done"):
            self.ended = "flight computer finished"
        elif self.context.mode is Mode.LOCKSTEP:
            self.ended = "flight computer exited"
            self.error = f"the loopback flight computer exited mid-run (see {self.context.run_dir / 'fc.log'})"
        elif not self._gone_logged:
            self._gone_logged = True
            self.context.log(f"t={t_ns / NS:.0f} s: the loopback flight computer exited mid-mission; "
                             "the watchdog takes over")

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        if self.track is not None:
            self.track.append(t_ns / NS, float(state.eta[0]), float(state.eta[1]))

    def _status(self) -> dict[str, Any]:
        try:
            return dict(json.loads(self.status_path.read_text()))
        except (OSError, ValueError):
            return {}

    def _truth_ne(self, t_s: float) -> tuple[float, float]:
        return self.track.at(t_s) if self.track is not None else (math.nan, math.nan)

    def summary(self) -> dict[str, Any]:
        ctx = self.context
        fc = self._status()
        wps = self.mission.waypoints
        details = []
        for r in fc.get("waypoints_reached", []):
            i, t = int(r["index"]), float(r["t_s"])
            n, e = self._truth_ne(t)
            wn, we, _ = ctx.frame.ned_of(wps[i][0], wps[i][1], 0.0)
            miss = math.hypot(n - float(wn), e - float(we))
            details.append({"index": i, "t_s": t, "true_distance_m": round(miss, 2)})
        dr = []
        for item in fc.get("dead_reckoning_before_fix", []):
            t, lat, lon = (float(x) for x in item)
            n, e = self._truth_ne(t)
            fn, fe, _ = ctx.frame.ned_of(lat, lon, 0.0)
            dr.append(math.hypot(float(fn) - n, float(fe) - e))
        streams = {name: {"decode_errors": st.get("decode_errors"), "messages_decoded": st.get("messages"),
                          "bytes_read": st.get("bytes_read", st.get("bytes")), "fc_hangups": st.get("hangups", 0)}
                   for name, st in fc.get("streams", {}).items()}
        return {
            "streams": streams,
            "mission": {
                "waypoints_total": len(wps), "waypoints_reached": len(details), "waypoints": details,
                "surfacings": fc.get("surfacings", 0), "gps_fixes": fc.get("gps_fixes", 0),
                "done": bool(fc.get("done", False)), "laps": fc.get("laps", 0),
                "gps_timeouts": fc.get("gps_timeouts", 0), "gps_timeout_t_s": fc.get("gps_timeout_t_s", []),
                "early_climbs": fc.get("early_climbs", 0), "early_climbs_t_s": fc.get("early_climbs_t_s", []),
            },
            "dead_reckoning_error_m": round(max(dr), 2) if dr else None,
        }

    def close(self) -> None:
        """Let a live flight computer read what is still in its ports, then stop it."""
        proc = self.proc
        if proc is not None and self.ctx is not None:
            ports = [t for t in self.ctx.ports.values() if t.status().get("peer_open", True)]
            deadline = time.monotonic() + DRAIN_S
            with contextlib.suppress(Exception):
                while time.monotonic() < deadline and proc.poll() is None:
                    for t in ports:
                        t.pump()
                    if all(t.backlog() == 0 for t in ports):
                        break
                    time.sleep(0.002)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(EXIT_WAIT_S)  # it reads what is left, reports and exits on the link's $HBEND
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            self.proc = None
        if self._log is not None:
            self._log.close()
            self._log = None
        if self.track is not None:
            self.track.close()  # still readable: the summary is built after close()


class TrueTrack:
    """The true track (t_s, north_m, east_m), one row per cycle, appended to ``path`` (rows of three native float64)
    in blocks of ``block`` rows: memory stays flat however long the run. Held in memory it grew by 24 bytes a
    cycle, 3.6 MB a simulated week of 4 s cycles, the one thing in the bridge that grew with the run's length.
    :meth:`at` reads the file back (once, then again only after new rows), for the summary's scoring."""

    def __init__(self, path: Path, block: int = TRACK_BLOCK) -> None:
        self.path = path
        self.block = max(1, int(block))
        self._buf = array("d")
        self._file: IO[bytes] | None = open(path, "wb")  # noqa: SIM115 (appended every cycle, closed in close())
        self._rows: np.ndarray[Any, np.dtype[np.float64]] | None = None

    @property
    def rows_in_memory(self) -> int:
        """Rows buffered, not yet in the file (at most ``block``)."""
        return len(self._buf) // 3

    def append(self, t_s: float, north_m: float, east_m: float) -> None:
        self._buf.extend((t_s, north_m, east_m))
        if len(self._buf) >= 3 * self.block:
            self._flush()

    def _flush(self) -> None:
        if self._file is not None and self._buf:
            self._buf.tofile(self._file)
            self._file.flush()
            del self._buf[:]
        self._rows = None

    def rows(self) -> np.ndarray[Any, np.dtype[np.float64]]:
        """The whole track so far, [n, 3]."""
        if self._rows is None:
            self._flush()
            try:
                flat = np.fromfile(self.path, dtype=np.float64)
            except (OSError, ValueError):
                flat = np.empty(0)
            self._rows = np.concatenate([flat, np.frombuffer(self._buf, dtype=np.float64)]).reshape(-1, 3)
        return self._rows

    def at(self, t_s: float) -> tuple[float, float]:
        """(north_m, east_m) at the first cycle at or after ``t_s`` (the last one after the end); NaN when empty."""
        track = self.rows()
        if not len(track):
            return (math.nan, math.nan)
        k = min(int(np.searchsorted(track[:, 0], t_s, side="left")), len(track) - 1)
        return float(track[k, 1]), float(track[k, 2])

    def close(self) -> None:
        self._flush()
        if self._file is not None:
            self._file.close()
            self._file = None


def make_peers(spec: RunSpec) -> list[Peer]:
    fc = spec.rig.flight_computer
    if fc is None or not fc.loopback or spec.rig.mission is None:
        return []
    return [LoopbackSupervisor(spec.rig, spec.rig.mission, spec.options.fc_reopen)]
