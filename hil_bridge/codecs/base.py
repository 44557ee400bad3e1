"""The push-parser base class shared by every codec.

Template method: :meth:`PushParser.feed` owns the buffer, the resynchronisation and the statistics;
a subclass implements :meth:`PushParser._next`, which looks at the head of the buffer and says how
many bytes it consumed and whether they formed a message, an error, or garbage.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import Counter
from dataclasses import dataclass, field
from typing import Generic, NamedTuple, TypeVar

from hil_bridge.errors import DecodeError

__all__ = ["DecodeError", "ParserStats", "PushParser", "Step"]

M = TypeVar("M")


@dataclass
class ParserStats:
    """What a parser has seen: messages, errors by reason, bytes skipped while resynchronising."""

    messages: int = 0
    bytes_in: int = 0
    bytes_dropped: int = 0
    errors: Counter[str] = field(default_factory=Counter)

    @property
    def error_count(self) -> int:
        return sum(self.errors.values())


class Step(NamedTuple, Generic[M]):
    """One decision of :meth:`PushParser._next`.

    * ``consumed == 0``: the head of the buffer is an incomplete message; wait for more bytes.
    * ``message`` set: ``consumed`` bytes formed it.
    * ``error`` set: ``consumed`` bytes were a rejected message (counted under that reason).
    * neither: ``consumed`` bytes were garbage before the next candidate start (counted as dropped).
    """

    consumed: int
    message: M | None = None
    error: str | None = None


class PushParser(ABC, Generic[M]):
    """Fed arbitrary chunks of bytes; returns the complete messages found in them.

    ``feed`` never raises on bad input: bad messages are counted in :attr:`stats` and skipped.
    ``max_buffer`` bounds the memory a stream of garbage can take.
    """

    max_buffer: int = 65536

    def __init__(self) -> None:
        self.stats = ParserStats()
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[M]:
        """Append ``data`` and return every message completed by it, in order."""
        self.stats.bytes_in += len(data)
        buf = self._buf
        buf += data
        out: list[M] = []
        pos = 0
        n = len(buf)
        while pos < n:
            step = self._next(buf, pos)
            if step.consumed <= 0:
                break
            if step.message is not None:
                out.append(step.message)
                self.stats.messages += 1
            elif step.error is not None:
                self.stats.errors[step.error] += 1
            else:
                self.stats.bytes_dropped += step.consumed
            pos += step.consumed
        if pos:
            del buf[:pos]
        if len(buf) > self.max_buffer:
            # an unterminated candidate that can never complete: drop it and resynchronise
            self.stats.bytes_dropped += len(buf) - 1
            self.stats.errors["overlong"] += 1
            del buf[:-1]
        return out

    def flush(self) -> int:
        """Discard an incomplete message at the head of the buffer; returns the bytes discarded."""
        n = len(self._buf)
        self.stats.bytes_dropped += n
        self._buf.clear()
        return n

    @abstractmethod
    def _next(self, buf: bytearray, pos: int) -> Step[M]:
        """Decide about the bytes at ``buf[pos:]`` (see :class:`Step`). Must not raise."""


def require(cond: bool, reason: str) -> None:
    """Raise :class:`DecodeError` with ``reason`` unless ``cond`` holds (for strict decoders)."""
    if not cond:
        raise DecodeError(reason)
