"""The layered-control interpreter: arbitration, conditions, and the real missions flown against the
6-DOF sim_core glider through the direct harness (no ports)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.slocum.enums import FIRMWARE_TABLES, When, when_table
from hil_bridge.slocum.harness import fly
from hil_bridge.slocum.interpreter import Inputs, Interpreter, SlocumConfig
from hil_bridge.slocum.mission import MissionError, parse_mission

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "slocum"
MIT = DATA / "mit-mers-slocum_glider"
COMET = DATA / "glidersim" / "comet"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="the real Slocum files are absent")


def _mission(tmp: Path, text: str) -> Path:
    p = tmp / "t.mi"
    p.write_text(text)
    return p


def test_earlier_behaviour_wins_each_actuator(tmp_path: Path) -> None:
    # set_heading (fin 0.3) above a goto_wpt: the fin is the set_heading's; the pump the yo's
    p = _mission(tmp_path, """
behavior: set_heading
  b_arg: use_heading(bool) 4
  b_arg: heading_value(X) 0.3
behavior: goto_wpt
  b_arg: wpt_units(enum) 0
  b_arg: wpt_x(X) 1000
  b_arg: wpt_y(X) 0
behavior: yo
  b_arg: start_when(enum) 0
  b_arg: d_target_depth(m) 20
  b_arg: d_bpump_value(X) -150
  b_arg: d_use_pitch(enum) 1
  b_arg: d_pitch_value(X) 0.5
""")
    fc = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0)
    sp = fc.cycle(Inputs(t_s=0.0, depth_m=5.0))
    assert sp.rudder_rad == pytest.approx(0.3)
    assert sp.pump_cc == pytest.approx(-150.0)
    assert sp.battery_m == pytest.approx(0.5 * 0.0254)
    assert fc.cur.owner == {"heading": "0:set_heading", "bpump": "2:yo", "pitch": "2:yo"}


def test_indirection_is_read_every_cycle(tmp_path: Path) -> None:
    p = _mission(tmp_path, """
behavior: yo
  b_arg: start_when(enum) 0
  b_arg: d_target_depth(m) 1000002
  b_arg: c_target_depth(m) 2
""")
    fc = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0, overrides={"u_mission_param_c": 30.0})
    fc.cycle(Inputs(t_s=0.0, depth_m=5.0))
    fc.cycle(Inputs(t_s=4.0, depth_m=25.0))
    assert not fc.inflections  # 25 m < 30 m
    fc.vars.set("u_mission_param_c", 20.0)
    fc.cycle(Inputs(t_s=8.0, depth_m=25.5))
    assert fc.inflections and fc.inflections[-1][2] is True


def test_mission_mode_bits_switch_behaviours(tmp_path: Path) -> None:
    p = _mission(tmp_path, """
behavior: set_heading
  b_arg: start_when(enum) 15
  b_arg: stop_when(enum) 15
  b_arg: when_secs(sec) 8
  b_arg: use_heading(bool) 4
  b_arg: heading_value(X) -0.45
behavior: set_heading
  b_arg: start_when(enum) 0
  b_arg: use_heading(bool) 4
  b_arg: heading_value(X) 0.1
