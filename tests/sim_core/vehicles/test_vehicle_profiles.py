"""Vehicle profiles: the shipped ones load and build in both modes; bad files give one clear line."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim_core.errors import ProfileError
from sim_core.vehicles import build_vehicle, load_vehicle_profile, vehicle_profile_names
from sim_core.vehicles.glider import Mode
from sim_core.vehicles.params import trim_hull_x_m
from sim_core.vehicles.profile import profile_path

SHIPPED = ("choi2022-field", "choi2022-verification", "slocum-hybrid")


def test_shipped_profiles_are_found_by_name() -> None:
    assert set(SHIPPED) <= set(vehicle_profile_names())


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_profile_builds_in_both_modes(name: str) -> None:
    p = load_vehicle_profile(name)
    assert p.name == name
    modes: tuple[Mode, ...] = ("6dof", "kinematic")
    for mode in modes:
        veh = build_vehicle(p, mode=mode)
        veh.advance(3)
        assert veh.t_ns == 3 * veh.dt_ns


def test_published_values_are_in_the_profiles() -> None:
    f = load_vehicle_profile("choi2022-field")
    v = load_vehicle_profile("choi2022-verification")
    assert (f.mass.hull_kg, f.geometry.z_cg_m, f.geometry.ballast_x0_m, f.environment.rho_kg_m3) == (
        43.8,
        0.008,
        0.75,
        1025.0,
    )
    assert (v.mass.hull_kg, v.geometry.z_cg_m, v.geometry.ballast_x0_m, v.environment.rho_kg_m3) == (
        48.2,
        0.0054,
        0.711,
        1024.0,
    )
    assert (f.damping.X_u, f.damping.Z_w, f.damping.M_q) == (0.0, -14.0, -12.0)
    # trim with the ballast water: the hull mass sits further aft than the paper's -(m_s/m_h) x_s0
    assert trim_hull_x_m(f) < -(7.8 / 43.8) * 0.4


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _good_text() -> str:
    return profile_path("slocum-hybrid").read_text()


@pytest.mark.parametrize(
    ("edit", "field", "expected"),
    [
        (lambda t: t.replace("hull_kg = 55.7", 'hull_kg = "heavy"'), "mass.hull_kg", "a finite number"),
        (lambda t: t.replace("hull_kg = 55.7", "hull_kg = -1.0"), "mass.hull_kg", "a number > 0"),
        (lambda t: t.replace("M_q = -8.0", "M_q = 8.0"), "damping.M_q", "a number <= 0"),
        (
            lambda t: t.replace('inertia_model = "solid"', 'inertia_model = "cube"'),
            "geometry.inertia_model",
            "one of 'paper', 'solid'",
        ),
        (lambda t: t.replace("z_cg_m = 0.006", "z_cgm = 0.006"), "geometry.z_cgm", "did you mean 'z_cg_m'"),
        (lambda t: t.replace("z_cg_m = 0.006", ""), "geometry.z_cg_m", "a value (required)"),
        (lambda t: t.replace("[damping]", "[dampng]"), "dampng", "a section among"),
        (lambda t: t.replace("enabled = true", "enabled = 1", 1), "wings.enabled", "true or false"),
        (
            lambda t: t.replace("pump_min_cc = -233.0", "pump_min_cc = 10.0"),
            "actuators.pump_min_cc",
            "pump_min_cc <= 0 <= pump_max_cc",
        ),
        (lambda t: t.replace("hull_kg = 55.7", "hull_kg = "), "toml", "valid TOML"),
    ],
)
def test_bad_profile_gives_one_line_naming_file_field_and_expectation(
    tmp_path: Path, edit: object, field: str, expected: str
) -> None:
    path = _write(tmp_path, edit(_good_text()))  # type: ignore[operator]
    with pytest.raises(ProfileError) as info:
        load_vehicle_profile(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(path) in msg
    assert f": {field}: " in msg or f": {field}" in msg
    assert expected in msg
    assert info.value.field == field


def test_missing_profile_names_the_known_ones() -> None:
    with pytest.raises(ProfileError) as info:
        load_vehicle_profile("no-such-glider")
    assert "slocum-hybrid" in str(info.value)
    assert "no-such-glider.toml" in str(info.value)


def test_cli_reports_a_bad_profile_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hil_bridge.cli import main

    path = _write(tmp_path, _good_text().replace("M_q = -8.0", "M_q = 8.0"))
    assert main(["validate", "--profile", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "damping.M_q" in err and str(path) in err
