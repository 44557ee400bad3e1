"""The byte stream of one instrument: the messages due at each sample epoch, encoded, and poll replies."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hil_bridge.codecs.registry import CodecRegistry
from hil_bridge.instruments.profile import InstrumentProfile

__all__ = ["Emitted", "InstrumentStream"]


@dataclass(frozen=True)
class Emitted:
    """One message an instrument sent: when, which, the bytes, and the sample behind them."""

    t_ns: int
    message: str
    data: bytes
    sample: Any


class InstrumentStream:
    """The byte stream of one instrument: call :meth:`on_sample` once per instrument epoch.

    Messages come out in the profile's order; a message with ``every = N`` goes out on every Nth
    epoch (the first epoch included), one with its own ``rate_hz`` on the first epoch at or after each
    tick of its own absolute schedule (so a rate that does not divide the instrument's is honoured on
    average, without drift).
    """

    def __init__(self, profile: InstrumentProfile, registry: CodecRegistry | None = None) -> None:
        self.profile = profile
        self.codec = profile.codec(registry)
        self._plan = [
            (m, self.codec.encoder(m.name), self.codec.sample_types[m.name]) for m in profile.messages
        ]
        self._epoch = 0
        self._t0_ns: int | None = None
        self._ticks = [0] * len(self._plan)
        self.messages_sent = 0
        self.bytes_sent = 0

    @property
    def sample_types(self) -> set[type]:
        """The sample classes this instrument needs (one per message type it sends)."""
        return {st for _, _, st in self._plan}

    def on_sample(self, t_ns: int, samples: Mapping[type, Any]) -> list[Emitted]:
        """The messages due at this epoch, encoded. ``samples`` maps sample class to the current sample.

        A message whose sample is absent from ``samples`` (the sensor produced none this epoch) is skipped.
        """
        if self._t0_ns is None:
            self._t0_ns = t_ns
        out: list[Emitted] = []
        if self.profile.polled:
            self._epoch += 1
            return out
        for i, (spec, enc, st) in enumerate(self._plan):
            if spec.rate_hz is not None:
                due = self._t0_ns + round(self._ticks[i] * 1e9 / spec.rate_hz)
                if t_ns < due:
                    continue
                # catch up without bursts: skip to the first tick after now
                while self._t0_ns + round(self._ticks[i] * 1e9 / spec.rate_hz) <= t_ns:
                    self._ticks[i] += 1
            elif self._epoch % spec.every:
                continue
            sample = samples.get(st)
            if sample is None:
                continue
            data = enc(sample, self.profile.options)
            out.append(Emitted(t_ns, spec.name, data, sample))
            self.messages_sent += 1
            self.bytes_sent += len(data)
        self._epoch += 1
        return out

    def answer(self, request: bytes, samples: Mapping[type, Any]) -> bytes | None:
        """The instrument's reply to a poll request, or None when the request is not for it."""
        if self.codec.answer is None:
            return None
        for _, _, st in self._plan:
            sample = samples.get(st)
            if sample is None:
                continue
            reply = self.codec.answer(request, sample, self.profile.options)
            if reply is not None:
                self.messages_sent += 1
                self.bytes_sent += len(reply)
                return reply
        return None
