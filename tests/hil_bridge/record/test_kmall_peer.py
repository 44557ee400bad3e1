"""The .kmall capture peer in process: it records what its port sends, and a map that cannot be made is one line."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

from hil_bridge.environment.dem import open_profile_seabed
from hil_bridge.paths import PROFILES_DIR
from hil_bridge.record.kmall import KmallCapture
from hil_bridge.run.peer import RunContext
from hil_bridge.timing import Mode
from sim_core.environment.profile import load_environment


def _ctx(tmp_path: Path, seabed: object = None) -> RunContext:
    env = load_environment(PROFILES_DIR / "environments" / "conception_bay.toml")
    return RunContext(mode=Mode.MAX, speed=1.0, period_ns=4 * 10**9, frame=env.frame(),
                      start_utc=datetime(2026, 6, 1, tzinfo=UTC), t0_ns=0, run_dir=tmp_path / "run", seed=0,
                      rig_name="t", sim_clock=lambda: 0, seabed=seabed)  # type: ignore[arg-type]


def test_the_peer_writes_what_the_port_sends_and_reports_a_failed_map_in_one_line(tmp_path: Path) -> None:
    ctx = _ctx(tmp_path)
    peer = KmallCapture(["mb"], tmp_path / "cap")
    peer.open(ctx)
    port = ctx.open_port("mb", "udp://127.0.0.1:9")  # discard port: nobody listens
    other = ctx.open_port("gps", "udp://127.0.0.1:9")
    port.send(b"not a datagram")
    other.send(b"$GPGGA")
    port.close()
    other.close()
    peer.close()
    assert (tmp_path / "cap" / "mb.kmall").read_bytes() == b"not a datagram"
    assert not (tmp_path / "cap" / "gps.kmall").exists()
    s = peer.summary()
    assert s["kmall"] == {"mb": {"file": str(tmp_path / "cap" / "mb.kmall"), "bytes": 14}}
    assert s["map"] == {"error": "ValueError: the run's environment has no DEM to compare the soundings with"}

    env = load_environment(PROFILES_DIR / "environments" / "conception_bay.toml")
    ctx2 = _ctx(tmp_path, open_profile_seabed(env, env.frame()))
    peer2 = KmallCapture(["mb"], None)  # no --capture: scratch in the run directory, no path reported
    peer2.open(ctx2)
    peer2.close()
    s2 = peer2.summary()
    assert (tmp_path / "run" / "mb.kmall").exists() and s2["kmall"]["mb"]["file"] is None
    assert s2["map"] == {"error": "ConfigError: no soundings to map"}
