"""Exceptions raised by :mod:`sim_core`. One base class; subclasses also inherit the matching builtin."""

from __future__ import annotations

__all__ = ["ProfileError", "SimCoreError"]


class SimCoreError(Exception):
    """Base class of every error :mod:`sim_core` raises on purpose."""


class ProfileError(SimCoreError, ValueError):
    """A profile (vehicle, environment, sensor) has a missing or invalid field.

    The message is one line: ``<file>: <field>: <what was expected>, got <what was found>``.
    """

    def __init__(self, source: str, field: str, expected: str, got: object = None) -> None:
        self.source = source
        self.field = field
        self.expected = expected
        self.got = got
        msg = f"{source}: {field}: expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)
