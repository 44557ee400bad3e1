"""The glider's side of extctl: the science computer's ``extctl`` proglet, toward a real backseat computer.

Protocol: ``shared/specs/slocum.md`` s. 1 (MIT ``slocum_glider_extctl_serial``, Teledyne's class as quoted
by the Rutgers manual). :class:`ExtctlGlider` is the session, pure bytes in and out (files go through a
:class:`FileStore`, the run directory in a run):

* start: ``START`` (a plain line) then ``$HI*01``, repeated each cycle until the backseat answers
  (MIT's blocker waits for ``START``, writes ``Waiting for the $HI`` and waits for ``$HI*01``; a backseat
  that skips the wait just sees the ``$HI``); at the end ``$BY*1B``;
* every cycle ``$SD,i:v,...`` with the ``is`` sensors of ``extctl.ini`` (several sentences of
  :data:`PAIRS_PER_SD` pairs), values from the variable store in Slocum units;
* ``$SW,i:v`` writes ``os`` (and ``mp``) sensors into the variable store (a write to an ``is`` index is
  refused and counted); ``$MD,mask,value`` sets ``u_mission_mode`` = (old & ~mask) | (value & mask);
* files: ``$FR,name[,dir]`` is answered with ``$FI,<base64>`` chunks of ``packet_size`` bytes and
  ``$FI*0F``; in the ``go`` flow (Teledyne's) each next chunk waits for the backseat's ``$GO``, in the
  ``plain`` flow (MIT's) they go at once; a missing file is ``$ER,name``. ``$FW,name[,dir]`` opens a file,
  each ``$FO,<base64>`` chunk is decoded on its own and appended (and answered ``$NEXT``, which Teledyne's
  sender waits for and MIT's ignores), ``$FC`` closes it. ``$LS,dir,pattern`` is answered with
  ``$DIR,<paths>,`` (trailing empty field, as Teledyne's example shows);
* ``$TT*00`` (the pilot's ``u4stalk``) asks the backseat for a terminal; ``$TS,S`` accepts (bytes that
  follow are the backseat's terminal until ``$TS`` ends it or the pilot leaves), ``$TS,F`` refuses.

Input lines that are not valid sentences are cut at their last ``$`` and tried again (MIT's receiver,
for the glider's boot junk); what still fails is counted (``garbage``, ``bad_checksum``) and ignored.
"""

from __future__ import annotations

import base64
import binascii
import fnmatch
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from hil_bridge.codecs.nmea_framing import RawSentence, checksum, frame, split_sentence
from hil_bridge.errors import ConfigError, DecodeError
from hil_bridge.links.extctl import ExtctlConfig, parse_extctl_ini
from hil_bridge.slocum.variables import Variables

__all__ = ["PAIRS_PER_SD", "DirectoryFiles", "ExtctlGlider", "FileStore", "detect_dialect", "load_extctl_ini"]

PAIRS_PER_SD = 8
MAX_LINE = 4096  # an FO line of Teledyne's 600-byte packets is 809 bytes; MIT's 265
START_LINE = b"START\r\n"


class FileStore(Protocol):
    """Where the proglet's files live (science ``config/`` for FR, ``logs/`` for FW)."""

    def read(self, name: str, directory: str) -> bytes | None: ...
    def open_write(self, name: str, directory: str) -> None: ...
    def append(self, data: bytes) -> None: ...
    def close_write(self) -> str | None: ...
    def listdir(self, directory: str, pattern: str) -> list[str]: ...


def _safe(name: str) -> str:
    base = name.replace("\\", "/").split("/")[-1]
    if not base or base in (".", "..") or not all(c.isalnum() or c in "._-" for c in base):
        raise ValueError(f"bad file name {name!r}")
    return base


