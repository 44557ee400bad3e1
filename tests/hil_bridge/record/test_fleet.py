"""A fleet over zenoh: two bridge processes (one per glider); the vessel's USBL of one tracks the other's glider.

Real processes (``hil-bridge run`` twice, each with its loopback flight computer), a real zenoh session
each on 127.0.0.1, and the bags they record read back with rosbags.
"""

from __future__ import annotations

import math
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[3]
NS = 1_000_000_000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _bravo_rig(tmp: Path) -> Path:
    """The loopback rig as a second glider: another name, 400 m east, no vessel of its own."""
    s = (REPO / "device_profiles" / "rigs" / "loopback.toml").read_text()
    s = s.replace('name = "loopback"', 'name = "bravo"')
    s = s.replace("start = { lat_deg = 47.5, lon_deg = -53.0,", "start = { lat_deg = 47.5012, lon_deg = -52.9935,")
    s = re.sub(r'\[\[instrument\]\]\nname = "usbl".*?\n\n', "", s, flags=re.S)
    s = re.sub(r"\[vessel\].*?\n\n", "", s, flags=re.S)
    assert "bravo" in s and "[vessel]" not in s and "kongsberg" not in s
    out = tmp / "bravo.toml"
    out.write_text(s)
    return out


def _read(bag: Path, topics: set[str]) -> dict[str, list[tuple[int, Any]]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([bag]) as rd:
        for con, t, raw in rd.messages():
            if con.topic in topics:
                out.setdefault(con.topic, []).append((t, rd.deserialize(raw, con.msgtype)))
    return out


def _metres(a: Any, b: Any) -> float:
    return math.hypot((a.latitude - b.latitude) * 111_200.0,
                      (a.longitude - b.longitude) * 111_200.0 * math.cos(math.radians(47.5)))


def _nearest(fixes: list[tuple[int, Any]], t: int) -> Any:
    return min(fixes, key=lambda tf: abs(tf[0] - t))[1]


def test_the_vessel_of_one_bridge_tracks_the_glider_of_another(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    common = ["--speed", "10", "--duration", "4m", "--no-progress", "--zenoh", "--zenoh-listen", endpoint]
    a = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "run", "loopback", *common,
                          "--zenoh-track", "bravo/glider=2", "--record", str(tmp_path / "a")],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)  # the second joins the first's session (its listening port is then taken)
    b = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "run", str(_bravo_rig(tmp_path)), *common,
                          "--record", str(tmp_path / "b")],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out_b, err_b = b.communicate(timeout=300)
    out_a, err_a = a.communicate(timeout=300)
    assert a.returncode == 0, err_a
    assert b.returncode == 0, err_b
    assert '"bravo/glider"' in out_a and '"loopback/glider"' in out_b  # each saw the other's vehicles
    got_a = _read(tmp_path / "a", {"/ship/usbl/usbl", "/glider/truth/fix"})
    truth_b = _read(tmp_path / "b", {"/glider/truth/fix"})["/glider/truth/fix"]
    fixes = [(t, m) for t, m in got_a["/ship/usbl/usbl"] if m.target_id == 2 and m.valid]
    assert len(fixes) >= 5, [(m.target_id, m.valid) for _, m in got_a["/ship/usbl/usbl"]]
    for t, m in fixes:
        # where the other process's glider was (within the USBL's error and a cycle's travel), not ours
        assert _metres(m, _nearest(truth_b, t)) < 4 * m.accuracy_m + 10.0
        assert _metres(m, _nearest(got_a["/glider/truth/fix"], t)) > 200.0
    # our own glider is still transponder 1, and nothing of the other glider is this run's truth
    assert any(m.target_id == 1 and m.valid for _, m in got_a["/ship/usbl/usbl"])
    with __import__("rosbags.highlevel", fromlist=["AnyReader"]).AnyReader([tmp_path / "a"]) as rd:
        assert not [c.topic for c in rd.connections if "bravo" in c.topic]


def test_tracking_needs_a_vessel_with_a_usbl(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", str(_bravo_rig(tmp_path)), "--duration", "1m",
                           "--no-progress", "--zenoh-track", "loopback/glider"], cwd=tmp_path, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
    assert done.returncode == 2 and "needs a [vessel] and a USBL" in done.stderr
    done = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "loopback", "--duration", "1m",
                           "--no-progress", "--zenoh-track", "glider=1"], cwd=tmp_path, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
    assert done.returncode == 2 and "expected RIG/VEHICLE[=ID]" in done.stderr
    assert len([ln for ln in done.stderr.splitlines() if not ln.startswith("compiling")]) == 1
