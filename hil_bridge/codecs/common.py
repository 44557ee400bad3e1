"""Helpers shared by the line-oriented instrument codecs (altimeters, pressure, USBL, DVLs, NMEA 2000).

The :class:`Protocol` namespace each module's ``PROTOCOLS`` entry is, checked ``options_from_dict``
builders (``choice``/``bounded`` field specs, :func:`checked_options`, :func:`options_reader`), a line
push parser (:class:`LineParser`), strict decoding of one message (:func:`strict`), and strict number
parsing and fixed-width formatting.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.nmea_framing import RawSentence, split_sentence
from hil_bridge.errors import ConfigError, DecodeError

__all__ = [
    "LineParser",
    "Protocol",
    "bounded",
    "checked_options",
    "choice",
    "fixed",
    "options_reader",
    "parse_int",
    "parse_number",
    "sentence",
    "strict",
    "text_line",
]

M = TypeVar("M")

# ---------------------------------------------------------------------------------------------
# shared helpers


@dataclass(frozen=True)
class Protocol:
    """One protocol's codec namespace, the shape ``hil_bridge/codecs/CONTRACT.md`` asks for."""

    name: str
    Options: type
    options_from_dict: Callable[[Mapping[str, Any], str], Any]
    ENCODERS: Mapping[str, Callable[[Any, Any], Any]]
    SAMPLE_TYPES: Mapping[str, type]
    make_parser: Callable[..., Any]
    decode: Callable[..., Any]
    answer: Callable[[bytes, Any, Any], bytes | None] | None = None


def choice(default: Any, choices: tuple[Any, ...]) -> Any:
    """A dataclass field whose value must be one of ``choices``."""
    return field(default=default, metadata={"choices": choices})


def bounded(default: float, lo: float, hi: float) -> Any:
    """A numeric dataclass field that must lie in ``[lo, hi]``."""
    return field(default=default, metadata={"range": (lo, hi)})


def _check_value(value: Any, f: dataclasses.Field[Any], where: str) -> Any:
    default = f.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        value = float(value)
    elif isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"{where}: expected a string, got {value!r}")
    choices = f.metadata.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{where}: expected one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    rng = f.metadata.get("range")
    if rng is not None and not rng[0] <= value <= rng[1]:
        raise ConfigError(f"{where}: expected {rng[0]} to {rng[1]}, got {value!r}")
    return value


