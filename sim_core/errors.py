"""Exceptions raised by :mod:`sim_core`. One base class; subclasses also inherit the matching builtin."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["ProfileError", "SimCoreError", "known_key_hint"]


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


def known_key_hint(key: str, known: Iterable[str]) -> str:
    """What a misspelled ``key`` should have been: ``a known key (did you mean 'noise_m'?)``, or the known
    keys when none is near (the ``expected`` part of a :class:`ProfileError`)."""
    names = sorted(known)
    near = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    if near:
        return f"a known key (did you mean {near[0]!r}?)"
    return f"one of {', '.join(names)}"
