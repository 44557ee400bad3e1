"""The one transport base class, its statistics, and URL parsing with strictly checked options.

Template method (python-can ``BusABC`` style): :class:`Transport` owns the statistics, the
open/closed state and the non-blocking contract once; a subclass implements ``_open``, ``_send``,
``_recv`` and ``_close`` for one kind of link.

The contract every transport keeps, whatever is behind it:

* :meth:`Transport.send` never blocks and never raises because the peer is absent, slow or gone:
  an item it cannot deliver now is dropped and counted (``dropped_messages``/``dropped_bytes``,
  with the reason in ``drop_reasons``). It returns whether the item was accepted.
* :meth:`Transport.recv` never blocks: one item (a chunk of bytes for streams, one datagram, one
  CAN frame), or ``None`` when nothing is waiting.
* :meth:`Transport.pump` does the transport's housekeeping (paced output, peer open/close detection,
  reconnects); the run loop calls it every block, and :meth:`Transport.next_due_ns` says when it
  next has paced output due, on the pacing clock.

A transport is named by a URL-like string (``pty://GPS``, ``udp://127.0.0.1:14550?listen``) whose
query options are checked against the option table of its class: an unknown or malformed option is
a one-line :class:`~hil_bridge.errors.ConfigError`.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import ClassVar, Generic, Self, TypeVar
from urllib.parse import parse_qsl, urlsplit

from hil_bridge.errors import ConfigError, TransportError

__all__ = [
    "Option",
    "ParsedUrl",
    "Transport",
    "TransportStats",
    "Wrapper",
    "parse_bool",
    "parse_url",
]

T = TypeVar("T")
log = logging.getLogger("hil_bridge.transports")


@dataclass
class TransportStats:
    """What a transport has carried. Messages are ``send``/``recv`` items; bytes their payload size."""

    messages_out: int = 0
    bytes_out: int = 0
    messages_in: int = 0
    bytes_in: int = 0
    dropped_messages: int = 0
    dropped_bytes: int = 0
    drop_reasons: Counter[str] = field(default_factory=Counter)

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready copy (for the run summary)."""
        return {
            "messages_out": self.messages_out,
            "bytes_out": self.bytes_out,
            "messages_in": self.messages_in,
            "bytes_in": self.bytes_in,
            "dropped_messages": self.dropped_messages,
            "dropped_bytes": self.dropped_bytes,
            "drop_reasons": dict(self.drop_reasons),
        }


def parse_bool(text: str) -> bool:
    """A URL flag: ``?listen`` (empty), ``1``/``true``/``yes`` or ``0``/``false``/``no``."""
    t = text.strip().lower()
    if t in ("", "1", "true", "yes", "on"):
        return True
    if t in ("0", "false", "no", "off"):
        return False
    raise ValueError("expected a flag (1/0, true/false)")


@dataclass(frozen=True)
class Option:
    """One query option of a transport URL: how to parse it, its default, what it means."""

    parse: Callable[[str], object]
    default: object
    help: str


