"""The behaviour codes round 1 refused: start_when 14 and 16-18, use_heading 2/3/5, UTM waypoints,
list_stop_when other than 7, end_action 3 (drift), and the dialog reprinted every printout_cycle_time.
Each through the interpreter (fed measurements, or flown against the 6-DOF glider by the harness) and,
where the pilot sees it, through the console. Meanings: masterdata.mi (MIT repo c50e32c, its BAW table
and surface / goto_list / set_heading b_args), quoted in hil_bridge/slocum/enums.py and behaviors.py."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pyproj import Transformer

from hil_bridge.links.extctl import deg_to_ddmm
from hil_bridge.slocum.behaviors import State
from hil_bridge.slocum.console import Console
from hil_bridge.slocum.harness import fly
from hil_bridge.slocum.interpreter import Inputs, Interpreter
from hil_bridge.slocum.mission import MissionError, parse_mission

YO = """
behavior: yo
  b_arg: start_when(enum) 0
  b_arg: num_half_cycles_to_do(nodim) -1
  b_arg: d_target_depth(m) 30
  b_arg: d_use_pitch(enum) 3
  b_arg: d_pitch_value(X) -0.45
  b_arg: c_target_depth(m) 4
  b_arg: c_use_pitch(enum) 3
  b_arg: c_pitch_value(X) 0.45
"""


def _mission(tmp: Path, text: str, name: str = "t") -> Path:
    p = tmp / f"{name}.mi"
    p.write_text(text)
    return p


def _surface(start_when: int, extra: str = "") -> str:
    return f"""
behavior: surface
  b_arg: start_when(enum) {start_when}
  b_arg: end_action(enum) 2
  b_arg: gps_wait_time(s) 120
{extra}"""


def test_start_when_16_after_a_number_of_inflections(tmp_path: Path) -> None:
    # masterdata: M_NUM_DC_IN_SEGMENT > when_num_inflections; the count restarts with each segment
    p = _mission(tmp_path, _surface(16, "  b_arg: when_num_inflections(nodim) 3") + YO)
    f = fly(parse_mission(p), lat_deg=54.0, lon_deg=7.0, duration_s=6000.0, vehicle="slocum-g2")
    fc = f.interpreter
    starts = [t for t, _ in fc.surface_starts]
    assert len(starts) >= 2
    infl = [t for t, _, _ in fc.inflections]
    # the 4th inflection (> 3) of the first segment: the surface takes over in the same cycle
    assert starts[0] == pytest.approx(infl[3], abs=4.0)
    # after the resume 4 more inflections (the climb to the surface is the surface's, not counted)
    resumed = fc.surface_phases[0]["final_fix"]
    later = [t for t in infl if t > resumed]
    assert starts[1] == pytest.approx(later[3], abs=4.0)


def test_start_when_14_when_the_glider_hovers(tmp_path: Path) -> None:
    p = _mission(tmp_path, _surface(14))
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    t = 0.0
    for d in (5.0, 10.0, 15.0, 20.0):
        fc.cycle(Inputs(t_s=t, depth_m=d))
        t += 4.0
    assert not fc.surface_starts  # diving at 1.25 m/s: not hovering
    held = t
    while not fc.surface_starts and t < 200:
        fc.cycle(Inputs(t_s=t, depth_m=20.0 + 0.01 * (t - held)))  # 1 cm/s: slower than u_hover_rate
        t += 4.0
    # x_hover_active after the depth held for hover_for_s (20 s); the rate is measured from the cycle before
    assert fc.surface_starts and fc.surface_starts[0][0] == pytest.approx(held - 4.0 + 20.0 + 4.0, abs=4.0)
    assert fc.vars.get("x_hover_active") == 1.0


def test_start_when_17_and_18_primary_waypoint(tmp_path: Path) -> None:
    goto = """
behavior: goto_list
  b_arg: num_waypoints(nodim) 2
  b_arg: num_legs_to_run(nodim) -1
  b_arg: initial_wpt(enum) 0
  b_arg: list_stop_when(enum) 7
  b_arg: list_when_wpt_dist(m) 20
  b_arg: primary_wpt(bool) 1
  b_arg: primary_stop_when(enum) 5
  b_arg: wpt_units_0(enum) 0
  b_arg: wpt_x_0(X) 0
  b_arg: wpt_y_0(X) 300
  b_arg: wpt_units_1(enum) 0
  b_arg: wpt_x_1(X) 0
  b_arg: wpt_y_1(X) 1500
