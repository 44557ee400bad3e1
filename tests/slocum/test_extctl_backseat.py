"""The extctl proglet toward a real backseat process on a real pty (9600 8N1), flying MIT's backse01.

The backseat (tests/slocum/backseat_client.py) is written from the protocol description, not from our
implementation: it does MIT's START/$HI handshake, reads extctl.ini with FR, sends junk and a wrong
checksum, takes over the waypoint (SW u_mission_param_a/b, MD bit 4 = goto_wpt), and round-trips a file
(FW/FO/FC then FR). The glider must turn to the waypoint, count and ignore the junk, and keep the file
byte for byte. The run loop is driven by tests/slocum/drive.py (the loop itself is not in this worktree).
"""

from __future__ import annotations

import base64
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_bridge.codecs.nmea_framing import frame
from hil_bridge.links.extctl import deg_to_ddmm, parse_extctl_ini
from hil_bridge.slocum.extctl_glider import DirectoryFiles, ExtctlGlider, detect_dialect
from hil_bridge.slocum.interpreter import SlocumConfig
from hil_bridge.slocum.peer import SlocumFlightComputer, SlocumSettings
from hil_bridge.slocum.variables import Variables

from .drive import Driver, mean_heading

HERE = Path(__file__).resolve().parent
MIT = HERE.parents[2] / "shared" / "data" / "real" / "slocum" / "mit-mers-slocum_glider"
needs_data = pytest.mark.skipif(not MIT.is_dir(), reason="the real Slocum files are absent")
pytest.importorskip("serial", reason="the backseat client opens the pty with pyserial")

LAT, LON = 41.5, -70.7
PARAMS = {"u_mission_param_c": 15.0, "u_mission_param_d": 3.0, "u_mission_param_e": 3.0,
          "u_mission_param_f": -0.45, "u_mission_param_h": 0.45, "u_mission_param_j": 0.0}


