"""The Slocum variable store: ``m_`` measured, ``c_`` commanded, ``u_`` user settings, ``x_`` derived,
``f_`` factory, ``s_`` simulated, ``sci_`` science variables, by name, all floats (Slocum keeps every
sensor as a number: bools are 0/1, enums integers).

A b_arg value of ``1000000 + k`` (k = 0..23) is not a value but a reference to
``u_mission_param_<'a'+k>`` (MIT's backseat convention, ``shared/specs/slocum.md`` s. 1, "Mission-level
handshake"): :meth:`Variables.deref` resolves it when the behaviour reads the argument, each cycle, so a
backseat or a pilot that changes the parameter changes the behaviour.
"""

from __future__ import annotations

import re
import string
from collections.abc import Iterator, Mapping

from hil_bridge.errors import ConfigError

__all__ = ["DEFAULTS", "INDIRECT_BASE", "PREFIXES", "Variables", "parse_set"]

PREFIXES = ("m_", "c_", "u_", "x_", "f_", "s_", "sci_")
INDIRECT_BASE = 1_000_000
MISSION_PARAMS = tuple(f"u_mission_param_{c}" for c in string.ascii_lowercase[:24])
_NAME = re.compile(r"[a-z][a-z0-9_]*")

DEFAULTS: Mapping[str, float] = {
    # masterdata values this interpreter reads (Teledyne masterdata.mi, as quoted in the MIT repo)
    "u_cycle_time": 4.0,
    "u_reqd_depth_at_surface": 1.0,
    "u_use_current_correction": 0.0,
    "u_mission_mode": 0.0,
    "u_mission_mode_clear": 0.0,
    "u_hover_rate": 0.05,      # m/s: slower than this counts as hovering (d/c_stop_when_hover_for)
    "u_stall_speed": 0.05,     # m/s: the same test for stalled_for (no speed-through-water sensor here)
    # the pitch servo (masterdata.mi of 2019 in the MIT repo, c50e32c): delta battpos (in) per cycle =
    # -u_pitch_ap_gain * m_pitch_error + u_pitch_ap_dgain * m_pitch_derror, outside the deadband
    "u_pitch_ap_gain": -3.0,          # 1/rad
    "u_pitch_ap_dgain": 1.0,          # s/rad
    "u_pitch_ap_deadband": 0.0524,    # rad: 3 deg
    "u_pitch_max_delta_battpos": 0.2,  # in per autopilot run
    "u_use_pitch_servo_memory": 1.0,  # start each dive/climb at c_dive_battpos / c_climb_battpos
    "u_battpos_avg_num_min": 5.0,     # samples within the deadband before the memory is written
    "u_min_pitch_ap_period": 2.0,     # s: the servo runs no more often than this
    "f_battpos_nominal_vel": 0.1,     # in/s: the battery motor (masterdata 0.16; the vehicle profiles' 2.54 mm/s)
    "c_dive_battpos": 0.0,
    "c_climb_battpos": 0.0,
    "u_heading_ap_gain": 0.4,    # fin rad per rad of heading error
    "u_heading_ap_igain": 0.0,
    "u_heading_ap_dgain": 1.0,   # fin rad per rad/s
    "u_max_fin": 0.45,
    "f_battpos_safety_max": 1.4,   # in
    "f_battpos_safety_min": -1.4,
    "f_ballast_pumped_safety_max": 233.0,  # cc: the shallow 100 m pump
    "m_battery": 15.0,
    "m_coulomb_amphr_remaining": 100.0,
    "x_in_gliderdos": 1.0,
    **{k: 0.0 for k in MISSION_PARAMS},
}


class Variables:
    """Name -> value, with the masterdata defaults; unknown names read as ``default`` (or NaN)."""

    def __init__(self, initial: Mapping[str, float] | None = None) -> None:
        self._v: dict[str, float] = dict(DEFAULTS)
        if initial:
            for k, v in initial.items():
                self.set(k, v)

    def set(self, name: str, value: float) -> None:
        if name in self._v:  # the cycle's own writes: known names, no checks (a few per behaviour)
            self._v[name] = float(value)
            return
        name = name.lower()  # GliderDOS names are case-insensitive (ini0.mi writes F_MAX_WORKING_DEPTH)
        if not name.startswith(PREFIXES) or not _NAME.fullmatch(name):
            raise ConfigError(f"{name!r} is not a Slocum variable name (m_, c_, u_, x_, f_, s_ or sci_ ...)")
        self._v[name] = float(value)

    def get(self, name: str, default: float = float("nan")) -> float:
        v = self._v.get(name)
        if v is None:
            return self._v.get(name.lower(), default)
        return v

    def __contains__(self, name: object) -> bool:
        return name in self._v

    def __iter__(self) -> Iterator[str]:
        return iter(self._v)

    def items(self) -> Iterator[tuple[str, float]]:
        return iter(self._v.items())

    def deref(self, value: float) -> float:
        """A b_arg value, with ``1000000 + k`` resolved to ``u_mission_param_<'a'+k>``."""
        k = value - INDIRECT_BASE
        if 0 <= k < len(MISSION_PARAMS) and k == int(k):
            return self._v[MISSION_PARAMS[int(k)]]
        return value


def parse_set(text: str) -> tuple[str, float]:
    """``u_var=value`` (the ``--set`` option, the console's ``put``): a one-line error otherwise."""
    name, sep, value = text.partition("=")
    name = name.strip().lower()
    if not sep or not name:
        raise ConfigError(f"--set {text!r}: expected NAME=VALUE, e.g. u_mission_param_c=20")
    if not name.startswith(PREFIXES) or not _NAME.fullmatch(name):
        raise ConfigError(f"--set {text!r}: {name!r} is not a Slocum variable (m_, c_, u_, x_ ...)")
    try:
        return name, float(value)
    except ValueError:
        raise ConfigError(f"--set {text!r}: {value.strip()!r} is not a number") from None
