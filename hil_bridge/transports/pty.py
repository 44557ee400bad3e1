"""``pty://NAME``: a virtual serial port for flight software on the same machine.

A raw pseudo-terminal; ``NAME`` becomes a stable symlink in the run directory (``run/ttyGPS`` ->
``/dev/pts/7``) that the flight software opens like any serial port. Behaviour (facts in
``shared/specs/interfaces.md``):

* Output is paced at the baud rate the peer set on its end (read from ``termios.tcgetattr(master)``
  at 10 bits a byte, 8N1) on an absolute schedule: byte ``k`` of a busy line is released at
  ``origin + k * 10 s / baud`` on the pacing clock, so late pumps catch up and nothing drifts. The
  pacing clock is wall time by default; the run loop passes the simulation clock estimate in
  accelerated modes (so pacing scales with the speed) and turns pacing off at max speed
  (:meth:`PtyTransport.set_pacing`).
* Non-blocking: while no peer has the port open, or the peer leaves more than ``max_backlog`` bytes
  unread, output is dropped and counted; a message that does not fit the pacing queue (the peer's
  baud rate is too low for the stream) is dropped and counted too, and reported.
* The bridge keeps its own slave descriptor open, so the peer can close and reopen the port (the
  pty, and its raw settings, survive; reading the master never sees EIO). Opens and closes by the
  peer are seen through inotify on the slave device; on either, bytes left unread in the port are
  flushed, so a reopening peer reads only fresh data. Opens, closes and baud changes are noticed
  in :meth:`~hil_bridge.transports.base.Transport.pump` (call it every block), not per message.
* ``min_baud`` (or :meth:`PtyTransport.require_rate`) states what the stream needs; a peer that sets
  a lower rate is reported once per rate in :attr:`warnings`.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import fcntl
import os
import re
import struct
import termios
import time
import tty
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

from hil_bridge.errors import ConfigError, TransportError
from hil_bridge.transports.base import Option, ParsedUrl, Transport

__all__ = ["BAUD_RATES", "NullModem", "PtyTransport", "baud_of", "make_raw_pty"]

_BITS_PER_BYTE = 10  # 8N1: start bit, 8 data bits, stop bit
_TEN_S_NS = _BITS_PER_BYTE * 1_000_000_000  # numerator of the per-byte time, kept integral

BAUD_RATES: dict[int, int] = {
    getattr(termios, name): int(name[1:]) for name in dir(termios) if re.fullmatch(r"B\d+", name)
}
"""termios speed constant -> bits per second."""

_NAME = re.compile(r"[A-Za-z0-9_.-]+")
_IN_OPEN = 0x20
_IN_CLOSE_WRITE = 0x08
_IN_CLOSE_NOWRITE = 0x10
_EVENT = struct.Struct("iIII")


_BOTHER = 0o010000
"""Linux ``BOTHER`` (asm-generic/termbits.h): the speed is the number in ``termios2.c_ospeed``."""
_TCGETS2 = 0x802C542A
"""Linux ``_IOR('T', 0x2A, struct termios2)``: 4 flag words, c_line, c_cc[19], c_ispeed, c_ospeed (44 bytes)."""
_TERMIOS2 = struct.Struct("4IB19sII")


def baud_of(fd: int) -> int:
    """The output baud rate set on a terminal (either end of a pty), in bits per second (0 = hang-up).

    A peer that set its speed with ``TCSETS2`` and ``BOTHER`` (ArduPilot SITL's ``set_speed`` on Linux
    does, for every rate, AP_HAL_SITL/UART_utils.cpp) shows ``BOTHER`` in the classic speed field: then
    the rate is read with ``TCGETS2``."""
    speed = termios.tcgetattr(fd)[5]
    if speed != _BOTHER:
        return BAUD_RATES.get(speed, 0)
    try:
        buf = fcntl.ioctl(fd, _TCGETS2, bytes(_TERMIOS2.size))
    except OSError:
        return 0
    return int(_TERMIOS2.unpack(buf)[-1])


def make_raw_pty() -> tuple[int, int]:
    """``(master, slave)`` of a new pty, both ends raw (no echo, no line editing, no CR/LF mapping)."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    return master, slave


