"""The recorder's fast MCAP path (its own message append and chunk close) writes the same file, byte for
byte, as rosbags' public ``Writer.write`` and its own chunk close; and the recorder's bytes decode."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from hil_bridge.record.bag import BagRecorder, BagWriter
from hil_bridge.record.msgs import MsgFactory, make_typestore
from hil_bridge.run.peer import Delivered

sys.path.insert(0, str(Path(__file__).parent))
from helpers import NS, START, Clock, context, samples, state


def _messages() -> list[tuple[str, str, int, Any] | None]:
    """(topic, msgtype, bag time, message) in writing order; None where the recorder flushes. Includes
    enough big raw items to pass rosbags' 1 MiB chunk limit between flushes."""
    m = MsgFactory(make_typestore(False))
    utc0 = int(START.timestamp() * NS)
    out: list[tuple[str, str, int, Any] | None] = []
    for c in range(1, 8):
        t = c * 4 * NS
        for name, s in samples(t):
            for suffix, msgtype, msg in m.sample(name, utc0 + t, s):
                out.append((f"/glider/{name}/{suffix}", msgtype, utc0 + t, msg))
        out.append(("/glider/setpoints", "hil_bridge_msgs/msg/Actuators", utc0 + t,
                    m.actuators(utc0 + t, "glider", (1.0, 2.0, 3.0, 4.0))))
        big = 400 if c == 3 else 2
        for k in range(big):
            raw = m.raw(utc0 + t + k, "dvl", k % 3, seq=k, sim_ns=t + k, wall_ns=5, data=bytes([k % 251]) * 4000)
            out.append(("/raw/dvl", "hil_bridge_msgs/msg/RawBytes", utc0 + t + k, raw))
        out.append(None)
    return out


def test_fast_mcap_file_is_rosbags_own_bytes(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    msgs = _messages()
    ts = make_typestore(False)
    ref = Writer(tmp_path / "refs", version=9, storage_plugin=StoragePlugin.MCAP)
    ref.open()
    conns: dict[str, Any] = {}
    for item in msgs:
        if item is None:
            st: Any = ref.storage  # rosbags' McapWriter (what the recorder's flush closes too)
            if st.chunk.bio.tell():
                st.close_chunk()
            continue
        topic, msgtype, t, msg = item
        if topic not in conns:
            conns[topic] = ref.add_connection(topic, msgtype, typestore=ts)
        ref.write(conns[topic], t, bytes(ts.serialize_cdr(msg, msgtype)))
    ref.close()

    ours = BagWriter(tmp_path / "ours", "mcap")
    for item in msgs:
        if item is None:
            ours.flush()
            continue
        ours.write(*item)
    ours.close()
    a = (tmp_path / "refs" / "refs.mcap").read_bytes()
    b = (tmp_path / "ours" / "ours.mcap").read_bytes()
    assert len(a) > 2**20  # 1.6 MB between two flushes: the 1 MiB chunk limit was passed
    assert a.count(b"refs.mcap") == b.count(b"ours.mcap") > 0  # the file names (same length)
    assert a.replace(b"refs.mcap", b"ours.mcap") == b
    meta = (tmp_path / "refs" / "metadata.yaml").read_text().replace("refs.mcap", "ours.mcap")
    assert meta == (tmp_path / "ours" / "metadata.yaml").read_text()


def test_recorder_bag_decodes_in_mcap_ros2_support(tmp_path: Path) -> None:
    """Every message the recorder packed itself decodes with Foxglove's decoder to the values given."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    clk = Clock()
    ctx = context(tmp_path, clk)
    r = BagRecorder(tmp_path / "bag", "mcap", min_free_mb=1)
    r.open(ctx)
    port = ctx.open_port("dvl", "loop://dvl?echo=0")
    for c in range(1, 4):
        clk.t = c * 4 * NS
        r.on_samples(clk.t, [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)])
        port.send(b"$PRDID,1,2,3*00\r\n")
        r.on_cycle(clk.t, state(clk.t))
    port.close()
    r.close()
    seen: dict[str, Any] = {}
    with (tmp_path / "bag" / "bag.mcap").open("rb") as f:
        for _, ch, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen[ch.topic] = msg
    assert {"/glider/gps/fix", "/glider/imu/imu", "/glider/dvl/dvl", "/glider/usbl/usbl", "/glider/truth/odom",
            "/ship/truth/fix", "/glider/actuators", "/raw/dvl"} <= set(seen)
    assert bytes(seen["/raw/dvl"].data) == b"$PRDID,1,2,3*00\r\n" and seen["/raw/dvl"].port == "dvl"
    assert seen["/glider/truth/odom"].child_frame_id == "glider/base_link"
    assert seen["/glider/dvl/dvl"].beam_velocity[3] == 0.4000000059604645  # float32
    assert seen["/glider/gps/fix"].header.frame_id == "gps"
    assert r.summary()["record"]["lost"] == 0


def test_a_value_the_packing_refuses_is_counted_not_a_crash(tmp_path: Path) -> None:
    """A range beyond float32 (struct refuses it, and so does rosbags' serialiser): that one message is
    counted as lost and named in the summary; the rest of the cycle and the run are recorded."""
    from dataclasses import replace

    from rosbags.highlevel import AnyReader

    from sim_core.samples import AltimeterSample

    clk = Clock()
    lines: list[str] = []
    ctx = context(tmp_path, clk, lines)
    r = BagRecorder(tmp_path / "bag", "mcap", min_free_mb=1)
    r.open(ctx)
    for c in (1, 2):
        clk.t = c * 4 * NS
        items = [Delivered(clk.t, "glider", n, s) for n, s in samples(clk.t)]
        if c == 2:
            items = [Delivered(d.t_ns, d.vehicle, d.sensor, replace(d.sample, range_m=1e300))
                     if isinstance(d.sample, AltimeterSample) else d for d in items]
        r.on_samples(clk.t, items)
        r.on_cycle(clk.t, state(clk.t))
    r.close()
    rec = r.summary()["record"]
    ranges = []
    with AnyReader([tmp_path / "bag"]) as rd:
        topics = {c.topic for c in rd.connections}
        for con, _, raw in rd.messages():
            if con.topic == "/glider/altimeter/range":
                ranges.append(rd.deserialize(raw, con.msgtype).range)
    if rec["lost"]:  # rosbags refused it too
        assert rec == {**rec, "lost": 1, "unencodable": {"sensor_msgs/msg/Range": 1}}
        assert len(ranges) == 1 and any("Range message cannot be serialised" in line for line in lines)
    else:  # rosbags made it +inf
        assert ranges[1] == float("inf")
    # the run info, 13 messages a cycle (7 from the samples, odometry and fix of 2 vehicles, setpoints, actuators)
    assert "/glider/dvl/dvl" in topics and rec["messages"] == 1 + 2 * 13 - rec["lost"]
