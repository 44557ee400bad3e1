"""What the autopilot links (PX4 over MAVLink HIL, ArduPilot's JSON physics) share: one small base class.

:class:`AutopilotLink` is a :class:`~hil_bridge.run.peer.FlightComputer` that keeps the latest
samples the autopilot's sensors are made from, the cycle interpolator (:mod:`hil_bridge.links.frames`),
the setpoints with the profile's watchdog (``timeout_s`` of simulation time without a valid command,
then ``hold`` or ``surface``), and the per-link counters of the summary. Subclasses implement the wire.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from hil_bridge.errors import ConfigError
from hil_bridge.links.frames import CycleInterpolator
from hil_bridge.links.profile import Failsafe, FlightComputerProfile
from hil_bridge.run.peer import ALL_SAMPLES, CycleState, Delivered, FlightComputer
from sim_core.samples import AltimeterSample, DvlSample, GpsSample, HeadingSample, ImuSample, PressureSample
from sim_core.vehicles.base import ActuatorSetpoints

__all__ = ["AutopilotLink", "Settings"]

WATER_DENSITY_KG_M3 = 1025.0
ATMOSPHERE_HPA = 1013.25
_HPA_PER_M = WATER_DENSITY_KG_M3 * 9.80665 / 100.0


class Settings:
    """Strict reader of a link's settings table (one-line errors naming the profile and the key)."""

    def __init__(self, profile: FlightComputerProfile, table: str) -> None:
        self.src = profile.source
        self.table = table
        self.raw = dict(profile.settings)
        self.used: set[str] = set()

    def _fail(self, key: str, expected: str, got: object) -> ConfigError:
        return ConfigError(f"{self.src}: {self.table}.{key}: expected {expected}, got {got!r}")

    def number(self, key: str, default: float, *, lo: float, hi: float) -> float:
        self.used.add(key)
        v = self.raw.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
            raise self._fail(key, f"a number in [{lo:g}, {hi:g}]", v)
        return float(v)

    def integer(self, key: str, default: int, *, lo: int, hi: int) -> int:
        self.used.add(key)
        v = self.raw.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise self._fail(key, f"an integer in [{lo}, {hi}]", v)
        return v

    def flag(self, key: str, default: bool) -> bool:
        self.used.add(key)
        v = self.raw.get(key, default)
        if not isinstance(v, bool):
            raise self._fail(key, "true or false", v)
        return v

    def text(self, key: str, default: str) -> str:
        self.used.add(key)
        v = self.raw.get(key, default)
        if not isinstance(v, str) or not v:
            raise self._fail(key, "a non-empty string", v)
        return v

    def fail(self, key: str, expected: str, got: object) -> ConfigError:
        return self._fail(key, expected, got)

    def done(self, extra: frozenset[str] = frozenset()) -> None:
        unknown = set(self.raw) - self.used - extra
        if unknown:
            k = sorted(unknown)[0]
            raise ConfigError(f"{self.src}: {self.table}.{k}: expected one of {sorted(self.used | extra)}, "
                              f"got 'unknown key'")