class _OpenWatch:
    """Counts opens and closes of a device node by other processes (inotify on the slave path)."""

    def __init__(self, path: str) -> None:
        self.fd = -1
        name = ctypes.util.find_library("c")
        try:
            libc = ctypes.CDLL(name, use_errno=True)
            fd = libc.inotify_init1(os.O_NONBLOCK | os.O_CLOEXEC)
            if fd < 0:
                return
            if libc.inotify_add_watch(fd, path.encode(), _IN_OPEN | _IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE) < 0:
                os.close(fd)
                return
            self.fd = fd
        except (OSError, AttributeError):
            self.fd = -1

    @property
    def available(self) -> bool:
        return self.fd >= 0

    def deltas(self) -> list[int]:
        """+1 for each open, -1 for each close since the last call, in order."""
        if self.fd < 0:
            return []
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            return []
        out: list[int] = []
        off = 0
        while off + _EVENT.size <= len(data):
            _wd, mask, _cookie, ln = _EVENT.unpack_from(data, off)
            off += _EVENT.size + ln
            if mask & _IN_OPEN:
                out.append(1)
            if mask & (_IN_CLOSE_WRITE | _IN_CLOSE_NOWRITE):
                out.append(-1)
        return out

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


def _inq(fd: int) -> int:
    """Bytes waiting unread in a terminal's input queue."""
    buf = fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0")
    return int(struct.unpack("i", buf)[0])


def _check_name(url: str, name: str) -> None:
    """The port name of ``pty://NAME``: one path component (the symlink made in the run directory)."""
    if not name:
        raise ConfigError(f"{url}: no port name (expected pty://NAME, e.g. pty://ttyGPS: the symlink NAME "
                          "made in the run directory)")
    if "/" in name:
        raise ConfigError(f"{url}: {name!r} is a path, but a pty is named, not placed: pty://NAME makes the "
                          "symlink NAME in the run directory (--run-dir); a real device is serial:///dev/...")
    if name in (".", ".."):
        raise ConfigError(f"{url}: {name!r} is not a port name (expected pty://NAME, e.g. pty://ttyGPS)")
    if not _NAME.fullmatch(name):
        bad = sorted({c for c in name if not _NAME.fullmatch(c)})
        raise ConfigError(f"{url}: the port name {name!r} has {' '.join(repr(c) for c in bad)}: use letters, "
                          "digits, '_', '.' or '-'")


