"""`hil-bridge run slocum --mission PATH.mi`: the shipped rig names no environment and no start, the run is
placed at the mission's position over a flat seabed, and the real missions fly through the run loop
(hil_bridge/run/loop.py) on the rig's real ptys: nsb3 as a subprocess of the CLI, spiral, MIT inibox02 and
backse01 in process (the same RunLoop, built by hil_bridge.run.build.build_run)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.links.extctl import ddmm_to_deg
from hil_bridge.rig import load_rig
from hil_bridge.run.build import build_run
from hil_bridge.run.loop import RunLoop
from hil_bridge.run.options import RunOptions
from hil_bridge.timing import Mode

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "real" / "slocum"
COMET = DATA / "glidersim" / "comet"
MIT = DATA / "mit-mers-slocum_glider"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="the real Slocum files are absent")
HOME = (41.507, -70.737)  # device_profiles/flight_computers/slocum.toml slocum.home_*


def _options(tmp_path: Path, mission: Path, sets: tuple[str, ...] = (), duration_s: float | None = None) -> RunOptions:
    return RunOptions(mode=Mode.MAX, duration_s=duration_s, run_dir=tmp_path, progress=False,
                      extra={"mission": str(mission), "slocum_set": list(sets)}, log=lambda s: None)


def _fly(tmp_path: Path, mission: Path, sets: tuple[str, ...] = (), duration_s: float | None = None
         ) -> tuple[dict[str, Any], Any]:
    built = build_run(load_rig("slocum"), _options(tmp_path, mission, sets, duration_s))
    loop = RunLoop(built.source, built.peers, built.context, duration_s=duration_s, announce_wait=False)
    return loop.run(), built


def test_the_slocum_rig_names_no_place() -> None:
    rig = load_rig("slocum")
    assert rig.environment is None and rig.start is None and rig.seabed_depth_m == 1000.0
    assert rig.flight_computer is not None and rig.flight_computer.profile.link.value == "slocum"


@pytest.mark.parametrize(("body", "msg"), [
    ("", r"r\.toml: environment: expected an environment profile name .*link = \"slocum\""),
    ('environment = "conception_bay"\n', r"r\.toml: vehicle\.start: expected a table"),
    ('environment = "conception_bay"\nseabed_depth_m = -3\n', r"r\.toml: seabed_depth_m: expected a number in"),
])
def test_other_rigs_still_need_a_place(tmp_path: Path, body: str, msg: str) -> None:
    p = tmp_path / "r.toml"
    p.write_text(body + '[vehicle]\nprofile = "slocum-hybrid"\n[flight_computer]\nprofile = "generic-line"\n'
                 'port = "pty://ttyFC"\n')
    with pytest.raises(ConfigError, match=msg):
        load_rig(p)


@needs_data
def test_placed_at_the_missions_position_over_a_flat_seabed(tmp_path: Path) -> None:
    nsb3 = build_run(load_rig("slocum"), _options(tmp_path, COMET / "nsb3" / "missions" / "nsb3.mi"))
    f = nsb3.context.frame
    assert (f.lat0_deg, f.lon0_deg) == pytest.approx((54 + 33.5 / 60, 7 + 13.0 / 60))  # goto_l10.ma's first
    assert nsb3.spec.rig.start is not None and nsb3.spec.rig.start.depth_m == pytest.approx(0.3)
    assert nsb3.source.seabed is not None and nsb3.source.seabed.depth(5000.0, -3000.0) == 1000.0
    assert nsb3.source.world.vehicles["glider"].eta[:2] == pytest.approx([0.0, 0.0], abs=1e-6)
    # LMC waypoints only: the profile's home; backse01 with --set a/b: the backseat's waypoint
    box = build_run(load_rig("slocum"), _options(tmp_path, MIT / "bear/flight/missions/inibox02.mi"))
    assert (box.context.frame.lat0_deg, box.context.frame.lon0_deg) == pytest.approx(HOME)
    bs = build_run(load_rig("slocum"), _options(tmp_path, MIT / "backse01" / "backse01.mi",
                                                ("u_mission_param_a=-7044.22", "u_mission_param_b=4130.42")))
    assert (bs.context.frame.lat0_deg, bs.context.frame.lon0_deg) == pytest.approx(
        (ddmm_to_deg(4130.42), ddmm_to_deg(-7044.22)))
    for b in (nsb3, box, bs):
        for p in b.peers:
            p.close()


@needs_data
@pytest.mark.timeout(300)
def test_cli_flies_nsb3_to_its_planned_limit(tmp_path: Path) -> None:
    """nsb3 has no overtime (-1): it flies until the pilot stops it; 4 h covers its 3 h surfacing."""
    summary = tmp_path / "s.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "slocum", "--mission",
                        str(COMET / "nsb3" / "missions" / "nsb3.mi"), "--duration", "4h", "--no-progress",
                        "--summary", str(summary)], capture_output=True, text=True, env=env, timeout=280)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(summary.read_text())
    assert s["error"] is None and s["ended_by"] == "duration" and s["sim_seconds"] == 14400.0
    sl = s["slocum"]
    assert sl["mission"] == "nsb3" and sl["mode"] == "running"
    # surface every 3 h (start_when 9, when_secs 10800): once, a little after 10800 s (on the climb)
    assert [x["because"] for x in sl["surfacings"]] == ["every when_secs since the last surfacing"]
    assert 10800 <= sl["surfacings"][0]["t_s"] <= 10800 + 600
    assert sl["inflections"] >= 10 and sl["science_switches"] > 0 and s["seabed_contacts"] == 0
    assert set(s["ports"]) >= {"gps", "pressure", "altimeter", "dvl", "extctl", "console"}


@needs_data
@pytest.mark.timeout(300)
def test_spiral_flies_its_fixed_fin_through_the_loop(tmp_path: Path) -> None:
    """spiral has no overtime either: 3.5 h covers its 3 h surfacing."""
    s, built = _fly(tmp_path, COMET / "spiral" / "missions" / "spiral.mi", duration_s=3.5 * 3600)
    assert s["error"] is None and s["ended_by"] == "duration"
    fc = next(p for p in built.peers if p.name == "slocum").interpreter
    assert fc.vars.get("c_fin") == pytest.approx(0.2)  # set_heading use_heading 4: fin 0.2 rad
    assert len([1 for _, _, diving in fc.inflections if diving]) >= 5
    # every 3 h: the surface behaviour takes over at 10800 s and the glider is up after its climb from 50 m
    assert [10800 <= x["t_s"] <= 10800 + 600 for x in s["slocum"]["surfacings"]] == [True]
    assert not [e for e in fc.events if e.kind == "abort"]


@needs_data
@pytest.mark.timeout(300)
def test_inibox02_flies_its_box_and_quits_through_the_loop(tmp_path: Path) -> None:
    s, built = _fly(tmp_path, MIT / "bear/flight/missions/inibox02.mi")
    assert s["error"] is None and "end_action 0: quit" in s["ended_by"]
    fc = next(p for p in built.peers if p.name == "slocum").interpreter
    assert [e.data["index"] for e in fc.events if e.kind == "waypoint"] == [0, 1, 2, 3]
    assert s["sim_seconds"] < 3600 and s["slocum"]["waypoints_hit"] == 4


@needs_data
@pytest.mark.timeout(400)
def test_backse01_runs_to_its_overtime_abort_through_the_loop(tmp_path: Path) -> None:
    sets = ("u_mission_param_c=20", "u_mission_param_d=3", "u_mission_param_e=3", "u_mission_param_f=-0.45",
            "u_mission_param_h=0.45", "u_mission_param_j=1.0")
    s, built = _fly(tmp_path, MIT / "backse01" / "backse01.mi", sets)
    assert s["error"] is None and s["ended_by"] == "mission aborted: MS_ABORT_OVERTIME"
    assert 43200 <= s["sim_seconds"] <= 43200 + 600  # overtime 43200 s
    g = built.source.glider
    assert math.hypot(float(g.eta[0]), float(g.eta[1])) > 1000  # it flew (heading u_mission_param_j)
