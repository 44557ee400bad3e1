"""The loopback-multibeam rig from outside: KMALL on UDP, the ``.kmall`` capture, the map.

``hil-bridge run`` runs the rig as a real process (its loopback flight computer a process of its own
on ptys, which must skip the multibeam's UDP port), with the multibeam's port pointed at this test's
UDP socket. Checked:

* every UDP packet that arrives is exactly one KMALL datagram (its length field is the packet's
  length) and is byte for byte one of the datagrams of ``<capture>/multibeam.kmall``: the file
  holds what went on the wire (packets the kernel drops when this reader falls behind are not
  counted against the bridge: the check is on what arrived);
* the independent reader pykmall (UNH CCOM) indexes the file (one #IIP, one #IOP, an #SKM and #SPO
  per #MRZ) and its soundings match the run's DEM: unbiased within 5 cm, spread under 0.2 m (the
  profile's range noise, 2 cm + 0.1 % of up to 45 m slant ranges over 45-50 m of water, and its
  0.1 deg pointing noise at up to 60 deg off vertical, 0.12 m at the swath edge);
* no ``samples_multibeam.csv`` (its pings are in the .kmall);
* the run summary's ``map`` and ``hil-bridge map`` on the capture agree on the multibeam's numbers
  (the same soundings), and the map's GeoTIFFs carry the UTM CRS.
"""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
RIG = REPO / "device_profiles" / "rigs" / "loopback-multibeam.toml"


def _datagrams(data: bytes) -> list[bytes]:
    out, i = [], 0
    while i + 4 <= len(data):
        (n,) = struct.unpack_from("<I", data, i)
        out.append(data[i : i + n])
        i += n
    return out


