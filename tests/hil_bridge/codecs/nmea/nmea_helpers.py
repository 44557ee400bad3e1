"""Shared helpers for the NMEA 0183 codec tests (imported by path: tests run with --import-mode=importlib)."""

from __future__ import annotations

import datetime as dt
import math
from functools import reduce
from typing import Any

__all__ = ["assert_fields", "utc_ns", "xor_checksum"]


def utc_ns(y: int, mo: int, d: int, h: int = 0, mi: int = 0, s: int = 0, ns: int = 0) -> int:  # noqa: PLR0917
    """UTC nanoseconds since 1970 for a calendar time (integer arithmetic, no float rounding)."""
    days = dt.date(y, mo, d).toordinal() - dt.date(1970, 1, 1).toordinal()
    return ((days * 86400 + h * 3600 + mi * 60 + s) * 1_000_000_000) + ns


def xor_checksum(sentence: bytes) -> int:
    """The checksum recomputed independently of the codec: XOR of the bytes between ``$`` and ``*``."""
    body = sentence[1 : sentence.rindex(b"*")]
    return reduce(lambda a, c: a ^ c, body, 0)


def assert_fields(msg: Any, expected: dict[str, Any], *, tol: float = 1e-9) -> None:
    """Every expected attribute equals the message's (floats within ``tol``; nan matches nan)."""
    for name, want in expected.items():
        got = getattr(msg, name)
        if isinstance(want, float):
            assert isinstance(got, float), (name, got)
            if math.isnan(want):
                assert math.isnan(got), (name, got)
            else:
                assert math.isclose(got, want, rel_tol=0.0, abs_tol=tol), (name, got, want)
        else:
            assert got == want, (name, got, want)
