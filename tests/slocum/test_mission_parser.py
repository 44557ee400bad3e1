"""The .mi/.ma parser on every real mission file and on the field quirks, one at a time."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_bridge.slocum.mission import MissionError, ma_filename, parse_mission
from hil_bridge.slocum.variables import Variables, parse_set

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "slocum"
REAL = sorted(DATA.rglob("*.mi")) if DATA.is_dir() else []
needs_data = pytest.mark.skipif(not REAL, reason="the real Slocum files (../shared/data/real/slocum) are absent")


@needs_data
@pytest.mark.parametrize("path", [p for p in REAL if p.stem != "helgo"], ids=lambda p: p.name)
def test_every_real_mission_parses(path: Path) -> None:
    m = parse_mission(path)
    assert m.name == path.stem.lower()
    for b in m.behaviors:
        assert b.name == b.name.lower()
        assert all(":" in a.where for a in b.args.values())


@needs_data
def test_helgo_is_refused_listing_both_missing_ma_files() -> None:
    with pytest.raises(MissionError) as e:
        parse_mission(DATA / "glidersim/amadeus/helgo/missions/helgo.mi")
    msg = str(e.value)
    assert "\n" not in msg and "helgo.mi" in msg
    assert "sample50.ma" in msg and "sample51.ma" in msg
    assert "yo50.ma" not in msg


@needs_data
def test_nsb3_as_written() -> None:
    m = parse_mission(DATA / "glidersim/comet/nsb3/missions/nsb3.mi")
    names = [b.name for b in m.behaviors]
    assert names == ["abend", "surface", "surface", "surface", "goto_list", "yo", "prepare_to_dive",
                     "sample", "sample", "sample", "sample", "sensors_in"]
    goto = m.behaviors[4]
    assert goto.ma_file == "goto_l10.ma"  # 6-letter rule
    assert goto.waypoints == ((713.0, 5433.5), (725.8, 5418.0))  # commented waypoints left out
    assert goto.get("initial_wpt", 0) == -1  # trailing comment and a continuation comment line
    yo = m.behaviors[5]
    assert yo.get("d_target_depth", 0) == 50 and yo.get("c_target_depth", 0) == 3
    surf10 = m.behaviors[3]
    assert surf10.get("start_when", 0) == 9  # from the .mi
    assert surf10.get("when_secs", 0) == 10800  # from surfac10.ma, whose unit is written (sec)
    assert m.behaviors[1].args["gps_wait_time"].unit == "s"
    assert m.sensors["u_use_current_correction"].value == 1
    assert m.behaviors[7].get("sensor_type", -1) == 1  # sample10.ma has no final newline


@needs_data
def test_mi_b_arg_overrides_the_ma_whatever_the_order() -> None:
    # helgo.mi writes start_when AFTER args_from_file; spiral.mi BEFORE: the .mi wins both times
    m = parse_mission(DATA / "glidersim/comet/spiral/missions/spiral.mi")
    assert m.behaviors[2].get("start_when", -9) == 1
    assert m.behaviors[4].name == "set_heading" and m.behaviors[4].get("use_heading", 0) == 4


def _write(tmp: Path, mi: str, **ma: str) -> Path:
    (tmp / "missions").mkdir()
    (tmp / "mafiles").mkdir()
    for k, v in ma.items():
        (tmp / "mafiles" / f"{k}.ma").write_text(v)
    p = tmp / "missions" / "t.mi"
    p.write_text(mi)
    return p


def test_ma_precedence_and_the_ma_wins_option(tmp_path: Path) -> None:
    p = _write(tmp_path, "behavior: Yo\n  b_arg: d_target_depth(m) 30\n\tb_arg: args_from_file(enum) 7 # x\n",
               yo07="behavior_name=YO\n<start:b_arg>\n b_arg: d_target_depth(m) 20 # c\n"
                    " b_arg: c_target_depth(m) 4\n<end:b_arg>")
    m = parse_mission(p)
    assert m.behaviors[0].get("d_target_depth", 0) == 30
    assert m.behaviors[0].get("c_target_depth", 0) == 4
    assert parse_mission(p, ma_wins=True).behaviors[0].get("d_target_depth", 0) == 20
    assert ma_filename("prepare_to_dive", 3) == "prepar03.ma"


@pytest.mark.parametrize(("mi", "ma", "where", "what"), [
    ("behavior: yo\n b_arg: d_target_depth(m) fifty\n", None, "t.mi:2", "expected a number"),
    ("b_arg: x(m) 1\n", None, "t.mi:1", "before any behavior"),
    ("behavior: yo\nfoo bar baz\n", None, "t.mi:2", "expected 'behavior:'"),
    ("behavior: yo\n b_arg: d_target_depth 5\n", None, "t.mi:2", "name(units) value"),
    ("behavior: yo\n b_arg: args_from_file(enum) 1\n", "behavior_name=surface\n<start:b_arg>\n<end:b_arg>\n",
     "yo01.ma:1", "not 'yo'"),
    ("behavior: yo\n b_arg: args_from_file(enum) 1\n", "behavior_name=yo\n<start:b_arg>\nb_arg: a(m) 1\n",
     "yo01.ma", "never closed"),
    ("behavior: goto_list\n b_arg: args_from_file(enum) 1\n",
     "behavior_name=goto_list\n<start:waypoints>\n725.8\n<end:waypoints>\n", "goto_l01.ma:3", "waypoint"),
])
def test_one_line_errors_name_file_and_line(tmp_path: Path, mi: str, ma: str | None, where: str, what: str) -> None:
    name = "goto_l01" if "goto_list" in mi else "yo01"
    p = _write(tmp_path, mi, **({name: ma} if ma is not None else {}))
    with pytest.raises(MissionError) as e:
        parse_mission(p)
    assert where in str(e.value) and what in str(e.value) and "\n" not in str(e.value)


def test_variables_indirection_and_set() -> None:
    v = Variables()
    v.set("u_mission_param_c", 20.0)
    assert v.deref(1_000_002) == 20.0
    assert v.deref(1_000_002.5) == 1_000_002.5  # not an index
    assert v.deref(1_000_024) == 1_000_024  # beyond u_mission_param_x
    v.set("F_MAX_WORKING_DEPTH", 100)  # GliderDOS names are case-insensitive
    assert v.get("f_max_working_depth") == 100
    assert parse_set("u_mission_param_c=20") == ("u_mission_param_c", 20.0)
    for bad in ("u_mission_param_c", "mission_param=1", "u_x=abc", "=3"):
        with pytest.raises(ValueError):
            parse_set(bad)
