"""Vehicle profiles: one TOML file per glider, validated into a typed, frozen :class:`VehicleProfile`.

Both the 6-DOF and the kinematic model are built from the same profile, so the two modes describe
the same vehicle. Profiles live in ``device_profiles/vehicles/<name>.toml``; :func:`load_vehicle_profile`
takes a name (resolved there, through the installed ``device_profiles`` package, without importing
:mod:`hil_bridge`) or a path.

A bad file raises :class:`~sim_core.errors.ProfileError` with one line naming the file, the field
(``section.key``) and what was expected. Unknown sections and keys are errors too (a misspelt key
must not silently fall back to a default).

Units are in the key names (``_m``, ``_kg``, ``_cc``, ``_rad``, ``_w``). Damping coefficients are
Fossen's (negative, N s/m or N m s/rad); added-mass entries are positive kg or kg m^2 magnitudes.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

from sim_core.errors import ProfileError, known_key_hint

__all__ = [
    "Actuators",
    "AddedMass",
    "Damping",
    "Environment",
    "Geometry",
    "Hull",
    "Kinematic",
    "Mass",
    "Rudder",
    "Thruster",
    "VehicleInfo",
    "VehicleProfile",
    "Wings",
    "load_vehicle_profile",
    "profile_from_dict",
    "profile_path",
    "profile_to_dict",
    "vehicle_profile_names",
]


def _c(check: str, default: Any = MISSING) -> Any:
    """A field with a validation rule: "pos" (> 0), "nonneg" (>= 0), "nonpos" (<= 0), "any", or "a|b" choices."""
    if default is MISSING:
        return field(metadata={"check": check})
    return field(default=default, metadata={"check": check})


@dataclass(frozen=True)
class VehicleInfo:
    name: str = _c("any")
    description: str = _c("any", "")


@dataclass(frozen=True)
class Environment:
    """Gravity (m/s^2) and the nominal water density (kg/m^3) the vehicle was trimmed in."""

    g_m_s2: float = _c("pos", 9.81)
    rho_kg_m3: float = _c("pos", 1025.0)


@dataclass(frozen=True)
class Mass:
    """Hull, sliding battery and ballast water held at zero pumped volume (m_w0)."""

    hull_kg: float = _c("pos")
    battery_kg: float = _c("pos")
    ballast_water_kg: float = _c("nonneg")


@dataclass(frozen=True)
class Geometry:
    """Positions along body x from the CB (m), hull shape, trim.

    ``hull_volume_m3`` = 0 means "neutral at zero pumped volume": V = (m_h + m_s + m_w0) / rho.
    ``inertia_model``: "paper" (Ixx = 8/15 m b^2, Iyy = Izz = 4/15 m (a^2 + b^2), Choi et al. 2022) or
    "solid" (solid prolate spheroid, 2/5 and 1/5).
    ``battery_zero_m``: where the flight computer's battery zero sits forward of the trim position (a
    Slocum's zero is not its trim point); the 6-DOF battery is at battery_x0_m + battery + battery_zero_m.
    ``y_cg_m``: lateral CG offset (starboard +): a glider that flies with a list.
    ``thermal_expansion_per_k``: volumetric expansion of the hull with the water temperature over
    ``reference_temperature_c`` (only with a water column set, see ``GliderBase.set_water``).
    """

    half_length_m: float = _c("pos")
    radius_m: float = _c("pos")
    battery_x0_m: float = _c("any")
    ballast_x0_m: float = _c("any")
    ballast_radius_m: float = _c("pos")
    z_cg_m: float = _c("nonneg")
    hull_volume_m3: float = _c("nonneg", 0.0)
    compressibility_per_pa: float = _c("nonneg", 0.0)
    ballast_centroid_factor: float = _c("nonneg", 0.5)
    x_cb_m: float = _c("any", 0.0)
    y_cb_m: float = _c("any", 0.0)
    z_cb_m: float = _c("any", 0.0)
    trim_offset_m: float = _c("any", 0.0)
    inertia_model: str = _c("paper|solid", "paper")
    antenna_height_m: float = _c("nonneg", 0.5)
    battery_zero_m: float = _c("any", 0.0)
    y_cg_m: float = _c("any", 0.0)
    thermal_expansion_per_k: float = _c("any", 0.0)
    reference_temperature_c: float = _c("any", 10.0)


@dataclass(frozen=True)
class AddedMass:
    """``model = "lamb"``: Lamb's prolate spheroid from a, b and the displaced mass; "given": the kg below."""

    model: str = _c("lamb|given", "lamb")
    X_udot_kg: float = _c("nonneg", 0.0)
    Y_vdot_kg: float = _c("nonneg", 0.0)
    Z_wdot_kg: float = _c("nonneg", 0.0)
    K_pdot_kg_m2: float = _c("nonneg", 0.0)
    M_qdot_kg_m2: float = _c("nonneg", 0.0)
    N_rdot_kg_m2: float = _c("nonneg", 0.0)


