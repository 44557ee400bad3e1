"""The ``--zenoh`` peer against a second, real zenoh session in a separate process: states, samples (JSON and
CDR decoded by rosbags), commands on the documented key, the status queryable; and two bridge processes that
find each other on one machine (the second joins the first's port) and see each other's vehicles."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_bridge.run.peer import Delivered
from hil_bridge.telemetry.zenoh_peer import ZenohPeer

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, Clock, context, samples, state

REPO = Path(__file__).resolve().parents[3]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


CLIENT = r"""
import json, sys, time, zenoh
from rosbags.typesys import Stores, get_typestore
sys.path.insert(0, sys.argv[2])
from hil_bridge.record.msgs import make_typestore
ts = make_typestore()
cfg = {"mode": "peer", "connect": {"endpoints": [sys.argv[1]]}, "listen": {"endpoints": []},
       "scouting": {"multicast": {"enabled": False}}}
s = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
got = {}
def on(sample):
    k = str(sample.key_expr)
    if k not in got:
        got[k] = (sample.payload.to_bytes(), str(sample.encoding))
sub = s.declare_subscriber("hil/test/**", on)
print("ready", flush=True)
need = ["hil/test/glider/state", "hil/test/ship/state", "hil/test/glider/gps", "hil/test/glider/state/cdr",
        "hil/test/glider/dvl/dvl/cdr"]
deadline = time.monotonic() + 20
while time.monotonic() < deadline and not all(k in got for k in need):
    time.sleep(0.02)
out = {"keys": sorted(got)}
st = json.loads(got["hil/test/glider/state"][0])
out["state"] = st
out["gps"] = json.loads(got["hil/test/glider/gps"][0])
odom = ts.deserialize_cdr(got["hil/test/glider/state/cdr"][0], "nav_msgs/msg/Odometry")
out["odom_up"] = odom.pose.pose.position.z
out["odom_encoding"] = got["hil/test/glider/state/cdr"][1]
dvl = ts.deserialize_cdr(got["hil/test/glider/dvl/dvl/cdr"][0], "marine_acoustic_msgs/msg/Dvl")
out["dvl_x"] = dvl.velocity.x
s.put("hil/test/glider/cmd/actuators", json.dumps({"pump_cc": -150.0, "rudder_rad": 0.1}))
s.put("hil/test/glider/cmd/mission", json.dumps({"command": "abort"}))
s.put("hil/test/glider/cmd/actuators", b"not json")
time.sleep(0.3)
replies = [r.ok.payload.to_bytes() for r in s.get("hil/test/status", timeout=5.0) if r.ok is not None]
out["status"] = json.loads(replies[0]) if replies else None
print(json.dumps(out), flush=True)
sub.undeclare()
time.sleep(0.2)
s.close()
"""


def test_a_second_zenoh_process_sees_states_samples_and_commands_reach_the_bridge(tmp_path: Path) -> None:
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    clk = Clock()
    ctx = context(tmp_path, clk)
    ctx.rig_name = "test"
    peer = ZenohPeer(listen=endpoint, rate_hz=1.0)
    peer.open(ctx)
    child = subprocess.Popen([sys.executable, "-c", CLIENT, endpoint, str(REPO)], stdout=subprocess.PIPE, text=True,
                             cwd=REPO)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        result = None
        k = 0
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            k += 1
            clk.t = k * 4 * NS
            peer.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
            peer.on_cycle(clk.t, state(clk.t))
            time.sleep(0.05)
            if child.poll() is not None:
                break
        result = json.loads(child.stdout.read().strip().splitlines()[-1])
    finally:
        child.kill()
        child.wait()
    cmds = peer.take_commands()
    summary = peer.summary()["zenoh"]
    peer.close()
    assert result["state"]["depth_m"] > 0 and result["state"]["setpoints"]["pump_cc"] == 100.0
    assert result["state"]["lat"] == pytest.approx(47.5, abs=0.01)
    assert result["gps"]["type"] == "GpsSample" and result["gps"]["lat_deg"] == pytest.approx(47.5, abs=1e-3)
    assert result["odom_encoding"] == "application/cdr;nav_msgs/msg/Odometry"
    assert result["odom_up"] < 0  # ENU: below the surface
    assert result["dvl_x"] == pytest.approx(0.3)
    assert ("glider", "actuators", {"pump_cc": -150.0, "rudder_rad": 0.1}) in cmds
    assert ("glider", "mission", {"command": "abort"}) in cmds
    assert summary["rejected_commands"] == 1
    st = result["status"]
    assert st is not None and st["rig"] == "test" and "glider" in st["vehicles"] and "ship" in st["vehicles"]
    assert st["counts"]["states"] > 0


BRIDGE = r"""
import sys, time
sys.path.insert(0, sys.argv[3])
from pathlib import Path
from helpers import NS, Clock, context, state
from hil_bridge.telemetry.zenoh_peer import ZenohPeer
clk = Clock()
ctx = context(Path(sys.argv[4]), clk)
ctx.rig_name = sys.argv[1]
peer = ZenohPeer(listen=sys.argv[2], cdr=False)
peer.open(ctx)
print("open", flush=True)
deadline = time.monotonic() + 30
k = 0
seen_at = None
while time.monotonic() < deadline:
    k += 1
    clk.t = k * 4 * NS
    peer.on_cycle(clk.t, state(clk.t))
    time.sleep(0.05)
    if seen_at is None and any(r.endswith("/glider") for r in peer.remote):
        seen_at = time.monotonic()
    if seen_at is not None and time.monotonic() - seen_at > 3.0:  # keep publishing for the other one
        break
