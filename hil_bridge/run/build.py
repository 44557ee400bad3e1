"""From a rig to a run: the simulation as a :class:`~hil_bridge.run.source.SampleSource`, the peers, the context.

:func:`build_run` is the only place that knows what a rig turns into: the world (environment,
glider, vessel, sensors: :class:`WorldSource`), the peers (every module of
:data:`~hil_bridge.run.registry.PEER_MODULES` asked in turn) and the :class:`~hil_bridge.run.peer.RunContext`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hil_bridge.errors import ConfigError
from hil_bridge.instruments.port import sensor_vehicle
from hil_bridge.instruments.profile import sensor_config_class
from hil_bridge.rig import InstrumentSpec, Rig, Start
from hil_bridge.run.options import RunOptions
from hil_bridge.run.peer import CycleState, Peer, RunContext
from hil_bridge.run.registry import RunSpec, link_module, peer_modules
from sim_core.environment.geodesy import LocalFrame
from sim_core.fields import FlatSeabed, Seabed
from sim_core.vehicles.base import ActuatorSetpoints, Vehicle
from sim_core.vehicles.remote import RemoteVehicle
from sim_core.world import World, WorldStep

if TYPE_CHECKING:
    from sim_core.environment.profile import EnvironmentProfile

__all__ = ["BuiltRun", "WorldSource", "build_run", "initial_setpoints", "placed", "run_rig", "still_water"]

NS = 1_000_000_000
GLIDER = "glider"
VESSEL = "ship"


class _Step:
    """A :class:`~sim_core.world.WorldStep` seen through the source protocol."""

    def __init__(self, step: WorldStep) -> None:
        self.t_start_ns = step.t_start_ns
        self.t_end_ns = step.t_end_ns
        self._step = step

    def samples(self) -> Iterator[tuple[int, str, str, Any]]:
        return self._step.samples()


class WorldSource:
    """The simulated world as the run loop's sample source: the glider flies the flight computer's setpoints."""

    def __init__(self, world: World, glider: Vehicle, frame: LocalFrame, seabed: Seabed | None,
                 remote: dict[str, RemoteVehicle] | None = None) -> None:
        self.world = world
        self.glider = glider
        self.frame = frame
        self.seabed = seabed
        self.remote: dict[str, RemoteVehicle] = dict(remote or {})
        """Vehicles of other processes (fleet runs): their states come from a peer, not from here."""
        self._contacts: dict[str, int] = {}

    @property
    def t_ns(self) -> int:
        return self.world.t_ns

    def advance(self, duration_ns: int) -> _Step:
        step = self.world.advance(duration_ns / NS)
        self._contacts = step.contacts
        return _Step(step)

    def apply(self, setpoints: ActuatorSetpoints) -> None:
        self.glider.set_setpoints(setpoints)

    def state(self, setpoints: ActuatorSetpoints) -> CycleState:
        g = self.glider
        others = {name: (v.eta.copy(), v.nu.copy()) for name, v in self.world.vehicles.items()
                  if v is not g and name not in self.remote}
        return CycleState(self.world.t_ns, GLIDER, g.eta.copy(), g.nu.copy(),
                          np.asarray(g.actuators, dtype=float).copy(), setpoints, others)

    def summary(self) -> dict[str, Any]:
        contacts = getattr(self.glider, "contact_events", None)
        return {"seabed_contacts": contacts}


def _surface_pump_cc(rig: Rig) -> float:
    fc = rig.flight_computer
    if fc is not None:
        return fc.profile.field_map("pump_cc").max
    from sim_core.vehicles.profile import load_vehicle_profile

    return load_vehicle_profile(rig.vehicle_profile).actuators.pump_max_cc


def initial_setpoints(spec: RunSpec) -> ActuatorSetpoints:
    """What the glider holds before its flight computer's first command: pump full buoyant, all else
    neutral, as a glider waits at the surface before its mission (antenna out, GPS acquiring)."""
    return ActuatorSetpoints(pump_cc=_surface_pump_cc(spec.rig))


def _sensor_config(rig: Rig, spec: InstrumentSpec) -> Any:
    kind = spec.profile.sensor_kind
    cls = sensor_config_class(kind)
    if cls is None:
        raise ConfigError(f"{spec.profile.source}: sensor.kind: no sensor model {kind!r} in sim_core")
    body = {k: v for k, v in spec.profile.sensor.items() if k != "kind"}
    body.update(spec.sensor_overrides)
    body["rate_hz"] = spec.profile.rate_hz
    return cls.from_dict(body, f"{rig.source}: instrument {spec.name}")


def _waits_for_flight_software(rig: Rig) -> bool:
    """Whether the glider waits for flight software outside the bridge (a bench rig), not a flight computer
    that runs inside it (the loopback process, an in-process link such as the Slocum interpreter)."""
    fc = rig.flight_computer
    if fc is None:
        return True
    if fc.loopback:
        return False
    from hil_bridge.run.registry import link_module

    return not getattr(link_module(str(fc.profile.link)), "IN_PROCESS", False)


SETTLE_S = 300.0
"""How long a bench rig's glider floats before the run (in a throwaway copy) to find where it rests."""