@dataclass(frozen=True)
class Damping:
    """Linear damping, Fossen's sign: negative, so tau_D = diag(...) nu_r opposes motion."""

    X_u: float = _c("nonpos")
    Y_v: float = _c("nonpos")
    Z_w: float = _c("nonpos")
    K_p: float = _c("nonpos")
    M_q: float = _c("nonpos")
    N_r: float = _c("nonpos")


@dataclass(frozen=True)
class Hull:
    """Hull lift, drag and moment on the frontal area pi b^2 (Graver 2005 form, alpha in rad)."""

    cd0: float = _c("nonneg")
    cd2: float = _c("nonneg")
    cl1: float = _c("any")
    cl2: float = _c("any")
    cm1: float = _c("any")
    moment_ref_length_m: float = _c("pos")


@dataclass(frozen=True)
class Wings:
    """A wing pair at x_m; lift slope from aspect ratio and sweep (Merckelbach et al. 2019, after Whitcomb)."""

    enabled: bool = _c("any", True)
    area_m2: float = _c("pos", 0.1)
    aspect_ratio: float = _c("pos", 7.0)
    sweep_deg: float = _c("any", 43.0)
    oswald: float = _c("pos", 0.8)
    cd0: float = _c("nonneg", 0.0)
    x_m: float = _c("any", 0.0)


@dataclass(frozen=True)
class Rudder:
    """Tail fin/rudder at (x_m, z_m); side force slope per rad."""

    enabled: bool = _c("any", True)
    area_m2: float = _c("pos", 0.01)
    lift_slope: float = _c("pos", 3.0)
    cd0: float = _c("nonneg", 0.01)
    x_m: float = _c("any", -0.8)
    z_m: float = _c("any", -0.1)


@dataclass(frozen=True)
class Thruster:
    """Electrical power P = a x^2 + b x + c (W) for a command magnitude x in (0, 1]; actuator-disk thrust."""

    power_a_w: float = _c("any", 12.0)
    power_b_w: float = _c("any", 3.0)
    power_c_w: float = _c("any", 0.0)
    efficiency: float = _c("pos", 0.4)
    disk_diameter_m: float = _c("pos", 0.1)


@dataclass(frozen=True)
class Actuators:
    """Ranges and rates (spec table, Slocum class)."""

    pump_min_cc: float = _c("any")
    pump_max_cc: float = _c("any")
    pump_rate_cc_s: float = _c("pos")
    battery_min_m: float = _c("any")
    battery_max_m: float = _c("any")
    battery_rate_m_s: float = _c("pos")
    rudder_max_rad: float = _c("pos", 0.45)
    rudder_rate_rad_s: float = _c("pos", 0.02)


