"""The soak benchmark's measuring pieces (the week-long run itself is `hil-bridge bench --only soak`)."""

from __future__ import annotations

import os
import subprocess
import sys

from hil_bridge.benchmarks.soak import SOAK_FAULTS, conservation, tree_rss_kb, unexplained_decode_errors
from hil_bridge.faults.peer import rig_ports
from hil_bridge.faults.script import load_fault_script
from hil_bridge.rig import load_rig


def test_rss_of_a_process_tree_counts_the_children() -> None:
    mine = tree_rss_kb(os.getpid())
    assert mine > 1000
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        assert tree_rss_kb(os.getpid()) > mine
    finally:
        assert child.stdin is not None
        child.stdin.close()
        child.wait(10)
    assert tree_rss_kb(child.pid) == 0  # gone


def test_conservation_balances_or_names_what_is_missing() -> None:
    # 90 accepted by the port (10 of them flushed unread when the reader reopened it), 10 refused
    gps = {"bytes": 90, "bytes_read": 80, "dropped_bytes": 10, "flushed_bytes": 10, "decode_errors": 0}
    s = {"streams": {"gps": gps, "dvl": {"bytes": 100, "dropped_bytes": 0, "decode_errors": 2}}}
    c = conservation(s)
    assert c["gps"] == {"written": 100, "read": 80, "dropped": 20, "balance": 0}
    gps["bytes_read"] = 79
    assert conservation(s)["gps"]["balance"] == 1  # a byte lost without a count shows
    assert c["dvl"]["balance"] is None and c["dvl"]["missing"] == ["bytes_read"]
    assert unexplained_decode_errors(s) == 2
    s["faults"] = {"windows": [{"on": "dvl", "fault": "bit_flips", "injected": 3}]}
    assert unexplained_decode_errors(s) == 0
    s["faults"] = {"windows": [{"on": "dvl", "fault": "dvl_bottom_loss", "injected": 3}]}
    assert unexplained_decode_errors(s) == 2  # a sample-level fault makes valid messages: no excuse


def test_the_soak_fault_cycle_fits_the_loopback_rig() -> None:
    script = load_fault_script(SOAK_FAULTS)
    script.check_targets(rig_ports(load_rig("loopback")))
    assert script.repeat_s == 6 * 3600
    assert {f.level for f in script.faults} == {"sample", "byte", "link"}
