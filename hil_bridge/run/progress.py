"""The progress bar of ``hil-bridge run`` (simulated time and speed-up on stderr)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["rich_progress"]

NS = 1_000_000_000


@contextmanager
def rich_progress(total_ns: int | None, enabled: bool) -> Iterator[Callable[[int, float], None] | None]:
    """A progress bar on stderr (simulated time, speed-up), updated at most five times a second."""
    if not enabled:
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    cols = [TextColumn("[bold]sim {task.fields[sim]}"), BarColumn(), TextColumn("{task.fields[rtf]}"),
            TimeElapsedColumn()]
    with Progress(*cols, console=Console(stderr=True), transient=False, refresh_per_second=4) as prog:
        task = prog.add_task("run", total=total_ns / NS if total_ns else None, sim="0:00:00", rtf="")
        last = [0.0]

        def advance(sim_ns: int, wall_s: float) -> None:
            now = time.monotonic()
            if now - last[0] < 0.2:
                return
            last[0] = now
            s = int(sim_ns / NS)
            rtf = f"{sim_ns / NS / wall_s:,.0f}x" if wall_s > 0 else ""
            prog.update(task, completed=sim_ns / NS, sim=f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}", rtf=rtf)

        yield advance