@dataclass(frozen=True)
class Kinematic:
    """Steady-glide (flight-model) coefficients, Merckelbach et al. (2019) form on reference area S.

    theta = pitch_per_battery_rad_m * battery + pitch_per_pump_rad_cc * pump + pitch_offset_rad,
    reached through a first-order lag of ``pitch_time_constant_s`` (0: at once, the steady map);
    L = q S lift_slope alpha, D = q S (cd0 + cd1 alpha^2); heading rate = turn_per_rad_m * U * rudder.
    Fitted to the 6-DOF steady glides by :func:`sim_core.vehicles.steady.fit_kinematic` (the lag is
    not: steady glides cannot tell it), or to a record by ``hil-bridge calibrate``.
    """

    pitch_per_battery_rad_m: float = _c("any")
    area_m2: float = _c("pos")
    lift_slope: float = _c("pos")
    cd0: float = _c("pos")
    cd1: float = _c("nonneg")
    pitch_per_pump_rad_cc: float = _c("any", 0.0)
    pitch_offset_rad: float = _c("any", 0.0)
    turn_per_rad_m: float = _c("any", 0.0)
    pitch_time_constant_s: float = _c("nonneg", 0.0)
    """Time constant (s) of the pitch's first-order approach to the map: a real glider's pitch trails
    its battery and pump by its rotational dynamics (about 10 s on the amadeus record)."""


@dataclass(frozen=True)
class VehicleProfile:
    """A whole vehicle profile; ``source`` is the file it came from (for messages)."""

    vehicle: VehicleInfo
    environment: Environment
    mass: Mass
    geometry: Geometry
    added_mass: AddedMass
    damping: Damping
    hull: Hull
    wings: Wings
    rudder: Rudder
    thruster: Thruster
    actuators: Actuators
    kinematic: Kinematic
    source: str = "<memory>"

    @property
    def name(self) -> str:
        return self.vehicle.name

    def with_params(self, changes: dict[str, Any], *, source: str | None = None) -> VehicleProfile:
        """A copy with ``changes`` (``{"section.key": value}``) applied and the whole profile validated
        again (:class:`ProfileError` naming the field for a bad value). The ``[kinematic]`` section is
        NOT refitted here: :func:`sim_core.vehicles.steady.with_params` does that after a 6-DOF change."""
        data = profile_to_dict(self)
        for key, value in changes.items():
            sec, _, name = key.partition(".")
            if not name or sec not in _SECTIONS:
                raise ProfileError(self.source, key, "a 'section.key' name", "an unknown parameter")
            data.setdefault(sec, {})[name] = value
        return profile_from_dict(data, source if source is not None else self.source)

    @property
    def displaced_volume_m3(self) -> float:
        """Hull volume at the surface: given, or the one that makes the glider neutral at zero pump."""
        if self.geometry.hull_volume_m3 > 0.0:
            return self.geometry.hull_volume_m3
        m = self.mass
        return (m.hull_kg + m.battery_kg + m.ballast_water_kg) / self.environment.rho_kg_m3


_SECTIONS: dict[str, type] = {
    "vehicle": VehicleInfo,
    "environment": Environment,
    "mass": Mass,
    "geometry": Geometry,
    "added_mass": AddedMass,
    "damping": Damping,
    "hull": Hull,
    "wings": Wings,
    "rudder": Rudder,
    "thruster": Thruster,
    "actuators": Actuators,
    "kinematic": Kinematic,
}
_OPTIONAL_SECTIONS = {"environment", "added_mass", "wings", "rudder", "thruster"}


def _check_value(src: str, name: str, f: Any, value: Any) -> Any:
    check: str = f.metadata["check"]
    if f.type in ("str", str):
        if not isinstance(value, str):
            raise ProfileError(src, name, "a string", value)
        if "|" in check and value not in check.split("|"):
            raise ProfileError(src, name, "one of " + ", ".join(repr(c) for c in check.split("|")), value)
        return value
    if f.type in ("bool", bool):
        if not isinstance(value, bool):
            raise ProfileError(src, name, "true or false", value)
        return value
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProfileError(src, name, "a finite number", value)
    v = float(value)
    if check == "pos" and not v > 0.0:
        raise ProfileError(src, name, "a number > 0", value)
    if check == "nonneg" and v < 0.0:
        raise ProfileError(src, name, "a number >= 0", value)
    if check == "nonpos" and v > 0.0:
        raise ProfileError(src, name, "a number <= 0 (Fossen's sign: damping opposes motion)", value)
    return v


