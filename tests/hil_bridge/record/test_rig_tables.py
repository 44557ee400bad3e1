"""A rig's ``[telemetry]`` and ``[replay]`` tables: what ``--zenoh``/``--foxglove`` and ``--map`` say, kept in the rig.

Real processes: ``hil-bridge run`` of a rig with ``[telemetry]`` publishes on zenoh with no zenoh option (a
real zenoh session in this test subscribes); ``hil-bridge replay`` of a field bag (Foxglove's writer) onto a
rig with ``[replay]`` re-encodes its topics with no ``--map`` (a separate process reads the ptys, pynmea2
parses the NMEA). Bad tables are one line naming the file and the key.
"""

from __future__ import annotations

import itertools
import json
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pynmea2
import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.rig import load_rig
from hil_bridge.run.registry import RunSpec
from hil_bridge.telemetry.zenoh_peer import DEFAULT_LISTEN, zenoh_settings

sys.path.insert(0, str(Path(__file__).parent))
from helpers import write_field_bag

HERE = Path(__file__).parent
REPO = HERE.parents[2]
LOOPBACK = (REPO / "device_profiles" / "rigs" / "loopback.toml").read_text()


def _rig(tmp: Path, tables: str, name: str = "tables") -> Path:
    p = tmp / f"{name}.toml"
    p.write_text(LOOPBACK.replace('name = "loopback"', f'name = "{name}"') + "\n" + tables)
    return p


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hil_bridge.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


def _one_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("compiling")]
    assert len(lines) == 1, err
    return lines[0]


# ------------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(("tables", "needle"), [
    ("[telemetry]\nstate_rate = 2.0\n", "telemetry.state_rate: no such key; did you mean 'state_rate_hz'"),
    ("[replay]\nmaps = { \"/fix\" = \"gps\" }\n", "replay.maps: no such key; did you mean 'map'"),
    ("[telemetry]\nmode = \"router\"\n", "telemetry.mode: expected peer or client"),
    ("[telemetry]\nmode = \"client\"\n", "telemetry.connect: expected the router a client connects to"),
    ("[telemetry]\nstate_rate_hz = 0\n", "telemetry.state_rate_hz: expected a number in"),
    ("[telemetry]\nfoxglove = \"yes\"\n", "telemetry.foxglove: expected true, false or a TCP port"),
    ("[telemetry]\nname = \"a/b\"\n", "telemetry.name: expected one key chunk"),
    ("[replay]\nmap = { \"/fix\" = \"sonar\" }\n", "replay.map./fix: the rig has no instrument 'sonar'"),
    ("[replay]\nmap = \"/fix=gps\"\n", "replay.map: expected a table"),
    ("[telemetry]\nros2_domain = 300\n", "telemetry.ros2_domain: expected a ROS domain id"),
])
def test_bad_tables_are_one_line_naming_the_key(tmp_path: Path, tables: str, needle: str) -> None:
    path = _rig(tmp_path, tables)
    with pytest.raises(ConfigError) as e:
        load_rig(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(path)) and needle in msg, msg


def test_unknown_keys_name_the_nearest_one(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="state_rate_hz"):
        load_rig(_rig(tmp_path, "[telemetry]\nstate_rate = 2.0\n"))
    with pytest.raises(ConfigError, match="'map'"):
        load_rig(_rig(tmp_path, "[replay]\nmaps = {}\n"))