def _floating(rig: Rig, depth_m: float, pump_cc: float, kwargs: dict[str, Any]) -> tuple[float, float, float]:
    """Depth (m), pitch (rad) and pump (cc) of the glider at rest at the surface with its pump full up.

    A glider dropped at the surface bobs under for several seconds before it settles (and a GPS
    receiver restarts its acquisition each time the antenna goes under); a bench rig starts it already
    settled, found by floating a copy of it in still water for :data:`SETTLE_S`.
    """
    from sim_core.vehicles import ActuatorSetpoints, Trajectory, build_vehicle
    from sim_core.vehicles.glider import InitialState

    probe = build_vehicle(rig.vehicle_profile, mode=rig.vehicle_model,  # type: ignore[arg-type]
                          initial=InitialState(depth_m=depth_m, pump_cc=pump_cc), **kwargs)
    probe.set_setpoints(ActuatorSetpoints(pump_cc=pump_cc))
    n = max(1, round(SETTLE_S / probe.dt_s))
    out = Trajectory(n)
    probe.advance(n, out)
    return float(out.eta[n - 1, 2]), float(out.eta[n - 1, 4]), float(out.actuators[n - 1, 0])


@dataclass
class BuiltRun:
    """Everything a run loop needs, before anything is opened."""

    source: WorldSource
    peers: list[Peer]
    context: RunContext
    spec: RunSpec
    start_utc: datetime


def build_world(rig: Rig, options: RunOptions, seed: int, period_s: float) -> tuple[WorldSource, datetime]:
    """The environment, glider, vessel and sensors of ``rig`` (nothing opened, nothing started)."""
    from hil_bridge.environment.dem import open_profile_seabed
    from hil_bridge.environment.ocean_model import env_current_source, profile_ocean_field
    from sim_core.environment.profile import load_environment
    from sim_core.sensors.usbl import UsblConfig
    from sim_core.vehicles.glider import InitialState, build_vehicle
    from sim_core.vessel import SurfaceVessel

    start_pos = rig.require_start("the run")
    env = load_environment(rig.environment) if rig.environment is not None else still_water(rig, start_pos)
    start = options.start_time or rig.start_time or env.start_utc
    if start is None:
        raise ConfigError(f"{rig.source}: start_time: expected a UTC start time in the rig, its environment "
                          "or --start-time")
    frame = env.frame()
    seabed: Seabed | None = open_profile_seabed(env, frame)
    if seabed is None and rig.seabed_depth_m is not None:
        seabed = FlatSeabed(rig.seabed_depth_m)
    world = World(frame, start_utc_ns=int(start.timestamp() * NS), seabed=seabed, declination=env.declination(),
                  water=env.water_column(), block_s=period_s, seed=seed)
    n, e, _ = frame.ned_of(start_pos.lat_deg, start_pos.lon_deg, 0.0)
    kwargs: dict[str, Any] = {} if rig.vehicle_dt_s is None else {"dt_s": rig.vehicle_dt_s}
    # a bench rig whose glider starts at the surface (depth_m = 0) has it waiting there, settled, with
    # its pump already full up (antenna out, GPS acquiring) until the flight software takes over; a
    # start below the surface, and the loopback's, are flown from there with the pump at zero
    depth, pitch, pump = start_pos.depth_m, 0.0, 0.0
    if _waits_for_flight_software(rig) and start_pos.depth_m == 0.0:
        depth, pitch, pump = _floating(rig, start_pos.depth_m, _surface_pump_cc(rig), kwargs)
    glider = build_vehicle(rig.vehicle_profile, mode=rig.vehicle_model,  # type: ignore[arg-type]
                           initial=InitialState(north_m=float(n), east_m=float(e), depth_m=depth, pitch_rad=pitch,
                                                heading_rad=math.radians(start_pos.heading_deg), pump_cc=pump),
                           **kwargs)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0FFEE]))
    field = profile_ocean_field(env)  # an [ocean_model] file, opened once for every vehicle (None without)
    # no world-side dead reckoning: the flight computer keeps its own (and is judged against the truth)
    world.add_vehicle(glider, env_current_source(env, rng, start, frame=frame, name=GLIDER, field=field), name=GLIDER)
    if rig.vessel is not None:
        vn, ve, _ = frame.ned_of(rig.vessel.start.lat_deg, rig.vessel.start.lon_deg, 0.0)
        ship = SurfaceVessel(VESSEL, dt_s=1.0, north_m=float(vn), east_m=float(ve))
        if rig.vessel.track:
            pts = [tuple(float(x) for x in frame.ned_of(la, lo, 0.0)[:2]) for la, lo in rig.vessel.track]
            ship.follow_track(pts, loop=rig.vessel.loop)  # type: ignore[arg-type]
        world.add_vehicle(ship, env_current_source(env, np.random.default_rng([seed, 7]), start, frame=frame,
                                                   name=VESSEL, field=field))
    remote = remote_targets(rig, options)
    ghosts: dict[str, RemoteVehicle] = {}
    for name in remote:  # the gliders of other bridge processes (fed by a peer that hears them: --zenoh-track)
        ghosts[name] = RemoteVehicle(name, dt_s=glider.dt_ns / NS, t0_ns=glider.t_ns)
        world.add_vehicle(ghosts[name], name=name)
    for spec in rig.instruments:
        kind = spec.profile.sensor_kind
        cfg = _sensor_config(rig, spec)
        if sensor_vehicle(kind) == VESSEL:
            world.add_usbl(VESSEL, {GLIDER: 1, **remote}, cfg if cfg is not None else UsblConfig(), name=spec.name)
        else:
            world.add_sensor(GLIDER, kind, cfg, name=spec.name, source=spec.profile.source)
    return WorldSource(world, glider, frame, seabed, ghosts), start