""")
    fc = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0)
    assert fc.cycle(Inputs(t_s=0.0, depth_m=5.0)).rudder_rad == pytest.approx(0.1)
    fc.vars.set("u_mission_mode", 8)
    assert fc.cycle(Inputs(t_s=4.0, depth_m=5.0)).rudder_rad == pytest.approx(-0.45)
    fc.vars.set("u_mission_mode", 16)
    assert fc.cycle(Inputs(t_s=8.0, depth_m=5.0)).rudder_rad == pytest.approx(0.1)
    # the same file under the 2019 masterdata table: 15 means "waypoint further than when_wpt_dist"
    fc2 = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0,
                      config=SlocumConfig(firmware="masterdata-2019"))
    assert fc2.behaviors[0].start_when is When.WPT_EXCEEDS_DIST


def test_when_tables() -> None:
    assert FIRMWARE_TABLES["ini0"].get(15) is None
    assert when_table("mit-sim")[15] is When.MISSION_MODE
    assert when_table("masterdata-2019")[16] is When.NUM_INFLECTIONS
    with pytest.raises(ConfigError, match="unknown Slocum firmware"):
        when_table("g3s")


def test_unimplemented_codes_and_behaviours_are_one_line_errors(tmp_path: Path) -> None:
    p = _mission(tmp_path, "behavior: yo\n b_arg: start_when(enum) 15\n")
    with pytest.raises(MissionError, match=r"t\.mi:2.*start_when 15 is not in the 'ini0' table"):
        Interpreter(parse_mission(p), lat0_deg=0, lon0_deg=0, config=SlocumConfig(firmware="ini0"))
    p = _mission(tmp_path, "behavior: drift_at_depth\n")
    with pytest.raises(MissionError, match=r"t\.mi:1: behavior 'drift_at_depth' is not implemented"):
        Interpreter(parse_mission(p), lat0_deg=0, lon0_deg=0)


@needs_data
@pytest.mark.parametrize(("name", "hours"), [("nsb3", 4.0), ("spiral", 3.0)])
def test_comet_missions_run_to_the_time_limit(name: str, hours: float) -> None:
    m = parse_mission(COMET / name / "missions" / f"{name}.mi")
    f = fly(m, lat_deg=54.3, lon_deg=7.4, duration_s=hours * 3600, water_depth_m=40.0, vehicle="comet",
            config=SlocumConfig(battpos_trim_in=0.41))
    fc = f.interpreter
    assert f.ended is None and f.t_s[-1] == pytest.approx(hours * 3600)
    assert not [e for e in fc.events if e.kind == "abort"]
    bottoms = [d for _, d, diving in fc.inflections if diving]
    assert len(bottoms) >= 10
    assert all(34.0 <= d <= 37.0 for d in bottoms)  # 4 m altitude over 40 m of water (d_target 50 m)
    assert len(fc.surface_starts) == 1 and fc.surface_starts[0][0] == pytest.approx(10800, abs=4)
    if name == "spiral":  # fin fixed at +0.2 rad: turns to starboard all the time
        assert f.heading_rad[-1] != f.heading_rad[0]
        assert fc.vars.get("c_fin") == pytest.approx(0.2)  # climbing to the surface: the set_heading still steers


@needs_data
def test_inibox02_flies_its_box_and_quits() -> None:
    f = fly(parse_mission(MIT / "bear/flight/missions/inibox02.mi"), lat_deg=41.5, lon_deg=-70.7,
            duration_s=1200, water_depth_m=50.0)
    fc = f.interpreter
    assert [e.data["index"] for e in fc.events if e.kind == "waypoint"] == [0, 1, 2, 3]
    assert f.ended is not None and "end_action 0: quit" in f.ended
    assert max(f.depth_m) < 12.0  # the yo is 3-10 m


@needs_data
def test_inibox01_flies_four_headings_then_quits() -> None:
    f = fly(parse_mission(MIT / "bear/flight/missions/inibox01.mi"), lat_deg=41.5, lon_deg=-70.7,
            duration_s=1200, water_depth_m=50.0)
    legs = [e.text for e in f.interpreter.events if e.kind == "behavior" and "set_heading active" in e.text]
    assert legs == ["5:set_heading active", "4:set_heading active", "3:set_heading active", "2:set_heading active"]
    assert f.ended is not None and "quit" in f.ended


@needs_data
def test_backse01_runs_to_its_overtime_abort() -> None:
    params = {"u_mission_param_c": 20.0, "u_mission_param_d": 3.0, "u_mission_param_e": 3.0,
              "u_mission_param_f": -0.45, "u_mission_param_h": 0.45, "u_mission_param_j": 1.0}
    f = fly(parse_mission(MIT / "backse01/backse01.mi"), lat_deg=41.5, lon_deg=-70.7, duration_s=13 * 3600,
            water_depth_m=50.0, overrides=params)
    assert f.ended == "mission aborted: MS_ABORT_OVERTIME"
    assert 43200 <= f.t_s[-1] <= 43200 + 600
    under = f.depth_m > 5
    h = f.heading_rad[under]
    mean = math.atan2(sum(map(math.sin, h)), sum(map(math.cos, h)))
    assert mean == pytest.approx(1.0, abs=0.15)  # set_heading 1000009 = u_mission_param_j


def test_overdepth_abort_climbs_then_ends_in_gliderdos(tmp_path: Path) -> None:
    p = _mission(tmp_path, """
behavior: abend
  b_arg: overdepth(m) 10
behavior: yo
  b_arg: start_when(enum) 0
  b_arg: d_target_depth(m) 30
  b_arg: c_target_depth(m) 3
""")
    fc = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0)
    assert fc.cycle(Inputs(t_s=0.0, depth_m=5.0)).pump_cc < 0
    sp = fc.cycle(Inputs(t_s=4.0, depth_m=10.5))
    assert sp.pump_cc == pytest.approx(233.0) and fc.mode.value == "aborting"
    fc.cycle(Inputs(t_s=8.0, depth_m=4.0))
    assert fc.ended is None
    fc.cycle(Inputs(t_s=12.0, depth_m=0.4))
    assert fc.ended == "mission aborted: MS_ABORT_OVERDEPTH" and fc.mode.value == "gliderdos"


def test_samedepth_abort(tmp_path: Path) -> None:
    p = _mission(tmp_path, """
behavior: abend
  b_arg: samedepth_for(s) 120
  b_arg: samedepth_for_sample_time(s) 30
behavior: yo
  b_arg: start_when(enum) 0
  b_arg: d_target_depth(m) 30
""")
    fc = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0)
    for k in range(40):  # stuck at 12 m (on the bottom, say) for 160 s
        fc.cycle(Inputs(t_s=4.0 * k, depth_m=12.0))
    assert any(e.text == "ABORT MS_ABORT_SAMEDEPTH" for e in fc.events)


def test_surface_dialog_callback_and_set_beats_sensor_lines(tmp_path: Path) -> None:
    p = _mission(tmp_path, """
sensor: u_mission_param_c(m) 12
behavior: surface
  b_arg: start_when(enum) 0
  b_arg: end_action(enum) 1
  b_arg: gps_wait_time(s) 100
  b_arg: keystroke_wait_time(s) 60
""")
    fc = Interpreter(parse_mission(p), lat0_deg=50.0, lon0_deg=-10.0, overrides={"u_mission_param_c": 20})
    assert fc.vars.get("u_mission_param_c") == 20.0  # --set wins over the mission's sensor: line
    t = 0.0
    while fc.dialog is None:
        fc.cycle(Inputs(t_s=t, depth_m=0.2, gps=(50.0, -10.0)))
        t += 4.0
    t_dialog = fc.dialogs[0]
    assert fc.callback(2) == "staying at the surface 2 more minute(s)"
    while fc.dialog is not None:
        fc.cycle(Inputs(t_s=t, depth_m=0.2))
        t += 4.0
    resumed = next(e.t_s for e in fc.events if e.text.endswith("resume"))
    assert resumed == pytest.approx(t_dialog + 60 + 120, abs=8)
