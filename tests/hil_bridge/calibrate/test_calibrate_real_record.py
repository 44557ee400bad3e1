"""Calibration against the real amadeus Slocum record (../shared/data/real/slocum-dbd/).

The held-out figures are computed here from the SHIPPED profile (device_profiles/vehicles/slocum-g2.toml,
fitted on the first half of the record) and the record itself, over the second half, measured as
issue 12 defines them.
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.calibrate.fit import _least_squares, bounds
from hil_bridge.calibrate.records import (
    DiveRecord,
    measured_w,
    parse_window,
    read_records,
    selection_mask,
)
from hil_bridge.calibrate.replay import replay
from hil_bridge.cli import main
from hil_bridge.errors import ConfigError
from sim_core.vehicles import WaterTable, load_vehicle_profile


@pytest.fixture(scope="module")
def amadeus(real_data: Path) -> tuple[list[Path], Path]:
    d = real_data / "slocum-dbd" / "amadeus-2014-204-05-000"
    return [d / "amadeus-2014-204-05-000.dbd", d / "amadeus-2014-204-05-000.ebd"], d / "cac"


@pytest.fixture(scope="module")
def record(amadeus: tuple[list[Path], Path]) -> DiveRecord:
    files, cac = amadeus
    return read_records(list(files), cac)


def _second_half(rec: DiveRecord) -> tuple[float, float]:
    return parse_window("0.5:1", float(rec.t_s[0]), float(rec.t_s[-1]))


def test_the_record_reads_in_si_units_and_our_sign_conventions(record: DiveRecord) -> None:
    assert 1.1 < record.duration_s / 3600 < 1.3
    assert record.ctd_depth_m.max() == pytest.approx(41.0, abs=1.5)
    assert np.abs(record.battery_m).max() < 0.03  # inches converted to metres
    dive = (record.pump_cc < -100) & (record.depth_m > 5)
    assert np.median(record.pitch_rad[dive]) < 0  # heavy: nose down (pitch positive nose up)
    climb = (record.pump_cc > 100) & (record.depth_m > 5)
    assert np.median(record.battery_m[dive]) > np.median(record.battery_m[climb])
    assert 1022 < record.ctd_rho.min() < record.ctd_rho.max() < 1027  # German Bight in July: stratified


def test_measured_w_is_the_centred_least_squares_slope() -> None:
    t = np.arange(0.0, 200.0, 2.0)
    z = 5.0 + 0.1 * t + 0.002 * (t - 100.0) ** 2  # dz/dt = 0.1 + 0.004 (t - 100)
    n = np.zeros(5)
    rec = DiveRecord("x", np.array([50.0, 100.0, 150.0, 195.0, 199.0]), n, n, n, n, n, n, n, t, z, t, t, t, 54.0, 7.0)
    w = measured_w(rec)
    # a least-squares line through a parabola sampled symmetrically has the parabola's centre slope
    assert w[:3] == pytest.approx(-(0.1 + 0.004 * (np.array([50.0, 100.0, 150.0]) - 100.0)), abs=1e-9)
    assert math.isfinite(w[3]) and w[3] != pytest.approx(-(0.1 + 0.004 * 95.0), abs=1e-6)  # one-sided at the end


def test_selection_leaves_out_shallow_level_small_pump_and_just_after_the_pump(record: DiveRecord) -> None:
    m = selection_mask(record)
    assert 0.4 < m.mean() < 0.9
    assert np.all(np.abs(record.pump_cc[m]) >= 100)
    assert np.all(np.abs(np.degrees(record.pitch_rad[m])) >= 10)
    assert np.all(record.ctd_depth_at(record.t_s[m]) > 3.0)
    moved = record.t_s[1:][np.abs(np.diff(record.pump_cc)) / np.diff(record.t_s) > 0.5]
    for t in record.t_s[m]:
        assert not np.any((t - moved >= 0) & (t - moved < 30.0))


def test_shipped_slocum_g2_on_the_held_out_half_meets_issue_12(record: DiveRecord) -> None:
    prof = load_vehicle_profile("slocum-g2")
    rp = replay(prof, record, "6dof", _second_half(record))
    assert rp.mask.sum() > 200
    # goal: below gliderflight's dynamic model (1.37 cm/s) with pitch within 2 deg
    assert rp.w_rms_m_s < 0.0137
    assert rp.pitch_rms_deg < 2.0
    # at most one reset per dive or climb: the half holds 6 half-yos
    assert len(rp.resets_s) <= 7


def test_shipped_slocum_g2_kinematic_beats_the_uncalibrated_profile(record: DiveRecord) -> None:
    win = _second_half(record)
    cal = replay(load_vehicle_profile("slocum-g2"), record, "kinematic", win)
    raw = replay(load_vehicle_profile("slocum-hybrid"), record, "kinematic", win)
    # with its fitted pitch lag (9 s) the kinematic pitch beats the issue's kinematic reference, 2.02 deg
    # (without it: 2.42 deg), and w its 1.52 cm/s
    assert cal.w_rms_m_s < 0.0152 and cal.pitch_rms_deg < 2.02
    assert 3.0 < load_vehicle_profile("slocum-g2").kinematic.pitch_time_constant_s < 30.0
    assert raw.w_rms_m_s > 2 * cal.w_rms_m_s and raw.pitch_rms_deg > 5 * cal.pitch_rms_deg


def test_flight_replay_writes_the_csv_and_prints_the_rms(
    amadeus: tuple[list[Path], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files, cac = amadeus
    out = tmp_path / "r.csv"
    args = [*map(str, files), "--cache", str(cac), "--profile", "slocum-g2", "--mode", "6dof", "--csv", str(out)]
    assert main(["flight-replay", *args, "--window", "0.5:1", "--plots", str(tmp_path / "pl")]) == 0
    line = capsys.readouterr().out
    m = re.search(r"w RMS ([0-9.]+) cm/s, pitch RMS ([0-9.]+) deg over (\d+) samples", line)
    assert m is not None, line
    assert float(m[1]) < 1.37 and float(m[2]) < 2.0 and int(m[3]) > 200
    rows = out.read_text().splitlines()
    assert rows[0] == "m_present_time,model_depth_m,depth_m,model_w_m_s,w_m_s,model_pitch_deg,pitch_deg,compared"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape[1] == 8 and 1406223500 < data[0, 0] < 1406223700
    c = data[:, 7] == 1
    assert np.sqrt(np.mean((data[c, 3] - data[c, 4]) ** 2)) < 0.0137
    assert (tmp_path / "pl" / "slocum-g2-6dof.png").stat().st_size > 10_000


def test_calibrate_kinematic_writes_a_profile_that_loads_with_provenance(
    amadeus: tuple[list[Path], Path], tmp_path: Path
) -> None:
    files, cac = amadeus
    out = tmp_path / "g.toml"
    rc = main(["calibrate", *map(str, files), "--cache", str(cac), "--fit-window", "0:0.5", "--mode", "kinematic",
               "--out", str(out), "--report", str(tmp_path / "rep"), "--no-plots"])
    assert rc == 0
    text = out.read_text()
    assert "amadeus-2014-204-05-000.dbd" in text and "fitted (kinematic)" in text
    prof = load_vehicle_profile(out)
    assert prof.name == "g"
    assert 0.0014 < prof.kinematic.pitch_per_pump_rad_cc < 0.002  # the issue's 0.0015-0.0017 rad/cc
    assert (tmp_path / "rep" / "fit.json").exists() and (tmp_path / "rep" / "kinematic-check.csv").exists()


# ---------------------------------------------------------------------------------------------- bad input
def _err(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def test_missing_cache_names_the_file_and_the_cache(
    amadeus: tuple[list[Path], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files, _ = amadeus
    empty = tmp_path / "cac"
    empty.mkdir()
    err = _err(["flight-replay", str(files[0]), str(files[1]), "--cache", str(empty), "--profile", "slocum-g2",
                "--csv", str(tmp_path / "x.csv")], capsys)
    assert "amadeus-2014-204-05-000" in err and ".cac not found" in err and "--cache" in err
    err = _err(["flight-replay", str(files[0]), "--cache", str(tmp_path / "nope"), "--profile", "slocum-g2",
                "--csv", str(tmp_path / "x.csv")], capsys)
    assert "nope" in err and "cache folder not found" in err


def test_a_record_without_ctd_or_without_actuators_is_one_line(
    amadeus: tuple[list[Path], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files, cac = amadeus
    base = ["--cache", str(cac), "--profile", "slocum-g2", "--csv", str(tmp_path / "x.csv")]
    err = _err(["flight-replay", str(files[0]), *base], capsys)
    assert "amadeus-2014-204-05-000.dbd" in err and "no CTD" in err
    err = _err(["flight-replay", str(files[1]), *base], capsys)
    assert "amadeus-2014-204-05-000.ebd" in err and "no actuators" in err


def test_empty_and_corrupt_files_are_one_line(
    amadeus: tuple[list[Path], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import dbdreader

    files, cac = amadeus
    base = ["--cache", str(cac), "--profile", "slocum-g2", "--csv", str(tmp_path / "x.csv")]
    data = Path(dbdreader.__file__).parent / "data"  # dbdreader's own test files of this kind
    empty = data / "empty-2014-204-05-000.dbd"
    invalid = data / "invalid_encoding-2014-204-05-000.dbd"
    if not (empty.exists() and invalid.exists()):
        pytest.skip("this dbdreader release does not ship its empty/invalid test files")
    err = _err(["flight-replay", str(empty), str(files[1]), *base], capsys)
    assert "empty-2014-204-05-000.dbd" in err and "empty" in err
    err = _err(["flight-replay", str(invalid), str(files[1]), *base], capsys)
    assert "invalid_encoding-2014-204-05-000.dbd" in err and "encoding" in err
    cut = tmp_path / "cut-2014-204-05-000.dbd"
    cut.write_bytes(files[0].read_bytes()[:3000])  # a transfer that broke off: header, then nothing
    err = _err(["flight-replay", str(cut), str(files[1]), *base], capsys)
    assert "cut-2014-204-05-000.dbd" in err
    junk = tmp_path / "junk-2014-204-05-000.dbd"
    junk.write_bytes(b"\x00\xff" * 5000)
    err = _err(["flight-replay", str(junk), str(files[1]), *base], capsys)
    assert "junk-2014-204-05-000.dbd" in err


def test_bad_windows_are_one_line(record: DiveRecord) -> None:
    t0, t1 = float(record.t_s[0]), float(record.t_s[-1])
    assert parse_window("0:0.5", t0, t1) == (t0, 0.5 * (t0 + t1))
    assert parse_window("1406221416:1406223600", t0, t1) == (t0, 1406223600.0)
    for bad in ("0.5", "a:b", "0.6:0.2", "0.2:1406223600", "1:2"):
        with pytest.raises(ConfigError, match="window"):
            parse_window(bad, t0, t1, "--window")


def test_a_window_too_short_to_fit_or_replay_is_one_line(
    amadeus: tuple[list[Path], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files, cac = amadeus
    common = [*map(str, files), "--cache", str(cac)]
    err = _err(["calibrate", *common, "--fit-window", "0:0.01", "--out", str(tmp_path / "p.toml")], capsys)
    assert "amadeus-2014-204-05-000.dbd" in err and "widen --fit-window" in err
    err = _err(["flight-replay", *common, "--profile", "slocum-g2", "--csv", str(tmp_path / "x.csv"),
                "--window", "0:0.0005"], capsys)
    assert "fewer than 2 record samples" in err


# ------------------------------------------------------------------------------------------ bounds
def test_bounds_are_physical(record: DiveRecord) -> None:
    p = load_vehicle_profile("slocum-hybrid")
    lo, hi = bounds(p, record, "geometry.ballast_x0_m")
    assert (lo, hi) == (-p.geometry.half_length_m, p.geometry.half_length_m)  # the pump is inside the hull
    assert bounds(p, record, "hull.cd0")[0] > 0.0  # no negative drag
    assert bounds(p, record, "geometry.z_cg_m")[0] > 0.0  # statically stable in pitch
    vlo, vhi = bounds(p, record, "geometry.hull_volume_m3")
    mass = p.mass.hull_kg + p.mass.battery_kg + p.mass.ballast_water_kg
    # neutral within the pump's reach in the record's water
    assert vlo < mass / record.ctd_rho.max() and mass / record.ctd_rho.min() < vhi < mass / 1000.0


def test_a_fit_that_wants_an_impossible_value_is_bounded_and_says_so(record: DiveRecord) -> None:
    p = load_vehicle_profile("slocum-hybrid")
    # data that would want negative drag and a pump 1 m ahead of the CB of a 1.5 m hull
    def res(q: object) -> np.ndarray:
        return np.array([q.hull.cd0 + 0.5, q.geometry.ballast_x0_m - 1.0]) * 10.0  # type: ignore[attr-defined]

    prof, params, _, notes = _least_squares(p, record, ("hull.cd0", "geometry.ballast_x0_m"), res)
    assert all(q.at_bound for q in params)
    assert prof.hull.cd0 == pytest.approx(1e-3) and prof.geometry.ballast_x0_m == pytest.approx(0.75)
    assert any("hull.cd0: bounded" in n for n in notes) and any("ballast_x0_m: bounded" in n for n in notes)


def test_a_copied_record_elsewhere_reads_the_same(amadeus: tuple[list[Path], Path], tmp_path: Path) -> None:
    files, cac = amadeus
    for f in files:
        shutil.copy(f, tmp_path / f.name)
    rec = read_records([tmp_path / f.name for f in files], cac)
    assert rec.t_s.size > 800


def test_the_method_holds_unchanged_for_another_slocum(amadeus: tuple[list[Path], Path], tmp_path: Path) -> None:
    """sebastian, another Slocum off Helgoland the same day (dbdreader's own test files; its headers
    use the same sensor-list cache as amadeus): calibrated on its first half, checked on its second."""
    import json

    import dbdreader

    _, cac = amadeus
    data = Path(dbdreader.__file__).parent / "data"
    files = sorted(data.glob("sebastian-2014-204-05-00[01].[de]bd"))
    if len(files) != 4:
        pytest.skip("this dbdreader release does not ship the sebastian test record")
    out = tmp_path / "seb.toml"
    rc = main(["calibrate", *map(str, files), "--cache", str(cac), "--fit-window", "0:0.5", "--mode", "6dof",
               "--out", str(out), "--report", str(tmp_path / "rep"), "--no-plots"])
    assert rc == 0
    check = json.loads((tmp_path / "rep" / "fit.json").read_text())["fits"]["6dof"]["check"]
    assert check["w_rms_cm_s"] < 1.37 and check["pitch_rms_deg"] < 2.0
    # and the amadeus profile does not fly sebastian: the fit is this glider's, not a generic one
    rec = read_records(files, cac)
    other = replay(load_vehicle_profile("slocum-g2"), rec, "6dof", _second_half(rec))
    assert other.w_rms_m_s > 0.03


def test_between_resets_the_model_is_a_free_prediction(record: DiveRecord) -> None:
    """Changing the measured pitch and depth everywhere but at the resets changes nothing the model says."""
    import dataclasses

    prof = load_vehicle_profile("slocum-g2")
    win = _second_half(record)
    a = replay(prof, record, "6dof", win)
    keep = np.isin(record.t_s, a.resets_s)
    pitch = np.where(keep, record.pitch_rad, record.pitch_rad + 0.3)
    ctd_keep = np.zeros(record.ctd_t_s.shape, dtype=bool)
    for t in a.resets_s:  # the CTD samples either side of each reset time (the reset interpolates them)
        i = np.searchsorted(record.ctd_t_s, t)
        ctd_keep[max(i - 1, 0) : i + 1] = True
    depth = np.where(ctd_keep, record.ctd_depth_m, record.ctd_depth_m + 5.0)
    other = dataclasses.replace(record, pitch_rad=pitch, ctd_depth_m=depth)
    b = replay(
        prof, other, "6dof", win, water=_water(record, win), w_meas=measured_w(record), mask=selection_mask(record)
    )
    assert np.array_equal(a.model_pitch_rad, b.model_pitch_rad)
    assert np.array_equal(a.model_w_m_s, b.model_w_m_s)
    assert np.array_equal(a.model_depth_m, b.model_depth_m)
    assert not np.array_equal(a.pitch_rad, b.pitch_rad)


def _water(rec: DiveRecord, win: tuple[float, float]) -> WaterTable:
    from hil_bridge.calibrate.replay import water_table

    return water_table(rec, *win)


def test_the_shipped_profile_is_what_its_command_produces(amadeus: tuple[list[Path], Path], tmp_path: Path) -> None:
    """Provenance: slocum-g2.toml is the output of the command in its header, nothing edited by hand."""
    from sim_core.vehicles import profile_to_dict
    from sim_core.vehicles.profile import profile_path

    files, cac = amadeus
    shipped = profile_path("slocum-g2").read_text()
    assert "--fit-window 0:0.5" in shipped and "amadeus-2014-204-05-000.ebd" in shipped
    out = tmp_path / "slocum-g2.toml"
    assert main(["calibrate", *map(str, files), "--cache", str(cac), "--fit-window", "0:0.5", "--out", str(out)]) == 0
    mine = profile_to_dict(load_vehicle_profile(out))
    ship = profile_to_dict(load_vehicle_profile("slocum-g2"))
    for sec, table in ship.items():
        for key, value in table.items():
            if isinstance(value, float):
                assert mine[sec][key] == pytest.approx(value, rel=1e-6, abs=1e-12), f"{sec}.{key}"
            else:
                assert mine[sec][key] == value, f"{sec}.{key}"
