"""The autopilot flight-computer profiles and rigs: shipped ones load, bad ones fail in one line."""

from __future__ import annotations

import tomllib

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.links.ardupilot_json import ArduPilotJsonLink, JsonSettings
from hil_bridge.links.profile import LinkKind, load_flight_computer, parse_flight_computer
from hil_bridge.links.px4 import Px4Settings
from hil_bridge.paths import PROFILES_DIR
from hil_bridge.rig import load_rig
from hil_bridge.run.registry import link_module


def _raw(name: str) -> dict:
    return tomllib.loads((PROFILES_DIR / "flight_computers" / f"{name}.toml").read_text())


def test_shipped_profiles_and_rigs_load_and_name_their_link_kinds() -> None:
    px4, sub = load_flight_computer("px4-hil"), load_flight_computer("ardusub-json")
    assert px4.link is LinkKind.PX4 and sub.link is LinkKind.ARDUPILOT_JSON
    assert Px4Settings(px4).sensor_interval_us == 4000 and set(JsonSettings(sub).axes) == {"yaw", "forward",
                                                                                           "climb", "tilt"}
    assert link_module("px4").make_link is not None and link_module("ardupilot_json").make_link is not None
    assert load_rig("px4-sitl").flight_computer.profile.name == "px4-hil"  # type: ignore[union-attr]
    assert load_rig("ardusub-sitl").flight_computer.profile.name == "ardusub-json"  # type: ignore[union-attr]
    # 1200 Hz frames fit the control cycle exactly; PX4's step divides it
    assert sub.control_period_ns * 1200 % 1_000_000_000 == 0
    assert px4.control_period_ns % (Px4Settings(px4).sensor_interval_us * 1000) == 0


@pytest.mark.parametrize(("name", "edit", "message"), [
    ("px4-hil", lambda r: r["mapping"]["pump_cc"].update(field="servo5"), "mapping.pump_cc.field"),
    ("px4-hil", lambda r: r.update(ardupilot={}), r"no \[ardupilot\] table"),
    ("ardusub-json", lambda r: r["mapping"]["thruster"].update(field="control3"), "mapping.thruster.field"),
])
def test_bad_profiles_fail_in_one_line(name: str, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    raw = _raw(name)
    edit(raw)
    with pytest.raises(ConfigError, match=message) as exc:
        parse_flight_computer(raw, name, PROFILES_DIR)
    assert "\n" not in str(exc.value)


def test_bad_link_settings_fail_in_one_line() -> None:
    raw = _raw("px4-hil")
    raw["px4"]["sensor_interval"] = 4000
    prof = parse_flight_computer(raw, "p.toml", PROFILES_DIR)
    with pytest.raises(ConfigError, match=r"p.toml: px4.sensor_interval: expected one of"):
        Px4Settings(prof)
    raw = _raw("ardusub-json")
    raw["ardupilot"]["axes"]["climb"] = {"servo40": 1.0}
    prof = parse_flight_computer(raw, "a.toml", PROFILES_DIR)
    with pytest.raises(ConfigError, match=r"a.toml: ardupilot.axes.climb.servo40"):
        ArduPilotJsonLink("ardupilot", prof, "udp://127.0.0.1:0?listen")


