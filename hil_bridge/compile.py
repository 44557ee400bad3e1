"""The numba kernels, compiled once after an install, with a message while it happens.

The glider's RK4 loop and the sensor kernels are ``@njit(cache=True)``: the first run after an
install compiles them (about 15-20 s on a 2-core machine) and stores them next to the package (numba's
own rule: in ``__pycache__`` beside the source when that folder is writable, else in the user-wide
cache folder, ``~/.cache/numba`` or ``$NUMBA_CACHE_DIR``); later runs load them in about a second.
:func:`ensure_compiled` builds a glider and steps it in both modes so that this happens up front, and
says so when it takes a while.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

__all__ = ["ensure_compiled"]

NOTICE_AFTER_S = 1.5


def ensure_compiled(log: Callable[[str], None]) -> None:
    """Load (or compile, with a notice after :data:`NOTICE_AFTER_S`) the glider kernels."""
    timer = threading.Timer(NOTICE_AFTER_S, log, args=(
        "compiling the glider kernels, once after an install: about 15-20 s (later runs load them from the cache)",))
    timer.daemon = True
    timer.start()
    try:
        from sim_core.vehicles import Trajectory, build_vehicle

        for mode in ("6dof", "kinematic"):
            veh = build_vehicle("slocum-hybrid", mode=mode)
            veh.advance(2, Trajectory(2))
    finally:
        timer.cancel()