@needs_data
@pytest.mark.timeout(300)
def test_backseat_takes_over_the_waypoint_and_round_trips_a_file(tmp_path: Path) -> None:
    settings = SlocumSettings(SlocumConfig(), MIT / "backse01" / "backse01.mi", "pty://ttyEXTCTL",
                              MIT / "backse01" / "extctl.ini", "auto", None, PARAMS)
    peer = SlocumFlightComputer("slocum", settings)
    drv = Driver(peer, tmp_path, lat=LAT, lon=LON)
    # the waypoint 1.5 km east of the start
    wlat, wlon, _ = drv.frame.geodetic_of(0.0, 1500.0)
    blob = tmp_path / "blob.bin"
    blob.write_bytes(os.urandom(1000) + bytes(range(256)) + b"=\r\n$FI*0F\r\n")  # awkward bytes included
    client = subprocess.Popen([sys.executable, str(HERE / "backseat_client.py"), str(tmp_path / "ttyEXTCTL"),
                               f"{deg_to_ddmm(wlon):.6f}", f"{deg_to_ddmm(wlat):.6f}", str(blob)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    fc = peer.interpreter
    try:
        guard = time.monotonic() + 120  # a guard against a hung client, not a timing assertion
        while not (Path(str(blob) + ".back").exists() and int(fc.vars.get("u_mission_mode")) == 4):
            assert client.poll() is None, client.stderr.read() if client.stderr else ""
            assert time.monotonic() < guard, "the backseat did not finish its part"
            drv.cycle(wait_s=0.05)
        switched = len(drv.heading)
        for _ in range(150):  # 10 minutes of flight on the backseat's waypoint
            drv.cycle(wait_s=0.002)
        drv.service(0.2)
    finally:
        drv.end()
    out, err = client.communicate(timeout=60)
    assert client.returncode == 0, err
    seen = [json.loads(x) for x in out.splitlines()]
    assert seen[0]["index"]["u_mission_param_a"] == 1 and seen[0]["index"]["m_depth"] == 18
    assert seen[-1]["bye"] and seen[-1]["sd_lines"] > 10

    st = peer.extctl.stats
    assert st.garbage >= 1 and st.bad_checksum >= 1  # counted ...
    assert fc.vars.get("u_mission_param_a") == pytest.approx(deg_to_ddmm(wlon), abs=1e-6)  # ... and ignored
    assert fc.vars.get("u_mission_param_b") == pytest.approx(deg_to_ddmm(wlat), abs=1e-6)
    assert Path(str(blob) + ".back").read_bytes() == blob.read_bytes()
    assert (tmp_path / "slocum" / "science" / "logs" / "bsd.log").read_bytes() == blob.read_bytes()
    # before the switch the glider held param j (north); after it, it flies to the waypoint (east)
    n0, e0 = drv.pos[switched + 60]
    bearing = math.atan2(1500.0 - e0, 0.0 - n0)
    late = drv.heading[switched + 60:]
    assert abs(math.remainder(mean_heading(late) - bearing, 2 * math.pi)) < math.radians(20)
    assert drv.pos[-1][1] > drv.pos[switched][1] + 100  # it made way east (yos of 3-15 m at ~0.25 m/s)
    assert any(e.text.startswith("4:goto_wpt active") for e in fc.events)


TWR_INI = """# extctl.ini in Teledyne's layout: comments, mp section, trailing keys
mp
u_mission_param_a   # the backseat's waypoint
os
sci_generic_a X
is
m_present_time timestamp
m_depth m   # depth

baud
9600
packet_size
100
"""


def test_teledyne_dialect_go_flow_and_mp_writes(tmp_path: Path) -> None:
    assert detect_dialect(TWR_INI) == "teledyne"
    assert detect_dialect((MIT / "backse01" / "extctl.ini").read_text()) == "mit" if MIT.is_dir() else True
    cfg = parse_extctl_ini(TWR_INI)
    v = Variables({"m_depth": 12.5, "m_present_time": 1.5e9})
    files = DirectoryFiles(tmp_path)
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "a.tbd").write_bytes(b"x" * 250)
    g = ExtctlGlider(cfg, v, files, flow="go")
    assert g.start() == b"START\r\n$HI*01\r\n"
    sd = g.cycle()
    assert b"$SD,2:1500000000.000000,3:12.500000*" in sd
    # SW on the mp index and the os index; an is index is refused and counted
    g.feed(frame("SW,0:-7044.220000,1:3.5") + frame("SW,3:1.0"))
    assert v.get("u_mission_param_a") == -7044.22 and v.get("sci_generic_a") == 3.5
    assert v.get("m_depth") == 12.5 and g.stats.rejected == 1
    # FR with a directory, GO flow: one chunk per $GO, 100-byte packets
    first = g.feed(frame("FR,a.tbd,logs"))
    got = [first]
    while not got[-1].startswith(b"$FI*0F"):
        got.append(g.feed(frame("GO")))
    assert len(got) == 4  # 100 + 100 + 50 bytes, then the end
    assert b"".join(base64.b64decode(c[4:].split(b"*")[0]) for c in got[:-1]) == b"x" * 250
    assert g.feed(frame("FR,nothere.tbd,logs")).startswith(b"$ER,nothere.tbd*")
    # FW/FO answered with $NEXT (Teledyne's sender waits for it); no FC needed for the data to be there
    assert g.feed(frame("FW,bsd.log,logs")) == b""
    assert g.feed(frame("FO," + base64.b64encode(b"abc").decode())) == b"$NEXT*07\r\n"
    assert (tmp_path / "logs" / "bsd.log").read_bytes() == b"abc"
    assert g.feed(frame("LS,logs,.tbd")).startswith(b"$DIR,c:/logs/a.tbd,*")
    # MD: bits in mask take those of value
    v.set("u_mission_mode", 0b10011)
    g.feed(frame("MD,3,2"))
    assert int(v.get("u_mission_mode")) == 0b10010
    # $TT / $TS: S opens the terminal, everything after it is the backseat's terminal output
    assert g.request_terminal() == b"$TT*00\r\n"
    g.feed(b"$TS,S*78\r\nlogin: ")
    assert g.terminal and bytes(g.terminal_rx) == b"login: "
    g2 = ExtctlGlider(cfg, v, files)
    g2.feed(b"$TS,F*6D\r\n")
    assert g2.last_tt == "F" and not g2.terminal
    # the README's wrong checksums are bad checksums here
    g2.feed(b"$TS,S*7f\r\n$TS,F*6a\r\n")
    assert g2.stats.bad_checksum == 2 and not g2.terminal
