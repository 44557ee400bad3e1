"""``hil-bridge rig show`` prints the rig's [telemetry] and [replay] tables, read from the rig file itself."""

from __future__ import annotations

import subprocess
import sys
import tomllib

from hil_bridge.paths import PROFILES_DIR


def _show(name: str) -> str:
    out = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "rig", "show", name], capture_output=True,
                         text=True, timeout=120, check=True)
    return out.stdout


def test_the_sheet_shows_the_telemetry_and_replay_tables_of_the_rig() -> None:
    raw = tomllib.loads((PROFILES_DIR / "rigs" / "loopback-live.toml").read_text())
    text = _show("loopback-live")
    tel = text[text.index("  telemetry:"):]
    assert f"keys hil/{raw.get('name', 'loopback-live')}/..." in tel
    assert f"states at {raw['telemetry']['state_rate_hz']:g} Hz" in tel
    assert f"Foxglove live view on ws://127.0.0.1:{raw['telemetry']['foxglove']}" in tel
    for topic, inst in raw["replay"]["map"].items():
        assert f"    {topic} -> {inst}" in text


def test_a_rig_without_the_tables_prints_neither() -> None:
    text = _show("ardusub-sitl")
    assert "telemetry:" not in text and "replay map" not in text