def _count(lo: int, what: str) -> Callable[[str], int]:
    """An integer URL option at least ``lo``, with an error that says what it counts."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise ValueError(f"expected {what} (a whole number >= {lo})") from None
        if v < lo:
            raise ValueError(f"expected {what} >= {lo}")
        return v

    return parse


class PtyTransport(Transport[bytes]):
    """A paced, non-blocking virtual serial port (see the module docstring)."""

    scheme = "pty"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "min_baud": Option(_count(0, "a baud rate in bits/s"), 0,
                           "lowest peer baud rate the stream needs; a lower one is reported"),
        "max_backlog": Option(_count(1, "a number of bytes"), 4096,
                              "bytes the peer may leave unread before output is dropped"),
        "max_pending": Option(_count(1, "a number of bytes"), 4096,
                              "bytes queued for pacing before messages are dropped"),
    }

    def __init__(
        self,
        name: str,
        run_dir: Path,
        *,
        min_baud: int = 0,
        max_backlog: int = 4096,
        max_pending: int = 4096,
        url: str | None = None,
    ) -> None:
        _check_name(url or f"pty://{name}", name)
        super().__init__(url or f"pty://{name}")
        self.name = name
        self.link = Path(run_dir) / name
        self.min_baud = min_baud
        self.max_backlog = max_backlog
        self.max_pending = max_pending
        self._master = self._slave = -1
        self._watch: _OpenWatch | None = None
        self._tty = ""
        self._clock: Callable[[], int] | None = time.monotonic_ns
        self._pending = bytearray()
        self._baud = 0
        self._origin_ns = 0  # release time of _pending[0]'s schedule origin
        self._sent = 0  # bytes released since _origin_ns
        self._line_free_ns = 0  # when the last released byte has left the (virtual) UART
        self._peers = 0
        self._warned_bauds: set[int] = set()
        self.peer_opens = 0
        self.peer_closes = 0
        self.flushed_bytes = 0
        self.written_bytes = 0  # bytes actually released into the port (paced or not)

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> PtyTransport:
        return cls(
            parsed.location,
            run_dir,
            min_baud=parsed.get_int("min_baud"),
            max_backlog=parsed.get_int("max_backlog"),
            max_pending=parsed.get_int("max_pending"),
            url=parsed.url,
        )

    # ------------------------------------------------------------------ public extras
    @property
    def address(self) -> str:
        return str(self.link)

    @property
    def device(self) -> str:
        """The pty slave device the symlink points to (``/dev/pts/N``)."""
        return self._tty

    @property
    def peer_open(self) -> bool:
        """Whether anyone but the bridge's own slave descriptor has the port open (another process,
        or another descriptor in this one); always true if inotify is unavailable."""
        return self._peers > 0 or self._watch is None or not self._watch.available

    @property
    def peer_baud(self) -> int:
        """The baud rate the peer set (bits/s), as last read."""
        return self._baud

    @property
    def paced(self) -> bool:
        return self._clock is not None

    @property
    def pending_bytes(self) -> int:
        """Bytes accepted but not yet released into the port (waiting for their pacing slot)."""
        return len(self._pending)

    @property
    def unread_bytes(self) -> int:
        """Bytes in the port that the peer has not read yet.

        The kernel moves written bytes into the port's input queue a moment after the write, so
        right after a burst of writes this can lag: the backlog limit then applies a few
        messages late, never early.
        """
        return _inq(self._slave) if self._slave >= 0 else 0

    def set_pacing(self, clock: Callable[[], int] | None) -> None:
        """Pace output on ``clock`` (ns; wall time, or the simulation-time estimate), or not at all (``None``)."""
        self._clock = clock
        self._line_free_ns = 0  # times on the old clock mean nothing on the new one
        self._restart_schedule()
        if clock is None:
            self._write_unpaced()

    def room(self) -> int | None:
        """Bytes that fit within the backlog allowance now; ``None`` while no peer has the port open
        (output is dropped then whatever the loop does: waiting for an absent reader helps nobody)."""
        if not self.peer_open:
            return None
        return self.max_backlog - self.backlog()

    def delivered(self) -> int:
        self.pump()
        return self.written_bytes - self.flushed_bytes

    def backlog(self) -> int:
        """Bytes the peer has not read yet, plus those still queued for their pacing slot."""
        return self.unread_bytes + self.pending_bytes

    def require_rate(self, bytes_per_s: float) -> None:
        """The stream carries ``bytes_per_s`` on average: report a peer whose baud rate cannot carry it."""
        self.min_baud = max(self.min_baud, int(-(-bytes_per_s * _BITS_PER_BYTE // 1)))
        self._check_baud()

    def next_due_ns(self) -> int | None:
        if not self._pending or self._clock is None or self._baud <= 0:
            return None
        return self._release_ns(self._sent)

    def fileno(self) -> int | None:
        return self._master if self._master >= 0 else None

    def status(self) -> dict[str, object]:
        return {
            **super().status(),
            "device": self._tty,
            "peer_open": self.peer_open,
            "peer_baud": self._baud,
            "paced": self.paced,
            "peer_opens": self.peer_opens,
            "peer_closes": self.peer_closes,
            "flushed_bytes": self.flushed_bytes,
            "written_bytes": self.written_bytes,
            "pending_bytes": len(self._pending),
            "unread_bytes": self.unread_bytes,
        }

    # ------------------------------------------------------------------ raw hooks
    def _open(self) -> None:
        self.link.parent.mkdir(parents=True, exist_ok=True)
        if self.link.is_symlink():
            self.link.unlink()  # a stale link from an earlier run
        elif self.link.exists():
            raise TransportError(f"{self.url}: {self.link} exists and is not a symlink")
        master, slave = make_raw_pty()
        self._master, self._slave = master, slave
        try:
            os.set_blocking(master, False)
            self._tty = os.ttyname(slave)
            self._watch = _OpenWatch(self._tty)
            os.symlink(self._tty, self.link)
        except OSError:
            self._close()
            raise
        if not self._watch.available:
            self.warn("cannot watch the port for opens and closes (no inotify): output is never dropped for it")
        self._baud = baud_of(master)
        self._restart_schedule()

    def _close(self) -> None:
        if self._watch is not None:
            self._watch.close()
        with contextlib.suppress(OSError):
            if self.link.is_symlink() and os.readlink(self.link) == self._tty:
                self.link.unlink()
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        self._pending.clear()

    def _send(self, item: bytes) -> str | None:
        # peer opens/closes and baud changes are noticed in pump(), once per block, not per message
        if not self.peer_open:
            return "peer closed"
        if self._baud <= 0:
            return "peer hung up (baud 0)"
        if _inq(self._slave) + len(self._pending) + len(item) > self.max_backlog:
            return "peer not reading"
        if self._clock is None:
            if self._pending:
                self._pending += item
            else:
                self._pending[:] = item
            self._write_unpaced()
            return None
        if len(self._pending) + len(item) > self.max_pending:
            self.warn(f"peer baud rate {self._baud} too low for the stream: output dropped")
            return "baud too low"
        now = self._clock()
        if not self._pending:
            # an idle line restarts its schedule; a busy one keeps its absolute schedule
            self._origin_ns = max(now, self._line_free_ns)
            self._sent = 0
        self._pending += item
        self._write_paced(now)
        return None

    def _recv(self) -> bytes | None:
        try:
            data = os.read(self._master, 65536)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as exc:
            if exc.errno == errno.EIO:  # no slave open: cannot happen while we hold ours
                return None
            raise TransportError(f"{self.url}: read failed: {exc}") from exc
        return data or None

    def _pump(self) -> None:
        self._poll_peer()
        self._poll_baud()
        if not self._pending:
            return
        if self._clock is None:
            self._write_unpaced()
        else:
            self._write_paced(self._clock())

    # ------------------------------------------------------------------ internals
    def _release_ns(self, k: int) -> int:
        # rounded up, so that a byte's slot is never earlier than the exact 10 bits / baud allows
        # (and agrees with the due count in _write_paced: byte k is due iff k * 10 s / baud <= now - origin)
        return self._origin_ns - (-(k * _TEN_S_NS) // self._baud)

    def _restart_schedule(self) -> None:
        now = self._clock() if self._clock is not None else 0
        self._origin_ns = max(now, self._line_free_ns) if self._clock is not None else 0
        self._line_free_ns = self._origin_ns
        self._sent = 0

    def _write(self, data: bytes | bytearray) -> int:
        try:
            n = os.write(self._master, data)
        except (BlockingIOError, InterruptedError):
            return 0
        self.written_bytes += n
        return n

    def _write_unpaced(self) -> None:
        if self._pending:
            n = self._write(self._pending)
            del self._pending[:n]

    def _write_paced(self, now: int) -> None:
        if self._baud <= 0 or now < self._origin_ns:
            return
        due = (now - self._origin_ns) * self._baud // _TEN_S_NS + 1 - self._sent
        if due <= 0:
            return
        n = self._write(self._pending[:due])
        del self._pending[:n]
        self._sent += n
        if not self._pending:
            self._line_free_ns = self._release_ns(self._sent)

    def _poll_peer(self) -> None:
        if self._watch is None:
            return
        for d in self._watch.deltas():
            was_open = self._peers > 0
            self._peers = max(0, self._peers + d)
            if d > 0:
                self.peer_opens += 1
            else:
                self.peer_closes += 1
            if was_open != (self._peers > 0):
                self._flush_stale()

    def _flush_stale(self) -> None:
        """The peer opened or closed the port: whatever it has not read is stale now."""
        stale = _inq(self._slave) + len(self._pending)
        termios.tcflush(self._slave, termios.TCIFLUSH)
        self._pending.clear()
        self.flushed_bytes += stale
        self._restart_schedule()

    def _poll_baud(self) -> None:
        baud = baud_of(self._master)
        if baud != self._baud:
            if self._pending and self._clock is not None and self._baud > 0:
                # keep what was already released, restart the schedule at the new rate
                self._line_free_ns = self._release_ns(self._sent)
            self._baud = baud
            self._restart_schedule()
            self._check_baud()

    def _check_baud(self) -> None:
        if self.min_baud and 0 < self._baud < self.min_baud and self._baud not in self._warned_bauds:
            self._warned_bauds.add(self._baud)
            self.warn(f"peer set {self._baud} baud; the stream needs at least {self.min_baud}")

    @property
    def baud_too_low(self) -> bool:
        """Whether the peer's baud rate is below what the stream needs (``min_baud``)."""
        return bool(self.min_baud) and 0 < self._baud < self.min_baud


