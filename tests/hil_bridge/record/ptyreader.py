"""A separate process reading ptys: ``python ptyreader.py OUT_DIR TOTAL_BYTES PATH...``.

Opens every path (raw, as flight software would), reads until TOTAL_BYTES arrived over all of them or
3 s pass without a byte, then writes ``OUT_DIR/<basename>.bin`` with what each one carried, and exits.
Prints ``ready`` once every port is open.
"""

from __future__ import annotations

import os
import select
import sys
import time
import tty
from pathlib import Path


def main() -> None:
    out, total, paths = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
    fds = {}
    for p in paths:
        fd = os.open(p, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(fd)
        fds[fd] = Path(p).name
    got = {fd: bytearray() for fd in fds}
    print("ready", flush=True)
    last = time.monotonic()
    open_fds = set(fds)
    while open_fds and sum(len(b) for b in got.values()) < total and time.monotonic() - last < 3.0:
        r, _, _ = select.select(list(open_fds), [], [], 0.2)
        for fd in r:
            try:
                data = os.read(fd, 65536)
            except BlockingIOError:
                continue
            except OSError:  # EIO: the bridge closed its side
                data = b""
            if not data:
                open_fds.discard(fd)
                continue
            got[fd].extend(data)
            last = time.monotonic()
    for fd, name in fds.items():
        (out / f"{name}.bin").write_bytes(bytes(got[fd]))
    print("done", flush=True)


if __name__ == "__main__":
    main()
