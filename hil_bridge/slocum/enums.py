"""The start_when / stop_when enumeration (``beh_args.h`` BAW_*), one table per firmware generation.

Sources (``shared/specs/slocum.md`` s. 4): Teledyne's ``ini0.mi`` (codes 0-12), ``masterdata.mi`` of 2019
(read in dsor-isr/slocum_glider @ c50e32c, ``slocum_glider_extctl_sim/example_gliders/bear/masterdata.mi``,
its BAW table: 13 BAW_WHEN_UTC_TIME, 14 BAW_HOVER_ACTIVE "drifting at depth (hovering)", 15
BAW_WHEN_WPT_EXCEEDS_DIST "m_dist_to_wpt > when_wpt_dist", 16 BAW_NUM_INFLECTIONS "M_NUM_DC_IN_SEGMENT >
when_num_inflections", 17 BAW_WHEN_PRIMARY_WPT_DIST "m_dist_to_primary_wpt < when_wpt_dist", 18
BAW_WHEN_PRIMARY_WPT_EXCEEDS_DIST ">"; the same names in STF33/Glider-Guidance-System @ 7ee5204,
``GGS_MissionToolbox/X_CommentDictionary.py``) and MIT's simulator, which
reads 15 as "mission mode": ``when_secs`` is a bit mask of ``u_mission_mode`` (the convention MIT's
backse01 mission was flown with); its other codes are masterdata's. stop_when uses the same codes:
0 = "when the behaviour completes", 1..N = the same condition as start_when becoming true. End actions
(surfac40.ma; masterdata the same): 0 quit, 1 wait for ^C quit/resume, 2 resume, 3 drift til
end_wpt_dist, 4 wait for ^C once, 5 wait for ^C quit on timeout.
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
    HOVER_ACTIVE = "hovering (drifting at depth)"
    PRIMARY_WPT_DIST = "primary waypoint within when_wpt_dist"
    PRIMARY_WPT_EXCEEDS_DIST = "primary waypoint further than when_wpt_dist"


_COMMON: dict[int, When] = {
    0: When.IMMEDIATELY, 1: When.STACK_IDLE, 2: When.PITCH_IDLE, 3: When.HEADING_IDLE,
    4: When.UPDOWN_IDLE, 5: When.NEVER, 6: When.WHEN_SECS, 7: When.WHEN_WPT_DIST,
    8: When.WHEN_HIT_WAYPOINT, 9: When.EVERY_SECS, 10: When.EVERY_SECS_UPDOWN_IDLE,
    11: When.SCI_SURFACE, 12: When.NOCOMM_SECS,
}

_LATER: dict[int, When] = {
    13: When.UTC_TIME, 14: When.HOVER_ACTIVE, 16: When.NUM_INFLECTIONS, 17: When.PRIMARY_WPT_DIST,
    18: When.PRIMARY_WPT_EXCEEDS_DIST,
}

FIRMWARE_TABLES: Mapping[str, Mapping[int, When]] = {
    "ini0": dict(_COMMON),
    "masterdata-2019": {**_COMMON, **_LATER, 15: When.WPT_EXCEEDS_DIST},
    "mit-sim": {**_COMMON, **_LATER, 15: When.MISSION_MODE},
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