def _section(src: str, key: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ProfileError(src, key, "a table [" + key + "]", table)
    known = {f.name: f for f in fields(cls)}
    for k in table:
        if k not in known:
            raise ProfileError(src, f"{key}.{k}", known_key_hint(k, known), "an unknown key")
    kwargs: dict[str, Any] = {}
    for name, f in known.items():
        full = f"{key}.{name}"
        if name in table:
            kwargs[name] = _check_value(src, full, f, table[name])
        elif f.default is MISSING:
            raise ProfileError(src, full, "a value (required)", None)
    return cls(**kwargs)


def profile_to_dict(profile: VehicleProfile) -> dict[str, dict[str, Any]]:
    """The profile as the nested dict of its TOML document (every key, defaults included)."""
    return {
        key: {f.name: getattr(getattr(profile, key), f.name) for f in fields(cls)} for key, cls in _SECTIONS.items()
    }


def profile_from_dict(data: dict[str, Any], source: str = "<memory>") -> VehicleProfile:
    """Validate a parsed TOML document into a :class:`VehicleProfile`."""
    for k in data:
        if k not in _SECTIONS:
            raise ProfileError(source, k, "a section among " + ", ".join(_SECTIONS), "an unknown section")
    parts: dict[str, Any] = {}
    for key, cls in _SECTIONS.items():
        if key not in data and key not in _OPTIONAL_SECTIONS:
            raise ProfileError(source, key, f"a [{key}] section (required)", None)
        parts[key] = _section(source, key, cls, data.get(key, {}))
    a: Actuators = parts["actuators"]
    if not a.pump_min_cc <= 0.0 <= a.pump_max_cc:
        raise ProfileError(source, "actuators.pump_min_cc", "pump_min_cc <= 0 <= pump_max_cc", a.pump_min_cc)
    if not a.battery_min_m <= 0.0 <= a.battery_max_m:
        raise ProfileError(source, "actuators.battery_min_m", "battery_min_m <= 0 <= battery_max_m", a.battery_min_m)
    g: Geometry = parts["geometry"]
    if g.radius_m >= g.half_length_m:
        raise ProfileError(
            source, "geometry.radius_m", "a radius smaller than half_length_m (a prolate hull)", g.radius_m
        )
    return VehicleProfile(**parts, source=source)


def profile_path(name_or_path: str | Path) -> Path:
    """A profile name (``slocum-hybrid``) resolved in ``device_profiles/vehicles/``, or a path as given."""
    p = Path(name_or_path)
    if p.suffix or "/" in str(name_or_path) or p.exists():
        return p
    import device_profiles  # the data package installed beside sim_core; data only, no hil_bridge

    return Path(device_profiles.__file__).resolve().parent / "vehicles" / f"{name_or_path}.toml"


def vehicle_profile_names() -> list[str]:
    """Names of the vehicle profiles shipped in ``device_profiles/vehicles/``."""
    folder = profile_path("x").parent
    return sorted(p.stem for p in folder.glob("*.toml"))


def load_vehicle_profile(name_or_path: str | Path | VehicleProfile) -> VehicleProfile:
    """Load and validate a vehicle profile by name or path (a profile passes through unchanged)."""
    if isinstance(name_or_path, VehicleProfile):
        return name_or_path
    path = profile_path(name_or_path)
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        names = ", ".join(vehicle_profile_names())
        raise ProfileError(src, "file", f"an existing profile file or one of the names {names}", None) from None
    except OSError as exc:
        raise ProfileError(src, "file", "a readable file", str(exc)) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(src, "toml", "valid TOML", str(exc)) from exc
    return profile_from_dict(data, src)