print(sorted(peer.remote), flush=True)
import json
print(json.dumps({k: [list(map(float, eta)), peer.remote[k]["north_m"], peer.remote[k]["east_m"]]
                  for k, (eta, nu) in peer.remote_vehicles(ctx.frame).items()}), flush=True)
peer.close()
"""


def test_two_bridge_processes_see_each_others_vehicles(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    procs = []
    for rig in ("alpha", "bravo"):
        p = subprocess.Popen([sys.executable, "-c", BRIDGE, rig, endpoint, str(Path(__file__).parent), str(tmp_path)],
                             stdout=subprocess.PIPE, text=True, cwd=REPO, env={"PYTHONPATH": str(REPO),
                                                                                "PATH": "/usr/bin:/bin"})
        assert p.stdout is not None and p.stdout.readline().strip() == "open"
        procs.append(p)
    outs = [p.communicate(timeout=60)[0] for p in procs]
    assert "bravo/glider" in outs[0] and "bravo/ship" in outs[0]
    assert "alpha/glider" in outs[1]
    # the other rig's glider in this rig's frame (both rigs share the origin here): where it said it was
    seen = json.loads(outs[1].strip().splitlines()[-1])
    eta, north, east = seen["alpha/glider"]
    assert eta[0] == pytest.approx(north, abs=0.01) and eta[1] == pytest.approx(east, abs=0.01)
    assert eta[2] > 0


FLIGHT_SOFTWARE = r"""
import json, sys, time, zenoh
cfg = {"mode": "peer", "connect": {"endpoints": [sys.argv[1]]}, "listen": {"endpoints": []},
       "scouting": {"multicast": {"enabled": False}}}
s = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
pub = s.declare_publisher("hil/test/glider/fc/cmd")
acks = []
seq = [0]
def on_tick(sample):
    t = json.loads(sample.payload.to_bytes())
    seq[0] += 1
    pub.put(json.dumps({"seq": seq[0], "t_ms": t["t_ms"], "pump_cc": -100.0 - t["t_ms"] / 1000.0,
                        "rudder_deg": 5.0}).encode())
sub = s.declare_subscriber("hil/test/glider/fc/tick", on_tick)
acksub = s.declare_subscriber("hil/test/glider/fc/ack", lambda a: acks.append(json.loads(a.payload.to_bytes())))
time.sleep(0.5)
pub.put(b'{"seq": "x"}')
print("ready", flush=True)
sys.stdin.readline()
print(json.dumps(acks), flush=True)
s.close()
"""


def test_zenoh_flight_computer_link_in_lockstep_with_a_separate_process(tmp_path: Path) -> None:
    import math

    from hil_bridge.links.profile import load_flight_computer
    from hil_bridge.telemetry.zenoh_link import ZenohFlightComputer

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    clk = Clock()
    ctx = context(tmp_path, clk)
    ctx.rig_name = "test"
    fc = ZenohFlightComputer(load_flight_computer("generic-zenoh"), listen=endpoint)
    fc.open(ctx)
    child = subprocess.Popen([sys.executable, "-c", FLIGHT_SOFTWARE, endpoint], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdin is not None
        assert child.stdout.readline().strip() == "ready"
        for k in range(1, 11):
            clk.t = k * NS
            fc.service(clk.t)
            fc.on_cycle(clk.t, state(clk.t))
            deadline = time.monotonic() + 10
            while fc.holds(clk.t) is not None and time.monotonic() < deadline:
                time.sleep(0.005)
                fc.service(clk.t)
            assert fc.holds(clk.t) is None, f"no answer to tick {k}"
        assert fc.acked_ns == 10 * NS
        assert fc.setpoints.pump_cc == pytest.approx(-110.0)
        assert fc.setpoints.rudder_rad == pytest.approx(math.radians(5.0))
        time.sleep(0.3)
        child.stdin.write("\n")
        child.stdin.flush()
        acks = json.loads(child.stdout.readline())
    finally:
        child.kill()
        child.wait()
    s = fc.summary()["flight_computer"]
    assert s["actuator_commands"]["accepted"] == 10 and s["actuator_commands"]["rejected"] == 1
    assert {"seq": None, "status": "R", "reason": "seq: expected an integer >= 0"} in acks
    assert sum(a["status"] == "A" for a in acks) == 10
    # silence: the profile's watchdog fires its failsafe (surface: pump full up)
    assert fc.check_watchdog(25 * NS) is None
    event = fc.check_watchdog(41 * NS)
    assert event is not None and "failsafe surface" in event
    assert fc.setpoints.pump_cc == 300.0
    fc.close()
