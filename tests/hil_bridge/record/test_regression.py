"""Flight-software regression, end to end with real processes: a lockstep run of the loopback mission is
captured; ``hil-bridge replay --lockstep`` feeds the capture to a fresh loopback flight computer (a separate
process on real ptys) and compares its commands with the recorded ones. Identical software passes (exit 0),
a changed heading gain fails (exit 1) naming the first divergence; the same through a bag that the replay
itself recorded (``--record``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hil_bridge.links.line_protocol import ActuatorCommand
from hil_bridge.replay.regression import compare, parse_tolerances

REPO = Path(__file__).resolve().parents[3]


def _cli(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil_bridge.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


@pytest.fixture(scope="module")
def capture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("lockstep")
    p = _cli("run", "loopback", "--lockstep", "--duration", "3m", "--capture", str(tmp / "cap"), "--run-dir",
             str(tmp / "run"), "--no-progress", "--summary", str(tmp / "s.json"))
    assert p.returncode == 0, p.stderr[-2000:]
    return tmp / "cap"


def test_identical_flight_software_passes_and_a_changed_gain_fails(capture: Path, tmp_path: Path) -> None:
    same = _cli("replay", str(capture), "loopback", "--lockstep", "--run-dir", str(tmp_path / "a"),
                "--record", str(tmp_path / "replayed"))
    assert same.returncode == 0, same.stdout[-2000:] + same.stderr[-2000:]
    assert "45 commands compared, 0 missing, 0 extra: PASS" in same.stdout
    changed = _cli("replay", str(capture), "loopback", "--lockstep", "--run-dir", str(tmp_path / "b"),
                   "--fc-set", "heading_gain=0.8")
    assert changed.returncode == 1, changed.stdout[-2000:] + changed.stderr[-2000:]
    assert "FAIL" in changed.stdout
    assert "first divergence at t=" in changed.stdout and "rudder_deg" in changed.stdout
    # the bag the first replay recorded is itself a reference: replaying it passes and fails the same way
    again = _cli("replay", str(tmp_path / "replayed"), "loopback", "--lockstep", "--run-dir", str(tmp_path / "c"))
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    assert "PASS" in again.stdout
    worse = _cli("replay", str(tmp_path / "replayed"), "loopback", "--lockstep", "--run-dir", str(tmp_path / "d"),
                 "--fc-set", "heading_gain=0.8", "--tolerance", "rudder_deg=0.5")
    assert worse.returncode == 1 and "rudder_deg" in worse.stdout
    loose = _cli("replay", str(tmp_path / "replayed"), "loopback", "--lockstep", "--run-dir", str(tmp_path / "e"),
                 "--fc-set", "heading_gain=0.8", "--tolerance", "rudder_deg=90")
    assert loose.returncode == 0, loose.stdout[-2000:]


def test_compare_reports_first_divergence_worst_field_and_missing() -> None:
    rec = {t: ActuatorCommand(k, t, -200.0, 12.0, float(k), 0.0) for k, t in enumerate(range(4000, 40001, 4000))}
    same = compare(rec, dict(rec))
    assert same.passed and same.compared == 10
    new = dict(rec)
    new[12000] = ActuatorCommand(2, 12000, -200.0, 12.0, 2.5, 0.0)
    new[20000] = ActuatorCommand(4, 20000, -150.0, 12.0, 4.0, 0.0)
    del new[40000]
    r = compare(rec, new, parse_tolerances(["rudder_deg=0.1"]))
    assert not r.passed
    assert r.first == (12000, "rudder_deg", 2.0, 2.5)
    assert r.worst["pump_cc"].diff == 50.0 and r.worst["pump_cc"].t_ms == 20000
    assert r.missing == [40000]
    assert any("first missing answer: tick t=40.000 s" in line for line in r.lines())