def remote_targets(rig: Rig, options: RunOptions) -> dict[str, int]:
    """The remote vehicles the vessel's USBL tracks (``--zenoh-track``, else the rig's ``[telemetry] track``:
    ``RIG/VEHICLE[=ID]`` strings, transponder ids 2, 3, ... unless given; this rig's own glider is 1)."""
    from hil_bridge.telemetry.zenoh_peer import zenoh_settings

    items = list(zenoh_settings(rig, options.extra).track)
    if not items:
        return {}
    if rig.vessel is None or not any(sensor_vehicle(i.profile.sensor_kind) == VESSEL for i in rig.instruments):
        raise ConfigError(f"{rig.source}: tracking remote vehicles needs a [vessel] and a USBL instrument")
    out: dict[str, int] = {}
    for k, item in enumerate(items):
        name, sep, tid = str(item).partition("=")
        try:
            n = int(tid) if sep else k + 2
        except ValueError:
            n = -1
        if name.count("/") != 1 or not all(name.split("/")) or n < 2 or n in out.values() or name in out:
            raise ConfigError(f"--zenoh-track {item!r}: expected RIG/VEHICLE[=ID], a new name and a transponder "
                              "id >= 2 not used yet (1 is this rig's glider)")
        out[name] = n
    return out


def still_water(rig: Rig, start: Start) -> EnvironmentProfile:
    """The environment of a rig that names none: still water, a uniform column, no declination, its
    origin at the start (the flat seabed is the rig's ``seabed_depth_m``)."""
    from sim_core.environment.profile import EnvironmentProfile

    return EnvironmentProfile(f"{rig.source} (no environment: still water at the start)", "still-water", None,
                              (start.lat_deg, start.lon_deg, 0.0), {}, Path(rig.source).parent, None)


def placed(rig: Rig, options: RunOptions) -> Rig:
    """``rig`` with its start: a rig that names none is placed by its flight computer's link module
    (``place(spec) -> Start``: the slocum link puts the glider at its mission's position)."""
    if rig.start is not None or rig.flight_computer is None:
        return rig
    place = getattr(link_module(rig.flight_computer.profile.link.value), "place", None)
    if place is None:
        return replace(rig, start=rig.require_start(f"link {rig.flight_computer.profile.link.value!r}"))
    start: Start = place(RunSpec(rig, options, dict(options.extra)))
    return replace(rig, start=start)


def build_run(rig: Rig, options: RunOptions) -> BuiltRun:
    """The source, the peers (in registry order) and the context of one run of ``rig``."""
    rig = placed(rig, options)
    seed = rig.seed if options.seed is None else options.seed
    period_s = rig.flight_computer.profile.control_period_s if rig.flight_computer else 1.0
    source, start = build_world(rig, options, seed, period_s)
    spec = RunSpec(rig, replace(options, seed=seed), dict(options.extra))
    peers: list[Peer] = []
    for mod in peer_modules():
        make = getattr(mod, "make_peers", None)
        if make is not None:
            peers.extend(make(spec))
    ctx = RunContext(
        mode=options.mode, speed=options.speed, period_ns=round(period_s * NS), frame=source.frame, start_utc=start,
        t0_ns=source.t_ns, run_dir=options.run_dir.resolve(), seed=seed, rig_name=rig.name,
        rig_source=rig.source, sim_clock=lambda: source.t_ns, seabed=source.seabed, log=options.log,
        waypoints=rig.mission.waypoints if rig.mission is not None else (),
        remote_vehicles=dict(source.remote),
    )
    return BuiltRun(source, peers, ctx, spec, start)


def run_rig(rig: Rig, options: RunOptions, *, summary_path: Any = None, progress: Any = None) -> dict[str, Any]:
    """Build and run ``rig`` to its end; the summary (the library entry point behind ``hil-bridge run``)."""
    from hil_bridge.run.loop import RunLoop

    built = build_run(rig, options)
    duration = options.duration_s if options.duration_s is not None else rig.duration_s
    loop = RunLoop(built.source, built.peers, built.context, duration_s=duration,
                   lockstep_timeout_s=options.lockstep_timeout_s, summary_path=summary_path, progress=progress,
                   announce_wait=rig.has_external_hardware, wall_clock=options.wall_clock, sleep=options.sleep)
    return loop.run()
