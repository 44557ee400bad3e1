"""Flight-computer profiles (shipped ones load; broken ones give one line), the actuator input's
clamping and rejection counts, and the watchdog firing the failsafe in simulation time."""

from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import astuple
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.links.actuators import ActuatorInput
from hil_bridge.links.line_protocol import AckStatus, ActuatorCommand
from hil_bridge.links.profile import (
    Failsafe,
    FlightComputerProfile,
    LinkKind,
    load_flight_computer,
    parse_flight_computer,
)
from hil_bridge.paths import PROFILES_DIR
from sim_core.vehicles.base import ActuatorSetpoints

S = 1_000_000_000


def line_profile(**over: Any) -> FlightComputerProfile:
    raw = tomllib.loads((PROFILES_DIR / "flight_computers" / "generic-line.toml").read_text())
    for key, value in over.items():
        section, _, name = key.rpartition("__")
        target = raw
        for part in section.split("__") if section else []:
            target = target[part]
        target[name] = value
    return parse_flight_computer(raw, "test.toml", PROFILES_DIR / "flight_computers")


def test_shipped_profiles_load() -> None:
    line = load_flight_computer("generic-line")
    assert line.link is LinkKind.LINE and line.failsafe is Failsafe.SURFACE
    assert line.field_map("rudder_rad").to_setpoint(10.0) == pytest.approx(math.radians(10.0))
    can = load_flight_computer("generic-can")
    assert can.link is LinkKind.CAN and can.can is not None and can.can.dbc.is_file()
    assert line.control_period_ns == S and line.watchdog_timeout_ns == 30 * S


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (lambda r: r.pop("name"), "test.toml: name: expected a non-empty string"),
        (lambda r: r.__setitem__("link", "carrier-pigeon"), "test.toml: link: expected 'line' or 'can'"),
        (lambda r: r.__setitem__("colour", 1), "test.toml: colour: expected no such field"),
        (lambda r: r["watchdog"].__setitem__("timeout_s", -1), "watchdog.timeout_s: expected a positive number"),
        (lambda r: r["watchdog"].__setitem__("failsafe", "panic"), "watchdog.failsafe: expected 'hold' or 'surface'"),
        (lambda r: r["mapping"].pop("thruster"), "mapping.thruster: expected a table"),
        (lambda r: r["mapping"]["pump_cc"].__setitem__("field", "pump"), "mapping.pump_cc.field: expected one of"),
        (lambda r: r["mapping"]["pump_cc"].__setitem__("scale", 0), "mapping.pump_cc.scale: expected a non-zero"),
        (lambda r: r["mapping"]["pump_cc"].__setitem__("min", float("nan")), "mapping.pump_cc.min: expected a finite"),
        (lambda r: r["mapping"]["pump_cc"].__setitem__("max", -400.0), "mapping.pump_cc.max: expected more than min"),
        (lambda r: r.__setitem__("lockstep", "yes"), "lockstep: expected true or false"),
        (lambda r: r.__setitem__("link", "can"), "can: expected a table"),
    ],
)
def test_profile_errors_are_one_line(edit: Any, fragment: str) -> None:
    raw = tomllib.loads((PROFILES_DIR / "flight_computers" / "generic-line.toml").read_text())
    edit(raw)
    with pytest.raises(ConfigError) as err:
        parse_flight_computer(raw, "test.toml", PROFILES_DIR)
    assert fragment in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_missing_or_broken_profile_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such flight-computer profile"):
        load_flight_computer(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [\n")
    with pytest.raises(ConfigError) as err:
        load_flight_computer(bad)
    assert "\n" not in str(err.value)


def test_commands_map_clamp_and_reject(caplog: pytest.LogCaptureFixture) -> None:
    inp = ActuatorInput(line_profile())
    v = inp.apply(ActuatorCommand(1, 0, -250.0, 12.5, -5.0, 50.0), 1 * S)
    assert v.status is AckStatus.ACCEPTED
    assert astuple(inp.setpoints) == pytest.approx((-250.0, 0.0125, math.radians(-5.0), 0.5))
    # out of range: 999 cc clamped to the 300 cc limit, thruster 150 % to 1.0; others kept as sent
    with caplog.at_level(logging.WARNING, "hil_bridge.links"):
        v = inp.apply(ActuatorCommand(2, 1000, 999.0, None, None, 150.0), 2 * S)
    assert v.status is AckStatus.CLAMPED and "pump_cc" in v.reason and "thruster_pct" in v.reason
    assert inp.setpoints.pump_cc == 300.0 and inp.setpoints.thruster == 1.0
    assert inp.setpoints.battery_m == 0.0125, "an empty field keeps the previous setpoint"
    assert any("clamped" in r.message for r in caplog.records)
    # NaN never reaches a setpoint: the whole command is rejected and the setpoints stay
    before = inp.setpoints
    v = inp.apply(ActuatorCommand(3, 2000, float("nan"), 0.0, 0.0, 0.0), 3 * S)
    assert v.status is AckStatus.REJECTED and inp.setpoints == before
    v = inp.apply(ActuatorCommand(4, 3000, 0.0, float("-inf"), 0.0, 0.0), 3 * S)
    assert v.status is AckStatus.REJECTED
    # an exact repeat of the last accepted seq is a duplicate; a jump is accepted and counted as a gap
    assert inp.apply(ActuatorCommand(2, 1000, 0.0), 4 * S).status is AckStatus.REJECTED
    assert inp.apply(ActuatorCommand(9, 1000, 0.0), 4 * S).status is AckStatus.ACCEPTED
    inp.reject("checksum mismatch")
    c = inp.counts
    assert (c.received, c.accepted, c.rejected, c.clamped, c.seq_gaps) == (7, 3, 4, 1, 1)
    assert c.reasons["pump_cc not finite"] == 1 and c.reasons["duplicate seq"] == 1


def test_reject_policy_drops_out_of_range_commands() -> None:
    inp = ActuatorInput(line_profile(out_of_range="reject"))
    assert inp.apply(ActuatorCommand(1, 0, 301.0), S).status is AckStatus.REJECTED
    assert inp.setpoints.pump_cc == 0.0 and inp.counts.rejected == 1 and inp.counts.clamped == 0


def test_watchdog_surface_failsafe_in_sim_time(caplog: pytest.LogCaptureFixture) -> None:
    prof = line_profile()  # timeout 30 s, surface
    inp = ActuatorInput(prof, t0_ns=0)
    inp.apply(ActuatorCommand(1, 0, -200.0, 10.0, 5.0, 80.0), 10 * S)
    assert inp.check(39 * S) is None, "29 s of silence is under the 30 s timeout"
    with caplog.at_level(logging.WARNING, "hil_bridge.links"):
        ev = inp.check(40 * S)
    assert ev is not None and ev.silent_ns == 30 * S and ev.failsafe is Failsafe.SURFACE
    # surface: pump full up (the profile's +300 cc), thruster off; battery and rudder held
    assert astuple(inp.setpoints) == pytest.approx((300.0, 0.01, math.radians(5.0), 0.0))
    assert any("failsafe surface" in r.message for r in caplog.records)
    assert inp.check(100 * S) is None and len(inp.events) == 1, "fires once per silence"
    # a rejected command does not release the failsafe; an accepted one does
    inp.apply(ActuatorCommand(2, 0, float("nan")), 101 * S)
    assert inp.failsafe_active
    inp.apply(ActuatorCommand(3, 0, -100.0), 102 * S)
    assert not inp.failsafe_active and inp.setpoints.pump_cc == -100.0
    assert inp.check(131 * S) is None and inp.check(132 * S) is not None
    assert inp.summary()["watchdog_events"] == 2


def test_watchdog_hold_and_no_command_ever() -> None:
    inp = ActuatorInput(line_profile(watchdog__failsafe="hold", watchdog__timeout_s=5.0),
                        initial=ActuatorSetpoints(50.0, 0.0, 0.0, 0.3), t0_ns=100 * S)
    assert inp.check(104 * S) is None
    ev = inp.check(105 * S)  # never a command: timed from the start of the run
    assert ev is not None and inp.setpoints == ActuatorSetpoints(50.0, 0.0, 0.0, 0.3)
