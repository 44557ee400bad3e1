"""The in-process loopback flight computer decides as the one behind the ptys does, on the same mission.

The wire run is the real thing: ``hil-bridge run loopback --lockstep`` (the loopback rig: 6-DOF glider,
GPS/DVL/altimeter/pressure/USBL on ptys, the flight-computer process reading them). The in-process run
flies the same rig, seed and mission with the controller fed the samples directly. What differs is only
what the instrument formats round (NMEA positions, PD0 velocities to mm/s and attitude to 0.01 deg, the
pressure to 0.01 dbar), so a threshold (a depth, a waypoint radius) can be crossed one control cycle
earlier or later: the tolerance is two 4 s cycles on every waypoint and surfacing time, the same order
of waypoints and the same number of surfacings.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from hil_bridge.loopback.inprocess import run_inprocess
from hil_bridge.rig import load_rig
from hil_bridge.run.options import RunOptions
from hil_bridge.timing import Mode

TOL_S = 8.0  # two control cycles


def test_inprocess_flies_the_mission_as_the_wire_run(tmp_path: Path) -> None:
    wire_dir = tmp_path / "wire"
    summary = tmp_path / "wire.json"
    subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "loopback", "--lockstep", "--no-progress",
                    "--summary", str(summary), "--run-dir", str(wire_dir)], check=True, capture_output=True)
    wire = json.loads(summary.read_text())
    wire_fc = json.loads((wire_dir / "fc_status.json").read_text())
    ip_dir = tmp_path / "ip"
    ip_dir.mkdir()
    ip = run_inprocess(load_rig("loopback"), RunOptions(mode=Mode.LOCKSTEP, run_dir=ip_dir, progress=False))
    assert wire["mission"]["done"] and ip["mission"]["done"]
    assert ip["ended_by"] == wire["ended_by"] == "flight computer ended the mission (done)"
    w_wp = [(r["index"], r["t_s"]) for r in wire["mission"]["waypoints"]]
    i_wp = [(r["index"], r["t_s"]) for r in ip["mission"]["waypoints"]]
    assert [i for i, _ in i_wp] == [i for i, _ in w_wp] == [0, 1, 2, 3]
    for (_, tw), (_, ti) in zip(w_wp, i_wp, strict=True):
        assert abs(tw - ti) <= TOL_S, (w_wp, i_wp)
    assert ip["mission"]["surfacings"] == wire["mission"]["surfacings"]
    # surfacing times: the first GPS fix after each dive, as each flight computer took it
    w_surf = [x[0] for x in wire_fc["dead_reckoning_before_fix"]]
    i_surf = ip["fc"]["surface_fix_times_s"]
    assert len(i_surf) == len(w_surf) >= 3
    for tw, ti in zip(w_surf, i_surf, strict=True):
        assert abs(tw - ti) <= TOL_S, (w_surf, i_surf)
    # the mission's end follows the last surfacing's GPS fixes, whose 1 s epochs fall in different 4 s
    # cycles once the two runs are a cycle apart: seen 12 s apart with slocum-g2 (7772 vs 7784 s)
    assert abs(ip["sim_seconds"] - wire["sim_seconds"]) <= 2 * TOL_S
    # the in-process flight computer decoded nothing: it read the samples
    assert ip["streams"]["dvl"]["messages_decoded"] > 1000
