"""The simulation clock: an integer count of nanoseconds since the start of a run.

Integer nanoseconds keep runs bit-for-bit repeatable (no float drift from summing steps) and map
directly onto ROS time stamps and MAVLink ``time_usec``.
"""

from __future__ import annotations

__all__ = ["NS_PER_S", "ns_to_s", "s_to_ns"]

NS_PER_S = 1_000_000_000


def s_to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds, rounded to the nearest nanosecond."""
    return round(seconds * NS_PER_S)


def ns_to_s(t_ns: int) -> float:
    """Integer nanoseconds to float seconds."""
    return t_ns / NS_PER_S
