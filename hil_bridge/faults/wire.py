"""Byte-level and link-level faults: :class:`~hil_bridge.transports.base.Wrapper` subclasses around a
port, damaging what goes over the wire while their scripted fault is active (simulation time from the
run's clock) and passing everything through untouched otherwise.

One wrapper per scripted fault; several faults on one port stack (the first scripted is closest to the
wire). Every damaged message, frame or line is recorded in the :class:`~hil_bridge.faults.log.FaultLog`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Self

import numpy as np

from hil_bridge.faults.log import FaultLog
from hil_bridge.faults.script import FaultScript, FaultSpec
from hil_bridge.transports.base import Transport, Wrapper
from hil_bridge.transports.can_bus import CanFrame, CanTransport

__all__ = [
    "WIRE_FAULTS",
    "BitFlips",
    "CanBusOff",
    "CanErrorFrames",
    "FaultWrapper",
    "Garbage",
    "LinkFault",
    "PortCycle",
    "Split",
    "Truncate",
    "WrongBaud",
    "uart_misread",
]

NS = 1_000_000_000
Item = Any  # bytes or CanFrame


class FaultWrapper(Wrapper[Item]):
    """A port with one scripted fault; subclasses implement :meth:`faulty_send` (and may override more).

    ``clock`` is the run's simulation clock (ns); ``t0_ns`` the run's start on it.
    """

    def __init__(self, inner: Transport[Item], spec: FaultSpec, script: FaultScript, log: FaultLog, *,
                 clock: Callable[[], int], t0_ns: int = 0, rng: np.random.Generator) -> None:
        super().__init__(inner)
        self.spec, self.script, self.log = spec, script, log
        self.clock, self.t0_ns, self.rng = clock, t0_ns, rng

    def __getattr__(self, name: str) -> Any:
        # a transport's own extras (a pty's peer_open and device, a server's local_address) stay reachable
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def t_rel_ns(self) -> int:
        return self.clock() - self.t0_ns

    def active(self) -> tuple[int, float] | None:
        """(window, seconds into it) when the fault is active now."""
        return self.script.active(self.spec, self.t_rel_ns() / NS)

    def record(self, window: int, detail: str = "", event: str = "inject") -> None:
        self.log.record(self.t_rel_ns(), self.spec, window, detail, event)

    def send(self, item: Item) -> bool:
        act = self.active()
        if act is None:
            return self.inner.send(item)
        return self.faulty_send(item, act[0])

    def faulty_send(self, item: Item, window: int) -> bool:
        return self.inner.send(item)

    def _size(self, item: Item) -> int:
        return len(item.data) if isinstance(item, CanFrame) else len(item)


class BitFlips(FaultWrapper):
    """``bit_flips``: each bit inverted with probability ``rate`` (CAN: the data bytes)."""

    def faulty_send(self, item: Item, window: int) -> bool:
        data = item.data if isinstance(item, CanFrame) else bytes(item)
        n_bits = 8 * len(data)
        k = int(self.rng.binomial(n_bits, self.spec.number("rate"))) if n_bits else 0
        if k == 0:
            return self.inner.send(item)
        pos = np.sort(self.rng.choice(n_bits, size=k, replace=False))
        buf = bytearray(data)
        for p in pos:
            buf[p >> 3] ^= 1 << (p & 7)
        self.record(window, "bits " + " ".join(str(int(p)) for p in pos))
        out = CanFrame(item.can_id, bytes(buf), item.extended) if isinstance(item, CanFrame) else bytes(buf)
        return self.inner.send(out)


class Truncate(FaultWrapper):
    """``truncate``: a message cut short at a random point; the rest is lost."""

    def faulty_send(self, item: Item, window: int) -> bool:
        if len(item) < 2 or self.rng.random() >= self.spec.number("prob"):
            return self.inner.send(item)
        cut = int(self.rng.integers(1, len(item)))
        self.record(window, f"kept {cut} of {len(item)} bytes")
        self.log.bytes_removed[self.spec.on] += len(item) - cut
        return self.inner.send(bytes(item[:cut]))


class Split(FaultWrapper):
    """``split``: a message sent as two writes ``gap_s`` apart (later messages queue behind the tail)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._held: deque[tuple[int, bytes]] = deque()

    def send(self, item: Item) -> bool:
        self._release()
        act = self.active()
        if self._held:  # a line's tail is still on its way: what follows waits behind it
            due = self._held[-1][0]
            if act is not None:
                return self._split(item, act[0], due)
            self._held.append((due, bytes(item)))
            return True
        if act is None:
            return self.inner.send(item)
        return self._split(item, act[0], None)

    def _split(self, item: Item, window: int, after: int | None) -> bool:
        data = bytes(item)
        if len(data) < 2 or self.rng.random() >= self.spec.number("prob"):
            if after is None:
                return self.inner.send(data)
            self._held.append((after, data))
            return True
        cut = int(self.rng.integers(1, len(data)))
        due = self.clock() + round(self.spec.number("gap_s") * NS)
        self.record(window, f"split at byte {cut} of {len(data)}, tail {self.spec.number('gap_s'):g} s later")
        if after is None:
            ok = self.inner.send(data[:cut])
        else:
            self._held.append((after, data[:cut]))
            ok = True
        self._held.append((max(due, after or 0), data[cut:]))
        return ok

    def _release(self) -> None:
        now = self.clock()
        while self._held and self._held[0][0] <= now:
            self.inner.send(self._held.popleft()[1])

    def pump(self) -> None:
        self._release()
        self.inner.pump()

    def close(self) -> None:
        for _, data in self._held:  # the run ended with a tail in flight: counted, not lost silently
            self.inner.drop(len(data), "fault: split tail at the end of the run")
        self._held.clear()
        super().close()


