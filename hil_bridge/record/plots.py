"""``--plots DIR``: depth, track and actuator PNGs of the run (drawn by :mod:`hil_bridge.plots` at the end)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from hil_bridge.record.truth import TruthLog
from hil_bridge.run.peer import CycleState, Peer

if TYPE_CHECKING:
    from hil_bridge.run.registry import RunSpec

__all__ = ["PlotWriter", "make_peers"]


class PlotWriter(Peer):
    """Keeps the truth per cycle and draws the plots when the run closes."""

    kind: ClassVar[str] = "plots"
    writes_outputs: ClassVar[bool] = True

    def __init__(self, folder: Path) -> None:
        super().__init__("plots")
        self.folder = folder
        self.truth = TruthLog()
        self.written: list[Path] = []

    def on_cycle(self, t_ns: int, state: CycleState) -> None:
        self.truth.add(state)

    def summary(self) -> dict[str, Any]:
        return {"plots": str(self.folder)}

    def close(self) -> None:
        if self.ctx is None or self.written:
            return
        from hil_bridge.plots import run_plots

        ctx = self.ctx
        self.written = run_plots(self.folder, self.truth.rows(ctx.frame, ctx.seabed), self.truth.actuator_rows,
                                 ctx.waypoints, ctx.frame, seabed=ctx.seabed)


def make_peers(spec: RunSpec) -> list[Peer]:
    folder = spec.options.plots_dir
    return [] if folder is None else [PlotWriter(folder)]
