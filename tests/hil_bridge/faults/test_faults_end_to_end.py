"""End to end: `hil-bridge run --faults` on the loopback rig, in lockstep (repeatable to the byte).

These need the run loop to build the fault peer (hil_bridge.faults.peer in PEER_MODULES, issue 8's loop):
until then `hil-bridge run` has no --faults option and they skip, saying so.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import pytest

from hil_bridge.cli import main


def _run_has_faults_option() -> bool:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        main(["run", "--help"])
    return "--faults" in out.getvalue()


pytestmark = pytest.mark.skipif(not _run_has_faults_option(),
                                reason="hil-bridge run has no --faults yet: the fault peer is not registered in "
                                       "hil_bridge.run.registry.PEER_MODULES (the lead wires it with the peer loop)")

SCRIPT = """
[[fault]]
at = "0s"
for = "2m"
on = "gps"
fault = "gps_denial"

[[fault]]
at = "4m"
for = "1m"
on = "dvl"
fault = "bit_flips"
rate = 0.001

[[fault]]
at = "8m"
for = "1m"
on = "altimeter"
fault = "altimeter_false_bottom"
range_m = 3.0
"""
WINDOWS = {"gps_denial": (0.0, 120.0), "bit_flips": (240.0, 300.0), "altimeter_false_bottom": (480.0, 540.0)}


def _fly(tmp_path: Path, tag: str) -> tuple[dict, list[dict[str, str]]]:  # type: ignore[type-arg]
    script = tmp_path / "faults.toml"
    script.write_text(SCRIPT)
    cap, summary = tmp_path / f"cap-{tag}", tmp_path / f"summary-{tag}.json"
    rc = main(["run", "loopback", "--lockstep", "--seed", "3", "--duration", "12m", "--faults", str(script),
               "--capture", str(cap), "--summary", str(summary), "--run-dir", str(tmp_path / f"run-{tag}")])
    assert rc == 0
    rows = list(csv.DictReader((cap / "faults.csv").open()))
    return json.loads(summary.read_text()), rows


def test_faults_land_where_scripted_and_the_flight_computer_survives(tmp_path: Path) -> None:
    s, rows = _fly(tmp_path, "a")
    assert s.get("error") is None
    by = s["faults"]["by_fault"]
    assert by["gps_denial"] > 0 and by["bit_flips"] > 0 and by["altimeter_false_bottom"] > 0
    for r in rows:
        a, b = WINDOWS[r["fault"]]
        assert a <= float(r["t_s"]) < b, r
    # damaged bytes are caught by the checksum and counted, only on the port that had them
    assert s["streams"]["dvl"]["decode_errors"] > 0
    assert all(v["decode_errors"] == 0 for k, v in s["streams"].items() if k != "dvl")
    _, rows2 = _fly(tmp_path, "b")
    assert rows2 == rows  # one seed, one injection