class Garbage(FaultWrapper):
    """``garbage``: 1..max_bytes random bytes written before a message."""

    def faulty_send(self, item: Item, window: int) -> bool:
        if self.rng.random() < self.spec.number("prob"):
            n = int(self.rng.integers(1, int(self.spec.number("max_bytes")) + 1))
            junk = self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()
            self.record(window, f"{n} bytes {junk.hex()}")
            self.log.bytes_added[self.spec.on] += n
            self.inner.send(junk)
        return self.inner.send(item)


def uart_misread(data: bytes, line_baud: float, reader_baud: float) -> bytes:
    """What a UART at ``reader_baud`` (8N1) receives from ``data`` sent at ``line_baud`` (8N1), the line idle
    (mark) before and after. The reader waits for a falling edge, samples mid-bit at its own rate and keeps
    every byte, framing errors included (as most drivers hand them up). Pure function."""
    bits: list[int] = []
    for b in data:
        bits.append(0)
        bits.extend((b >> i) & 1 for i in range(8))
        bits.append(1)
    n = len(bits)
    r = line_baud / reader_baud  # reader bit length in line bits

    def level(p: float) -> int:
        i = int(p)
        return bits[i] if 0 <= i < n else 1

    out = bytearray()
    p = 0.0
    step = min(r, 1.0) / 16.0  # the reader's 16x oversampling clock
    while p < n:
        if level(p) == 1:
            p += step
            continue
        if level(p + r / 2) != 0:  # a glitch, not a start bit
            p += step
            continue
        byte = 0
        for i in range(8):
            byte |= level(p + r * (1.5 + i)) << i
        out.append(byte)
        p += r * 9.5  # mid stop bit; then hunt for the next falling edge
        while p < n and level(p) == 0:  # a framing error: wait for the line to go idle again
            p += step
    return bytes(out)


class WrongBaud(FaultWrapper):
    """``wrong_baud``: each message as a reader at ``reader_baud`` sees it (``line_baud``: the instrument's)."""

    line_baud_default: float = 9600.0

    def faulty_send(self, item: Item, window: int) -> bool:
        line = self.spec.number("line_baud") or self.line_baud_default
        seen = uart_misread(bytes(item), line, self.spec.number("reader_baud"))
        self.record(window, f"{len(item)} bytes at {line:g} read as {len(seen)} at {self.spec.number('reader_baud'):g}")
        if len(seen) > len(item):
            self.log.bytes_added[self.spec.on] += len(seen) - len(item)
        else:
            self.log.bytes_removed[self.spec.on] += len(item) - len(seen)
        if not seen:
            self.inner.drop(len(item), "fault: wrong baud (nothing framed)")
            return False
        return self.inner.send(seen)