"""
    p = _mission(tmp_path, _surface(17, "  b_arg: when_wpt_dist(m) 600") + goto, "near")
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    t, north = 0.0, 0.0
    while not fc.surface_starts and north < 1500:
        # the glider moves north 20 m per cycle at the surface (GPS fixes): m_dist_to_primary_wpt falls
        fc.cycle(Inputs(t_s=t, depth_m=0.3, gps=(54.0 + math.degrees(north / 6_371_000.0), 7.0)))
        t, north = t + 4.0, north + 20.0
    # the primary waypoint (the list's last, 1500 m north) was just within 600 m when the surface started
    assert fc.surface_starts
    assert 580 <= 1500 - (north - 20.0) < 600
    assert fc.vars.get("m_dist_to_wpt") < fc.vars.get("m_dist_to_primary_wpt")  # heading for waypoint 0 or 1
    # 18: further than when_wpt_dist: fires at once at the start, 1500 m away
    p = _mission(tmp_path, _surface(18, "  b_arg: when_wpt_dist(m) 1000") + goto + YO, "far")
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    fc.cycle(Inputs(t_s=0.0, depth_m=0.3))
    fc.cycle(Inputs(t_s=4.0, depth_m=0.3))
    assert fc.surface_starts and fc.vars.get("m_dist_to_primary_wpt") == pytest.approx(1500, abs=1)
    # without a primary waypoint neither fires
    p = _mission(tmp_path, _surface(18, "  b_arg: when_wpt_dist(m) 1000") + goto.replace("primary_wpt(bool) 1",
                                                                                           "primary_wpt(bool) 0"))
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    for k in range(3):
        fc.cycle(Inputs(t_s=4.0 * k, depth_m=0.3))
    assert not fc.surface_starts


def _roll_by_phase(f, lo: float, hi: float) -> tuple[float, float]:
    """Median roll over the second half of the dives (16-29 m) and of the climbs (15-4 m): the bank
    settles within half a leg after each inflection flips the fin."""
    dive, climb = [], []
    for t, d, p, r in zip(f.t_s, f.depth_m, f.pitch_rad, f.roll_rad, strict=True):
        if lo < t < hi:
            if p < -0.2 and 16 < d < 29:
                dive.append(r)
            elif p > 0.2 and 4 < d < 15:
                climb.append(r)
    return float(np.median(dive)), float(np.median(climb))


# within what the fin can bank a yo-ing slocum-g2 (about 3.5 deg at the fin's 0.45 rad on a 26 deg dive)
@pytest.mark.parametrize(("mode", "value", "want"), [(2, 0.04, 0.04), (2, -0.05, -0.05),
                                                      (3, 0.07, math.atan(0.63 * math.sin(0.07)))])
def test_use_heading_roll_and_battroll(tmp_path: Path, mode: int, value: float, want: float) -> None:
    p = _mission(tmp_path, f"""
behavior: set_heading
  b_arg: use_heading(bool) {mode}
  b_arg: heading_value(X) {value}
  b_arg: start_when(enum) 0
  b_arg: stop_when(enum) 5
""" + YO)
    f = fly(parse_mission(p), lat_deg=54.0, lon_deg=7.0, duration_s=2400.0, vehicle="slocum-g2")
    dive, climb = _roll_by_phase(f, 600.0, 2400.0)
    # held on the dive and on the climb, although a fin banks the glider the other way on each
    assert dive == pytest.approx(want, abs=0.01)
    assert climb == pytest.approx(want, abs=0.01)
    assert f.interpreter.vars.get("c_roll") == pytest.approx(want)
    # with the fin alone (use_heading 4, 0 rad) it flies level
    text = p.read_text().replace(f"use_heading(bool) {mode}", "use_heading(bool) 4")
    level = fly(parse_mission(_mission(tmp_path, text.replace(f"heading_value(X) {value}", "heading_value(X) 0"),
                                       "level")), lat_deg=54.0, lon_deg=7.0, duration_s=1200.0, vehicle="slocum-g2")
    assert max(abs(x) for x in _roll_by_phase(level, 600.0, 1200.0)) < 0.003


def test_use_heading_5_relative_to_the_current(tmp_path: Path) -> None:
    p = _mission(tmp_path, """
behavior: set_heading
  b_arg: use_heading(bool) 5
  b_arg: heading_value(X) 3.14159
""")
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    fc.vars.set("m_water_vx", 0.1)  # flowing east
    fc.vars.set("m_water_vy", 0.0)
    fc.cycle(Inputs(t_s=0.0, depth_m=10.0))
    # masterdata: c_heading = heading_value + M_WATER_VEL_DIR: pi + east = west... (with the current)
    assert fc.vars.get("c_heading") == pytest.approx((math.pi / 2 + 3.14159) % (2 * math.pi), abs=1e-4)


def test_utm_waypoint(tmp_path: Path) -> None:
    lat, lon = 54.004, 7.005  # 445 m north, 330 m east of the start, UTM zone 32 U (band U = 20)
    e, n = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(lon, lat)
    p = _mission(tmp_path, f"""
