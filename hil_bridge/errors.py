"""Exceptions raised by :mod:`hil_bridge`. One base class; subclasses also inherit the matching builtin."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "ConfigError", "DecodeError", "HilBridgeError", "LinkTimeoutError", "TransportError", "unknown_key_message",
]


class HilBridgeError(Exception):
    """Base class of every error :mod:`hil_bridge` raises on purpose."""


class ConfigError(HilBridgeError, ValueError):
    """A rig, instrument or flight-computer profile, or a command-line value, is invalid (one line)."""


class DecodeError(HilBridgeError, ValueError):
    """Bytes that do not form a valid message (bad framing, checksum, field)."""


class TransportError(HilBridgeError, OSError):
    """A transport could not be opened or used."""


class LinkTimeoutError(HilBridgeError, TimeoutError):
    """A peer did not answer in time (lockstep, polled instruments)."""


def unknown_key_message(key: str, known: Iterable[str]) -> str:
    """``no such key; did you mean 'environment'?`` (the nearest known key by :mod:`difflib`), or the
    known keys when none is near: the tail of a one-line error about a misspelled key."""
    names = sorted(known)
    near = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    if near:
        return f"no such key; did you mean {near[0]!r}?"
    return f"no such key (known: {', '.join(names)})"
