"""A world of several vehicles (gliders and a surface vessel) in one ocean, advanced together in blocks.

Each vehicle feels the current at its own depth from its own current source (a
``sim_core.environment.currents.CurrentModel`` or anything with ``profile_at(t_ns)``), refreshed at
the start of every block, and the seabed under its own position (a local grid of the world's
seabed, refetched when it moves off it). One :meth:`World.advance` runs every vehicle through the
same blocks, then every sensor over each block's states, and returns the samples due in that time:
a :class:`WorldStep` holding one :class:`~sim_core.sensors.batch.SampleBatch` per vehicle and sensor
(sorted by delivery time) and :meth:`WorldStep.samples` merging them all in time order.

Per block and vehicle the world keeps a :class:`~sim_core.vehicles.base.Trajectory` whose row 0
is the state at the start of the block, so every sample instant in the block has a state row at or
before it. Sensor random streams are seeded from the world's seed and the vehicle and sensor names
(adding a sensor never changes another's noise).

Between blocks a caller (a flight-computer link, a test's yo-yo controller) may change setpoints:
``advance(duration, on_block=...)`` calls ``on_block(world)`` before each block.

Usage::

    world = World(LocalFrame(47.5, -53.0), start_utc_ns=..., seabed=tiled_dem, declination=DipoleDeclination())
    world.add_vehicle(build_vehicle("slocum-hybrid"), CurrentModel(profile, tide=tide), DeadReckoningConfig(),
                      name="glider")
    world.add_sensor("glider", "dvl", profile.sensor_config)     # or a [sensor] table (dict), or None
    world.add_vehicle(SurfaceVessel("ship", north_m=200.0), CurrentModel(profile, tide=tide))
    world.add_usbl("ship", {"glider": 1})
    step = world.advance(600.0)
    step[("glider", "dvl")]            # SampleBatch: len() free, objects built on first access
    for deliver_ns, vehicle, sensor, sample in step.samples(): ...

Cost: about 16 samples per simulated second for a glider with the full suite; the sensors' per-block
work is mostly fixed (numpy and kernel call overheads), so longer blocks are cheaper per simulated
second (see ``hil-bridge bench --only sensors``).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from sim_core.fields import CurrentProfile, Seabed, SeabedGrid
from sim_core.samples import VehicleTruth
from sim_core.sensors import build_sensor
from sim_core.sensors.base import BlockView, Geodesy, Sensor, WaterProfile
from sim_core.sensors.batch import SampleBatch
from sim_core.sensors.config import SensorConfig
from sim_core.sensors.dead_reckoning import DeadReckoner, DeadReckoningConfig
from sim_core.sensors.gps import GpsFixes, GpsSensor
from sim_core.sensors.truth import _truth, truth_rows
from sim_core.sensors.usbl import UsblConfig, UsblSensor
from sim_core.vehicles.base import Trajectory, Vehicle

__all__ = ["CurrentSource", "DeclinationSource", "StaticCurrent", "Stepper", "World", "WorldStep"]

Stepper = Callable[[Vehicle, int, Trajectory], None]
"""``stepper(vehicle, n_steps, trajectory)``: advance one vehicle a block, as ``vehicle.advance`` would."""


# np.interp's compiled core: the wrapper's checks (complex tables, periods) cost twice the
# interpolation itself for a block's few rows; the same function, so the same values
_interp: Callable[..., npt.NDArray[np.float64]] = getattr(getattr(np, "_core", None), "multiarray", np).interp


class CurrentSource(Protocol):
    """The water around one vehicle over time (``CurrentModel`` implements it).

    A source that also has ``profile_near(t_ns, north_m, east_m) -> CurrentProfile`` (the current
    varies in space: ``sim_core.environment.ocean_field.OceanCurrentSource``) is asked for the column
    under the vehicle's position at the start of every block instead; one with
    ``water_near(t_ns, north_m, east_m) -> WaterProfile | None`` gives that vehicle's sensors its
    temperature and salinity there (None: the world's water).
    """

    def profile_at(self, t_ns: int) -> CurrentProfile:
        """The current profile for a block starting at ``t_ns``."""
        ...


def _profile_for(src: CurrentSource, t_ns: int, north_m: float, east_m: float) -> CurrentProfile:
    near = getattr(src, "profile_near", None)
    return near(t_ns, north_m, east_m) if near is not None else src.profile_at(t_ns)


class DeclinationSource(Protocol):
    """Magnetic declination at a place (``FixedDeclination``, ``DipoleDeclination``)."""

    def declination_deg(self, lat_deg: float, lon_deg: float) -> float:
        """Declination, positive east, degrees."""
        ...


@dataclass(frozen=True)
class StaticCurrent:
    """A current profile that never changes."""

    profile: CurrentProfile

    def profile_at(self, t_ns: int) -> CurrentProfile:
        return self.profile


@dataclass(frozen=True)
class _FixedDeclination:
    value_deg: float

    def declination_deg(self, lat_deg: float, lon_deg: float) -> float:
        return self.value_deg


@dataclass
class _Slot:
    vehicle: Vehicle
    current: CurrentSource
    traj: Trajectory
    sensors: list[Sensor[Any, Any]] = field(default_factory=list)
    gps: GpsSensor | None = None
    dead_reckoner: DeadReckoner | None = None
    grid: SeabedGrid | None = None
    grid_centre: tuple[float, float] = (0.0, 0.0)
    pending: dict[str, SampleBatch[Any]] = field(default_factory=dict)
    profile: CurrentProfile | None = None
    contacts: int = 0
    water: WaterProfile | None = None


@dataclass
class WorldStep:
    """What one :meth:`World.advance` produced: samples per (vehicle, sensor), sorted by delivery time."""

    t_start_ns: int
    t_end_ns: int
    batches: dict[tuple[str, str], SampleBatch[Any]]
    contacts: dict[str, int] = field(default_factory=dict)
    """Steps spent touching the seabed since the world started, per vehicle (seabed contact events)."""

    def __getitem__(self, key: tuple[str, str]) -> SampleBatch[Any]:
        return self.batches[key]

    def count(self) -> int:
        """Number of samples delivered (without building them)."""
        return sum(len(b) for b in self.batches.values())

    def samples(self) -> Iterator[tuple[int, str, str, Any]]:
        """Every sample as ``(deliver_ns, vehicle, sensor, sample)`` in delivery order (ties: vehicle, sensor)."""
        # one sort of (time, vehicle, sensor, index): the order a merge of the sorted batches gives,
        # cheaper for the handful of samples of a short block (no generator per batch)
        keys: list[tuple[int, str, str, int]] = []
        objs: dict[tuple[str, str], list[Any]] = {}
        for (veh, sen), b in self.batches.items():
            if len(b):
                keys.extend((t, veh, sen, i) for i, t in enumerate(b.deliver_ns.tolist()))
                objs[(veh, sen)] = b.materialise()
        keys.sort()
        for t, veh, sen, i in keys:
            yield t, veh, sen, objs[(veh, sen)][i]


def _stable_key(text: str) -> int:
    return zlib.crc32(text.encode())


def _concat_batches(parts: list[SampleBatch[Any]]) -> SampleBatch[Any]:
    """One batch of a sensor's parts, in delivery order (parts are each sorted; late ones may overlap)."""
    parts = [p for p in parts if len(p)] or parts[:1]
    if len(parts) == 1:
        return parts[0]
    first = parts[0]
    cols = [np.concatenate([p.columns[i] for p in parts]) for i in range(len(first.columns))]
    t = np.concatenate([p.t_ns for p in parts])
    d = np.concatenate([p.deliver_ns for p in parts])
    out = SampleBatch(first.vehicle, first.sensor, t, d, cols, first.factory)
    if np.any(d[1:] < d[:-1]):
        out = out.take(np.argsort(d, kind="stable"))
    return out


class World:
    """Several vehicles in one ocean (see the module docstring).

    * ``frame``: the local NED frame (``LocalFrame``) for lat/lon.
    * ``start_utc_ns``: UTC of simulation time 0 (the GPS, DVL and USBL clocks), an input.
    * ``seabed``: any :class:`~sim_core.fields.Seabed` (the tiled DEM, a plane) or None.
    * ``declination``: a declination model or a fixed value in degrees.
    * ``block_s``: the longest block; a multiple of every vehicle's step.
    """

    def __init__(
        self,
        frame: Geodesy,
        *,
        start_utc_ns: int = 0,
        seabed: Seabed | None = None,
        declination: DeclinationSource | float = 0.0,
        water: WaterProfile | None = None,
        block_s: float = 10.0,
        seed: int = 0,
        grid_half_size_m: float = 2000.0,
    ) -> None:
        self.frame = frame
        self.start_utc_ns = int(start_utc_ns)
        self.seabed = seabed
        self.declination: DeclinationSource = (
            _FixedDeclination(float(declination)) if isinstance(declination, int | float) else declination
        )
        self.water = water
        self.block_ns = round(block_s * 1e9)
        self.seed = seed
        self.grid_half_size_m = grid_half_size_m
        self._slots: dict[str, _Slot] = {}
        self._t_ns: int | None = None
        self.stepper: Stepper | None = None
        """How a block's vehicle is advanced: ``stepper(vehicle, n_steps, trajectory)`` must do exactly
        what ``vehicle.advance(n_steps, trajectory)`` does (None: that call). A campaign batch uses it
        to step the gliders of several worlds in one fleet call (hil_bridge/campaign/batch.py)."""
        self._mpd: tuple[float, float] | None = None

    # ------------------------------------------------------------------ building
    @property
    def t_ns(self) -> int:
        """Simulation time of the world (all vehicles are at it between blocks)."""
        if self._t_ns is None:
            raise RuntimeError("World has no vehicles")
        return self._t_ns

    @property
    def vehicles(self) -> dict[str, Vehicle]:
        return {k: s.vehicle for k, s in self._slots.items()}

    def rng_for(self, vehicle: str, sensor: str) -> np.random.Generator:
        """The Generator of one sensor: from the world's seed and the two names only."""
        return np.random.default_rng(np.random.SeedSequence([self.seed, _stable_key(vehicle), _stable_key(sensor)]))

    def add_vehicle(
        self,
        vehicle: Vehicle,
        current: CurrentSource | CurrentProfile | None = None,
        dead_reckoning: DeadReckoningConfig | None = None,
        name: str | None = None,
    ) -> None:
        """Add a vehicle in its own current (None: still water). Dead reckoning needs a GPS (add it too).

        ``name`` renames the vehicle (two gliders built from one profile share the profile's name).
        """
        if name is not None:
            vehicle.name = name
        if vehicle.name in self._slots:
            raise ValueError(f"World: a vehicle named {vehicle.name!r} is already in the world")
        if self.block_ns % vehicle.dt_ns:
            raise ValueError(f"World: block {self.block_ns} ns is not a multiple of {vehicle.name}'s step")
        if self._t_ns is None:
            self._t_ns = vehicle.t_ns
        elif vehicle.t_ns != self._t_ns:
            raise ValueError(f"World: {vehicle.name} starts at {vehicle.t_ns} ns, the world is at {self._t_ns}")
        src: CurrentSource
        if current is None:
            src = StaticCurrent(CurrentProfile.still())
        elif isinstance(current, CurrentProfile):
            src = StaticCurrent(current)
        else:
            src = current
        slot = _Slot(vehicle, src, Trajectory(self.block_ns // vehicle.dt_ns + 1))
        tr = slot.traj
        tr.t_ns[0] = vehicle.t_ns
        tr.eta[0] = vehicle.eta
        tr.nu[0] = vehicle.nu
        tr.actuators[0] = vehicle.actuators
        tr.current_ned[0] = _profile_for(src, vehicle.t_ns, float(tr.eta[0, 0]), float(tr.eta[0, 1])).at(
            float(tr.eta[0, 2]))
        tr.length = 1
        if dead_reckoning is not None:
            slot.dead_reckoner = DeadReckoner("dead_reckoning", dead_reckoning)
            slot.dead_reckoner.start(vehicle.t_ns, float(tr.eta[0, 0]), float(tr.eta[0, 1]), float(tr.eta[0, 2]))
        self._slots[vehicle.name] = slot

    def add_sensor(
        self, vehicle: str, kind: str, config: SensorConfig | dict[str, Any] | None = None, name: str | None = None,
        source: str = "<sensor>",
    ) -> Sensor[Any, Any]:
        """Attach a sensor of a registered kind (config object, profile table, or None for defaults)."""
        slot = self._slots[vehicle]
        name = name or kind
        if any(s.name == name for s in slot.sensors):
            raise ValueError(f"World: {vehicle} already has a sensor named {name!r}")
        sensor = build_sensor(kind, name, config if config is not None else {}, self.rng_for(vehicle, name), source)
        self._attach(slot, sensor)
        return sensor

    def add_usbl(
        self, vessel: str, targets: Mapping[str, int], config: UsblConfig | None = None, name: str = "usbl"
    ) -> UsblSensor:
        """A USBL transceiver on ``vessel`` tracking the named vehicles (name -> transponder id)."""
        slot = self._slots[vessel]
        for t in targets:
            if t not in self._slots:
                raise ValueError(f"World: USBL target {t!r} is not a vehicle of this world")
        sensor = UsblSensor(name, config or UsblConfig(), self.rng_for(vessel, name), targets)
        self._attach(slot, sensor)
        return sensor

    def _attach(self, slot: _Slot, sensor: Sensor[Any, Any]) -> None:
        sensor.start(self.t_ns)
        slot.sensors.append(sensor)
        if isinstance(sensor, GpsSensor) and slot.gps is None:
            slot.gps = sensor
        # the GPS runs first: dead reckoning takes its fixes of the same block
        slot.sensors.sort(key=lambda s: not isinstance(s, GpsSensor))

    # ------------------------------------------------------------------ running
    def _approx_geodetic(self, north: float, east: float) -> tuple[float, float]:
        """lat/lon of a vehicle for its block's declination and gravity (TEOS-10): tangent-plane scaling.

        Off by about r^2 / R (60 m at 20 km), nothing to declination or gravity, and a pyproj call
        saved per vehicle and block. Positions the sensors report go through the full geodesy.
        """
        mpd = getattr(self.frame, "metres_per_degree", None)
        lat0 = getattr(self.frame, "lat0_deg", None)
        lon0 = getattr(self.frame, "lon0_deg", None)
        if mpd is None or lat0 is None or lon0 is None:
            lat, lon, _ = self.frame.to_geodetic(north, east, 0.0)
            return float(lat), float(lon)
        if self._mpd is None:
            self._mpd = mpd()
        return float(lat0) + north / self._mpd[0], float(lon0) + east / self._mpd[1]

    def _grid_for(self, slot: _Slot, north: float, east: float) -> SeabedGrid | None:
        if self.seabed is None:
            return None
        half = self.grid_half_size_m
        cn, ce = slot.grid_centre
        if slot.grid is None or max(abs(north - cn), abs(east - ce)) > half / 2:
            slot.grid = self.seabed.local_grid(north, east, half)
            slot.grid_centre = (north, east)
        return slot.grid

    def _view(self, name: str, slot: _Slot, declination: float, lat: float = math.nan, lon: float = math.nan
              ) -> BlockView:
        tr = slot.traj
        n = tr.length
        return BlockView(
            name, tr.t_ns[:n], tr.eta[:n], tr.nu[:n], tr.nu_dot[:n], tr.current_ned[:n], self.frame,
            utc0_ns=self.start_utc_ns, seabed=self.seabed, seabed_grid=slot.grid, actuators=tr.actuators[:n],
            contact=tr.contact[:n], declination_deg=declination,
            water=slot.water if slot.water is not None else self.water, lat0_deg=lat, lon0_deg=lon,
        )

    def _block(self, n_ns: int) -> dict[tuple[str, str], list[SampleBatch[Any]]]:
        t0 = self.t_ns
        views: dict[str, BlockView] = {}
        for name, slot in self._slots.items():
            v = slot.vehicle
            tr = slot.traj
            eta0 = tr.eta[0]
            profile = _profile_for(slot.current, t0, float(eta0[0]), float(eta0[1]))
            slot.profile = profile
            water_near = getattr(slot.current, "water_near", None)
            if water_near is not None:
                slot.water = water_near(t0, float(eta0[0]), float(eta0[1]))
            grid = self._grid_for(slot, float(eta0[0]), float(eta0[1]))
            v.set_environment(profile, grid)
            tr.length = 1
            if self.stepper is None:
                v.advance(n_ns // v.dt_ns, tr)
            else:
                self.stepper(v, n_ns // v.dt_ns, tr)
            n = tr.length
            # the current each row felt, from the block's profile at the row's depth (whatever the model wrote)
            z = tr.eta[1:n, 2]
            off = profile.offset_ned_m_s
            d = profile.depth_m
            tr.current_ned[1:n, 0] = _interp(z, d, profile.north_m_s) + off[0]
            tr.current_ned[1:n, 1] = _interp(z, d, profile.east_m_s) + off[1]
            tr.current_ned[1:n, 2] = _interp(z, d, profile.down_m_s) + off[2]
            slot.contacts += int(np.count_nonzero(tr.contact[1:n]))
            lat, lon = self._approx_geodetic(float(eta0[0]), float(eta0[1]))
            views[name] = self._view(name, slot, self.declination.declination_deg(lat, lon), lat, lon)
        for view in views.values():
            view.others = views
        t1 = t0 + n_ns
        out: dict[tuple[str, str], list[SampleBatch[Any]]] = {}
        for name, slot in self._slots.items():
            view = views[name]
            for sensor in slot.sensors:
                batch = sensor.sample_block(view)
                parts: list[SampleBatch[Any]] = []
                later: SampleBatch[Any] | None = None
                pend = slot.pending.pop(sensor.name, None)
                if pend is not None:  # delivered late from earlier blocks: those due now go first
                    ready, later = pend.split(t1)
                    parts.append(ready)
                if len(batch) and int(batch.deliver_ns[-1]) > t1:
                    batch, new_later = batch.split(t1)
                    later = new_later if later is None or not len(later) else later.concat(new_later)
                if later is not None and len(later):
                    slot.pending[sensor.name] = later
                parts.append(batch)
                out[(name, sensor.name)] = parts
            if slot.dead_reckoner is not None:
                fixes = slot.gps.last_fixes if slot.gps is not None else GpsFixes(
                    np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
                out[(name, slot.dead_reckoner.name)] = [slot.dead_reckoner.update(view, fixes)]
        for slot in self._slots.values():
            tr = slot.traj
            last = tr.length - 1
            for a in (tr.t_ns, tr.eta, tr.nu, tr.nu_dot, tr.current_ned, tr.actuators, tr.contact):
                a[0] = a[last]
            tr.length = 1
        self._t_ns = t1
        return out

    def advance(self, duration_s: float, on_block: Callable[[World], None] | None = None) -> WorldStep:
        """Advance every vehicle by ``duration_s`` (in blocks of at most ``block_s``); the samples delivered."""
        total = round(duration_s * 1e9)
        if total < 0:
            raise ValueError("World.advance: negative duration")
        t_start = self.t_ns
        parts: dict[tuple[str, str], list[SampleBatch[Any]]] = {}
        done = 0
        while done < total:
            n_ns = min(self.block_ns, total - done)
            for slot in self._slots.values():
                if n_ns % slot.vehicle.dt_ns:
                    raise ValueError(f"World.advance: {n_ns} ns is not a multiple of {slot.vehicle.name}'s step")
            if on_block is not None:
                on_block(self)
            for key, b in self._block(n_ns).items():
                parts.setdefault(key, []).extend(b)
            done += n_ns
        batches = {k: _concat_batches(v) for k, v in parts.items()}
        return WorldStep(t_start, self.t_ns, batches, {k: s.contacts for k, s in self._slots.items()})

    def step(self) -> WorldStep:
        """One block of ``block_s``."""
        return self.advance(self.block_ns * 1e-9)

    # ------------------------------------------------------------------ state
    def truth(self, vehicle: str) -> VehicleTruth:
        """The true state of one vehicle now, with lat/lon through the world's geodesy."""
        slot = self._slots[vehicle]
        view = self._view(vehicle, slot, 0.0)
        t = view.t_ns[:1]
        cols = truth_rows(view, t, np.zeros(1, dtype=np.intp))
        return _truth(*(c.tolist()[0] for c in cols))

    def current_profile(self, vehicle: str) -> CurrentProfile | None:
        """The current profile the vehicle flew the last block in."""
        return self._slots[vehicle].profile

    def trajectory_row(self, vehicle: str) -> dict[str, npt.NDArray[np.float64]]:
        """The vehicle's latest recorded state (eta, nu, current) as arrays, copies."""
        tr = self._slots[vehicle].traj
        return {"eta": tr.eta[0].copy(), "nu": tr.nu[0].copy(), "current_ned": tr.current_ned[0].copy()}
