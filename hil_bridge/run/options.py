"""What the command line adds to a rig for one run."""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from hil_bridge.timing import Mode

__all__ = ["RunOptions"]


@dataclass
class RunOptions:
    """The run's options beyond the rig (the ``hil-bridge run`` flags)."""

    mode: Mode
    speed: float = 1.0
    duration_s: float | None = None
    seed: int | None = None
    start_time: datetime | None = None
    run_dir: Path = Path("run")
    capture_dir: Path | None = None
    plots_dir: Path | None = None
    progress: bool = True
    lockstep_timeout_s: float = 10.0
    wait_for_fc: bool = True
    """Bench rigs: start the clock only once the flight computer has said something (``--no-wait``)."""
    fc_reopen: dict[str, Any] | None = None
    """Test hook for the loopback flight computer: close and reopen a port mid-run."""
    extra: Mapping[str, Any] = field(default_factory=dict)
    """Options that peer modules added to the command line, by argparse ``dest``."""
    log: Callable[[str], None] = field(default=lambda s: print(s, file=sys.stderr))
    wall_clock: Callable[[], int] | None = None
    """Tests: a fake monotonic wall clock (ns) for the wall-locked modes (with ``sleep``)."""
    sleep: Callable[[float], None] | None = None
