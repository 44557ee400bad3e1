"""The start_when / stop_when enumeration (``beh_args.h`` BAW_*), one table per firmware generation.

Sources (``shared/specs/slocum.md`` s. 4): Teledyne's ``ini0.mi`` (codes 0-12), ``masterdata.mi`` of 2019
(0-18: 15 BAW_WHEN_WPT_EXCEEDS_DIST, 16 NUM_INFLECTIONS, 17/18 PRIMARY_WPT) and MIT's simulator, which
reads 15 as "mission mode": ``when_secs`` is a bit mask of ``u_mission_mode`` (the convention MIT's
backse01 mission was flown with). stop_when uses the same codes: 0 = "when the behaviour completes",
1..N = the same condition as start_when becoming true. End actions (surfac40.ma): 0 quit, 1 wait for ^C
quit/resume, 2 resume, 3 drift til end_wpt_dist, 4 wait for ^C once, 5 wait for ^C quit on timeout.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

from hil_bridge.errors import ConfigError

__all__ = ["END_ACTIONS", "FIRMWARE_TABLES", "When", "when_table"]


class When(enum.Enum):
    """What a start_when/stop_when code means (the interpreter implements each of these)."""

    IMMEDIATELY = "immediately"
    STACK_IDLE = "stack idle"
    PITCH_IDLE = "pitch idle"
    HEADING_IDLE = "heading idle"
    UPDOWN_IDLE = "updown idle"
    NEVER = "never"
    WHEN_SECS = "when_secs after activation"
    WHEN_WPT_DIST = "waypoint within when_wpt_dist"
    WHEN_HIT_WAYPOINT = "waypoint achieved"
    EVERY_SECS = "every when_secs since the last surfacing"
    EVERY_SECS_UPDOWN_IDLE = "every when_secs, once updown idle"
    SCI_SURFACE = "science asks to surface"
    NOCOMM_SECS = "no comms for when_secs"
    UTC_TIME = "at a UTC time"
    MISSION_MODE = "u_mission_mode & when_secs"
    WPT_EXCEEDS_DIST = "waypoint further than when_wpt_dist"
    NUM_INFLECTIONS = "after a number of inflections"


_COMMON: dict[int, When] = {
    0: When.IMMEDIATELY, 1: When.STACK_IDLE, 2: When.PITCH_IDLE, 3: When.HEADING_IDLE,
    4: When.UPDOWN_IDLE, 5: When.NEVER, 6: When.WHEN_SECS, 7: When.WHEN_WPT_DIST,
    8: When.WHEN_HIT_WAYPOINT, 9: When.EVERY_SECS, 10: When.EVERY_SECS_UPDOWN_IDLE,
    11: When.SCI_SURFACE, 12: When.NOCOMM_SECS,
}

FIRMWARE_TABLES: Mapping[str, Mapping[int, When]] = {
    "ini0": dict(_COMMON),
    "masterdata-2019": {**_COMMON, 13: When.UTC_TIME, 15: When.WPT_EXCEEDS_DIST, 16: When.NUM_INFLECTIONS},
    "mit-sim": {**_COMMON, 13: When.UTC_TIME, 15: When.MISSION_MODE},
}
"""Code -> meaning by firmware generation; "mit-sim" is the default (backse01 needs 15 = mission mode)."""

END_ACTIONS: Mapping[int, str] = {
    0: "quit", 1: "wait for ^C quit/resume", 2: "resume", 3: "drift til end_wpt_dist",
    4: "wait for ^C once", 5: "wait for ^C quit on timeout",
}


def when_table(firmware: str) -> Mapping[int, When]:
    if firmware not in FIRMWARE_TABLES:
        raise ConfigError(f"unknown Slocum firmware table {firmware!r} (known: {', '.join(FIRMWARE_TABLES)})")
    return FIRMWARE_TABLES[firmware]
