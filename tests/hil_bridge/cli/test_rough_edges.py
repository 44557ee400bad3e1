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
