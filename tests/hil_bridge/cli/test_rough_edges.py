"""What a new user trips over first (issue 14): each case run as the user would, through the real CLI
in a subprocess where the behaviour is about the process (exit status, stdout, files left behind)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
TOOLS = sorted((REPO / "tools").glob("*.py"))


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


def test_python_dash_m_hil_bridge_is_the_cli() -> None:
    r = subprocess.run([sys.executable, "-m", "hil_bridge", "--help"], capture_output=True, text=True,
                       env=_env(), timeout=60)
    assert r.returncode == 0, r.stderr
    assert "usage: hil-bridge" in r.stdout and "profiles" in r.stdout


def test_a_reader_that_goes_away_is_not_a_traceback() -> None:
    """`hil-bridge profiles list | head`: the pipe closes before we finish writing (here: before we start)."""
    rd, wr = os.pipe()
    os.close(rd)
    try:
        r = subprocess.run([sys.executable, "-m", "hil_bridge", "profiles", "list"], stdout=wr,
                           stderr=subprocess.PIPE, text=True, env=_env(), timeout=60)
    finally:
        os.close(wr)
    assert "Traceback" not in r.stderr and "BrokenPipeError" not in r.stderr, r.stderr
    assert r.returncode == 0


@pytest.mark.parametrize("tool", TOOLS, ids=[t.name for t in TOOLS])
def test_every_tool_has_help_and_writes_nothing(tool: Path, tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, str(tool), "--help"], capture_output=True, text=True, cwd=tmp_path,
                       env=_env(), timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage:")
    assert list(tmp_path.iterdir()) == []  # make_demo_dem.py used to write a 170 kB file named --help


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    from hil_bridge.cli import main

    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_emit_can_instrument_to_a_wrong_suffix_leaves_nothing(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = _cli(["emit", "garmin-gps19x-n2k", "--duration", "5s", "--out", str(tmp_path / "foo.nmea"),
                       "--truth", str(tmp_path / "t.csv")], capsys)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for suffix in (".asc", ".blf", ".csv", ".log", ".trc"):
        assert suffix in err
    assert list(tmp_path.iterdir()) == []  # no --truth file, no half-written output


def test_emit_can_instrument_to_a_python_can_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import can

    rc, _, err = _cli(["emit", "garmin-gps19x-n2k", "--duration", "5s", "--out", str(tmp_path / "foo.asc")], capsys)
    assert rc == 0, err
    msgs = list(can.ASCReader(str(tmp_path / "foo.asc")))
    assert len(msgs) > 10


def test_emit_and_run_share_the_magnetic_declination_and_the_date(capsys: pytest.CaptureFixture[str]) -> None:
    """The canned dive's RMC variation and date are the default rig's environment's (-17.0 W, 2024)."""
    from hil_bridge.emit.canned_dive import DiveSpec
    from hil_bridge.rig import load_rig
    from sim_core.environment.profile import load_environment

    env = load_environment(load_rig("loopback").environment)
    assert env.start_utc is not None
    dec = env.declination().declination_deg(*env.origin[:2])
    spec = DiveSpec()
    assert spec.declination_deg == dec
    assert spec.start_utc_ns == round(env.start_utc.timestamp()) * 10**9
    rc, out, _ = _cli(["emit", "ublox-m8n", "--duration", "3s"], capsys)
    assert rc == 0
    rmc = next(line for line in out.splitlines() if line[3:6] == "RMC").split(",")
    assert float(rmc[10]) == abs(dec) and rmc[11][0] == ("W" if dec < 0 else "E")
    assert rmc[9] == env.start_utc.strftime("%d%m%y")


@pytest.mark.parametrize(("text", "seconds"), [("1h30m", 5400.0), ("90s", 90.0), ("2h", 7200.0), ("1d", 86400.0),
                                               ("600", 600.0), ("1.5s", 1.5), ("10m30s", 630.0)])
def test_one_duration_syntax(text: str, seconds: float) -> None:
    from hil_bridge.commands.emit import parse_duration as emit_duration
    from hil_bridge.durations import format_duration, parse_duration
    from hil_bridge.rig import parse_duration as rig_duration

    assert parse_duration(text) == emit_duration(text) == rig_duration(text) == seconds
    assert parse_duration(format_duration(seconds)) == seconds


@pytest.mark.parametrize("command", [["run"], ["emit", "ublox-m8n"]])
def test_negative_duration_is_a_clear_error_for_every_command(command: list[str],
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    """``--duration -5m`` reached argparse as an option ("expected one argument"); now the parser says why."""
    rc, out, err = _cli([*command, "--duration", "-5m"], capsys)
    assert rc == 2 and out == ""
    assert err.strip() == f"hil-bridge {command[0]}: --duration: expected a duration > 0 (90s, 10m, 2h or 1h30m), " \
                          "got '-5m'"


def test_bench_prints_codec_us_as_a_table() -> None:
    from hil_bridge.commands.bench import format_figures

    figures = {"codec_us": {f"nmea0183.{m}": {"encode": 10.0 + i, "parse": 50.0 + i}
                            for i, m in enumerate(("GGA", "RMC", "VTG", "ZDA", "GSA", "GST", "GLL", "HDT"))},
               "pd0_encode_us_bt_20cells": 12.5, "nmea_gga_rmc_us": {"ours": 1.0, "pynmeagps": 3.0}}
    lines = format_figures(figures)
    assert max(map(len, lines)) <= 80
    assert lines[0] == "codec_us:" and lines[1].split() == ["encode", "parse"]
    assert lines[2].split() == ["nmea0183.GGA", "10.000", "50.000"]
    assert len(lines) == 2 + 8 + 2
    assert lines[-1].split() == ["nmea_gga_rmc_us", '{"ours":', "1.0,", '"pynmeagps":', "3.0}"]


def test_actuator_plot_units(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The thruster is commanded in % (the protocol's unit) and achieves a thrust in N: two axes, not 'cmd, N'."""
    import matplotlib.figure

    from hil_bridge.plots import run_plots
    from sim_core.environment.geodesy import LocalFrame

    labels: dict[str, list[str]] = {}
    save = matplotlib.figure.Figure.savefig

    def spy(fig: matplotlib.figure.Figure, path: object, *a: object, **k: object) -> None:
        labels[Path(str(path)).name] = [ax.get_ylabel() for ax in fig.axes]
        save(fig, path, *a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    truth = [[float(t), 0, 0, 5, 0, 0, 0, 0, 0, 0, *([0.0] * 10)] for t in range(10)]
    act = [[float(t), 100, 0.01, 0.1, 0.5, 90, 0.009, 0.09, 3.2, 10] for t in range(10)]
    run_plots(tmp_path, truth, act, [], LocalFrame(47.5, -53.0))
    assert labels["actuators.png"] == ["pump (cc)", "battery (mm)", "rudder (deg)", "thruster command (%)",
                                       "thrust (N)"]
