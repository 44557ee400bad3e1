"""The soak benchmark's measuring pieces (the week-long run itself is `hil-bridge bench --only soak`)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

from hil_bridge.benchmarks.soak import (
    SOAK_FAULTS,
    RssSample,
    conservation,
    rss_points,
    tree_rss_kb,
    unexplained_decode_errors,
)
from hil_bridge.faults.peer import rig_ports
from hil_bridge.faults.script import load_fault_script
from hil_bridge.loopback.supervisor import TrueTrack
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


def test_memory_points_are_taken_at_simulated_times_with_both_processes_running() -> None:
    h = 3600.0
    samples = [
        RssSample(1.0, None, 200_000, 0),          # start-up: no flight computer yet
        RssSample(5.0, 0.5 * h, 270_000, 0),       # its status is there, its process not sampled yet
        RssSample(6.0, 0.9 * h, 271_000, 47_000),
        RssSample(7.0, 1.2 * h, 272_000, 47_000),  # the first at or after 1 h
        RssSample(9.0, 6.0 * h, 274_000, 47_100),
        RssSample(20.0, 23.9 * h, 275_000, 47_100),  # the last with the flight computer running
        RssSample(21.0, 24.0 * h, 250_000, 0),     # closing: the flight computer has exited
    ]
    r = rss_points(samples, 24 * h)
    assert list(r["soak_rss"]) == ["1h", "6h", "end"]  # 1 d is the run's end: reported as "end" only
    assert r["soak_rss"]["1h"] == {"sim_h": 1.2, "wall_s": 7.0, "bridge_mb": 265.6, "fc_mb": 45.9, "total_mb": 311.5}
    assert r["soak_rss"]["end"]["sim_h"] == 23.9
    assert r["soak_rss_mb_first_hour"] == 311.5 and r["soak_rss_mb_end"] == 314.6
    assert r["soak_rss_growth_pct"] == round(100 * (322_100 - 319_000) / 319_000, 2)
    assert r["soak_rss_growth_pct_bridge"] == round(100 * 3000 / 272_000, 2)
    assert r["soak_rss_growth_pct_fc"] == round(100 * 100 / 47_000, 2)
    assert r["soak_rss_growth_pct_after_6h"] == 0.31
    assert rss_points(samples[:2], 24 * h) == {"soak_rss": None}  # never both running: no figure, not a guess
    week = rss_points([*samples[:-1], RssSample(30.0, 80 * h, 276_000, 47_200)], 7 * 24 * h)
    assert list(week["soak_rss"]) == ["1h", "6h", "1d", "3d", "end"]
    assert week["soak_rss"]["3d"]["sim_h"] == 80.0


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


def test_the_true_track_goes_to_its_file_and_memory_stays_flat(tmp_path: Path) -> None:
    track = TrueTrack(tmp_path / "track.f64", block=100)
    assert math.isnan(track.at(5.0)[0])  # nothing yet
    held = []
    for k in range(1050):  # 1050 cycles of 4 s
        track.append(4.0 * k, float(k), -float(k))
        held.append(track.rows_in_memory)
    assert max(held) <= 100
    assert (tmp_path / "track.f64").stat().st_size == 1000 * 3 * 8  # ten blocks written, 50 rows still buffered
    assert track.at(8.0) == (2.0, -2.0)
    assert track.at(9.0) == (3.0, -3.0)  # the first cycle at or after
    assert track.at(1e9) == (1049.0, -1049.0)  # after the end: the last
    track.append(4200.0, 5.0, 5.0)  # rows after a read are seen by the next
    track.close()
    assert track.at(4200.0) == (5.0, 5.0)  # readable after close (the summary is built then)
    assert (tmp_path / "track.f64").stat().st_size == 1051 * 3 * 8