@pytest.mark.slow
def test_loopback_multibeam_rig_sends_kmall_over_udp_and_maps(tmp_path: Path) -> None:
    kmall_reader = pytest.importorskip("KMALL", reason="pykmall is in the test extra").kmall
    import rasterio

    from hil_bridge.environment.dem import open_profile_seabed
    from sim_core.environment.profile import load_environment

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    port = sock.getsockname()[1]
    got: list[bytes] = []
    stop = threading.Event()

    def listen() -> None:
        while not stop.is_set():
            try:
                got.append(sock.recv(65536))
            except TimeoutError:
                continue

    rig = tmp_path / "rig.toml"
    rig.write_text(RIG.read_text().replace("udp://127.0.0.1:6021", f"udp://127.0.0.1:{port}"))
    cap, summary_path = tmp_path / "cap", tmp_path / "summary.json"
    reader = threading.Thread(target=listen, daemon=True)
    reader.start()
    try:
        proc = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", str(rig), "--capture", str(cap),
                               "--summary", str(summary_path), "--no-progress", "--duration", "20m"],
                              capture_output=True, text=True, cwd=REPO, timeout=600,
                              env={**os.environ, "PYTHONPATH": str(REPO)})
    finally:
        stop.set()
        reader.join(2.0)
        sock.close()
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads(summary_path.read_text())
    assert s["error"] is None and s["ended_by"] == "duration"
    assert s["streams"]["multibeam"]["port"] == f"127.0.0.1:{port}"
    assert s["mission"]["gps_fixes"] >= 5  # the flight computer flew (and did not die on the UDP port)

    path = cap / "multibeam.kmall"
    data = path.read_bytes()
    assert s["kmall"]["multibeam"]["bytes"] == len(data) == s["streams"]["multibeam"]["bytes"]
    in_file = _datagrams(data)
    assert b"".join(in_file) == data
    assert got, "no UDP packet arrived"
    file_set = set(in_file)
    for pkt in got:
        assert struct.unpack_from("<I", pkt)[0] == len(pkt) and pkt in file_set
    assert {p[4:8] for p in got} >= {b"#MRZ", b"#SKM", b"#SPO"}
    assert not (cap / "samples_multibeam.csv").exists()

    k = kmall_reader(str(path))
    k.index_file()
    counts = k.Index["MessageType"].value_counts().to_dict()
    n_mrz = counts["b'#MRZ'"]
    assert n_mrz > 1000 and counts["b'#IIP'"] == 1 and counts["b'#IOP'"] == 1
    assert counts["b'#SKM'"] == counts["b'#SPO'"] == n_mrz
    # pykmall's extractLonLatZ keeps the rejected beams (zeros): read each #MRZ with it, keep detections
    lat_l, lon_l, z_l = [], [], []
    k.OpenFiletoRead()
    for off in (o for o, t in zip(k.msgoffset, k.msgtype, strict=True) if t == "b'#MRZ'"):
        k.FID.seek(off, 0)
        dg = k.read_EMdgmMRZ()
        snd, info = dg["sounding"], dg["pingInfo"]
        keep = np.asarray(snd["detectionType"]) == 0
        z_l.append(np.asarray(snd["z_reRefPoint_m"])[keep] - info["z_waterLevelReRefPoint_m"])
        lat_l.append(info["latitude_deg"] + np.asarray(snd["deltaLatitude_deg"])[keep])
        lon_l.append(info["longitude_deg"] + np.asarray(snd["deltaLongitude_deg"])[keep])
    k.closeFile()
    lat, lon, z = (np.concatenate(x) for x in (lat_l, lon_l, z_l))
    ok = np.isfinite(z)
    env = load_environment(REPO / "device_profiles" / "environments" / "conception_bay.toml")
    frame = env.frame()
    seabed = open_profile_seabed(env, frame)
    assert seabed is not None
    n, e, _ = frame.to_ned(lat[ok], lon[ok], 0.0)
    d = z[ok] - seabed.depth_many(n, e)
    assert d.size > 100_000 and abs(d.mean()) < 0.05 and d.std() < 0.2

    numbers = s["map"]
    assert numbers["soundings"] == d.size and numbers["coverage_km2"] > 0.01
    assert abs(numbers["difference_to_dem"]["mean_m"]) < 0.05
    mapped = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "map", str(cap), "--env", "conception_bay"],
                            capture_output=True, text=True, cwd=REPO, timeout=300,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    assert mapped.returncode == 0, mapped.stderr
    whole = json.loads(mapped.stdout)
    key = "multibeam:multibeam.kmall"
    assert whole["soundings_by_source"][key] == numbers["soundings"]
    assert whole["difference_to_dem"]["by_source"][key] == numbers["difference_to_dem"]["by_source"][key]
    assert set(whole["soundings_by_source"]) == {key, "dvl", "altimeter"}
    with rasterio.open(cap / "map" / "coverage.tif") as cov:
        assert cov.crs.to_epsg() == 32622  # UTM 22N off Newfoundland
    assert (cap / "map" / "map.png").stat().st_size > 10_000


def test_the_loopback_flight_computer_skips_network_ports(tmp_path: Path) -> None:
    """Its config lists every instrument; a UDP one (host:port, not a device path) is not opened as a pty."""
    from hil_bridge.loopback.process import build
    from hil_bridge.paths import PROFILES_DIR

    fds = [os.openpty(), os.openpty()]
    try:
        config = {
            "link": os.ttyname(fds[0][1]),
            "ports": [{"name": "pressure", "path": os.ttyname(fds[1][1]), "protocol": "valeport_miniips",
                       "options": {}, "kind": "pressure", "baud": 9600},
                      {"name": "multibeam", "path": "127.0.0.1:6021", "protocol": "kmall", "options": {},
                       "kind": "multibeam", "baud": 115200}],
            "mission": {"waypoints": [[47.5, -53.0]]}, "origin": [47.5, -53.0],
            "status": str(tmp_path / "status.json"),
            "fc_profile": str(PROFILES_DIR / "flight_computers" / "loopback-line.toml"),
        }
        fc = build(config)
        assert list(fc.ports) == ["pressure"]
        for p in fc.ports.values():
            p.close()
        os.close(fc.link_fd)
    finally:
        for a, b in fds:
            os.close(a)
            os.close(b)