class NullModem:
    """Two virtual serial ports wired to each other (a socat-style pty pair), relayed by :meth:`pump`.

    For protocols where both ends expect a serial device, such as slcan: the bridge's
    ``can://slcan/NAME_A`` and the flight computer's slcan adapter on ``NAME_B``. Symlinks
    ``run_dir/NAME_A`` and ``run_dir/NAME_B``; both slave ends stay open here so either side may
    close and reopen. Unpaced; bytes a side cannot take now wait (bounded by ``max_buffer``, then
    dropped and counted in :attr:`dropped_bytes`).
    """

    def __init__(self, run_dir: Path, name_a: str, name_b: str, *, max_buffer: int = 65536) -> None:
        for n in (name_a, name_b):
            if not _NAME.fullmatch(n):
                raise ConfigError(f"null modem {n!r}: the name must be letters, digits, '_', '.' or '-'")
        self.links = (Path(run_dir) / name_a, Path(run_dir) / name_b)
        self.max_buffer = max_buffer
        self._fds: list[tuple[int, int]] = []
        self._out = (bytearray(), bytearray())  # waiting to be written to side 0, side 1
        self.relayed_bytes = 0
        self.dropped_bytes = 0

    def open(self) -> NullModem:
        for link in self.links:
            link.parent.mkdir(parents=True, exist_ok=True)
            if link.is_symlink():
                link.unlink()
            m, sl = make_raw_pty()
            os.set_blocking(m, False)
            self._fds.append((m, sl))
            os.symlink(os.ttyname(sl), link)
        return self

    def pump(self) -> int:
        """Move whatever is waiting from each side to the other; the bytes moved."""
        moved = 0
        for side in (0, 1):
            m = self._fds[side][0]
            try:
                data = os.read(m, 65536)
            except (BlockingIOError, InterruptedError):
                data = b""
            except OSError:
                data = b""
            out = self._out[1 - side]
            room = self.max_buffer - len(out)
            if len(data) > room:
                self.dropped_bytes += len(data) - max(room, 0)
                data = data[: max(room, 0)]
            out += data
        for side in (0, 1):
            out = self._out[side]
            if out:
                try:
                    n = os.write(self._fds[side][0], out)
                except (BlockingIOError, InterruptedError):
                    n = 0
                del out[:n]
                moved += n
        self.relayed_bytes += moved
        return moved

    def close(self) -> None:
        for link in self.links:
            with contextlib.suppress(OSError):
                if link.is_symlink():
                    link.unlink()
        for m, sl in self._fds:
            for fd in (m, sl):
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._fds.clear()