class PortCycle(FaultWrapper):
    """``port_cycle``: the port really closes when the fault starts and reopens when it ends (a pty gets a
    new device behind its symlink, as a replugged USB adapter gets a new ttyUSB); output meanwhile is
    dropped and counted."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._down: int | None = None  # the window the port is closed for

    def _tick(self) -> None:
        act = self.active()
        if act is not None and self._down is None:
            self._down = act[0]
            unread = self.inner.backlog()  # what the reader had not read yet goes with the port
            if unread:
                self.inner.drop(unread, "fault: unread when the port closed")
                self.log.bytes_removed[self.spec.on] += unread
            self.inner.close()
            self.record(act[0], "port closed", "start")
        elif act is None and self._down is not None:
            w, self._down = self._down, None
            self.inner.open()
            self.record(w, "port reopened", "end")

    @property
    def is_open(self) -> bool:
        return self._is_open

    def send(self, item: Item) -> bool:
        self._tick()
        if self._down is not None:
            n = self._size(item)
            self.inner.drop(n, "fault: port closed")
            self.log.bytes_removed[self.spec.on] += n
            self.record(self._down, f"{n} bytes not sent")
            return False
        return self.inner.send(item)

    def recv(self) -> Item | None:
        self._tick()
        return None if self._down is not None else self.inner.recv()

    def pump(self) -> None:
        self._tick()
        if self._down is None:
            self.inner.pump()

    def fileno(self) -> int | None:
        return None if self._down is not None else self.inner.fileno()

    def room(self) -> int | None:
        return None if self._down is not None else self.inner.room()

    def backlog(self) -> int:
        return 0 if self._down is not None else self.inner.backlog()

    def open(self) -> Self:
        if self._down is None:
            self.inner.open()
        self._is_open = True
        return self

    def close(self) -> None:
        self._down = None
        super().close()


class CanBusOff(FaultWrapper):
    """``can_bus_off``: the instrument's controller is bus-off: its frames never reach the bus."""

    def faulty_send(self, item: Item, window: int) -> bool:
        n = self._size(item)
        self.inner.drop(n, "fault: CAN bus-off")
        self.log.bytes_removed[self.spec.on] += n
        self.record(window, f"frame {item.can_id:08X} not sent" if isinstance(item, CanFrame) else "not sent")
        return False


def _can_bus(t: Transport[Any]) -> CanTransport | None:
    while isinstance(t, Wrapper):
        t = t.inner
    return t if isinstance(t, CanTransport) else None


class CanErrorFrames(FaultWrapper):
    """``can_error_frames``: an error frame on the bus before a data frame (probability ``prob``)."""

    def faulty_send(self, item: Item, window: int) -> bool:
        if self.rng.random() < self.spec.number("prob"):
            bus = _can_bus(self.inner)
            if bus is not None and bus.send_error_frame():
                self.record(window, "error frame")
        return self.inner.send(item)


