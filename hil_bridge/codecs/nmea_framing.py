"""NMEA 0183 framing shared by every ``$``-sentence codec (GPS, sounders, altimeters, USBL, Nortek).

``$`` + body + ``*hh`` + CR LF, the checksum the XOR of the body bytes (strictly between ``$`` and
``*``) as two hex digits. The parser is liberal in what it accepts (LF-only endings, sentences longer
than the standard's 82 bytes, lowercase hex) and strict about checksums: a missing or malformed
``*hh`` rejects the sentence unless the parser was built with ``require_checksum=False``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.errors import DecodeError

__all__ = [
    "HEX_UPPER",
    "RawSentence",
    "SentenceParser",
    "TypedSentenceParser",
    "checksum",
    "frame",
    "next_line",
    "split_sentence",
]

_HEX = b"0123456789ABCDEFabcdef"
_HEX_CASE = {"any": _HEX, "upper": b"0123456789ABCDEF", "lower": b"0123456789abcdef"}
MAX_SENTENCE = 256  # far above any real sentence (93 bytes seen); bounds resynchronisation

HEX_UPPER: tuple[bytes, ...] = tuple(b"%02X" % i for i in range(256))
"""``HEX_UPPER[c]`` is the two-digit uppercase checksum field for checksum ``c`` (encoders use it)."""

# Masks for folding a body (read as one little-endian integer) onto itself: XOR of the two halves has
# the same byte-XOR as the whole. Seven big-int operations beat a Python loop over 70 bytes (~1.4 vs
# 1.8 us measured with timeit); the loop stays for bodies longer than 128 bytes.
_M512 = (1 << 512) - 1
_M256 = (1 << 256) - 1
_M128 = (1 << 128) - 1
_M64 = (1 << 64) - 1


def checksum(body: bytes) -> int:
    """XOR of ``body`` (the bytes between ``$`` and ``*``)."""
    if len(body) > 128:
        c = 0
        for b in body:
            c ^= b
        return c
    x = int.from_bytes(body, "little")
    x = (x ^ (x >> 512)) & _M512
    x = (x ^ (x >> 256)) & _M256
    x = (x ^ (x >> 128)) & _M128
    x = (x ^ (x >> 64)) & _M64
    x ^= x >> 32
    x ^= x >> 16
    x ^= x >> 8
    return x & 0xFF


def frame(body: str, *, start: str = "$", lowercase: bool = False, eol: str = "\r\n") -> bytes:
    """``start + body + '*hh' + eol`` as ASCII bytes."""
    raw = body.encode("ascii")
    ck = format(checksum(raw), "02x" if lowercase else "02X")
    return f"{start}{body}*{ck}{eol}".encode("ascii")


@dataclass(frozen=True, slots=True)
class RawSentence:
    """A checksum-verified sentence: ``address`` is the first field (``GPGGA``, ``PRVAT``, ``SDDBT``)."""

    start: str
    address: str
    fields: tuple[str, ...]
    raw: bytes

    @property
    def talker(self) -> str:
        """Two-letter talker for standard sentences (``GP``); ``P`` for proprietary ones."""
        return "P" if self.address.startswith("P") else self.address[:2]

    @property
    def kind(self) -> str:
        """Sentence type: ``GGA`` for ``GPGGA``; the whole address for proprietary ones (``PRVAT``)."""
        return self.address if self.address.startswith("P") else self.address[2:]


def split_sentence(
    line: bytes, *, require_checksum: bool = True, starts: bytes = b"$!", hex_case: str = "any"
) -> RawSentence:
    """Verify and split one sentence (with or without its line ending). Raises :class:`DecodeError`.

    ``hex_case`` ``"upper"`` (or ``"lower"``) accepts only that case of checksum digits: with ``"any"``
    a single bit flip turning ``A`` into ``a`` goes unnoticed, as both read as the same checksum.
    """
    digits = _HEX_CASE[hex_case]
    line = line.rstrip(b"\r\n")
    if len(line) < 2 or line[0] not in starts:
        raise DecodeError("no sentence start")
    star = line.rfind(b"*")
    if star < 0:
        if require_checksum:
            raise DecodeError("missing checksum")
        body = line[1:]
    else:
        ck = line[star + 1 :]
        if len(ck) != 2 or ck[0] not in digits or ck[1] not in digits:
            raise DecodeError("malformed checksum")
        body = line[1:star]
        if int(ck, 16) != checksum(body):
            raise DecodeError("checksum mismatch")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError as exc:
        raise DecodeError("non-ASCII byte in sentence") from exc
    if not text.isprintable():
        raise DecodeError("control character in sentence")
    parts = text.split(",")
    if not parts[0] or not parts[0].isalnum():
        raise DecodeError("bad address field")
    return RawSentence(chr(line[0]), parts[0], tuple(parts[1:]), bytes(line))


def next_line(buf: bytearray, pos: int, starts: bytes) -> tuple[int, bytes | None, str | None]:
    """The framing decision for ``buf[pos:]``, shared by every ``$``-sentence push parser.

    Returns ``(consumed, line, error)``: ``consumed == 0`` means wait for more bytes; ``line`` is one
    candidate sentence with its LF; ``error`` names a rejected candidate; neither is skipped garbage.
    """
    one = starts[0] if len(starts) == 1 else -1  # the common case, without the generator overhead
    if buf[pos] not in starts:
        # skip to the next candidate start
        if one >= 0:
            nxt = buf.find(one, pos)
        else:
            nxt = min((i for i in (buf.find(s, pos) for s in starts) if i >= 0), default=-1)
        return (len(buf) - pos if nxt < 0 else nxt - pos), None, None
    end = buf.find(b"\n", pos)
    # a new start before the line ends means the previous sentence was cut off
    stop = end if end >= 0 else len(buf)
    if one >= 0:
        restart = buf.find(one, pos + 1, stop)
    else:
        restart = min((i for i in (buf.find(s, pos + 1, stop) for s in starts) if i >= 0), default=-1)
    if restart >= 0:
        return restart - pos, None, "truncated sentence"
    if end < 0:
        if len(buf) - pos > MAX_SENTENCE:
            return len(buf) - pos, None, "overlong sentence"
        return 0, None, None
    return end + 1 - pos, bytes(buf[pos : end + 1]), None


class SentenceParser(PushParser[RawSentence]):
    """Push parser for ``$``-framed sentences, ending at LF (CR LF or LF alone)."""

    def __init__(self, *, require_checksum: bool = True, starts: bytes = b"$!", hex_case: str = "any") -> None:
        super().__init__()
        self.require_checksum = require_checksum
        self.starts = starts
        self.hex_case = hex_case

    def _next(self, buf: bytearray, pos: int) -> Step[RawSentence]:
        consumed, line, error = next_line(buf, pos, self.starts)
        if line is None:
            return Step(consumed, error=error)
        try:
            return Step(consumed, self._decode(line))
        except DecodeError as exc:
            return Step(consumed, error=str(exc))

    def _decode(self, line: bytes) -> RawSentence:
        return split_sentence(
            line, require_checksum=self.require_checksum, starts=self.starts, hex_case=self.hex_case
        )


T = TypeVar("T")


class TypedSentenceParser(PushParser[T]):
    """Framing and resynchronisation by :class:`SentenceParser`; each verified sentence becomes a typed
    message through ``convert`` (which raises :class:`DecodeError` for a sentence it cannot use; the
    sentence is then counted in ``stats.errors`` under that reason)."""

    def __init__(self, convert: Callable[[RawSentence], T], *, starts: bytes = b"$") -> None:
        super().__init__()
        self._convert = convert
        self._framing = SentenceParser(require_checksum=True, starts=starts)

    def _next(self, buf: bytearray, pos: int) -> Step[T]:
        step = self._framing._next(buf, pos)
        if step.message is None:
            return Step(step.consumed, None, step.error)
        try:
            return Step(step.consumed, self._convert(step.message))
        except DecodeError as exc:
            return Step(step.consumed, error=str(exc))
