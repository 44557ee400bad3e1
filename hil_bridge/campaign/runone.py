"""One run of a campaign: the rig variant of run ``i``, flown in-process, scored into one table row.

:func:`run_one` is what a dask task runs. It depends only on the spec and the index: the draws come
from (spec.seed, i) (:func:`hil_bridge.campaign.spec.draw`), the flight computer is the in-process
loopback (:mod:`hil_bridge.loopback.inprocess`, lockstep semantics, no wall clock in any decision),
and the row holds no wall-clock figure except ``wall_s``, ``cpu_s`` and ``worker`` (left out of the
determinism comparison).

:class:`CampaignScore` is the peer that measures the run once per control cycle: energy
(:mod:`hil_bridge.campaign.energy`), horizontal distance over ground and through the water (the
ground velocity minus the current at the glider, as the model sees it), the area the DVL ensonified
(the four beams' footprint circle, radius altitude x tan 30 deg, on a 5 m grid, at every cycle with
bottom lock), and a track decimated to one point a minute for the spaghetti plot.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import time
from collections.abc import Mapping, Sequence
from datetime import timedelta
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hil_bridge.campaign.energy import EnergyMeter
from hil_bridge.campaign.spec import CampaignSpec, RunDraw, draw, profile_sigmas, spec_from_dict
from hil_bridge.run.peer import CycleState, Delivered, Peer

__all__ = ["CampaignScore", "run_one"]

NS = 1_000_000_000
AREA_CELL_M = 5.0
TRACK_EVERY_S = 60.0
_TAN30 = math.tan(math.radians(30.0))


class CampaignScore(Peer):
    """Per-cycle measurements of one campaign run (see the module docstring)."""

    kind: ClassVar[str] = "campaign_score"

    def __init__(self, glider: Any, energy: EnergyMeter, dvl_names: Sequence[str]) -> None:
        super().__init__("campaign_score")
        self.glider = glider
        self.energy = energy
        self.subscriptions = frozenset(("glider", n) for n in dvl_names)
        self._footprint_r = math.nan
        self._last: tuple[int, float, float] | None = None
        self.dist_ground_m = 0.0
        self.dist_water_m = 0.0
        self.cells: set[tuple[int, int]] = set()
        self.track: list[tuple[float, float, float]] = []
        self._next_track_s = 0.0

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        for d in items:
            s = d.sample
            if getattr(s, "bottom_valid", False):
                r = [x for x in s.beam_ranges_m if math.isfinite(x)]
                if r:
                    self._footprint_r = float(np.mean(r)) * math.cos(math.radians(30.0)) * _TAN30

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        n, e, z = (float(x) for x in state.eta[:3])
        phi, th, psi = (float(x) for x in state.eta[3:6])
        if self._last is not None:
            t0, n0, e0 = self._last
            dt = (t_ns - t0) / NS
            self.dist_ground_m += math.hypot(n - n0, e - e0)
            from sim_core.rotations import rotation_matrix

            v_ned = rotation_matrix(phi, th, psi) @ state.nu[:3]
            cur = self.glider._current_at(z)  # the current the model flies in (m/s NED)
            self.dist_water_m += math.hypot(float(v_ned[0] - cur[0]), float(v_ned[1] - cur[1])) * dt
            a = state.actuators
            self.energy.add(dt, z, pitch_rad=th, pump_cc=float(a[0]), battery_m=float(a[1]),
                            thruster_w=float(a[4]) if len(a) > 4 else 0.0)
        else:
            a = state.actuators
            self.energy.add(0.0, z, pitch_rad=th, pump_cc=float(a[0]), battery_m=float(a[1]), thruster_w=0.0)
        self._last = (t_ns, n, e)
        if math.isfinite(self._footprint_r):
            r = self._footprint_r
            c = AREA_CELL_M
            k = math.ceil(r / c)
            i0, j0 = math.floor(n / c), math.floor(e / c)
            for i in range(i0 - k, i0 + k + 1):
                for j in range(j0 - k, j0 + k + 1):
                    if math.hypot((i + 0.5) * c - n, (j + 0.5) * c - e) <= r:
                        self.cells.add((i, j))
            self._footprint_r = math.nan
        t_s = t_ns / NS
        if t_s >= self._next_track_s:
            self.track.append((t_s, n, e))
            self._next_track_s = t_s + TRACK_EVERY_S

    @property
    def area_m2(self) -> float:
        return len(self.cells) * AREA_CELL_M * AREA_CELL_M


def _vehicle_variant(profile: Any, deltas: Mapping[str, float]) -> Any:
    from sim_core.vehicles.profile import profile_to_dict
    from sim_core.vehicles.steady import with_params

    if not deltas:
        return profile
    d = profile_to_dict(profile)
    changes: dict[str, object] = {}
    for key, delta in deltas.items():
        sec, _, name = key.partition(".")
        base = d.get(sec, {}).get(name)
        if not isinstance(base, int | float):
            from hil_bridge.errors import ConfigError

            raise ConfigError(f"vary.vehicle.{key}: the profile {profile.name} has no numeric {key}")
        changes[key] = float(base) + delta
    six = {k: v for k, v in changes.items() if not k.startswith("kinematic.")}
    kin = {k: v for k, v in changes.items() if k.startswith("kinematic.")}
    # no refit of the [kinematic] section: a 6-DOF run does not fly it, and a kinematic run varies
    # the kinematic fit's own parameters (their sigmas), not the 6-DOF ones
    out = with_params(profile, six, refit_kinematic=False) if six else profile
    return out.with_params(kin) if kin else out


def rig_variant(spec: CampaignSpec, rd: RunDraw) -> tuple[Any, Any]:
    """The rig of run ``rd.index`` and its start time."""
    from hil_bridge.rig import load_rig
    from sim_core.environment.profile import load_environment
    from sim_core.vehicles.profile import load_vehicle_profile

    rig = load_rig(spec.rig)
    if rig.mission is None:
        from hil_bridge.errors import ConfigError

        raise ConfigError(f"{spec.source}: rig {spec.rig}: a campaign needs a rig with a [mission]")
    if rig.environment is None:
        from hil_bridge.errors import ConfigError

        raise ConfigError(f"{spec.source}: rig {spec.rig}: a campaign needs a rig that names its environment")
    start_pos = rig.require_start("a campaign")
    env = load_environment(rig.environment)
    base = rig.start_time or env.start_utc
    if base is None:
        from hil_bridge.errors import ConfigError

        raise ConfigError(f"{spec.source}: rig {spec.rig}: a campaign needs a start time in the rig or its environment")
    start = base + timedelta(seconds=rd.start_offset_s)
    frame = env.frame()  # the start offset on the rig's own geodesy (pyproj), not a spherical Earth
    n0, e0, _ = frame.ned_of(start_pos.lat_deg, start_pos.lon_deg, 0.0)
    glat, glon, _ = frame.to_geodetic(float(n0) + rd.start_dn_m, float(e0) + rd.start_de_m, 0.0)
    lat, lon = float(glat), float(glon)
    prof = _vehicle_variant(load_vehicle_profile(spec.vehicle_profile or rig.vehicle_profile), rd.vehicle)
    mission = dataclasses.replace(rig.mission, **rd.mission) if rd.mission else rig.mission
    rig = dataclasses.replace(rig, start=dataclasses.replace(start_pos, lat_deg=lat, lon_deg=lon),
                              vehicle_profile=prof, vehicle_model=spec.model or rig.vehicle_model, mission=mission)
    return rig, start


def sigmas_of(spec: CampaignSpec) -> dict[str, float]:
    """The 1-sigma of every varied vehicle parameter: the profile's fitted ones (if asked), then the spec's."""
    from hil_bridge.rig import load_rig
    from sim_core.vehicles.profile import load_vehicle_profile

    out: dict[str, float] = {}
    if spec.vehicle_uncertainty:
        rig = load_rig(spec.rig)
        model = spec.model or rig.vehicle_model
        all_s = profile_sigmas(load_vehicle_profile(spec.vehicle_profile or rig.vehicle_profile).source)
        # the mode flies one set: the 6-DOF's parameters or the kinematic fit's
        out = {k: v for k, v in all_s.items() if k.startswith("kinematic.") == (model == "kinematic")}
    out.update(spec.vehicle)
    return out


def run_one(spec_d: Mapping[str, Any], index: int, run_dir: str | None = None, stepper: Any = None
            ) -> dict[str, Any]:
    """Run ``index`` of the campaign ``spec_d`` (a :meth:`CampaignSpec.as_dict`); its row and its track.

    ``stepper``: how the run's World steps its glider (``World.stepper``: a batch's
    :class:`~hil_bridge.campaign.batch.FleetStepper`); None: the glider steps itself."""
    from hil_bridge.instruments.port import InstrumentPort
    from hil_bridge.loopback.inprocess import inprocess_rig
    from hil_bridge.run.build import build_run
    from hil_bridge.run.loop import RunLoop
    from hil_bridge.run.options import RunOptions
    from hil_bridge.timing import Mode

    w0, c0 = time.perf_counter(), time.thread_time()
    spec = _spec(spec_d)
    rd = draw(spec, index, sigmas_of(spec))
    row: dict[str, Any] = {"index": index, "seed": rd.seed, "start_offset_s": rd.start_offset_s,
                           "start_dn_m": rd.start_dn_m, "start_de_m": rd.start_de_m,
                           "vehicle_draws": json.dumps(rd.vehicle, sort_keys=True),
                           "mission_draws": json.dumps(rd.mission, sort_keys=True), "error": None}
    track: list[tuple[float, float, float]] = []
    try:
        rig, start = rig_variant(spec, rd)
        rdir = Path(run_dir or os.environ.get("TMPDIR", "/tmp")) / f"campaign-run-{index}-{os.getpid()}"
        rdir.mkdir(parents=True, exist_ok=True)
        opts = RunOptions(mode=Mode.LOCKSTEP, seed=rd.seed, start_time=start, run_dir=rdir, progress=False,
                          log=lambda s: None)
        built = build_run(inprocess_rig(rig), opts)
        built.source.world.stepper = stepper
        vp = rig.vehicle_profile
        meter = EnergyMeter(rho=vp.environment.rho_kg_m3, g=vp.environment.g_m_s2, battery_kg=vp.mass.battery_kg,
                            pump_efficiency=spec.pump_efficiency,
                            battery_motor_efficiency=spec.battery_motor_efficiency, hotel_w=spec.hotel_w)
        dvls = [s.name for s in rig.instruments if s.profile.sensor_kind == "dvl"]
        score = CampaignScore(built.source.glider, meter, dvls)
        peers = [p for p in built.peers if not isinstance(p, InstrumentPort)] + [score]
        duration = spec.duration_s if spec.duration_s is not None else rig.duration_s
        s = RunLoop(built.source, peers, built.context, duration_s=duration, announce_wait=False).run()
        m = s.get("mission", {})
        n_wp = int(m.get("waypoints_total", 0))
        reached = {int(w["index"]): float(w["t_s"]) for w in m.get("waypoints", [])}
        dr = s.get("fc", {}).get("dead_reckoning_true_error_at_fix_m", [])
        row.update({
            "mission_time_s": float(s["sim_seconds"]), "done": bool(m.get("done", False)),
            "ended_by": str(s.get("ended_by")), "waypoints_total": n_wp, "waypoints_reached": len(reached),
            "surfacings": int(m.get("surfacings", 0)),
            "energy_pump_wh": meter.pump_j / 3600.0, "energy_battery_motor_wh": meter.battery_motor_j / 3600.0,
            "energy_thruster_wh": meter.thruster_j / 3600.0, "energy_hotel_wh": meter.hotel_j / 3600.0,
            "energy_total_wh": meter.total_j / 3600.0,
            "dist_water_m": score.dist_water_m, "dist_ground_m": score.dist_ground_m,
            "dr_error_at_surfacing_m": json.dumps(dr), "dr_error_max_m": max(dr) if dr else math.nan,
            "area_mapped_dvl_m2": score.area_m2, "seabed_contacts": s.get("seabed_contacts"),
            "error": s.get("error"),
        })
        for i in range(n_wp):
            row[f"wp{i}_t_s"] = reached.get(i, math.nan)
        track = score.track
    except Exception as exc:  # one bad draw is a row with its error, never a lost campaign
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_s"] = time.perf_counter() - w0
    row["cpu_s"] = time.thread_time() - c0  # this thread's CPU: the run's own cost on a shared machine
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return {"row": row, "track": track}


def _spec(d: Mapping[str, Any]) -> CampaignSpec:
    d = dict(d)
    for k in ("tide_phase_deg", "start_time_h"):
        if d.get(k) is not None:
            d[k] = tuple(d[k])
    return CampaignSpec(**d)


__all__ += ["rig_variant", "sigmas_of", "spec_from_dict"]
