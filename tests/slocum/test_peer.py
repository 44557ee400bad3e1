"""The slocum link kind: profile table validation, run flags, registry, mission placement, the peer's
hooks driven directly (no ports), and console commands that change the mission."""

from __future__ import annotations

import argparse
from pathlib import Path
from types import SimpleNamespace

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.links.profile import LinkKind, load_flight_computer
from hil_bridge.run.registry import LINK_KINDS, PEER_MODULES, link_module
from hil_bridge.slocum import peer as slocum_peer
from hil_bridge.slocum.console import Console
from hil_bridge.slocum.interpreter import Inputs, Interpreter, Mode
from hil_bridge.slocum.mission import parse_mission
from hil_bridge.slocum.peer import SlocumFlightComputer, SlocumSettings, mission_position

from .drive import Driver

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "slocum"
NSB3 = DATA / "glidersim" / "comet" / "nsb3" / "missions" / "nsb3.mi"
MIT = DATA / "mit-mers-slocum_glider"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="the real Slocum files are absent")


def test_profile_and_registry() -> None:
    prof = load_flight_computer("slocum")
    assert prof.link is LinkKind.SLOCUM and prof.control_period_s == 4.0
    assert prof.settings["extctl_flow"] == "auto"
    assert LINK_KINDS["slocum"] == "hil_bridge.slocum.peer" and "hil_bridge.slocum.peer" in PEER_MODULES
    assert link_module("slocum") is slocum_peer


@pytest.mark.parametrize(("table", "msg"), [
    ({"battpos_trim_in": "x"}, "p.toml: slocum.battpos_trim_in: expected a finite number"),
    ({"firmware": "g9"}, "slocum.firmware: expected one of ini0"),
    ({"extctl_flow": "fast"}, "slocum.extctl_flow: expected 'auto', 'plain' or 'go'"),
    ({"colour": 1}, "slocum.colour: no such key"),
    ({"stay_in_gliderdos": 1}, "expected true or false"),
])
def test_settings_errors_are_one_line(table: dict[str, object], msg: str) -> None:
    with pytest.raises(ConfigError, match=msg):
        SlocumSettings.from_table(table, "p.toml", Path("."))


def test_run_flags(tmp_path: Path) -> None:
    p = argparse.ArgumentParser()
    slocum_peer.add_arguments(p)
    a = p.parse_args(["--mission", "x.mi", "--set", "u_mission_param_c=20", "--set", "U_MISSION_PARAM_D=3"])
    s = SlocumSettings.from_table({"mission": "other.mi"}, "p.toml", tmp_path, mission=a.mission, sets=a.slocum_set)
    assert s.mission == Path("x.mi") and s.sets == {"u_mission_param_c": 20.0, "u_mission_param_d": 3.0}
    assert SlocumSettings.from_table({"mission": "m/a.mi"}, "p.toml", tmp_path).mission == tmp_path / "m/a.mi"
    with pytest.raises(ConfigError, match="--set 'c_x': expected NAME=VALUE"):
        SlocumSettings.from_table({}, "p.toml", tmp_path, sets=["c_x"])
    with pytest.raises(ConfigError, match="needs a mission"):
        SlocumFlightComputer("slocum", SlocumSettings.from_table({}, "p.toml", tmp_path))
    # --mission on a rig whose flight computer is not slocum: refused in one line
    spec = SimpleNamespace(options=SimpleNamespace(extra={"mission": "x.mi"}), extra={},
                           rig=SimpleNamespace(flight_computer=None))
    with pytest.raises(ConfigError, match="--mission and --set need a rig"):
        slocum_peer.make_peers(spec)  # type: ignore[arg-type]


@needs_data
def test_make_link_and_mission_position(tmp_path: Path) -> None:
    fc_spec = SimpleNamespace(profile=load_flight_computer("slocum"), port="pty://ttyBS", loopback=False)
    spec = SimpleNamespace(options=SimpleNamespace(extra={}), extra={"mission": str(NSB3),
                                                                      "slocum_set": ["u_mission_param_c=7"]})
    peer = slocum_peer.make_link(spec, fc_spec)  # type: ignore[arg-type]
    assert isinstance(peer, SlocumFlightComputer)
    assert peer.settings.extctl_port == "pty://ttyBS" and peer.settings.sets == {"u_mission_param_c": 7.0}
    assert peer.settings.config.cycle_s == 4.0
    lat, lon = mission_position(parse_mission(NSB3)) or (0, 0)
    assert lat == pytest.approx(54 + 33.5 / 60) and lon == pytest.approx(7 + 13.0 / 60)
    assert mission_position(parse_mission(MIT / "bear/flight/missions/inibox02.mi")) is None  # LMC only


@needs_data
def test_peer_hooks_fly_nsb3_and_summarise(tmp_path: Path) -> None:
    s = SlocumSettings.from_table({"battpos_trim_in": 0.41}, "p.toml", tmp_path, mission=str(NSB3))
    peer = SlocumFlightComputer("slocum", s, load_flight_computer("slocum"))
    drv = Driver(peer, tmp_path, lat=54.3, lon=7.4, water_depth_m=40.0, vehicle="comet")
    for _ in range(400):
        drv.cycle()
    assert peer.acked_ns == drv.t_ns - drv.period_ns
    assert max(drv.depth) > 30.0 and peer.holds(drv.t_ns) is None
    summ = peer.summary()["slocum"]
    assert summ["mission"] == "nsb3" and summ["inflections"] >= 2 and summ["ended"] is None
    drv.end()


@needs_data
def test_console_loadmission_and_sequence(tmp_path: Path) -> None:
    root = DATA / "glidersim" / "comet" / "nsb3"
    fc = Interpreter(None, lat0_deg=54.3, lon0_deg=7.4)
    con = Console(fc, root)
    out = con.feed(b"ls missions\r")
    assert b"nsb3.mi" in out
    assert b"GliderDOS I -3 >" in out
    assert b"no such mission" in con.feed(b"run helgo.mi\r")
    con.feed(b"sequence nsb3.mi(2)\r")
    assert fc.mode is Mode.RUNNING and fc.mission is not None and len(fc.sequence) == 1
    fc.cycle(Inputs(t_s=0.0, depth_m=0.2, gps=(54.3, 7.4)))
    assert b"run: a mission is running" in con.feed(b"run nsb3.mi\r")
    assert b"exit: end the mission first" in con.feed(b"exit\r")
    assert b"surfac10.ma" not in con.feed(b"type nothere.ma\r")
    assert b"behavior_name=Yo" in con.feed(b"type yo10.ma\r")
    spiral = DATA / "glidersim" / "comet" / "spiral" / "missions" / "spiral.mi"
    con.root = spiral.parent.parent
    fc.dialog = fc.behaviors[3]  # type: ignore[assignment]  # as if at the surface dialog
    con.feed(b"loadmission spiral.mi\r")
    assert fc.mission.name == "spiral" and fc.dialog is None  # flies the new one from the next dive