def test_a_topic_mapped_to_a_missing_instrument_is_one_line_from_the_command(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap", n=3)
    done = _cli("replay", str(bag), str(_rig(tmp_path, '[replay]\nmap = { "/fix" = "sonar" }\n')),
                "--run-dir", str(tmp_path / "run"))
    assert done.returncode == 2 and "replay.map./fix: the rig has no instrument 'sonar'" in _one_line(done.stderr)


def test_the_command_line_wins_over_the_rig(tmp_path: Path) -> None:
    rig = load_rig(_rig(tmp_path, '[telemetry]\nzenoh = true\nstate_rate_hz = 2.0\nname = "g1"\ncdr = false\n'
                                  'listen = "tcp/127.0.0.1:7999"\ntrack = ["other/glider=3"]\nfoxglove = true\n'))
    z = zenoh_settings(rig, {})
    assert (z.enabled, z.rate_hz, z.name, z.cdr, z.listen, z.track) == (True, 2.0, "g1", False, "tcp/127.0.0.1:7999",
                                                                          ("other/glider=3",))
    z = zenoh_settings(rig, {"zenoh_rate": 5.0, "zenoh_name": "g2", "zenoh_listen": "tcp/127.0.0.1:7000",
                             "remote_vehicles": ["x/glider"]})
    assert (z.rate_hz, z.name, z.listen, z.track) == (5.0, "g2", "tcp/127.0.0.1:7000", ("x/glider",))
    assert not zenoh_settings(rig, {"zenoh": False}).enabled  # --no-zenoh
    assert zenoh_settings(rig, {}).ros2_domain is None and zenoh_settings(rig, {"zenoh_ros2": 0}).ros2_domain == 0
    ros = load_rig(_rig(tmp_path, "[telemetry]\nzenoh = true\nros2_domain = 5\n", name="ros"))
    assert zenoh_settings(ros, {}).ros2_domain == 5 and zenoh_settings(ros, {"zenoh_ros2": 2}).ros2_domain == 2
    plain = load_rig("loopback")
    assert not zenoh_settings(plain, {}).enabled and zenoh_settings(plain, {}).listen == DEFAULT_LISTEN
    assert zenoh_settings(plain, {"zenoh": True}).enabled
    from hil_bridge.run.options import RunOptions
    from hil_bridge.telemetry import foxglove_view
    from hil_bridge.timing import Mode

    (view,) = foxglove_view.make_peers(RunSpec(rig, RunOptions(mode=Mode.MAX), {}))
    assert view.port == 8765 and view.host == "127.0.0.1"
    (view,) = foxglove_view.make_peers(RunSpec(rig, RunOptions(mode=Mode.MAX), {"foxglove": 9000}))
    assert view.port == 9000
    assert foxglove_view.make_peers(RunSpec(plain, RunOptions(mode=Mode.MAX), {})) == []


def test_the_shipped_live_rig_documents_and_uses_both_tables() -> None:
    rig = load_rig("loopback-live")
    assert rig.telemetry.zenoh and rig.telemetry.foxglove_port == 8765
    assert rig.replay_map == {"/fix": "gps", "/depth": "pressure", "/alt": "altimeter"}


# ------------------------------------------------------------------------------------------ telemetry
class _Subscriber:
    """A zenoh session of this test, listening on ``endpoint``: the bridge's rig connects to it."""

    def __init__(self, endpoint: str, keys: str) -> None:
        import zenoh

        cfg = {"mode": "peer", "listen": {"endpoints": [endpoint]}, "connect": {"endpoints": []},
               "scouting": {"multicast": {"enabled": False}}}
        self.session = zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
        self.got: dict[str, list[bytes]] = {}
        self._lock = threading.Lock()
        self.sub = self.session.declare_subscriber(keys, self._on)

    def _on(self, sample: Any) -> None:
        with self._lock:
            self.got.setdefault(str(sample.key_expr), []).append(sample.payload.to_bytes())

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def test_a_rig_with_telemetry_publishes_on_zenoh_without_the_option(tmp_path: Path) -> None:
    mine, bridge = f"tcp/127.0.0.1:{_free_port()}", f"tcp/127.0.0.1:{_free_port()}"
    rig = _rig(tmp_path, f'[telemetry]\nzenoh = true\nname = "tabled"\nstate_rate_hz = 0.125\ncdr = false\n'
                         f'listen = "{bridge}"\nconnect = ["{mine}"]\n')
    sub = _Subscriber(mine, "hil/**")
    try:
        done = _cli("run", str(rig), "--speed", "20", "--duration", "60s", "--no-progress",
                    "--run-dir", str(tmp_path / "run"), timeout=300)
        time.sleep(0.3)
    finally:
        sub.close()
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)
    assert summary["zenoh"]["prefix"] == "hil/tabled"
    states = [json.loads(b) for b in sub.got.get("hil/tabled/glider/state", [])]
    # one state per 8 simulated seconds (state_rate_hz; the control cycle is 4 s)
    assert len(states) >= 4 and all(s["lat"] == pytest.approx(47.5, abs=0.01) for s in states)
    t = [s["t_s"] for s in states][1:]
    assert all(round(b - a, 3) == 8.0 for a, b in itertools.pairwise(t)), t
    assert "hil/tabled/glider/gps" in sub.got and "hil/tabled/ship/state" in sub.got
    assert not any(k.endswith("/cdr") for k in sub.got)  # cdr = false


