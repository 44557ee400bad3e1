"""The campaign spec (TOML) and what it makes of run ``i``: a rig variant and its seeds.

::

    name = "box-under-uncertainty"
    rig = "loopback"              # a shipped rig name or a path; its [mission] is flown in-process
    vehicle_profile = "slocum-g2" # optional: fly this vehicle profile instead of the rig's
    runs = 100
    seed = 15                     # the campaign's seed: run i's seeds come from (seed, i) only
    model = "6dof"                # or "kinematic" (default: the rig's)
    duration = "3h"               # cap of each run (default: the rig's, else 2 days)
    batch = 1                     # runs per task whose gliders step together in one fleet call
                                  # (hil_bridge/campaign/batch.py; changes no result, only the cost)

    [vary]
    current_noise = true          # each run its own Gauss-Markov current and sensor noise (default true)
    tide_phase_deg = [0, 360]     # uniform: the start moves by phase / 360 of an M2 period (12.42 h)
    start_time_h = [0, 48]        # uniform offset of the start time (h)
    start_sigma_m = 50            # normal offset of the start position, north and east (m)
    vehicle_uncertainty = true    # every 'fitted ... +- s (1 sigma)' parameter of the vehicle profile
    [vary.vehicle]                # or by name: normal 1-sigma, absolute
    "hull.cd0" = 0.02
    [vary.mission]                # uniform [lo, hi] (integers stay integers) or a list of choices
    dive_depth_m = [35, 42]
    yos_per_surfacing = {choices = [2, 3, 4]}

    [energy]                      # the energy model (hil_bridge/campaign/energy.py); defaults shown
    pump_efficiency = 0.5
    battery_motor_efficiency = 0.3
    hotel_w = 0.0

Draws for run i come from ``numpy.random.default_rng(SeedSequence([seed, i]))`` in a fixed order,
so a run depends only on the spec and its index.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.errors import ConfigError

__all__ = ["CampaignSpec", "RunDraw", "load_spec", "profile_sigmas"]

M2_PERIOD_H = 12.4206012
"""The principal lunar semidiurnal period (h), Doodson; what a tide phase is a fraction of."""

_SIGMA = re.compile(r"^\s*(\w+)\s*=\s*[-+0-9.eE]+\s*#.*fitted.*\+-\s*([0-9.eE+-]+)\s*\(1 sigma\)")


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring). Times in s, angles in degrees."""

    source: str
    name: str
    rig: str
    runs: int
    seed: int
    model: str | None = None
    vehicle_profile: str | None = None
    duration_s: float | None = None
    current_noise: bool = True
    tide_phase_deg: tuple[float, float] | None = None
    start_time_h: tuple[float, float] | None = None
    start_sigma_m: float = 0.0
    vehicle_uncertainty: bool = False
    vehicle: Mapping[str, float] = field(default_factory=dict)
    mission: Mapping[str, Any] = field(default_factory=dict)
    pump_efficiency: float = 0.5
    battery_motor_efficiency: float = 0.3
    hotel_w: float = 0.0
    text: str = ""
    batch: int = 1

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["vehicle"] = dict(self.vehicle)
        d["mission"] = dict(self.mission)
        return d


@dataclass(frozen=True)
class RunDraw:
    """What run ``index`` draws: its seed and its variations (recorded beside its results)."""

    index: int
    seed: int
    start_offset_s: float
    start_dn_m: float
    start_de_m: float
    vehicle: dict[str, float]
    mission: dict[str, Any]