def checked_options(cls: type[M], d: Mapping[str, Any], source: str) -> M:
    """Build the options dataclass ``cls`` from a profile table, one clear ConfigError per bad key."""
    if not isinstance(d, Mapping):
        raise ConfigError(f"{source}: options: expected a table, got {type(d).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, value in d.items():
        f = fields.get(key)
        if f is None:
            raise ConfigError(f"{source}: options.{key}: expected one of {', '.join(fields)}")
        kwargs[key] = _check_value(value, f, f"{source}: options.{key}")
    return cls(**kwargs)


def options_reader(cls: type[M]) -> Callable[[Mapping[str, Any], str], M]:
    def from_dict(d: Mapping[str, Any], source: str) -> M:
        return checked_options(cls, d, source)

    from_dict.__doc__ = f"``{cls.__name__}`` from a profile's options table (ConfigError if invalid)."
    return from_dict


_NUMBER = re.compile(rb"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")


def parse_number(text: bytes | str, what: str) -> float:
    """A decimal number as the instruments print it; DecodeError otherwise (no ``nan``, ``_``, spaces)."""
    raw = text.encode("ascii", "replace") if isinstance(text, str) else text
    if not _NUMBER.fullmatch(raw):
        raise DecodeError(f"bad {what}: {raw[:20]!r}")
    return float(raw)


def parse_int(text: bytes | str, what: str) -> int:
    raw = text.encode("ascii", "replace") if isinstance(text, str) else text
    if not re.fullmatch(rb"[+-]?\d{1,19}", raw):
        raise DecodeError(f"bad {what}: {raw[:20]!r}")
    return int(raw)


def fixed(x: float, int_digits: int, decimals: int) -> str:
    """``x`` zero-padded to ``int_digits`` before the point; a minus sign adds one character.

    Rounds first, so that -0.0004 prints as ``000.000`` (no negative zero on the wire).
    """
    s = f"{abs(x):0{int_digits + 1 + decimals if decimals else int_digits}.{decimals}f}"
    return "-" + s if x < 0 and float(s) != 0.0 else s


class LineParser(PushParser[M], Generic[M]):
    """Push parser for LF-terminated lines (CR LF or LF), each turned into a message by ``decode_line``.

    With ``sync`` (e.g. ``b"$"``) bytes before a start character are dropped as garbage, and (unless
    ``restart`` is off, as for JSON whose start character nests) a new start character inside a line
    cuts the line before it (a truncated sentence) so that the next one still parses.
    """

    def __init__(
        self,
        decode_line: Callable[[bytes], M],
        *,
        sync: bytes = b"",
        max_line: int = 256,
        restart: bool = True,
        terminator: bytes = b"\n",
    ) -> None:
        super().__init__()
        self._end = terminator
        self._decode_line = decode_line
        self._sync = sync
        self._max_line = max_line
        self._restart = restart and bool(sync)

    def _next(self, buf: bytearray, pos: int) -> Step[M]:
        n = len(buf)
        sync = self._sync
        if sync and buf[pos] not in sync:
            starts = [i for i in (buf.find(s, pos) for s in sync) if i >= 0]
            return Step((min(starts) if starts else n) - pos)
        end = buf.find(self._end, pos)
        if self._restart:
            stop = end if end >= 0 else n
            if len(sync) == 1:  # the common case, without building a list
                restart = buf.find(sync, pos + 1, stop)
                if restart >= 0:
                    return Step(restart - pos, error="truncated sentence")
            else:
                restarts = [i for i in (buf.find(s, pos + 1, stop) for s in sync) if i >= 0]
                if restarts:
                    return Step(min(restarts) - pos, error="truncated sentence")
        if end < 0:
            if n - pos > self._max_line:
                return Step(n - pos, error="overlong line")
            return Step(0)
        line = bytes(buf[pos : end + 1])
        try:
            return Step(end + 1 - pos, self._decode_line(line))
        except DecodeError as exc:
            return Step(end + 1 - pos, error=str(exc))


def strict(parser: PushParser[M], data: bytes) -> M:
    """Exactly one message in ``data`` (a complete line), or DecodeError."""
    msgs = parser.feed(bytes(data))
    leftover = parser.flush()
    if parser.stats.error_count:
        raise DecodeError(next(iter(parser.stats.errors)))
    if len(msgs) != 1 or leftover or parser.stats.bytes_dropped:
        raise DecodeError(f"expected exactly one message, got {len(msgs)} (and {leftover} stray bytes)")
    return msgs[0]


def text_line(line: bytes) -> str:
    """The printable ASCII text of a line without its CR LF; DecodeError otherwise."""
    body = line.rstrip(b"\n").rstrip(b"\r")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError as exc:
        raise DecodeError("non-ASCII byte in line") from exc
    if not text.isprintable():
        raise DecodeError("control character in line")
    return text


def sentence(line: bytes, address: str, nfields: int | tuple[int, ...]) -> RawSentence:
    """A checksum-verified ``$address,...`` sentence with ``nfields`` fields."""
    s = split_sentence(line)
    # every instrument here prints upper-case hex; insisting on it makes a flipped case bit (0x20) in
    # the checksum field a rejected corruption instead of an accepted spelling of the same value
    star = s.raw.rfind(b"*")
    if not all(c in b"0123456789ABCDEF" for c in s.raw[star + 1 :]):
        raise DecodeError("checksum not upper-case hex")
    if s.address != address:
        raise DecodeError(f"not a {address} sentence: {s.address[:10]!r}")
    counts = (nfields,) if isinstance(nfields, int) else nfields
    if len(s.fields) not in counts:
        raise DecodeError(f"{address}: expected {counts[0]} fields, got {len(s.fields)}")
    return s


# ---------------------------------------------------------------------------------------------
# messages
