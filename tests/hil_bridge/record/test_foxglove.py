"""The Foxglove live view: a WebSocket client in a separate process (the ``websockets`` library, speaking the
Foxglove WebSocket protocol) subscribes to everything the server advertises and decodes it: LocationFix
and PoseInFrame from the protobuf descriptors in the advertisement (the ``protobuf`` library), the JSON
channels as JSON; the shipped layout plots only fields that are advertised."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hil_bridge.run.peer import Delivered
from hil_bridge.telemetry.foxglove_view import LAYOUT, FoxgloveView

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, Clock, context, samples, state

pytest.importorskip("websockets", reason="the websockets client library is a test dependency")
pytest.importorskip("google.protobuf", reason="protobuf decodes the advertised Foxglove schemas")

CLIENT = r"""
import asyncio, base64, json, struct, sys
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict

async def main(port):
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
        chans = {}
        subs = {}
        decoded = {}
        deadline = asyncio.get_running_loop().time() + 20
        want = {"/glider/fix", "/ship/fix", "/glider/gps", "/glider/pose", "/glider/state", "/glider/actuators"}
        pool = descriptor_pool.DescriptorPool()
        added = set()
        print("connected", flush=True)
        while asyncio.get_running_loop().time() < deadline and not want <= set(decoded):
            try:
                m = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:
                continue
            if isinstance(m, str):
                d = json.loads(m)
                if d["op"] == "advertise":
                    new = []
                    for c in d["channels"]:
                        chans[c["id"]] = c
                        sid = len(subs) + 1
                        subs[sid] = c
                        new.append({"id": sid, "channelId": c["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            op, sid, t = struct.unpack_from("<BIQ", m)
            payload = m[13:]
            c = subs[sid]
            if c["encoding"] == "json":
                value = json.loads(payload)
            else:
                fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(c["schema"]))
                for f in fds.file:
                    if f.name not in added:
                        pool.Add(f)
                        added.add(f.name)
                cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(c["schemaName"]))
                value = MessageToDict(cls.FromString(payload), preserving_proto_field_name=True)
            decoded.setdefault(c["topic"], {"schemaName": c["schemaName"], "encoding": c["encoding"],
                                            "schema": c["schema"] if c["encoding"] == "json" else None,
                                            "log_time": t, "value": value})
        print(json.dumps(decoded), flush=True)

asyncio.run(main(int(sys.argv[1])))
"""


def test_a_websocket_client_decodes_everything_advertised(tmp_path: Path) -> None:
    clk = Clock()
    ctx = context(tmp_path, clk)
    view = FoxgloveView(port=0)
    view.open(ctx)
    child = subprocess.Popen([sys.executable, "-c", CLIENT, str(view.bound_port)], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "connected"
        k = 0
        deadline = time.monotonic() + 30
        while child.poll() is None and time.monotonic() < deadline:
            k += 1
            clk.t = k * 4 * NS
            view.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
            view.on_cycle(clk.t, state(clk.t))
            time.sleep(0.05)
        got: dict[str, Any] = json.loads(child.stdout.read().strip().splitlines()[-1])
    finally:
        child.kill()
        child.wait()
        view.close()
    fix = got["/glider/fix"]
    assert fix["schemaName"] == "foxglove.LocationFix" and fix["encoding"] == "protobuf"
    assert fix["value"]["latitude"] == pytest.approx(47.5, abs=0.01)
    assert got["/ship/fix"]["value"]["latitude"] > 47.5  # 300 m north
    assert got["/glider/gps"]["value"]["frame_id"] == "gps"
    pose = got["/glider/pose"]["value"]
    assert pose["frame_id"] == "map" and pose["pose"]["position"]["z"] < 0  # ENU: below the surface
    st = got["/glider/state"]["value"]
    assert st["depth_m"] > 0 and st["pitch_deg"] == pytest.approx(-20.0)
    act = got["/glider/actuators"]["value"]
    assert act["setpoint"]["pump_cc"] == 100.0 and act["setpoint"]["battery_mm"] == pytest.approx(10.0)
    assert got["/glider/state"]["log_time"] > 1_700_000_000 * NS  # simulation time as UTC
    # every plot of the shipped layout names an advertised JSON field; the map and 3D panels advertised topics
    layout = json.loads(LAYOUT.read_text())
    for panel, cfg in layout["configById"].items():
        for path in cfg.get("paths", []):
            topic, _, field = path["value"].partition(".")
            schema = json.loads(got[topic]["schema"])
            for part in field.split("."):
                schema = schema["properties"][part]
            assert schema["type"] == "number", (panel, path)
        for topic in [*cfg.get("topicColors", {}), *cfg.get("topics", {})]:
            assert topic in got, (panel, topic)


def test_a_port_in_use_is_one_line(tmp_path: Path) -> None:
    from hil_bridge.errors import ConfigError

    ctx = context(tmp_path, Clock())
    first = FoxgloveView(port=0)
    first.open(ctx)
    try:
        with pytest.raises(ConfigError, match="cannot serve") as e:
            FoxgloveView(port=first.bound_port).open(ctx)
        assert "\n" not in str(e.value)
    finally:
        first.close()
