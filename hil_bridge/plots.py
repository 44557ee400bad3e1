"""PNG plots of a run: the depth-time profile, the track over the bathymetry, actuator traces.

matplotlib is imported here only (never in :mod:`sim_core`), with the Agg backend: no display.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ACTUATOR_AXES", "THRUSTER_CMD_LABEL", "THRUST_LABEL", "run_plots"]

ACTUATOR_AXES = (("pump (cc)", 1, 5, 1.0), ("battery (mm)", 2, 6, 1000.0), ("rudder (deg)", 3, 7, 57.29577951308232))
"""Plot label, command column, achieved column, factor from the row's SI unit (m, rad) to the label's."""
THRUSTER_CMD_LABEL = "thruster command (%)"
THRUST_LABEL = "thrust (N)"


def run_plots(out: Path, truth_rows: Sequence[Sequence[float]], actuator_rows: Sequence[Sequence[float]],
              waypoints: Sequence[tuple[float, float]], frame: Any, *, seabed: Any = None) -> list[Path]:
    """Write ``depth.png``, ``track.png`` and ``actuators.png`` into ``out``; the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    tr = np.asarray(truth_rows, dtype=float)
    act = np.asarray(actuator_rows, dtype=float)
    written: list[Path] = []
    if tr.size == 0:
        return written
    t_min = tr[:, 0] / 60.0

    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(t_min, tr[:, 5], lw=1, label="glider depth")
    if np.isfinite(tr[:, 12]).any():
        ax.plot(t_min, tr[:, 12], lw=1, color="saddlebrown", label="seabed below")
    ax.invert_yaxis()
    ax.set_xlabel("time (min)")
    ax.set_ylabel("depth (m)")
    ax.legend(loc="lower right")
    ax.set_title("Depth-time profile")
    fig.tight_layout()
    p = out / "depth.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    written.append(p)

    fig, ax = plt.subplots(figsize=(7, 7))
    n, e = tr[:, 3], tr[:, 4]
    pad = 500.0
    if seabed is not None:
        gn = np.linspace(n.min() - pad, n.max() + pad, 80)
        ge = np.linspace(e.min() - pad, e.max() + pad, 80)
        z = np.array([[seabed.depth(float(a), float(b)) for b in ge] for a in gn])
        if np.isfinite(z).any():
            cs = ax.contourf(ge, gn, z, levels=12, cmap="Blues")
            fig.colorbar(cs, ax=ax, shrink=0.8, label="seabed depth (m)")
    ax.plot(e, n, lw=1.2, color="k", label="true track")
    wp = [tuple(float(x) for x in frame.ned_of(la, lo, 0.0)[:2]) for la, lo in waypoints] if waypoints else []
    if wp:
        w = np.asarray(wp)
        ax.plot(w[:, 1], w[:, 0], "r^--", ms=8, lw=0.8, label="waypoints")
    ax.set_xlim(e.min() - pad, e.max() + pad)
    ax.set_ylim(n.min() - pad, n.max() + pad)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    ax.legend(loc="best")
    ax.set_title("Track (local NED about the rig origin)")
    fig.tight_layout()
    p = out / "track.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    written.append(p)

    if act.size:
        ta = act[:, 0] / 60.0
        fig, axs = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
        for ax, (lab, ci, ai, k) in zip(axs[:3], ACTUATOR_AXES, strict=True):
            ax.plot(ta, act[:, ci] * k, lw=0.8, label="command")
            if ai < act.shape[1]:
                ax.plot(ta, act[:, ai] * k, lw=0.8, label="achieved")
            ax.set_ylabel(lab)
        axs[0].legend(loc="upper right")
        # the thruster is commanded in % of full scale (the line protocol's unit) and achieves a thrust in
        # N: two quantities, two axes
        ax = axs[3]
        ax.plot(ta, act[:, 4] * 100.0, lw=0.8, label="command (%)")
        ax.set_ylabel(THRUSTER_CMD_LABEL)
        if act.shape[1] > 8:
            twin = ax.twinx()
            twin.plot(ta, act[:, 8], lw=0.8, color="tab:orange", label="achieved thrust (N)")
            twin.set_ylabel(THRUST_LABEL)
            lines = ax.get_lines() + twin.get_lines()
            ax.legend(lines, [str(ln.get_label()) for ln in lines], loc="upper right")
        axs[-1].set_xlabel("time (min)")
        fig.suptitle("Actuators")
        fig.tight_layout()
        p = out / "actuators.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written
