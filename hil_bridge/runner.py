"""The run loop behind ``hil-bridge run``: one simulation clock, the instruments, the flight computer.

Per control cycle (the flight-computer profile's ``control_period_s``; 1 s by default):

1. the :class:`~sim_core.world.World` advances the glider (and the vessel) one cycle and hands back
   the sensor samples delivered in it;
2. each sample goes to its instrument's :class:`~hil_bridge.instruments.InstrumentStream`, whose
   encoded messages are written to the instrument's transport at the sample's delivery time (the
   pacer waits for it in the wall-locked modes);
3. the bridge tells the flight computer how many bytes each port got this cycle (``$HBSYN``) and
   the simulation time (``$HBTIM``), services the actuator link, applies the setpoints to the
   glider and checks the watchdog. In lockstep it does not start the next cycle before the flight
   computer's command for this one has arrived.

In ``max`` mode nothing waits for the wall clock, but the bridge never outruns a reader: before it
writes what a virtual serial port would have to drop (its reader too far behind), it gives the reader
time to catch up (flow control), and it keeps the flight computer's commands within two control
cycles (they apply when they arrive). Polled instruments answer
the requests their port receives.

The run ends when the loopback flight computer finishes its mission (it exits), at ``--duration``,
on Ctrl-C or SIGTERM, or when a lockstep flight computer stops answering (a clear error).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hil_bridge.errors import ConfigError, HilBridgeError, LinkTimeoutError
from hil_bridge.instruments import InstrumentStream, sensor_config_class
from hil_bridge.links.actuator_link import ActuatorLink, LineActuatorLink, attach_lockstep, make_actuator_link
from hil_bridge.loopback.process import encode_sync
from hil_bridge.rig import InstrumentSpec, Rig
from hil_bridge.timing import LockstepPacer, Mode, Pacer, make_pacer
from hil_bridge.transports import open_transport
from hil_bridge.transports.base import Transport
from hil_bridge.transports.can_bus import CanFrame
from hil_bridge.transports.pty import PtyTransport
from hil_bridge.transports.tap import Tap
from sim_core.vehicles.base import ACTUATOR_FIELDS, ActuatorSetpoints

__all__ = ["Bridge", "RunOptions"]

NS = 1_000_000_000
GLIDER = "glider"
VESSEL = "ship"
FLOW_MARGIN_BYTES = 256
"""In max mode, a write that would leave less than this of the port's backlog allowance waits for the reader."""
FLOW_WAIT_S = 5.0
MAX_LAG_CYCLES = 2
"""In max mode, the flight computer's commands may trail the simulation by at most this many cycles."""
LAG_WAIT_S = 2.0
"""How long max mode waits for a trailing flight computer before flying on without it (the watchdog's case)."""
MISSION_CAP_S = 2 * 86400.0
"""The longest a run without --duration lasts when nothing ends it (a flight computer that never finishes)."""


@dataclass
class RunOptions:
    """What the command line adds to the rig."""

    mode: Mode
    speed: float = 1.0
    duration_s: float | None = None
    seed: int | None = None
    start_time: datetime | None = None
    run_dir: Path = Path("run")
    capture_dir: Path | None = None
    plots_dir: Path | None = None
    progress: bool = True
    lockstep_timeout_s: float = 10.0
    fc_reopen: dict[str, Any] | None = None
    """Test hook for the loopback flight computer: close and reopen a port mid-run."""
    log: Callable[[str], None] = field(default=lambda s: print(s, file=sys.stderr))


@dataclass
class _Instrument:
    spec: InstrumentSpec
    stream: InstrumentStream
    transport: Transport[Any]
    sensor: str
    vehicle: str
    latest: dict[type, Any] = field(default_factory=dict)


class _FlightComputerGoneError(Exception):
    """The loopback flight computer exited while the bridge waited for it."""


class _Stop:
    def __init__(self) -> None:
        self.requested = False
        self.reason = ""

    def __call__(self, signum: int, frame: object) -> None:
        self.requested = True
        self.reason = signal.Signals(signum).name