behavior: goto_wpt
  b_arg: stop_when(enum) 7
  b_arg: when_wpt_dist(m) 30
  b_arg: wpt_units(enum) 1
  b_arg: wpt_x(X) {e:.2f}
  b_arg: wpt_y(X) {n:.2f}
  b_arg: utm_zd(byte) 32
  b_arg: utm_zc(byte) 20
""" + YO)
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    fc.cycle(Inputs(t_s=0.0, depth_m=0.3))
    assert fc.vars.get("c_wpt_lat") == pytest.approx(deg_to_ddmm(lat), abs=1e-4)
    assert fc.vars.get("c_wpt_lon") == pytest.approx(deg_to_ddmm(lon), abs=1e-4)
    # zone and band default to the start's: the same waypoint without utm_zd/utm_zc
    p2 = _mission(tmp_path, p.read_text().replace("  b_arg: utm_zd(byte) 32\n  b_arg: utm_zc(byte) 20\n", ""), "t2")
    f = fly(parse_mission(p2), lat_deg=54.0, lon_deg=7.0, duration_s=3600.0, vehicle="slocum-g2")
    assert f.interpreter.waypoints_hit, "never reached the UTM waypoint"
    t_hit = f.interpreter.waypoints_hit[0][0]
    k = int(np.searchsorted(f.t_s, t_hit))
    n = math.radians(f.lat_deg[k] - lat) * 6_371_000.0
    e = math.radians(f.lon_deg[k] - lon) * 6_371_000.0 * math.cos(math.radians(lat))
    assert math.hypot(n, e) < 60  # the glider was there (30 m by its dead reckoning, still water)
    with pytest.raises(MissionError, match="UTM zone 61"):
        Interpreter(parse_mission(_mission(tmp_path, p.read_text().replace("utm_zd(byte) 32", "utm_zd(byte) 61"),
                                           "bad")), lat0_deg=54.0, lon0_deg=7.0).cycle(Inputs(t_s=0, depth_m=0.3))


def _goto(lsw: int, dist: float) -> str:
    return f"""
behavior: goto_list
  b_arg: num_waypoints(nodim) 3
  b_arg: num_legs_to_run(nodim) -2
  b_arg: initial_wpt(enum) 0
  b_arg: list_stop_when(enum) {lsw}
  b_arg: list_when_wpt_dist(m) {dist}
  b_arg: wpt_units_0(enum) 0
  b_arg: wpt_x_0(X) 0
  b_arg: wpt_y_0(X) 400
  b_arg: wpt_units_1(enum) 0
  b_arg: wpt_x_1(X) 400
  b_arg: wpt_y_1(X) 400
  b_arg: wpt_units_2(enum) 0
  b_arg: wpt_x_2(X) 400
  b_arg: wpt_y_2(X) 0
"""


def test_list_stop_when_other_than_7(tmp_path: Path) -> None:
    # 8 (hit): list_when_wpt_dist 1 m is never met; each leg ends as the glider passes the line square to it
    p = _mission(tmp_path, _goto(8, 1.0) + YO, "hit")
    f = fly(parse_mission(p), lat_deg=54.0, lon_deg=7.0, duration_s=7200.0, vehicle="slocum-g2")
    hits = f.interpreter.waypoints_hit
    assert len(hits) == 3
    fc = f.interpreter
    for (t, lat, lon), (wn, we) in zip(hits, [(400, 0), (400, 400), (0, 400)], strict=True):
        n = math.radians(lat - 54.0) * 6_371_000.0
        e = math.radians(lon - 7.0) * 6_371_000.0 * math.cos(math.radians(54.0))
        assert math.hypot(n - wn, e - we) < 120, (t, n, e)  # near it (passed, not within 1 m)
    assert fc.behaviors[0].state is State.COMPLETE  # num_legs_to_run -2: once through the list
    # 5 (never): the first waypoint forever
    p = _mission(tmp_path, _goto(5, 50.0) + YO, "never")
    f = fly(parse_mission(p), lat_deg=54.0, lon_deg=7.0, duration_s=3600.0, vehicle="slocum-g2")
    assert not f.interpreter.waypoints_hit
    assert f.interpreter.vars.get("c_wpt_lat") == pytest.approx(deg_to_ddmm(54.0 + math.degrees(400 / 6_371_000.0)),
                                                                  abs=1e-4)
    # 15 (further than list_when_wpt_dist): 400 m > 100 m, each leg ends at once
    p = _mission(tmp_path, _goto(15, 100.0) + YO, "exceeds")
    fc = Interpreter(parse_mission(p), lat0_deg=54.0, lon0_deg=7.0)
    for k in range(3):
        fc.cycle(Inputs(t_s=4.0 * k, depth_m=0.3))
    assert len(fc.waypoints_hit) == 3
    with pytest.raises(MissionError, match="list_stop_when 0 is not a stop condition"):
        Interpreter(parse_mission(_mission(tmp_path, _goto(0, 10.0), "zero")), lat0_deg=54.0, lon0_deg=7.0)


DRIFT = """
behavior: surface
  b_arg: start_when(enum) 0
  b_arg: end_action(enum) 3
  b_arg: end_wpt_dist(m) 100
  b_arg: gps_wait_time(s) 120
  b_arg: printout_cycle_time(sec) 60