class LinkFault(FaultWrapper):
    """``link_delay``, ``link_drop``, ``link_duplicate`` on the flight-computer port.

    Commands are what the flight computer sends (``$HBACT`` lines, or every CAN frame it sends);
    acknowledgements what the bridge sends back (``$HBACK`` lines, or every CAN frame the bridge sends).
    Byte streams are cut into lines for this (other lines pass untouched); delays run on simulation time.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        direction = self.spec.text("direction")
        self.on_commands = direction in ("commands", "both")
        self.on_acks = direction in ("acks", "both")
        self._rx_partial = b""
        self._rx_ready: deque[Item] = deque()
        self._rx_delayed: deque[tuple[int, Item]] = deque()
        self._tx_delayed: deque[tuple[int, Item]] = deque()

    # what is a command / an ack
    def _is_command(self, item: Item) -> bool:
        return isinstance(item, CanFrame) or bytes(item).lstrip().startswith(b"$HBACT")

    def _is_ack(self, item: Item) -> bool:
        return isinstance(item, CanFrame) or bytes(item).lstrip().startswith(b"$HBACK")

    def _apply(self, units: list[Item], window: int, which: str, delayed: deque[tuple[int, Item]]) -> list[Item]:
        """The units to pass on now (drops and duplicates applied; delayed ones queued)."""
        out: list[Item] = []
        name = self.spec.fault
        for u in units:
            hit = self.rng.random() < self.spec.number("prob") if name != "link_delay" else True
            if not hit:
                out.append(u)
                continue
            what = _short(u)
            if name == "link_drop":
                self.record(window, f"{which} dropped: {what}")
            elif name == "link_duplicate":
                self.record(window, f"{which} duplicated: {what}")
                out.extend((u, u))
            else:
                due = self.clock() + round(self.spec.number("delay_s") * NS)
                self.record(window, f"{which} delayed {self.spec.number('delay_s'):g} s: {what}")
                delayed.append((due, u))
        return out

    def _due(self, delayed: deque[tuple[int, Item]]) -> list[Item]:
        now = self.clock()
        out = []
        while delayed and delayed[0][0] <= now:
            out.append(delayed.popleft()[1])
        return out

    @staticmethod
    def _lines(data: bytes) -> tuple[list[bytes], bytes]:
        parts = data.split(b"\n")
        return [p + b"\n" for p in parts[:-1]], parts[-1]

    def recv(self) -> Item | None:
        if not self.on_commands:
            return self.inner.recv()
        for u in self._due(self._rx_delayed):
            self._rx_ready.append(u)
        if self._rx_ready:
            return self._join(self._rx_ready)
        act = self.active()
        item = self.inner.recv()
        if item is None:
            return None
        if act is None and not self._rx_partial:
            return item
        if isinstance(item, CanFrame):
            units: list[Item] = [item]
        else:
            units_b, self._rx_partial = self._lines(self._rx_partial + bytes(item))
            units = list(units_b)
        if act is None:
            self._rx_ready.extend(units)
        else:
            keep = [u for u in units if not self._is_command(u)]
            cmds = [u for u in units if self._is_command(u)]
            passed = self._apply(cmds, act[0], "command", self._rx_delayed)
            self._rx_ready.extend(keep + passed)
        return self._join(self._rx_ready) if self._rx_ready else None

    def _join(self, ready: deque[Item]) -> Item:
        if isinstance(ready[0], CanFrame):
            return ready.popleft()
        out = b"".join(ready)
        ready.clear()
        return out

    def send(self, item: Item) -> bool:
        if not self.on_acks:
            return self.inner.send(item)
        for u in self._due(self._tx_delayed):
            self.inner.send(u)
        act = self.active()
        if act is None:
            return self.inner.send(item)
        units: list[Item]
        rest = b""
        if isinstance(item, CanFrame):
            units = [item]
        else:
            lines, rest = self._lines(bytes(item))
            units = list(lines) if lines else [bytes(item)]
            if not lines:
                rest = b""  # one unterminated sentence: the unit itself
        acks = [u for u in units if self._is_ack(u)]
        if not acks:
            return self.inner.send(item)
        ok = True
        for u in units:
            if self._is_ack(u):
                for v in self._apply([u], act[0], "ack", self._tx_delayed):
                    ok = self.inner.send(v) and ok
            else:
                ok = self.inner.send(u) and ok
        if rest:
            ok = self.inner.send(rest) and ok
        return ok

    def pump(self) -> None:
        for u in self._due(self._tx_delayed):
            self.inner.send(u)
        self.inner.pump()


def _short(u: Item) -> str:
    if isinstance(u, CanFrame):
        return f"{u.can_id:08X}#{u.data.hex().upper()}"
    return bytes(u).decode("ascii", "replace").strip()[:60]


WIRE_FAULTS: dict[str, type[FaultWrapper]] = {
    "bit_flips": BitFlips, "truncate": Truncate, "split": Split, "garbage": Garbage, "wrong_baud": WrongBaud,
    "port_cycle": PortCycle, "can_bus_off": CanBusOff, "can_error_frames": CanErrorFrames,
    "link_delay": LinkFault, "link_drop": LinkFault, "link_duplicate": LinkFault,
}
"""The wrapper class of each byte- and link-level fault."""