class Bridge:
    """One run of a rig (see the module docstring). ``run()`` returns the summary dict."""

    def __init__(self, rig: Rig, options: RunOptions) -> None:
        self.rig = rig
        self.opt = options
        self.seed = rig.seed if options.seed is None else options.seed
        self.mode = options.mode
        self.instruments: list[_Instrument] = []
        self.link: ActuatorLink | None = None
        self.link_transport: Transport[Any] | None = None
        self.fc_proc: subprocess.Popen[bytes] | None = None
        self.pacer: Pacer | None = None
        self._raw_truth: list[tuple[float, ...]] = []
        self._truth_table: list[tuple[float, ...]] | None = None
        self.actuator_rows: list[tuple[float, ...]] = []
        self.watchdog_events: list[dict[str, Any]] = []
        self.stop = _Stop()
        self.flow_waits = 0
        self.lag_waits = 0
        self.fc_unresponsive = False
        self._anchored = False
        self._acks: LockstepPacer | None = None
        self.run_dir = options.run_dir.resolve()
        self._sample_csv: _SampleCsv | None = None
        self._build_world()

    # ------------------------------------------------------------------------------------ building
    def _build_world(self) -> None:
        from hil_bridge.environment.dem import open_profile_seabed
        from sim_core.environment.profile import load_environment
        from sim_core.sensors.usbl import UsblConfig
        from sim_core.vehicles.glider import InitialState, build_vehicle
        from sim_core.vessel import SurfaceVessel
        from sim_core.world import World

        rig = self.rig
        env = load_environment(rig.environment)
        self.env = env
        start = self.opt.start_time or rig.start_time or env.start_utc
        if start is None:
            raise ConfigError(f"{rig.source}: start_time: expected a UTC start time in the rig, its environment "
                              "or --start-time")
        self.start_time = start
        self.frame = env.frame()
        self.seabed = open_profile_seabed(env, self.frame)
        period = rig.flight_computer.profile.control_period_s if rig.flight_computer else 1.0
        self.period_ns = round(period * NS)
        self.world = World(self.frame, start_utc_ns=int(start.timestamp() * NS), seabed=self.seabed,
                           declination=env.declination(), water=env.water_column(), block_s=period, seed=self.seed)
        n, e, _ = self.frame.ned_of(rig.start.lat_deg, rig.start.lon_deg, 0.0)
        self.glider = build_vehicle(rig.vehicle_profile, mode=rig.vehicle_model,  # type: ignore[arg-type]
                                    initial=InitialState(north_m=float(n), east_m=float(e), depth_m=rig.start.depth_m,
                                                         heading_rad=math.radians(rig.start.heading_deg)))
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0xC0FFEE]))
        # no world-side dead reckoning: the flight computer keeps its own (and is judged against the truth)
        self.world.add_vehicle(self.glider, env.current_model(rng, start), name=GLIDER)
        if rig.vessel is not None:
            vn, ve, _ = self.frame.ned_of(rig.vessel.start.lat_deg, rig.vessel.start.lon_deg, 0.0)
            ship = SurfaceVessel(VESSEL, dt_s=1.0, north_m=float(vn), east_m=float(ve))
            if rig.vessel.track:
                pts = [tuple(float(x) for x in self.frame.ned_of(la, lo, 0.0)[:2]) for la, lo in rig.vessel.track]
                ship.follow_track(pts, loop=rig.vessel.loop)  # type: ignore[arg-type]
            self.world.add_vehicle(ship, env.current_model(np.random.default_rng([self.seed, 7]), start))
        for spec in rig.instruments:
            kind = spec.profile.sensor_kind
            cfg = self._sensor_config(spec)
            if kind == "usbl":
                self.world.add_usbl(VESSEL, {GLIDER: 1}, cfg if cfg is not None else UsblConfig(), name=spec.name)
                vehicle = VESSEL
            else:
                self.world.add_sensor(GLIDER, kind, cfg, name=spec.name, source=spec.profile.source)
                vehicle = GLIDER
            self.instruments.append(_Instrument(spec, InstrumentStream(spec.profile), None,  # type: ignore[arg-type]
                                                spec.name, vehicle))

    def _sensor_config(self, spec: InstrumentSpec) -> Any:
        kind = spec.profile.sensor_kind
        cls = sensor_config_class(kind)
        body = {k: v for k, v in spec.profile.sensor.items() if k != "kind"}
        body.update(spec.sensor_overrides)
        body["rate_hz"] = spec.profile.rate_hz
        if cls is None:
            raise ConfigError(f"{spec.profile.source}: sensor.kind: no sensor model {kind!r} in sim_core")
        return cls.from_dict(body, f"{self.rig.source}: instrument {spec.name}")

    def _open_ports(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        cap = self.opt.capture_dir
        if cap is not None:
            cap.mkdir(parents=True, exist_ok=True)
            self._sample_csv = _SampleCsv(cap)
        for inst in self.instruments:
            t: Transport[Any] = open_transport(inst.spec.port, run_dir=self.run_dir)
            if cap is not None:
                t = Tap(t, cap / f"{inst.spec.name}.tap", self._sim_clock)
            t.open()
            inst.transport = t
        fc = self.rig.flight_computer
        if fc is not None:
            lt: Transport[Any] = open_transport(fc.port, run_dir=self.run_dir)
            if cap is not None:
                lt = Tap(lt, cap / "flight_computer.tap", self._sim_clock)
            lt.open()
            self.link_transport = lt
            lockstep = self.mode is Mode.LOCKSTEP
            self.link = make_actuator_link(lt, fc.profile, self.mode, t0_ns=self.world.t_ns)
            if lockstep:
                self.pacer = attach_lockstep(self.link, timeout_s=self.opt.lockstep_timeout_s)
                link, pacer = self.link, self.pacer

                def poll(timeout: float) -> None:
                    link.poll(min(timeout, 0.05), pacer.t_sim_ns)
                    if self.fc_proc is not None and self.fc_proc.poll() is not None:
                        raise _FlightComputerGoneError

                pacer.set_poll(poll)
            elif self.mode is Mode.MAX:
                # never waited on: it only records which cycle the latest command answered
                self._acks = LockstepPacer(self.period_ns, lambda timeout: None)
                self.link.pacer = self._acks
        if self.pacer is None:
            if self.mode is Mode.LOCKSTEP:
                raise ConfigError(f"{self.rig.source}: lockstep needs a [flight_computer] that answers ticks")
            self.pacer = make_pacer(self.mode, speed=self.opt.speed)
        pacing = self.pacer.pacing_clock()
        for t in self._all_transports():
            inner = _inner(t)
            if isinstance(inner, PtyTransport):
                inner.set_pacing(pacing)

    def _all_transports(self) -> list[Transport[Any]]:
        out = [i.transport for i in self.instruments]
        if self.link_transport is not None:
            out.append(self.link_transport)
        return out

    def _sim_clock(self) -> int:
        return self.world.t_ns

    def ports(self) -> dict[str, str]:
        """Port name to the path or address a flight computer opens."""
        out = {i.spec.name: i.transport.address for i in self.instruments}
        if self.link_transport is not None:
            out["flight_computer"] = self.link_transport.address
        return out

    def _start_loopback(self) -> None:
        fc = self.rig.flight_computer
        if fc is None or not fc.loopback:
            return
        assert self.rig.mission is not None
        ports = []
        for inst in self.instruments:
            p = inst.spec.profile
            baud = getattr(p.link, "baud", 115200)
            ports.append({"name": inst.spec.name, "path": inst.transport.address, "protocol": p.protocol,
                          "options": dict(p.raw_options), "kind": p.sensor_kind, "baud": baud})
        mission = dataclasses.asdict(self.rig.mission)
        config = {
            "link": self.link_transport.address if self.link_transport else "",
            "ports": ports, "mission": mission, "origin": [self.frame.lat0_deg, self.frame.lon0_deg],
            "status": str(self.run_dir / "fc_status.json"), "fc_profile": str(fc.profile.source),
            "lockstep": self.mode is Mode.LOCKSTEP, "reopen": self.opt.fc_reopen,
        }
        cfg_path = self.run_dir / "fc_config.json"
        cfg_path.write_text(json.dumps(config, indent=1))
        status = self.run_dir / "fc_status.json"
        with contextlib.suppress(FileNotFoundError):
            status.unlink()
        self.fc_log = open(self.run_dir / "fc.log", "wb")  # noqa: SIM115 (lives as long as the process)
        self.fc_proc = subprocess.Popen(
            [sys.executable, "-m", "hil_bridge.loopback.process", str(cfg_path)],
            stdout=self.fc_log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        )
        # give it the time to open its ports before the first bytes flow
        deadline = time.monotonic() + 20.0
        ptys = [t for t in (_inner(x) for x in self._all_transports()) if isinstance(t, PtyTransport)]
        while time.monotonic() < deadline:
            for t in ptys:
                t.pump()
            if all(t.peer_open for t in ptys) and self.link is not None:
                self.link.service(self.world.t_ns)
                if self.link.hello is not None:
                    return
            if self.fc_proc.poll() is not None:
                raise HilBridgeError(f"the loopback flight computer exited at start (see {self.run_dir / 'fc.log'})")
            time.sleep(0.005)
        raise HilBridgeError("the loopback flight computer did not open its ports within 20 s")

    # ------------------------------------------------------------------------------------ running
    def _deliver(self, inst: _Instrument, t_ns: int, sample: Any, batch: dict[int, bytearray] | None) -> None:
        inst.latest[type(sample)] = sample
        for e in inst.stream.on_sample(t_ns, inst.latest):
            if batch is not None and isinstance(e.data, bytes):
                batch.setdefault(id(inst), bytearray()).extend(e.data)
            else:
                self._write(inst, e.data)

    def _write(self, inst: _Instrument, data: Any) -> None:
        t = inst.transport
        inner = _inner(t)
        if isinstance(data, list):  # a CAN codec's frames (python-can Messages)
            for m in data:
                t.send(CanFrame(int(m.arbitration_id), bytes(m.data), bool(m.is_extended_id)))
            return
        if self.mode is Mode.MAX and isinstance(inner, PtyTransport) and inner.peer_open:
            self._flow_control(inner, len(data))
        t.send(data)

    def _flow_control(self, pty: PtyTransport, nbytes: int) -> None:
        """Max mode: never write what the port would drop; give its reader the time to make room."""
        room = pty.max_backlog - FLOW_MARGIN_BYTES - nbytes
        if _unread(pty) <= room:
            return
        self.flow_waits += 1
        deadline = time.monotonic() + FLOW_WAIT_S
        while _unread(pty) > room and time.monotonic() < deadline:
            if self.fc_proc is not None and self.fc_proc.poll() is not None:
                return
            pty.pump()
            if self.link is not None:
                self.link.poll(0.0005, self.world.t_ns)

    def _bound_lag(self, t_end: int) -> None:
        """Max mode: keep the flight computer's commands within MAX_LAG_CYCLES of the simulation."""
        acks, link = self._acks, self.link
        if acks is None or link is None:
            return
        want = t_end - MAX_LAG_CYCLES * self.period_ns
        if want <= 0 or (acks.acked_ns is not None and acks.acked_ns >= want):
            self.fc_unresponsive = False
            return
        if self.fc_unresponsive:
            link.service(t_end)
            return
        self.lag_waits += 1
        deadline = time.monotonic() + LAG_WAIT_S
        while acks.acked_ns is None or acks.acked_ns < want:
            if time.monotonic() > deadline or (self.fc_proc is not None and self.fc_proc.poll() is not None):
                self.fc_unresponsive = True
                self.opt.log(f"t={t_end / NS:.0f} s: the flight computer stopped answering; flying on without it")
                return
            link.poll(0.001, t_end)

    def _answer_polls(self) -> None:
        for inst in self.instruments:
            if not inst.spec.profile.polled:
                continue
            while (req := inst.transport.recv()) is not None:
                reply = inst.stream.answer(bytes(req), inst.latest)
                if reply is not None:
                    self._write(inst, reply)
                    continue
                # polls sent back to back ("ZZ") arrive in one read: answer each of them
                for one in _split_polls(bytes(req), inst.spec.profile.poll_commands):
                    reply = inst.stream.answer(one, inst.latest)
                    if reply is not None:
                        self._write(inst, reply)

    def _cycle(self) -> None:
        world = self.world
        assert self.pacer is not None
        t_start = world.t_ns
        step = world.advance(self.period_ns / NS)
        wall_paced = self.mode in (Mode.REALTIME, Mode.SPEED)
        if wall_paced and not self._anchored:
            # the first block pays one-off costs (numba compilation, tiles: up to a second): anchor the
            # wall schedule after them, or the first seconds of simulation go out late in a burst
            self.pacer.start(t_start)
            self._anchored = True
        by_sensor = {(i.vehicle, i.sensor): i for i in self.instruments}
        # unpaced, a cycle's messages for one port go out in one write (one syscall, one wake-up)
        batch: dict[int, bytearray] | None = None if wall_paced else {}
        for t_ns, veh, sen, sample in step.samples():
            inst = by_sensor.get((veh, sen))
            if inst is None:
                continue
            if wall_paced:
                if t_ns > self.pacer.t_sim_ns:  # samples of one instant: one wait (a second one is no overrun)
                    self.pacer.wait_until(t_ns)
                self._pump()
                self._answer_polls()
            if self._sample_csv is not None:
                self._sample_csv.write(inst.spec.name, t_ns, sample)
            self._deliver(inst, t_ns, sample, batch)
        if batch:
            for inst in self.instruments:
                data = batch.get(id(inst))
                if data:
                    self._write(inst, bytes(data))
        t_end = world.t_ns
        if wall_paced and t_end > self.pacer.t_sim_ns:
            self.pacer.wait_until(t_end)
        self._answer_polls()
        self._record(t_end)
        if self.link is not None and self.link_transport is not None:
            if isinstance(self.link, LineActuatorLink):  # $HBSYN is a line sentence: not for a CAN link
                counts = [(i.spec.name, _delivered(i.transport)) for i in self.instruments]
                self.link_transport.send(encode_sync(t_end // 1_000_000, counts))
            self.link.send_tick(t_end)
        self._pump()
        if isinstance(self.pacer, LockstepPacer):
            # the command for the cycle that ends at t_end must arrive before the next one starts
            self.pacer.wait_until(t_end + 1)
        elif not wall_paced:
            self.pacer.wait_until(t_end)
            self._bound_lag(t_end)
        if self.link is not None:
            self.link.service(t_end)
            ev = self.link.check_watchdog(t_end)
            if ev is not None:
                self.watchdog_events.append({"t_s": t_end / NS, **_jsonable(ev)})
                self.opt.log(f"watchdog: {ev}")
            self.glider.set_setpoints(self.link.setpoints)

    def _pump(self) -> None:
        for t in self._all_transports():
            t.pump()

    def _record(self, t_ns: int) -> None:
        # cheap per cycle: the state arrays; lat/lon, NED velocity and seabed are computed once, at the end
        self._raw_truth.append((t_ns / NS, *self.glider.eta.tolist(), *self.glider.nu[:3].tolist()))
        sp = self.link.setpoints if self.link is not None else ActuatorSetpoints()
        self.actuator_rows.append((t_ns / NS, sp.pump_cc, sp.battery_m, sp.rudder_rad, sp.thruster,
                                   *(float(x) for x in self.glider.actuators)))

    def run(self) -> dict[str, Any]:
        """Open everything, run to the end, close everything; the summary."""
        old = {s: signal.signal(s, self.stop) for s in (signal.SIGINT, signal.SIGTERM)}
        wall0 = time.perf_counter()
        t0 = self.world.t_ns
        error: str | None = None
        try:
            self._open_ports()
            self.opt.log(f"rig {self.rig.name}: mode {self.mode.value}, seed {self.seed}, "
                         f"start {self.start_time:%Y-%m-%dT%H:%M:%SZ}")
            for name, addr in self.ports().items():
                self.opt.log(f"  {name:16s} {addr}")
            self._start_loopback()
            assert self.pacer is not None
            self.pacer.start(self.world.t_ns)
            duration = self.opt.duration_s or self.rig.duration_s
            limit_ns = t0 + round((duration if duration is not None else MISSION_CAP_S) * NS)
            wall0 = time.perf_counter()
            with self._progress(limit_ns - t0, duration is not None) as advance:
                while self.world.t_ns < limit_ns and not self.stop.requested:
                    if self.fc_proc is not None and self.fc_proc.poll() is not None:
                        self.stop.reason = "flight computer finished" if self._fc_done() else "flight computer exited"
                        if not self._fc_done() and self.mode is not Mode.LOCKSTEP:
                            self.fc_proc = None  # keep flying: the watchdog takes over
                            continue
                        break
                    self._cycle()
                    advance(self.world.t_ns - t0, time.perf_counter() - wall0)
        except _FlightComputerGoneError:
            self.stop.reason = "flight computer finished" if self._fc_done() else "flight computer exited"
            if not self._fc_done():
                error = f"the loopback flight computer exited mid-run (see {self.run_dir / 'fc.log'})"
        except LinkTimeoutError as exc:
            error = str(exc)
        finally:
            wall = time.perf_counter() - wall0
            self._shutdown()
            for s, h in old.items():
                signal.signal(s, h)
        summary = self._summary(t0, wall, error)
        if self.opt.capture_dir is not None:
            self._write_capture(self.opt.capture_dir)
        if self.opt.plots_dir is not None:
            self._plots(self.opt.plots_dir)
        return summary

    def _progress(self, total_ns: int, bounded: bool) -> Any:
        return _progress(total_ns, bounded, self.opt.progress)

    def _fc_done(self) -> bool:
        st = self._fc_status()
        return bool(st.get("done"))

    def _fc_status(self) -> dict[str, Any]:
        try:
            return dict(json.loads((self.run_dir / "fc_status.json").read_text()))
        except (OSError, ValueError):
            return {}

    def _drain(self) -> None:
        """Let a live flight computer read what is still in its ports before it is stopped."""
        ptys = [t for t in (_inner(x) for x in self._all_transports()) if isinstance(t, PtyTransport)]
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and self.fc_proc is not None and self.fc_proc.poll() is None:
            for t in ptys:
                t.pump()
            if all(_unread(t) == 0 for t in ptys if t.peer_open):
                time.sleep(0.05)  # and the time to parse the last of it
                return
            time.sleep(0.002)

    def _shutdown(self) -> None:
        with contextlib.suppress(Exception):
            self._drain()
        if self.fc_proc is not None and self.fc_proc.poll() is None:
            self.fc_proc.send_signal(signal.SIGTERM)
            try:
                self.fc_proc.wait(10)
            except subprocess.TimeoutExpired:
                self.fc_proc.kill()
                self.fc_proc.wait()
        for t in self._all_transports():
            with contextlib.suppress(Exception):
                t.close()
        if getattr(self, "fc_log", None) is not None:
            self.fc_log.close()
        if self._sample_csv is not None:
            self._sample_csv.close()

    # ------------------------------------------------------------------------------------ results
    @property
    def truth_rows(self) -> list[tuple[float, ...]]:
        """Per cycle: t_s, lat, lon, north, east, depth, roll, pitch, heading (deg), vn, ve, vd, seabed depth."""
        if self._truth_table is not None and len(self._truth_table) == len(self._raw_truth):
            return self._truth_table
        raw = np.asarray(self._raw_truth, dtype=float).reshape(-1, 10)
        t, n, e, d = raw[:, 0], raw[:, 1], raw[:, 2], raw[:, 3]
        phi, th, psi = raw[:, 4], raw[:, 5], raw[:, 6]
        u, v, w = raw[:, 7], raw[:, 8], raw[:, 9]
        lat, lon, _ = self.frame.to_geodetic(n, e, np.zeros_like(n))
        cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
        # Fossen (2.18): body to NED, zyx Euler angles
        vn = cp * ct * u + (cp * st * sf - sp * cf) * v + (cp * st * cf + sp * sf) * w
        ve = sp * ct * u + (sp * st * sf + cp * cf) * v + (sp * st * cf - cp * sf) * w
        vd = -st * u + ct * sf * v + ct * cf * w
        if self.seabed is not None and len(n):
            sea = np.asarray(self.seabed.depth_many(n, e), dtype=float)
        else:
            sea = np.full_like(n, math.nan)
        table = np.column_stack([t, lat, lon, n, e, d, np.degrees(phi), np.degrees(th), np.degrees(psi) % 360.0,
                                 vn, ve, vd, sea])
        self._truth_table = [tuple(r) for r in table.tolist()]
        return self._truth_table

    def _truth_at(self, t_s: float) -> tuple[float, ...]:
        rows = self.truth_rows
        if not rows:
            return (math.nan,) * 6
        times = [r[0] for r in rows]
        k = int(np.searchsorted(times, t_s))
        return rows[min(max(k, 0), len(rows) - 1)]

    def _summary(self, t0: int, wall: float, error: str | None) -> dict[str, Any]:
        sim_s = (self.world.t_ns - t0) / NS
        fc = self._fc_status()
        fc_streams = fc.get("streams", {})
        streams = {}
        for inst in self.instruments:
            st = inst.transport.stats
            rx = fc_streams.get(inst.spec.name, {})
            streams[inst.spec.name] = {
                "messages": inst.stream.messages_sent, "bytes": st.bytes_out,
                "decode_errors": rx.get("decode_errors") if rx else None,
                "messages_decoded": rx.get("messages") if rx else None,
                "dropped_messages": st.dropped_messages, "dropped_bytes": st.dropped_bytes,
                "drop_reasons": dict(st.drop_reasons),
                "port": inst.transport.address,
            }
        cmds: dict[str, Any] = {"received": 0, "rejected": 0, "clamped": 0}
        if self.link is not None:
            cmds = dict(self.link.input.counts.as_dict())
        reached = fc.get("waypoints_reached", [])
        wps = self.rig.mission.waypoints if self.rig.mission else ()
        details = []
        for r in reached:
            i, t = int(r["index"]), float(r["t_s"])
            row = self._truth_at(t)
            wn, we, _ = self.frame.ned_of(wps[i][0], wps[i][1], 0.0)
            details.append({"index": i, "t_s": t, "true_distance_m": round(math.hypot(row[3] - wn, row[4] - we), 2)})
        dr_err = self._dr_errors(fc)
        assert self.pacer is not None
        pst = self.pacer.stats
        summary = {
            "rig": self.rig.name,
            "sim_seconds": round(sim_s, 3),
            "wall_seconds": round(wall, 3),
            "rtf": round(sim_s / wall, 1) if wall > 0 else None,
            "mode": self.mode.value,
            "speed": self.opt.speed if self.mode is Mode.SPEED else None,
            "seed": self.seed,
            "start_time": self.start_time.strftime("%Y-%m-%dT%H:%M:%SZ"),
            "ports": self.ports() if self._ports_open() else {},
            "streams": streams,
            "actuator_commands": cmds,
            "overruns": pst.overruns,
            "watchdog_events": self.watchdog_events,
            "mission": {
                "waypoints_total": len(wps),
                "waypoints_reached": len(reached),
                "waypoints": details,
                "surfacings": fc.get("surfacings", 0),
                "gps_fixes": fc.get("gps_fixes", 0),
                "done": bool(fc.get("done", False)),
            },
            "dead_reckoning_error_m": round(max(dr_err), 2) if dr_err else None,
            "seabed_contacts": self.world.vehicles[GLIDER].contact_events  # type: ignore[attr-defined]
            if hasattr(self.world.vehicles[GLIDER], "contact_events") else None,
            "flow_control_waits": self.flow_waits,
            "lag_waits": self.lag_waits,
            "ended_by": self.stop.reason or ("error" if error else "duration"),
            "error": error,
        }
        return summary

    def _ports_open(self) -> bool:
        return all(i.transport is not None for i in self.instruments)

    def _dr_errors(self, fc: dict[str, Any]) -> list[float]:
        out = []
        for item in fc.get("dead_reckoning_before_fix", []):
            t, lat, lon = (float(x) for x in item)
            row = self._truth_at(t)
            n, e, _ = self.frame.ned_of(lat, lon, 0.0)
            out.append(math.hypot(float(n) - row[3], float(e) - row[4]))
        return out

    def _write_capture(self, cap: Path) -> None:
        with open(cap / "truth.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t_s", "lat_deg", "lon_deg", "north_m", "east_m", "depth_m", "roll_deg", "pitch_deg",
                        "heading_deg", "vn_m_s", "ve_m_s", "vd_m_s", "seabed_depth_m"])
            w.writerows(self.truth_rows)
        with open(cap / "actuators.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t_s", "cmd_pump_cc", "cmd_battery_m", "cmd_rudder_rad", "cmd_thruster",
                        *(f"achieved_{a}" for a in ACTUATOR_FIELDS)])
            w.writerows(self.actuator_rows)

    def _plots(self, out: Path) -> None:
        from hil_bridge.plots import run_plots

        run_plots(out, self.truth_rows, self.actuator_rows, self.rig.mission.waypoints if self.rig.mission else (),
                  self.frame, seabed=self.seabed)


class _SampleCsv:
    """``samples_<instrument>.csv``: every sensor sample an instrument encoded, one row each, flat columns."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self._files: dict[str, tuple[TextIO, Any]] = {}

    def write(self, name: str, t_ns: int, sample: Any) -> None:
        row = {"deliver_t_s": t_ns / NS}
        for f in dataclasses.fields(sample):
            v = getattr(sample, f.name)
            if isinstance(v, tuple):
                flat = _flatten(v)
                for i, x in enumerate(flat):
                    row[f"{f.name}_{i}"] = x
            else:
                row[f.name] = v
        entry = self._files.get(name)
        if entry is None:
            fh = open(self.folder / f"samples_{name}.csv", "w", newline="")  # noqa: SIM115 (closed in close())
            w = csv.DictWriter(fh, fieldnames=list(row), extrasaction="ignore")
            w.writeheader()
            entry = self._files[name] = (fh, w)
        entry[1].writerow(row)

    def close(self) -> None:
        for fh, _ in self._files.values():
            fh.close()
        self._files.clear()


def _flatten(v: tuple[Any, ...]) -> list[Any]:
    out: list[Any] = []
    for x in v:
        if isinstance(x, tuple):
            out.extend(_flatten(x))
        else:
            out.append(x)
    return out


def _split_polls(data: bytes, commands: tuple[bytes, ...]) -> list[bytes]:
    """The profile's poll commands found in ``data``, in order (line ends are the codecs' to tolerate)."""
    cores = sorted({c.rstrip(b"\r\n") for c in commands if c.rstrip(b"\r\n")}, key=len, reverse=True)
    out, i = [], 0
    while cores and i < len(data):
        hit = next((c for c in cores if data.startswith(c, i)), None)
        if hit is None:
            i += 1
            continue
        out.append(hit)
        i += len(hit)
    return out


def _inner(t: Transport[Any]) -> Transport[Any]:
    return t.inner if isinstance(t, Tap) else t


def _delivered(t: Transport[Any]) -> int:
    """Bytes put into a port so far that its reader can still get (a pty's stale flushes excluded)."""
    inner = _inner(t)
    if isinstance(inner, PtyTransport):
        inner.pump()
        return inner.written_bytes - inner.flushed_bytes
    return t.stats.bytes_out


def _unread(pty: PtyTransport) -> int:
    """Bytes written to a pty that its reader has not read yet, plus those still queued for pacing."""
    return pty.unread_bytes + pty.pending_bytes


def _jsonable(ev: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(ev) and not isinstance(ev, type):
        return {k: (v.value if hasattr(v, "value") else v) for k, v in dataclasses.asdict(ev).items()}
    return {"event": str(ev)}


@contextlib.contextmanager
def _progress(total_ns: int, bounded: bool, enabled: bool) -> Any:
    if not enabled:
        yield lambda sim_ns, wall_s: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    cols = [TextColumn("[bold]sim {task.fields[sim]}"), BarColumn(), TextColumn("{task.fields[rtf]}"),
            TimeElapsedColumn()]
    with Progress(*cols, console=console, transient=False, refresh_per_second=4) as prog:
        task = prog.add_task("run", total=total_ns / NS if bounded else None, sim="0:00:00", rtf="")
        last = [0.0]

        def advance(sim_ns: int, wall_s: float) -> None:
            now = time.monotonic()
            if now - last[0] < 0.2:
                return
            last[0] = now
            s = int(sim_ns / NS)
            rtf = f"{sim_ns / NS / wall_s:,.0f}x" if wall_s > 0 else ""
            prog.update(task, completed=sim_ns / NS, sim=f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}", rtf=rtf)

        yield advance


def default_run_dir() -> Path:
    """Where ports and run files go unless ``--run-dir`` says otherwise."""
    return Path(os.environ.get("XDG_RUNTIME_DIR", "/tmp")) / f"hil-bridge-{os.getpid()}"
