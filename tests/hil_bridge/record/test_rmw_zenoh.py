"""The zenoh telemetry in ROS 2 rmw_zenoh's layout (``--zenoh-ros2``), read by a client that speaks rmw_zenoh's
conventions: zenoh-ros2-sdk's ``ROS2Subscriber`` (a separate process; it computes the type hash itself from
.msg definitions and subscribes to ``<domain>/<topic>/<dds type>/<hash>``), and its graph discovery
sees our publishers by their liveliness tokens. Skips only when zenoh-ros2-sdk is not installed."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_bridge.run.peer import Delivered
from hil_bridge.telemetry.rmw import attachment, dds_type, publisher_token, topic_key
from hil_bridge.telemetry.zenoh_peer import ZenohPeer

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, Clock, context, samples, state

REPO = Path(__file__).resolve().parents[3]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_key_and_attachment_layout() -> None:
    assert dds_type("sensor_msgs/msg/NavSatFix") == "sensor_msgs::msg::dds_::NavSatFix_"
    assert topic_key(0, "/r/glider/gps/fix", "sensor_msgs/msg/NavSatFix", "RIHS01_ab") == \
        "0/r/glider/gps/fix/sensor_msgs::msg::dds_::NavSatFix_/RIHS01_ab"
    a = attachment(7, 1_700_000_000_123_456_789, bytes(range(16)))
    assert len(a) == 33 and a[:8] == (7).to_bytes(8, "little") and a[16] == 16 and a[17:] == bytes(range(16))
    tok = publisher_token(3, "zid", node_id=0, entity_id=2, node="n", topic="/r/glider/gps/fix",
                          msgtype="sensor_msgs/msg/NavSatFix", type_hash="RIHS01_ab")
    assert tok == ("@ros2_lv/3/zid/0/2/MP/%/%/n/%r%glider%gps%fix/sensor_msgs::msg::dds_::NavSatFix_/RIHS01_ab/"
                   "2::,10:,:,:,,")


CLIENT = r"""
import json, sys, time
from pathlib import Path
from rosbags.typesys import Stores, get_typestore
from zenoh_ros2_sdk import ROS2Subscriber, get_registry
msgs = Path(sys.argv[2])
ts = get_typestore(Stores.ROS2_HUMBLE)
for t in ("sensor_msgs/msg/NavSatFix", "nav_msgs/msg/Odometry"):
    text, _ = ts.generate_msgdef(t, ros_version=2)
    name = t
    for k, part in enumerate(text.split("=" * 80 + "\n")):
        if k:
            head, _, part = part.partition("\n")
            name = head.removeprefix("MSG: ").replace("/", "/msg/", 1)
        f = msgs / (name + ".msg")
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(part.strip() + "\n")
get_registry(str(msgs))  # the registry reads these .msg files (it would clone them from the net otherwise)
got = {"fix": [], "odom": []}
fix = ROS2Subscriber("/test/glider/gps/fix", "sensor_msgs/msg/NavSatFix", lambda m: got["fix"].append(
    [m.latitude, m.longitude, m.header.stamp.sec]), router_port=int(sys.argv[1]), domain_id=0)
odom = ROS2Subscriber("/test/glider/state", "nav_msgs/msg/Odometry", lambda m: got["odom"].append(
    m.pose.pose.position.z), router_port=int(sys.argv[1]), domain_id=0)
print(json.dumps({"ready": True, "fix_key": fix.keyexpr, "odom_key": odom.keyexpr}), flush=True)
deadline = time.monotonic() + 20
while time.monotonic() < deadline and not (len(got["fix"]) >= 3 and len(got["odom"]) >= 3):
    time.sleep(0.05)
from zenoh_ros2_sdk import ZenohSession
s = ZenohSession.get_instance()
tokens = [str(r.ok.key_expr) for r in s.session.liveliness().get("@ros2_lv/0/**", timeout=3.0) if r.ok is not None]
print(json.dumps({**got, "tokens": tokens}), flush=True)
import os
os._exit(0)  # the SDK's session singleton keeps threads that hold up a normal exit
"""


def test_a_ros2_rmw_zenoh_client_receives_the_telemetry(tmp_path: Path) -> None:
    pytest.importorskip("zenoh_ros2_sdk", reason="zenoh-ros2-sdk (the rmw_zenoh client of this test) is not installed")
    port = _free_port()
    clk = Clock()
    ctx = context(tmp_path, clk)
    ctx.rig_name = "test"
    peer = ZenohPeer(listen=f"tcp/127.0.0.1:{port}", rate_hz=1.0, ros2_domain=0)
    peer.open(ctx)
    (tmp_path / "msgs").mkdir()
    child = subprocess.Popen([sys.executable, "-c", CLIENT, str(port), str(tmp_path / "msgs")], stdout=subprocess.PIPE,
                             text=True, cwd=REPO)
    try:
        assert child.stdout is not None
        first = json.loads(child.stdout.readline())
        k = 0
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and child.poll() is None:
            k += 1
            clk.t = k * 4 * NS
            peer.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
            peer.on_cycle(clk.t, state(clk.t))
            time.sleep(0.05)
        out, _ = child.communicate(timeout=60)
        result = json.loads(out.strip().splitlines()[-1])
    finally:
        child.kill()
        child.wait()
        peer.close()
    # the client computed the same type hashes from the .msg definitions: its keys are ours
    h_fix = first["fix_key"].rsplit("/", 1)[1]
    assert first["fix_key"] == f"0/test/glider/gps/fix/sensor_msgs::msg::dds_::NavSatFix_/{h_fix}"
    assert h_fix.startswith("RIHS01_") and len(h_fix) == 7 + 64
    assert len(result["fix"]) >= 3 and result["fix"][0][0] == pytest.approx(47.5, abs=1e-3)
    assert result["fix"][0][2] > 1_700_000_000  # stamped with UTC
    assert len(result["odom"]) >= 3 and all(z < 0 for z in result["odom"][1:])  # ENU up: below the surface
    mine = [t for t in result["tokens"] if "/MP/" in t and "%test%glider%gps%fix" in t]
    assert mine and mine[0].endswith(f"/sensor_msgs::msg::dds_::NavSatFix_/{h_fix}/2::,10:,:,:,,")
    assert any("/NN/" in t and t.endswith("/hil_bridge_test") for t in result["tokens"])