@dataclass(frozen=True)
class ParsedUrl:
    """A transport URL split into scheme, location (host:port, name or path) and checked options."""

    url: str
    scheme: str
    location: str
    options: Mapping[str, object]

    def get_int(self, key: str) -> int:
        """An option parsed as an integer (by its table entry)."""
        v = self.options[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise TypeError(f"option {key} is not an integer")
        return v

    def get_float(self, key: str) -> float:
        """An option parsed as a number."""
        v = self.options[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise TypeError(f"option {key} is not a number")
        return float(v)

    def get_flag(self, key: str) -> bool:
        """An option parsed as a flag."""
        return bool(self.options[key])


def parse_url(url: str, table: Mapping[str, Option]) -> ParsedUrl:
    """Split ``scheme://location?opt=v&flag`` and check every option against ``table``.

    Raises :class:`ConfigError` (one line naming the URL and the option) for unknown options,
    repeated options and values that do not parse.
    """
    parts = urlsplit(url)
    if not parts.scheme or "://" not in url:
        raise ConfigError(f"{url!r}: not a transport URL (expected scheme://..., e.g. pty://GPS)")
    location = url.split("://", 1)[1].split("?", 1)[0]
    opts: dict[str, object] = {k: o.default for k, o in table.items()}
    seen: set[str] = set()
    for key, value in parse_qsl(parts.query, keep_blank_values=True, strict_parsing=False):
        if key not in table:
            known = ", ".join(sorted(table)) or "none"
            raise ConfigError(f"{url!r}: unknown option {key!r} (options of {parts.scheme}://: {known})")
        if key in seen:
            raise ConfigError(f"{url!r}: option {key!r} given twice")
        seen.add(key)
        try:
            opts[key] = table[key].parse(value)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{url!r}: option {key}={value!r}: {exc}") from exc
    return ParsedUrl(url, parts.scheme, location, opts)


class Transport(ABC, Generic[T]):
    """A non-blocking link carrying items of type ``T`` (bytes, datagrams or CAN frames).

    Subclasses set :attr:`scheme` and :attr:`OPTIONS`, implement :meth:`from_url` and the raw
    ``_open``/``_send``/``_recv``/``_close``, and may override ``_pump``, :meth:`next_due_ns`,
    :meth:`fileno` and :attr:`address`.
    """

    scheme: ClassVar[str] = ""
    OPTIONS: ClassVar[Mapping[str, Option]] = {}

    def __init__(self, url: str) -> None:
        self.url = url
        self.stats = TransportStats()
        self.warnings: list[str] = []
        self._is_open = False

    # ------------------------------------------------------------------ construction
    @classmethod
    @abstractmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> Transport[T]:
        """Build (not open) a transport from a checked URL; ``run_dir`` holds symlinks and sockets."""

    # ------------------------------------------------------------------ public API (template)
    @property
    def is_open(self) -> bool:
        return self._is_open

    @property
    def address(self) -> str:
        """Where a peer finds this transport (a path or host:port), for the run's port list."""
        return self.url

    def open(self) -> Self:
        """Open the link (idempotent); returns ``self``. Raises :class:`TransportError`."""
        if not self._is_open:
            try:
                self._open()
            except TransportError:
                raise
            except OSError as exc:
                raise TransportError(f"{self.url}: cannot open: {exc}") from exc
            self._is_open = True
        return self

    def close(self) -> None:
        """Close the link (idempotent, never raises)."""
        if self._is_open:
            self._is_open = False
            try:
                self._close()
            except OSError as exc:
                log.debug("%s: error while closing: %s", self.url, exc)

    def send(self, item: T) -> bool:
        """Hand ``item`` to the link without blocking. ``True`` if accepted, ``False`` if dropped (counted)."""
        self._require_open()
        n = self._size(item)
        reason = self._send(item)
        if reason is None:
            self.stats.messages_out += 1
            self.stats.bytes_out += n
            return True
        self.drop(n, reason)
        return False

    def recv(self) -> T | None:
        """One waiting item, or ``None``; never blocks."""
        self._require_open()
        item = self._recv()
        if item is not None:
            self.stats.messages_in += 1
            self.stats.bytes_in += self._size(item)
        return item

    def pump(self) -> None:
        """Housekeeping: write paced output that is due, notice peers opening and closing."""
        if self._is_open:
            self._pump()

    def next_due_ns(self) -> int | None:
        """Pacing-clock time at which :meth:`pump` next has output to write, or ``None``."""
        return None

    def fileno(self) -> int | None:
        """A file descriptor that becomes readable when :meth:`recv` has something, if there is one."""
        return None

    # ------------------------------------------------------------------ flow control (run loop)
    def set_pacing(self, clock: Callable[[], int] | None) -> None:
        """Pace output on ``clock`` (ns), or not at all (``None``); transports without pacing ignore it."""

    def room(self) -> int | None:
        """Bytes :meth:`send` can take now without dropping them, or ``None`` when there is no limit."""
        return None

    def delivered(self) -> int:
        """Bytes put into the link so far that its reader can still get (stale flushes excluded)."""
        return self.stats.bytes_out

    def backlog(self) -> int:
        """Bytes sent that the peer has not read yet (0 where the transport cannot tell)."""
        return 0

    def drop(self, n_bytes: int, reason: str) -> None:
        """Count one dropped item of ``n_bytes`` under ``reason`` (for subclasses and wrappers)."""
        self.stats.dropped_messages += 1
        self.stats.dropped_bytes += n_bytes
        self.stats.drop_reasons[reason] += 1

    def warn(self, message: str) -> None:
        """Record and log a condition the operator should know about (each distinct message once)."""
        if message not in self.warnings:
            self.warnings.append(message)
            log.warning("%s: %s", self.url, message)

    def status(self) -> dict[str, object]:
        """A JSON-ready report: address, statistics, warnings (subclasses add their own keys)."""
        return {"url": self.url, "address": self.address, **self.stats.as_dict(), "warnings": list(self.warnings)}

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.url} {'open' if self._is_open else 'closed'}>"

    # ------------------------------------------------------------------ subclass hooks
    def _require_open(self) -> None:
        if not self._is_open:
            raise TransportError(f"{self.url}: transport is not open")

    def _size(self, item: T) -> int:
        """Payload size of one item in bytes (``len`` for bytes; CAN frames override)."""
        return len(item)  # type: ignore[arg-type]

    @abstractmethod
    def _open(self) -> None:
        """Acquire the OS resources. Raise :class:`OSError` or :class:`TransportError` on failure."""

    @abstractmethod
    def _send(self, item: T) -> str | None:
        """Deliver or queue ``item`` without blocking; ``None`` if accepted, else the drop reason."""

    @abstractmethod
    def _recv(self) -> T | None:
        """One waiting item or ``None``, without blocking."""

    @abstractmethod
    def _close(self) -> None:
        """Release the OS resources."""

    def _pump(self) -> None:
        """Periodic work (default: none)."""


class Wrapper(Transport[T]):
    """A transport around another one that behaves exactly like it (same statistics object); subclasses
    override :meth:`send`/:meth:`recv` to look at or change the traffic (a tap, a fault injector)."""

    def __init__(self, inner: Transport[T]) -> None:
        super().__init__(inner.url)
        self.inner = inner
        self.stats = inner.stats
        self.warnings = inner.warnings
        self.scheme = inner.scheme  # type: ignore[misc]

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> Transport[T]:
        raise NotImplementedError(f"{cls.__name__} wraps an opened transport")

    @property
    def address(self) -> str:
        return self.inner.address

    @property
    def is_open(self) -> bool:
        return self.inner.is_open

    def open(self) -> Self:
        self.inner.open()
        self._is_open = True
        return self

    def close(self) -> None:
        self.inner.close()
        self._is_open = False

    def send(self, item: T) -> bool:
        return self.inner.send(item)

    def recv(self) -> T | None:
        return self.inner.recv()

    def pump(self) -> None:
        self.inner.pump()

    def next_due_ns(self) -> int | None:
        return self.inner.next_due_ns()

    def fileno(self) -> int | None:
        return self.inner.fileno()

    def status(self) -> dict[str, object]:
        return self.inner.status()

    def set_pacing(self, clock: Callable[[], int] | None) -> None:
        self.inner.set_pacing(clock)

    def room(self) -> int | None:
        return self.inner.room()

    def delivered(self) -> int:
        return self.inner.delivered()

    def backlog(self) -> int:
        return self.inner.backlog()

    # the wrapper delegates the public API; these hooks are never reached
    def _open(self) -> None:  # pragma: no cover
        raise NotImplementedError

    def _send(self, item: T) -> str | None:  # pragma: no cover
        raise NotImplementedError

    def _recv(self) -> T | None:  # pragma: no cover
        raise NotImplementedError

    def _close(self) -> None:  # pragma: no cover
        raise NotImplementedError
