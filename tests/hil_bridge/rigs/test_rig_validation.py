"""Rig files a new user gets wrong (issue 14): each refused in one line naming the file, the field, and
what was expected (the nearest valid key for a misspelling; a physical range, not 1e12, for numbers)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.rig import load_rig

REPO = Path(__file__).resolve().parents[3]
LOOPBACK = (REPO / "device_profiles" / "rigs" / "loopback.toml").read_text()


def _refused(tmp_path: Path, text: str) -> str:
    path = tmp_path / "my-rig.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_rig(path)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{path}: ")
    return msg.removeprefix(f"{path}: ")


def _with_gps_sensor(table: str) -> str:
    out = re.sub(r'(profile = "ublox-m8n"\n)', r"\1sensor = " + table + "\n", LOOPBACK, count=1)
    assert out != LOOPBACK
    return out


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("dive_depth_m = 40.0", "dive_depth_m = -40.0"),
     "mission.dive_depth_m: expected a number in [1, 1000] m, got -40.0"),
    (lambda t: t.replace("dive_depth_m = 40.0", 'dive_depth_m = "forty"'),
     "mission.dive_depth_m: expected a number (m), got 'forty'"),
    (lambda t: t.replace("dive_depth_m = 40.0", "dive_depth_m = 3.0"),
     "mission.dive_depth_m: expected surface_depth_m (1 m) < climb_depth_m (4 m) < dive_depth_m, got 3.0"),
    (lambda t: t.replace("yos_per_surfacing = 3", "yos_per_surfacing = 3.5"),
     "mission.yos_per_surfacing: expected a whole number, got 3.5"),
    (lambda t: t.replace("\nenvironment", "\nenviroment", 1),
     "enviroment: no such key; did you mean 'environment'?"),
    (lambda t: t.replace("waypoint_radius_m = 50.0", "waypoint_radius = 50.0"),
     "mission.waypoint_radius: no such key; did you mean 'waypoint_radius_m'?"),
    (lambda t: _with_gps_sensor("{ acquisiton_s = 30.0 }"),
     "instrument[0].sensor.acquisiton_s: no such key; did you mean 'acquisition_s'?"),
    (lambda t: _with_gps_sensor("{ acquisition_s = -3.0 }"),
     "instrument[0].sensor.acquisition_s: expected a number >= 0, got -3.0"),
    (lambda t: t.replace("lat_deg = 47.5", "lat_deg = 147.5", 1),
     "vehicle.start.lat_deg: expected a number in [-90, 90] deg, got 147.5"),
])
def test_bad_rigs_are_refused_in_one_line(edit: object, message: str, tmp_path: Path) -> None:
    assert callable(edit)
    text = edit(LOOPBACK)
    assert text != LOOPBACK
    assert _refused(tmp_path, text) == message


def test_a_vessel_flag_must_be_a_boolean(tmp_path: Path) -> None:
    text = LOOPBACK.replace("[vessel]\n", '[vessel]\nloop = "yes"\n', 1)
    assert text != LOOPBACK
    assert _refused(tmp_path, text) == "vessel.loop: expected true or false, got 'yes'"


def test_the_shipped_rigs_still_load() -> None:
    for p in sorted((REPO / "device_profiles" / "rigs").glob("*.toml")):
        assert load_rig(p).name


def test_a_misspelled_environment_or_vehicle_key_names_the_nearest(tmp_path: Path) -> None:
    from sim_core.environment.profile import load_environment
    from sim_core.errors import ProfileError

    env = tmp_path / "env.toml"
    env.write_text('name = "x"\n[magentic]\ndeclination_deg = -17.0\n')
    with pytest.raises(ProfileError) as ei:
        load_environment(env)
    assert str(ei.value) == f"{env}: magentic: expected a known key (did you mean 'magnetic'?), got 'magentic'"
