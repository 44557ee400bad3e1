"""An instrument on its port, as a peer of the run loop: samples in, the instrument's bytes out.

Each ``[[instrument]]`` of a rig becomes one :class:`InstrumentPort`. It subscribes to its sensor's
samples, encodes the messages due (:class:`~hil_bridge.instruments.stream.InstrumentStream`) and
writes them to its transport; a polled instrument answers the requests its port receives.

Flow control (max speed): the port never writes what its transport would drop because the reader is
behind (:meth:`~hil_bridge.transports.base.Transport.room`). What does not fit waits in the port's
outbox, and the port holds the loop (``Hold("flow")``) until its reader has made room; a reader that is
gone (port closed) takes nothing and holds nothing: its bytes are dropped and counted, as a real
instrument's would be.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar

from hil_bridge.instruments.stream import InstrumentStream
from hil_bridge.run.peer import Delivered, Hold, Peer, RunContext
from hil_bridge.timing import Mode
from hil_bridge.transports.base import Transport
from hil_bridge.transports.can_bus import CanFrame

if TYPE_CHECKING:
    from hil_bridge.rig import InstrumentSpec
    from hil_bridge.run.registry import RunSpec

__all__ = ["FLOW_MARGIN_BYTES", "InstrumentPort", "make_peers", "sensor_vehicle", "split_polls"]

FLOW_MARGIN_BYTES = 256
"""Max mode keeps this much of a port's backlog allowance free (the kernel counts a burst a moment late)."""


def sensor_vehicle(kind: str) -> str:
    """Which vehicle of the world carries a sensor of this kind (the USBL head is on the vessel)."""
    return "ship" if kind == "usbl" else "glider"


class InstrumentPort(Peer):
    """One instrument's byte stream on its transport (see the module docstring)."""

    kind: ClassVar[str] = "instrument"

    def __init__(self, spec: InstrumentSpec) -> None:
        super().__init__(spec.name)
        self.spec = spec
        self.stream = InstrumentStream(spec.profile)
        self.transport: Transport[Any] | None = None
        self.subscriptions = frozenset({(sensor_vehicle(spec.profile.sensor_kind), spec.name)})
        self.latest: dict[type, Any] = {}
        self._outbox = bytearray()
        self._flow = False
        self._datagrams = spec.port.startswith("udp:")
        """One message per UDP datagram, as network instruments send them (a KMALL datagram each)."""

    @property
    def port(self) -> Transport[Any]:
        if self.transport is None:
            raise RuntimeError(f"instrument {self.name}: port not open")
        return self.transport

    def open(self, ctx: RunContext) -> None:
        super().open(ctx)
        self.transport = ctx.open_port(self.name, self.spec.port)
        self._flow = ctx.mode is Mode.MAX

    def on_samples(self, t_ns: int, items: Sequence[Delivered]) -> None:
        data = bytearray()
        for item in items:
            self.latest[type(item.sample)] = item.sample
            for e in self.stream.on_sample(item.t_ns, self.latest):
                if isinstance(e.data, list):  # a CAN codec's frames (python-can Messages)
                    self._send_frames(e.data)
                elif self._datagrams:
                    self.port.send(e.data)
                else:
                    data += e.data
        if data:
            self._write(bytes(data))

    def _send_frames(self, frames: list[Any]) -> None:
        port = self.port
        for m in frames:
            port.send(CanFrame(int(m.arbitration_id), bytes(m.data), bool(m.is_extended_id)))

    def _write(self, data: bytes) -> None:
        if not self._flow:
            self.port.send(data)
            return
        if self._outbox:
            self._outbox += data
            self._drain_outbox()
            return
        room = self.port.room()
        if room is None or len(data) <= room - FLOW_MARGIN_BYTES:
            self.port.send(data)
        else:
            self._outbox += data

    def _drain_outbox(self) -> None:
        port = self.port
        port.pump()
        room = port.room()
        if room is None or len(self._outbox) <= room - FLOW_MARGIN_BYTES:
            port.send(bytes(self._outbox))  # a reader that left takes nothing: dropped, counted
            self._outbox.clear()

    def service(self, t_ns: int) -> None:
        port = self.port
        port.pump()
        if self._outbox:
            self._drain_outbox()
        if self.spec.profile.polled:
            self._answer_polls()

    def _answer_polls(self) -> None:
        port = self.port
        while (req := port.recv()) is not None:
            reply = self.stream.answer(bytes(req), self.latest)
            if reply is not None:
                self._write(reply)
                continue
            # polls sent back to back ("ZZ") arrive in one read: answer each of them
            for one in split_polls(bytes(req), self.spec.profile.poll_commands):
                reply = self.stream.answer(one, self.latest)
                if reply is not None:
                    self._write(reply)

    def holds(self, t_ns: int) -> Hold | None:
        if self._outbox:
            return Hold("flow", f"{self.name}: {len(self._outbox)} bytes wait for the reader")
        return None

    def waitables(self) -> list[int]:
        fd = self.port.fileno() if self.spec.profile.polled else None
        return [fd] if fd is not None else []

    def summary(self) -> dict[str, Any]:
        st = self.port.stats
        return {"streams": {self.name: {
            "messages": self.stream.messages_sent, "bytes": st.bytes_out,
            "dropped_messages": st.dropped_messages, "dropped_bytes": st.dropped_bytes,
            "drop_reasons": dict(st.drop_reasons), "port": self.port.address,
            # sent, then flushed unread by the port (a reader opened or closed it): also lost to the reader
            "flushed_bytes": int(self.port.status().get("flushed_bytes", 0) or 0),  # type: ignore[call-overload]
        }}}

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


def split_polls(data: bytes, commands: tuple[bytes, ...]) -> list[bytes]:
    """The profile's poll commands found in ``data``, in order (line ends are the codecs' to tolerate)."""
    cores = sorted({c.rstrip(b"\r\n") for c in commands if c.rstrip(b"\r\n")}, key=len, reverse=True)
    out, i = [], 0
    while cores and i < len(data):
        hit = next((c for c in cores if data.startswith(c, i)), None)
        if hit is None:
            i += 1
            continue
        out.append(hit)
        i += len(hit)
    return out


def make_peers(spec: RunSpec) -> list[Peer]:
    """One port per ``[[instrument]]`` of the rig."""
    return [InstrumentPort(s) for s in spec.rig.instruments]