class DirectoryFiles:
    """A :class:`FileStore` under ``root``: ``root/config`` (FR default), ``root/logs`` (FW default),
    other directories by name (``$FR,x.tbd,logs``); names are reduced to their last path component."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._w: Path | None = None
        self.written: list[Path] = []

    def _dir(self, directory: str, default: str) -> Path:
        d = _safe(directory) if directory else default
        return self.root / d

    def read(self, name: str, directory: str) -> bytes | None:
        try:
            return (self._dir(directory, "config") / _safe(name)).read_bytes()
        except (OSError, ValueError):
            return None

    def open_write(self, name: str, directory: str) -> None:
        d = self._dir(directory, "logs")
        d.mkdir(parents=True, exist_ok=True)
        self._w = d / _safe(name)
        self._w.write_bytes(b"")
        self.written.append(self._w)

    def append(self, data: bytes) -> None:
        if self._w is None:
            raise ValueError("no file open for writing")
        with self._w.open("ab") as f:
            f.write(data)

    def close_write(self) -> str | None:
        w, self._w = self._w, None
        return None if w is None else str(w)

    def listdir(self, directory: str, pattern: str) -> list[str]:
        d = self._dir(directory, "logs")
        pat = pattern if any(c in pattern for c in "*?[") else f"*{pattern}"
        try:
            names = sorted(p.name for p in d.iterdir() if p.is_file() and fnmatch.fnmatch(p.name, pat))
        except OSError:
            return []
        return [f"c:/{d.name}/{n}" for n in names]


def detect_dialect(text: str) -> str:
    """``teledyne`` when the file has ``#`` comments, an ``mp`` section or ``baud``/``packet_size`` keys
    (Teledyne's newer layout); else ``mit`` (bare ``os``/``is`` sections)."""
    for raw in text.splitlines():
        s = raw.strip()
        if s.startswith("#") or s.split("#")[0].strip() in ("mp", "baud", "packet_size"):
            return "teledyne"
    return "mit"


def load_extctl_ini(path: Path) -> tuple[ExtctlConfig, str]:
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read extctl.ini ({exc.strerror})") from exc
    return parse_extctl_ini(text, str(path)), detect_dialect(text)


@dataclass
class ExtctlStats:
    lines: int = 0
    garbage: int = 0
    bad_checksum: int = 0
    unknown: int = 0
    rejected: int = 0
    sd_sent: int = 0
    sw_values: int = 0
    md: int = 0
    files_read: int = 0
    files_written: int = 0
    chunks_in: int = 0
    chunks_out: int = 0
    errors: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        d = dict(self.__dict__)
        d["errors"] = self.errors[-5:]
        return d


class ExtctlGlider:
    """One proglet session. :meth:`feed` the bytes the backseat sent; send what every method returns."""

    def __init__(self, config: ExtctlConfig, variables: Variables, files: FileStore, *, flow: str = "plain") -> None:
        if flow not in ("plain", "go"):
            raise ConfigError(f"extctl flow {flow!r}: expected 'plain' (MIT) or 'go' (Teledyne)")
        self.config, self.vars, self.files, self.flow = config, variables, files, flow
        self.stats = ExtctlStats()
        self.running = False
        self.answered = False
        self.terminal = False
        self.terminal_rx = bytearray()
        self.last_tt: str | None = None
        self._buf = bytearray()
        self._pending: list[bytes] = []  # FI chunks waiting for $GO
        self.writable = {s.index for s in config.sensors if s.section in ("os", "mp")}
        self.log: list[str] = []

    # ------------------------------------------------------------------ glider -> backseat
    def start(self) -> bytes:
        self.running = True
        return START_LINE + frame("HI")

    def stop(self) -> bytes:
        self.running = False
        return frame("BY")

    def cycle(self) -> bytes:
        """Once per control cycle: the hello until answered, then the sensor data."""
        if not self.running:
            return b""
        out = b"" if self.answered else START_LINE + frame("HI")
        pairs = []
        for s in self.config.section("is"):
            v = self.vars.get(s.name)
            if math.isfinite(v):
                pairs.append(f"{s.index}:{v:.6f}")
        for k in range(0, len(pairs), PAIRS_PER_SD):
            out += frame("SD," + ",".join(pairs[k : k + PAIRS_PER_SD]))
            self.stats.sd_sent += 1
        return out

    def request_terminal(self) -> bytes:
        self.last_tt = "asked"
        return frame("TT")

    def end_terminal(self) -> None:
        self.terminal = False

    # ------------------------------------------------------------------ backseat -> glider
    def feed(self, data: bytes) -> bytes:
        """Process received bytes; the replies to send."""
        if self.terminal:
            self.terminal_rx += data
            return b""
        self._buf += data
        out = bytearray()
        while True:
            nl = self._buf.find(b"\n")
            if nl < 0:
                if len(self._buf) > MAX_LINE:
                    self.stats.garbage += 1
                    del self._buf[:]
                break
            line = bytes(self._buf[: nl + 1]).strip()
            del self._buf[: nl + 1]
            if not line:
                continue
            self.stats.lines += 1
            out += self._line(line)
            if self.terminal:  # the rest of the bytes belong to the terminal
                self.terminal_rx += self._buf
                del self._buf[:]
                break
        return bytes(out)

    def _line(self, line: bytes) -> bytes:
        if line.startswith(b"Waiting for the $HI"):
            self.answered = True
            return frame("HI")
        s = self._sentence(line)
        if s is None:
            return b""
        self.answered = True
        try:
            return self._handle(s)
        except (DecodeError, ValueError) as exc:
            self.stats.rejected += 1
            self.stats.errors.append(f"{s.raw[:40]!r}: {exc}")
            return b""

    def _sentence(self, line: bytes) -> RawSentence | None:
        first, last = line.find(b"$"), line.rfind(b"$")
        errors = []
        for start in dict.fromkeys((first, last)):
            if start < 0:
                continue
            try:
                return split_sentence(line[start:], starts=b"$")
            except DecodeError as exc:
                errors.append(str(exc))
        if any("checksum mismatch" in e for e in errors):
            self.stats.bad_checksum += 1
        else:
            self.stats.garbage += 1
        return None

    def _handle(self, s: RawSentence) -> bytes:
        a, f = s.address, s.fields
        if a == "SW":
            for item in f:
                idx, sep, val = item.partition(":")
                if not sep or not idx.isdigit():
                    raise DecodeError(f"SW: expected index:value, got {item!r}")
                i, v = int(idx), float(val)
                if not math.isfinite(v):
                    raise DecodeError("SW: not a finite value")
                if i not in self.writable:
                    raise DecodeError(f"SW: index {i} is not an os/mp sensor")
                self.vars.set(self.config.sensor(i).name, v)
                self.stats.sw_values += 1
            return b""
        if a == "MD":
            if len(f) != 2 or not all(x.isdigit() for x in f):
                raise DecodeError("MD: expected mask,value")
            mask, value = int(f[0]), int(f[1])
            old = int(self.vars.get("u_mission_mode", 0.0))
            self.vars.set("u_mission_mode", (old & ~mask) | (value & mask))
            self.stats.md += 1
            return b""
        if a == "FR":
            if not 1 <= len(f) <= 2 or not f[0]:
                raise DecodeError("FR: expected name[,dir]")
            return self._file_read(f[0], f[1] if len(f) > 1 else "")
        if a == "GO":
            return self._pending.pop(0) if self._pending else b""
        if a == "FW":
            if not 1 <= len(f) <= 2 or not f[0]:
                raise DecodeError("FW: expected name[,dir]")
            self.files.close_write()
            self.files.open_write(f[0], f[1] if len(f) > 1 else "")
            self.stats.files_written += 1
            self.log.append(f"FW {f[0]}")
            return b""
        if a == "FO":
            if len(f) != 1:
                raise DecodeError("FO: expected one base64 field")
            chunk = f[0] + "=" * (-len(f[0]) % 4)  # DSOR pads; each chunk decodes on its own
            try:
                data = base64.b64decode(chunk, validate=True)
            except (binascii.Error, ValueError) as exc:
                raise DecodeError("FO: bad base64") from exc
            self.files.append(data)
            self.stats.chunks_in += 1
            return frame("NEXT")
        if a == "FC":
            self.log.append(f"FC {self.files.close_write()}")
            return b""
        if a == "LS":
            d = f[0] if f else ""
            pat = f[1] if len(f) > 1 else "*"
            return frame("DIR," + ",".join([*self.files.listdir(d, pat), ""]))
        if a == "TS":
            ok = f == ("S",)
            self.last_tt = "S" if ok else "F"
            self.terminal = ok
            return b""
        if a in ("HI", "BY", "SD", "FI", "TT", "NEXT", "DIR", "ER"):
            self.stats.unknown += 1  # glider-side sentences echoed back: ignore
            return b""
        self.stats.unknown += 1
        return b""

    def _file_read(self, name: str, directory: str) -> bytes:
        data = self.files.read(name, directory)
        if data is None:
            self.stats.errors.append(f"FR {name}: no such file")
            return frame(f"ER,{name}")
        self.stats.files_read += 1
        size = max(1, self.config.packet_size)
        chunks = [frame("FI," + base64.b64encode(data[k : k + size]).decode("ascii"))
                  for k in range(0, len(data), size)]
        chunks.append(frame("FI"))
        self.stats.chunks_out += len(chunks) - 1
        if self.flow == "plain":
            return b"".join(chunks)
        self._pending = chunks[1:]
        return chunks[0]


def verify(line: bytes) -> bool:
    """Whether a line is a well-framed extctl sentence (for tests and tools)."""
    body, star, ck = line.strip().lstrip(b"$").partition(b"*")
    return bool(star) and len(ck) == 2 and format(checksum(body), "02X").encode() == ck.upper()