class AutopilotLink(FlightComputer):
    """Samples, state interpolation, setpoints and watchdog for an autopilot's simulator link."""

    kind: ClassVar[str] = "flight_computer"
    vehicle = "glider"

    def __init__(self, name: str, profile: FlightComputerProfile, port: str,
                 initial: ActuatorSetpoints | None = None) -> None:
        super().__init__(name)
        self.profile = profile
        self.port_url = port
        self.address = port
        self.subscriptions = ALL_SAMPLES  # filtered to the glider's in on_samples
        self.interp = CycleInterpolator()
        self.counts: Counter[str] = Counter()
        # before the autopilot's first command: what the run builder says (pump full buoyant, at the surface)
        self._setpoints = initial if initial is not None else ActuatorSetpoints()
        self._commanded = self._setpoints
        self.watchdog_events: list[dict[str, Any]] = []
        self._last_cmd_ns: int | None = None
        self._failsafe_active = False
        self._acked_ns: int | None = None
        self.gps: GpsSample | None = None
        self.gps_new: list[GpsSample] = []
        self.pressure: PressureSample | None = None
        self.altimeter: AltimeterSample | None = None
        self.alt_new: list[AltimeterSample] = []
        self.dvl_new: list[DvlSample] = []
        self.declination_deg: float | None = None
        self.temperature_c = 10.0
        self.events: list[str] = []

    # --------------------------------------------------------------------- FlightComputer
    @property
    def setpoints(self) -> ActuatorSetpoints:
        return self._setpoints

    @property
    def acked_ns(self) -> int | None:
        return self._acked_ns

    def command(self, t_ns: int, sp: ActuatorSetpoints) -> None:
        """A valid command from the autopilot at simulation time ``t_ns``."""
        self._commanded = sp
        self._last_cmd_ns = t_ns
        if self._failsafe_active:
            self._failsafe_active = False
            self.events.append(f"t={t_ns / 1e9:.3f}s: commands resumed, failsafe cleared")
        self._setpoints = sp

    def heard(self, t_ns: int) -> None:
        """A valid answer that commands nothing (the autopilot is disarmed): the link is alive, so the
        watchdog is fed, but the setpoints (and an active failsafe's) stay as they are."""
        self._last_cmd_ns = t_ns

    def check_watchdog(self, t_ns: int) -> str | None:
        if self._failsafe_active:
            return None
        since = self._last_cmd_ns if self._last_cmd_ns is not None else self.context.t0_ns
        if t_ns - since < self.profile.watchdog_timeout_ns:
            return None
        self._failsafe_active = True
        self.counts["watchdog_events"] += 1
        if self.profile.failsafe is Failsafe.SURFACE:
            pump = self.profile.field_map("pump_cc").max
            self._setpoints = replace(self._commanded, pump_cc=pump, thruster=0.0)
        sentence = (f"t={t_ns / 1e9:.3f}s: no valid command for {self.profile.watchdog_timeout_s:g} s: "
                    f"failsafe {self.profile.failsafe.value}")
        self.events.append(sentence)
        sp = self._setpoints
        self.watchdog_events.append({"t_s": t_ns / 1e9, "t_ns": t_ns, "silent_ns": t_ns - since,
                                     "failsafe": self.profile.failsafe.value, "link": self.name,
                                     "setpoints": dataclasses.asdict(sp)})
        return sentence

    # --------------------------------------------------------------------- samples
    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        for d in items:
            if d.vehicle != self.vehicle:
                continue
            s = d.sample
            if isinstance(s, GpsSample):
                self.gps = s
                self.gps_new.append(s)
            elif isinstance(s, PressureSample):
                self.pressure = s
                if math.isfinite(s.temperature_c):
                    self.temperature_c = s.temperature_c
            elif isinstance(s, AltimeterSample):
                self.altimeter = s
                self.alt_new.append(s)
            elif isinstance(s, DvlSample):
                self.dvl_new.append(s)
            elif isinstance(s, HeadingSample):
                self.declination_deg = s.variation_deg
            elif isinstance(s, ImuSample) and self.declination_deg is None:
                self.declination_deg = s.heading_true_deg - s.heading_mag_deg

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        self.interp.push(state)
        self.cycle_ready(t_ns)

    def cycle_ready(self, t_ns: int) -> None:
        """The cycle ending at ``t_ns`` is simulated: its frames may be played."""

    def abs_pressure_hpa_many(self, depth_m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The water pressure the autopilot's barometer reads at each of many true depths (hPa):
        hydrostatic (rho 1025 kg/m^3), offset to the pressure sensor's latest sample when the rig has
        one. The sample's offset is carried, not its age: an autopilot's baro reads every 20 ms, the
        rig's pressure instrument at its own slower rate, and a value held between samples is a step
        signal that PX4's sensor checks reject as STALE."""
        hydro: npt.NDArray[np.float64] = ATMOSPHERE_HPA + _HPA_PER_M * np.fmax(0.0, depth_m)
        p = self.pressure
        if p is not None and math.isfinite(p.pressure_dbar) and math.isfinite(p.depth_m):
            hydro = hydro + (p.absolute_dbar * 100.0 - (ATMOSPHERE_HPA + _HPA_PER_M * max(0.0, p.depth_m)))
        return hydro

    def base_summary(self) -> dict[str, Any]:
        return {"counts": dict(sorted(self.counts.items())), "events": self.events[-20:],
                "setpoints": dataclasses.asdict(self._setpoints)}

    def run_summary(self, link: dict[str, Any]) -> dict[str, Any]:
        """The run summary's part: ``links.<name>`` (this link's counters) and, as the line link
        reports them, ``actuator_commands`` and ``watchdog_events``."""
        c = self.counts
        accepted = c["commands"]
        return {"links": {self.name: {**link, **self.base_summary()}},
                "actuator_commands": {"received": accepted + c["commands_rejected"], "accepted": accepted,
                                      "rejected": c["commands_rejected"], "clamped": c["commands_clamped"]},
                "watchdog_events": list(self.watchdog_events)}

    @staticmethod
    def wall_ns() -> int:
        return time.monotonic_ns()