def test_no_zenoh_on_the_command_line_turns_the_rig_table_off(tmp_path: Path) -> None:
    rig = _rig(tmp_path, f'[telemetry]\nzenoh = true\nlisten = "tcp/127.0.0.1:{_free_port()}"\n')
    done = _cli("run", str(rig), "--no-zenoh", "--duration", "20s", "--no-progress", "--run-dir", str(tmp_path / "r"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "zenoh" not in json.loads(done.stdout)


# ------------------------------------------------------------------------------------------ replay
def _replay_read(tmp: Path, bag: Path, rig: str, *extra: str) -> tuple[dict[str, Any], dict[str, bytes]]:
    proc = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "replay", str(bag), rig, "--speed", "50",
                             "--run-dir", str(tmp / "run"), *extra], stdout=subprocess.PIPE, text=True, cwd=REPO)
    assert proc.stdout is not None
    ports = json.loads(proc.stdout.readline())["ports"]
    reader = subprocess.run([sys.executable, str(HERE / "ptyreader.py"), str(tmp), "100000000", *ports.values()],
                            capture_output=True, text=True, timeout=120)
    summary = json.loads(proc.communicate(timeout=120)[0])
    assert reader.returncode == 0 and proc.returncode == 0
    return summary, {n: (tmp / Path(p).name).with_suffix(".bin").read_bytes() for n, p in ports.items()}


def test_a_rig_with_replay_maps_a_field_bag_without_the_command_line_map(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap", n=12)
    summary, data = _replay_read(tmp_path, bag, "loopback-live")
    assert set(data) == {"gps", "pressure", "altimeter"}
    assert summary["routes"] == {"/fix": "gps", "/depth": "pressure", "/alt": "altimeter"}
    assert summary["ended_by"] == "replay finished" and summary["dropped"] == 0
    ggas = [pynmea2.parse(ln) for ln in data["gps"].decode().splitlines() if "GGA" in ln]
    assert len(ggas) == 12 and ggas[11].latitude == pytest.approx(47.5 + 11e-5, abs=1e-6)
    assert data["pressure"] and data["altimeter"]
    assert summary["unknown_types"] == {"sensor_msgs/msg/Imu": 12, "sensor_msgs/msg/BatteryState": 12}


def test_a_command_line_map_replaces_the_rigs(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap", n=5)
    summary, data = _replay_read(tmp_path, bag, "loopback-live", "--map", "/alt=altimeter")
    assert set(data) == {"altimeter"} and summary["routes"] == {"/alt": "altimeter"}


def test_a_rig_map_of_a_topic_the_bag_lacks_says_the_rig(tmp_path: Path) -> None:
    bag = write_field_bag(tmp_path / "field.mcap", n=3)
    rig = _rig(tmp_path, '[replay]\nmap = { "/gps/fix" = "gps" }\n')
    done = _cli("replay", str(bag), str(rig), "--run-dir", str(tmp_path / "run"))
    line = _one_line(done.stderr)
    assert done.returncode == 2, done.stderr
    assert re.search(r"tables\.toml: replay\.map /gps/fix=gps: the bag has no topic", line), line
