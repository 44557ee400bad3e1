"""A backseat computer for the tests, written from the protocol description in shared/specs/slocum.md s. 1
(MIT's slocum_glider_extctl_serial behaviour), NOT from hil_bridge's implementation: it imports nothing of
hil_bridge. Runs as its own process on the glider's extctl pty at 9600 8N1 (pyserial).

    python backseat_client.py PORT WPT_LON_DDMM WPT_LAT_DDMM BLOB_FILE

1. wait for the plain line START, write "Waiting for the $HI", wait for exactly $HI*01 (MIT blocker);
2. FR,extctl.ini: collect $FI,<b64> chunks (each decoded on its own) until $FI*0F; index map from it
   (MIT dialect: "os"/"is" section lines, index = position in the file, not reset at "is");
3. write junk and a sentence with a wrong checksum (to be counted and ignored), then take over the
   waypoint: SW u_mission_param_a/b (lon/lat DDMM) and MD setting mode bit 4 (goto_wpt);
4. send BLOB_FILE with FW,bsd.log / FO chunks of 192 bytes (256 base64 chars) / FC, then read it back
   with FR,bsd.log,logs and write it to BLOB_FILE + ".back";
5. print one JSON line of what it saw, keep reading SD until the glider says $BY*1B.
"""

from __future__ import annotations

import base64
import json
import sys
import time

import serial


def xor(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def nmea(body: str) -> bytes:
    return b"$" + body.encode() + b"*%02X\r\n" % xor(body.encode())


def valid(line: bytes) -> bool:
    line = line.strip()
    if len(line) < 4 or line[:1] != b"$" or line[-3:-2] != b"*":
        return False
    return line[-2:].upper() == b"%02X" % xor(line[1:-3])


class Port:
    def __init__(self, path: str) -> None:
        self.s = serial.Serial(path, baudrate=9600, bytesize=8, parity="N", stopbits=1, timeout=1.0,
                               xonxoff=False, rtscts=False, dsrdtr=False)
        self.sd: list[bytes] = []

    def line(self, deadline: float) -> bytes:
        while time.monotonic() < deadline:
            raw = self.s.readline()
            if raw:
                raw = raw.strip()
                if raw.startswith(b"$SD") and valid(raw):
                    self.sd.append(raw)
                return raw
        raise TimeoutError("no line from the glider")

    def write(self, data: bytes) -> None:
        self.s.write(data)
        self.s.flush()


def main() -> int:
    path, lon, lat, blob = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
    deadline = time.monotonic() + 120.0
    p = Port(path)
    while p.line(deadline) != b"START":
        pass
    p.write(b"Waiting for the $HI\r\n")
    while p.line(deadline) != b"$HI*01":
        pass
    # extctl.ini
    p.write(nmea("FR,extctl.ini"))
    ini = b""
    while True:
        ln = p.line(deadline)
        if ln == b"$FI*0F":
            break
        if ln.startswith(b"$FI,") and valid(ln):
            ini += base64.b64decode(ln[4:-3])
    index: dict[str, int] = {}
    n = 0
    for row in ini.decode().splitlines():
        if row.strip() in ("os", "is"):
            continue
        index[row.split()[0]] = n
        n += 1
    # garbage and a bad checksum: the glider must count and ignore them
    p.write(b"\x00\x07hello glider\r\n")
    p.write(b"$SW,%d:99.000000*00\r\n" % index["u_mission_param_a"])
    a, b = index["u_mission_param_a"], index["u_mission_param_b"]
    p.write(b"junk" + nmea(f"SW,{a}:{lon:f},{b}:{lat:f}"))
    p.write(nmea("MD,4,4"))
    # file round trip
    with open(blob, "rb") as f:
        data = f.read()
    p.write(nmea("FW,bsd.log"))
    for k in range(0, len(data), 192):
        p.write(nmea("FO," + base64.b64encode(data[k : k + 192]).decode()))
        time.sleep(0.01)
    p.write(nmea("FC"))
    time.sleep(0.2)
    p.write(nmea("FR,bsd.log,logs"))
    back = b""
    while True:
        ln = p.line(deadline)
        if ln == b"$FI*0F":
            break
        if ln.startswith(b"$FI,") and valid(ln):
            back += base64.b64decode(ln[4:-3])
    with open(blob + ".back", "wb") as f:
        f.write(back)
    print(json.dumps({"index": index, "ini_bytes": len(ini), "sd_lines": len(p.sd)}), flush=True)
    while p.line(deadline) != b"$BY*1B":
        pass
    print(json.dumps({"bye": True, "sd_lines": len(p.sd)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
