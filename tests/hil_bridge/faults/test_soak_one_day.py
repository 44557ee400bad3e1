"""The soak, one simulated day (the week is `hil-bridge bench --only soak`): `hil-bridge run soak --max-speed` as a
separate process, the soak fault cycle (device_profiles/faults/soak.toml) repeating every six hours, the loopback
flight computer flying its box mission round and round.

What must hold: the run completes the day without an error; every fault kind of the cycle is injected; every port
balances (bytes written = read by the flight computer + dropped); decode errors only on ports that had byte faults;
the flight computer reopened the port the fault unplugged and kept flying (laps, surfacings, fixes), and it
climbed early only inside a false-bottom window.
Cost: one run of 86 400 simulated seconds: about 1.5 min on an idle 2-core machine (the loopback rig runs at
rtf 600-950 at max speed), 5-15 min when the machine is shared (rtf 100-250 measured here); hence its own timeout.
Set HIL_SOAK_JSON=PATH to keep its figures.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from hil_bridge.benchmarks.soak import SOAK_FAULTS, soak
from hil_bridge.faults.script import load_fault_script


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_one_simulated_day_of_faults_balances_and_the_flight_computer_flies_on() -> None:
    r = soak(1.0, sample_s=2.0)
    if out := os.environ.get("HIL_SOAK_JSON"):
        Path(out).write_text(json.dumps(r, indent=1))
    assert r.get("soak_error") is None, r
    assert r["soak_complete"] and r["soak_ended_by"] == "duration"
    kinds = {f.fault for f in load_fault_script(SOAK_FAULTS).faults}
    by = r["soak_faults_by_kind"]
    assert set(by) == kinds and all(n > 0 for n in by.values()), by
    bad = {p: c for p, c in r["soak_conservation"].items() if c["balance"] != 0}
    assert not bad, bad
    assert r["soak_decode_errors_unexplained"] == 0
    m = r["soak_mission"]
    assert m["laps"] >= 5 and m["surfacings"] >= 20
    # a false bottom makes the glider climb early only when it is diving then (in max mode the phase at each
    # window moves with the machine: 0-2 of the day's 4 windows, 7 of 28 in a week), so the reaction itself is
    # test_faults_end_to_end's; here: the flight computer never climbs early without a false bottom
    script = load_fault_script(SOAK_FAULTS)
    assert script.repeat_s is not None
    fb = [(f.at_s + k * script.repeat_s, f.at_s + k * script.repeat_s + f.for_s) for f in script.faults
          if f.fault == "altimeter_false_bottom" for k in range(round(86400 / script.repeat_s))]
    climbs = m["early_climbs_t_s"]
    assert len(climbs) == m["early_climbs"] <= len(fb)
    assert all(any(a <= t <= b + 8.0 for a, b in fb) for t in climbs), (climbs, fb)  # within two 4 s cycles
    assert r["soak_fc_hangups"] == {"pressure": 4}  # port_cycle every 6 h: hung up on, reopened, read on
