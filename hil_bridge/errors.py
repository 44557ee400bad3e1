"""Exceptions raised by :mod:`hil_bridge`. One base class; subclasses also inherit the matching builtin."""

from __future__ import annotations

__all__ = ["ConfigError", "DecodeError", "HilBridgeError", "LinkTimeoutError", "TransportError"]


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
