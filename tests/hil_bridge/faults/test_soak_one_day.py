"""The soak, one simulated day (the week is `hil-bridge bench --only soak`): `hil-bridge run soak --max-speed` as a
separate process, the soak fault cycle (device_profiles/faults/soak.toml) repeating every six hours, the loopback
flight computer flying its box mission round and round.

What must hold: the run completes the day without an error; every fault kind of the cycle is injected; every port
balances (bytes written = read by the flight computer + dropped); decode errors only on ports that had byte faults;
the flight computer reopened the port the fault unplugged and kept flying (laps, surfacings, fixes).
Cost: one run of 86 400 simulated seconds, about 1.5-5 min here depending on the machine's load (rtf 300-950).
"""

from __future__ import annotations

import pytest

from hil_bridge.benchmarks.soak import SOAK_FAULTS, soak
from hil_bridge.faults.script import load_fault_script


@pytest.mark.slow
def test_one_simulated_day_of_faults_balances_and_the_flight_computer_flies_on() -> None:
    r = soak(1.0, sample_s=2.0)
    assert r.get("soak_error") is None, r
    assert r["soak_complete"] and r["soak_ended_by"] == "duration"
    kinds = {f.fault for f in load_fault_script(SOAK_FAULTS).faults}
    by = r["soak_faults_by_kind"]
    assert set(by) == kinds and all(n > 0 for n in by.values()), by
    bad = {p: c for p, c in r["soak_conservation"].items() if c["balance"] != 0}
    assert not bad, bad
    assert r["soak_decode_errors_unexplained"] == 0
    m = r["soak_mission"]
    assert m["laps"] >= 5 and m["surfacings"] >= 20 and m["early_climbs"] >= 1
    assert r["soak_fc_hangups"] == {"pressure": 4}  # port_cycle every 6 h: hung up on, reopened, read on