def _pair(v: Any, where: str) -> tuple[float, float]:
    if (isinstance(v, list) and len(v) == 2 and all(isinstance(x, int | float) for x in v) and v[0] <= v[1]):
        return float(v[0]), float(v[1])
    raise ConfigError(f"{where}: expected [lo, hi] with lo <= hi, got {v!r}")


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec; a one-line ConfigError names the key."""
    p = Path(path)
    try:
        text = p.read_text()
        raw = tomllib.loads(text)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read the campaign spec: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return spec_from_dict(raw, str(p), text)


def spec_from_dict(raw: Mapping[str, Any], source: str = "<spec>", text: str = "") -> CampaignSpec:
    from hil_bridge.durations import parse_duration

    known = {"name", "rig", "vehicle_profile", "runs", "seed", "model", "duration", "vary", "energy", "batch"}
    for k in raw:
        if k not in known:
            raise ConfigError(f"{source}: {k}: unknown key (known: {', '.join(sorted(known))})")
    if not isinstance(raw.get("rig"), str):
        raise ConfigError(f"{source}: rig: expected a rig name or path")
    runs = raw.get("runs")
    if not isinstance(runs, int) or isinstance(runs, bool) or not 1 <= runs <= 1_000_000:
        raise ConfigError(f"{source}: runs: expected an integer 1..1000000, got {runs!r}")
    batch = raw.get("batch", 1)
    if not isinstance(batch, int) or isinstance(batch, bool) or not 1 <= batch <= 1024:
        raise ConfigError(f"{source}: batch: expected an integer 1..1024, got {batch!r}")
    seed = raw.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{source}: seed: expected a non-negative integer, got {seed!r}")
    model = raw.get("model")
    if model not in (None, "6dof", "kinematic"):
        raise ConfigError(f"{source}: model: expected \"6dof\" or \"kinematic\", got {model!r}")
    dur = raw.get("duration")
    duration_s = None if dur is None else parse_duration(dur, f"{source}: duration")
    vary = raw.get("vary", {})
    vknown = {"current_noise", "tide_phase_deg", "start_time_h", "start_sigma_m", "vehicle_uncertainty", "vehicle",
              "mission"}
    for k in vary:
        if k not in vknown:
            raise ConfigError(f"{source}: vary.{k}: unknown key (known: {', '.join(sorted(vknown))})")
    vehicle: dict[str, float] = {}
    for k, v in vary.get("vehicle", {}).items():
        if "." not in k or not isinstance(v, int | float) or v < 0:
            raise ConfigError(f"{source}: vary.vehicle.{k}: expected \"section.key\" = a 1-sigma >= 0")
        vehicle[k] = float(v)
    mission: dict[str, Any] = {}
    from hil_bridge.mission import Mission

    mfields = {f.name for f in dataclasses.fields(Mission)}
    for k, v in vary.get("mission", {}).items():
        if k not in mfields or k == "waypoints":
            raise ConfigError(f"{source}: vary.mission.{k}: not a numeric mission field")
        if isinstance(v, dict) and set(v) == {"choices"} and isinstance(v["choices"], list) and v["choices"]:
            mission[k] = {"choices": list(v["choices"])}
        else:
            mission[k] = list(_pair(v, f"{source}: vary.mission.{k}"))
    energy = raw.get("energy", {})
    for k in energy:
        if k not in ("pump_efficiency", "battery_motor_efficiency", "hotel_w"):
            raise ConfigError(f"{source}: energy.{k}: unknown key")
    eff = {k: float(energy.get(k, d)) for k, d in (("pump_efficiency", 0.5), ("battery_motor_efficiency", 0.3))}
    for k, v in eff.items():
        if not 0 < v <= 1:
            raise ConfigError(f"{source}: energy.{k}: expected an efficiency in (0, 1], got {v}")
    hotel = float(energy.get("hotel_w", 0.0))
    sigma_m = float(vary.get("start_sigma_m", 0.0))
    if not (sigma_m >= 0 and math.isfinite(sigma_m)):
        raise ConfigError(f"{source}: vary.start_sigma_m: expected metres >= 0")
    return CampaignSpec(
        source=source, name=str(raw.get("name", Path(source).stem)), rig=raw["rig"], runs=runs, seed=seed,
        model=model, vehicle_profile=_opt_str(raw, "vehicle_profile", source),
        duration_s=duration_s, current_noise=bool(vary.get("current_noise", True)),
        tide_phase_deg=(_pair(vary["tide_phase_deg"], f"{source}: vary.tide_phase_deg")
                        if "tide_phase_deg" in vary else None),
        start_time_h=_pair(vary["start_time_h"], f"{source}: vary.start_time_h") if "start_time_h" in vary else None,
        start_sigma_m=sigma_m, vehicle_uncertainty=bool(vary.get("vehicle_uncertainty", False)),
        vehicle=vehicle, mission=mission, pump_efficiency=eff["pump_efficiency"],
        battery_motor_efficiency=eff["battery_motor_efficiency"], hotel_w=hotel, text=text, batch=batch,
    )


def _opt_str(raw: Mapping[str, Any], key: str, source: str) -> str | None:
    v = raw.get(key)
    if v is not None and not isinstance(v, str):
        raise ConfigError(f"{source}: {key}: expected a name or a path, got {v!r}")
    return v


def profile_sigmas(profile_source: str) -> dict[str, float]:
    """The 1-sigma of every ``fitted`` parameter in a vehicle profile's comments (``section.key`` -> sigma)."""
    out: dict[str, float] = {}
    section = ""
    try:
        lines = Path(profile_source).read_text().splitlines()
    except OSError:
        return out
    for line in lines:
        s = line.strip()
        if s.startswith("[") and s.endswith("]"):
            section = s[1:-1].strip()
            continue
        m = _SIGMA.match(line)
        if m and section and "BOUNDED" not in line:
            out[f"{section}.{m.group(1)}"] = float(m.group(2))
    return out


def draw(spec: CampaignSpec, index: int, sigmas: Mapping[str, float]) -> RunDraw:
    """Run ``index``'s draws, from (spec.seed, index) only, in a fixed order."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index]))
    seed = int(rng.integers(0, 2**31 - 1)) if spec.current_noise else spec.seed
    off = 0.0
    if spec.start_time_h is not None:
        off += float(rng.uniform(*spec.start_time_h)) * 3600.0
    if spec.tide_phase_deg is not None:
        off += float(rng.uniform(*spec.tide_phase_deg)) / 360.0 * M2_PERIOD_H * 3600.0
    dn = float(rng.normal(0.0, spec.start_sigma_m)) if spec.start_sigma_m > 0 else 0.0
    de = float(rng.normal(0.0, spec.start_sigma_m)) if spec.start_sigma_m > 0 else 0.0
    vehicle = {k: float(rng.normal(0.0, s)) for k, s in sorted(sigmas.items())}
    mission: dict[str, Any] = {}
    for k, v in sorted(spec.mission.items()):
        if isinstance(v, dict):
            mission[k] = v["choices"][int(rng.integers(0, len(v["choices"])))]
        else:
            lo, hi = v
            mission[k] = int(rng.integers(int(lo), int(hi) + 1)) if float(lo).is_integer() and float(hi).is_integer() \
                and k in _INT_FIELDS else float(rng.uniform(lo, hi))
    return RunDraw(index, seed, off, dn, de, vehicle, mission)


_INT_FIELDS = {"yos_per_surfacing", "gps_fixes_per_surfacing"}


def start_offset(draw_: RunDraw) -> timedelta:
    return timedelta(seconds=draw_.start_offset_s)