behavior: goto_wpt
  b_arg: wpt_units(enum) 0
  b_arg: wpt_x(X) 0
  b_arg: wpt_y(X) 0
"""


def _at_surface(fc: Interpreter, con: Console | None, t0: float, t1: float, drift_m_s: float) -> tuple[float, str]:
    """Surface cycles from t0 to t1 drifting north at drift_m_s (GPS fixes); the console's screen."""
    screen = ""
    t = t0
    while t < t1:
        lat = 54.0 + math.degrees(drift_m_s * t / 6_371_000.0)
        fc.cycle(Inputs(t_s=t, depth_m=0.2, gps=(lat, 7.0)))
        if con is not None:
            screen += con.cycle().decode("latin-1")
        t += 4.0
    return t, screen


def test_end_action_3_drifts_until_end_wpt_dist(tmp_path: Path) -> None:
    # masterdata: "end_action == 3 ==> stop when m_dist_to_wpt > end_wpt_dist": the glider stays at the
    # surface, drifting, until the current has carried it end_wpt_dist from its waypoint
    fc = Interpreter(parse_mission(_mission(tmp_path, DRIFT)), lat0_deg=54.0, lon0_deg=7.0)
    con = Console(fc, tmp_path, vehicle="unit_test")
    _, screen = _at_surface(fc, con, 0.0, 2000.0, 0.1)
    ph = fc.surface_phases[0]
    # the pilot sees why the glider stays up, and how far it has drifted at each reprint
    assert "Drifting until 100 m from the waypoint (now 6 m)" in screen  # 64 s at 0.1 m/s
    assert "Drifting until 100 m from the waypoint (now 96 m)" in screen
    assert "resumes by itself" not in screen
    # 100 m at 0.1 m/s: 1000 s from the start (dialog from ~64 s, the 60 s postfix wait)
    assert ph["dialog"] == pytest.approx(64.0, abs=8)
    assert ph["dialog_end"] == pytest.approx(1000.0, abs=8)
    assert ph["final_fix"] == pytest.approx(ph["dialog_end"] + 4.0, abs=0.1)
    # and it was not taken for end_action 2 (resume at once) or 1 (keystroke_wait_time 300 s)
    assert ph["dialog_end"] - ph["dialog"] > 600


def test_dialog_reprinted_every_printout_cycle_time_on_the_console(tmp_path: Path) -> None:
    text = DRIFT.replace("end_action(enum) 3", "end_action(enum) 1").replace(
        "  b_arg: end_wpt_dist(m) 100\n", "  b_arg: keystroke_wait_time(s) 300\n")
    fc = Interpreter(parse_mission(_mission(tmp_path, text)), lat0_deg=54.0, lon0_deg=7.0)
    # end_action 1: waits keystroke_wait_time (300 s) for ^C, then resumes by itself
    con = Console(fc, tmp_path, vehicle="unit_test")
    _, screen = _at_surface(fc, con, 0.0, 600.0, 0.0)
    prints = screen.count("Glider unit_test at surface.")
    t_first = fc.dialog_prints[0]
    # printed at t_first, then every 60 s while waiting for ^C: t_first + 60 ... + 240 (300 s: resumed)
    first = [t for t in fc.dialog_prints if t < fc.surface_phases[0]["dialog_end"]]
    assert first == pytest.approx([t_first + 60.0 * k for k in range(5)], abs=4.0)
    assert prints == len(fc.dialog_prints) and len(fc.surface_phases) == 2  # start_when 0: up again at once
    # each print counts down to the resume
    waits = [float(x.split()[1]) for x in screen.split("resumes by itself")[1:]]
    assert waits[:6] == pytest.approx([300, 240, 180, 120, 60, 300], abs=4.0)
