"""``hil-bridge validate``: fly the published verification cases in both modes and check the physics.

Prints a table (case, mode, run length, final depth change, pitch, speed, pass/fail with the reason),
optionally writes one PNG per case (depth, pitch and speed against time, both modes and both run
lengths), and exits 1 when any case fails. The cases and their criteria are in
:mod:`sim_core.vehicles.verification`.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

HELP = "run the published glider verification cases in 6-DOF and kinematic mode and check them"

__all__ = ["HELP", "add_arguments", "run"]

PUBLISHED_S = 60.0
STEADY_S = 600.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="choi2022-verification", help="vehicle profile name or path")
    p.add_argument("--plots", metavar="DIR", type=Path, help="write a PNG per case into DIR")
    p.add_argument("--dt", type=float, default=0.2, help="integration step in s (default 0.2)")


def run(args: argparse.Namespace) -> int:
    from rich import box
    from rich.console import Console
    from rich.table import Table

    from sim_core.vehicles import load_vehicle_profile
    from sim_core.vehicles.verification import CASES, START_DEPTH_M, CaseRun, check_case, run_case

    prof = load_vehicle_profile(args.profile)
    console = Console()
    # fits 80 columns: no vertical rules, one space between columns, the verdict and its reason in one
    # column (rich wraps cells that do not fit, which made every row two lines)
    table = Table(title=f"{prof.name}: published verification cases", box=box.SIMPLE_HEAD, padding=(0, 1),
                  collapse_padding=True, pad_edge=False, title_justify="left")
    legend = ("fins removed, 1 N thrust, inputs imposed, from rest 300 m deep; "
              + "; ".join(f"{c.number} {c.summary}" for c in CASES))
    for col, just in (
        ("case", "left"),
        ("mode", "left"),
        ("t s", "right"),
        ("dz m", "right"),
        ("pitch", "right"),
        ("U m/s", "right"),
        ("check", "left"),
    ):
        table.add_column(col, justify=just, no_wrap=True)  # type: ignore[arg-type]
    runs: dict[int, list[CaseRun]] = {}
    failed = 0
    for case in CASES:
        for mode in ("6dof", "kinematic"):
            full = run_case(prof, case, mode, STEADY_S, args.dt)
            runs.setdefault(case.number, []).append(full)
            for dur in (PUBLISHED_S, STEADY_S):
                r = full.until(dur)
                ok, why = check_case(prof, r, steady=dur == STEADY_S)
                failed += not ok
                table.add_row(
                    f"{case.number}" if mode == "6dof" and dur == PUBLISHED_S else "",
                    mode if dur == PUBLISHED_S else "",
                    f"{dur:.0f}",
                    f"{r.depth_m[-1] - START_DEPTH_M:+.1f}",
                    f"{math.degrees(r.pitch_rad[-1]):+.1f}°",
                    f"{r.speed_m_s[-1]:.3f}",
                    ("[green]ok[/green] " if ok else "[bold red]FAIL[/bold red] ") + why,
                )
        table.add_section()
    console.print(table)
    console.print(legend)
    if args.plots:
        _plots(args.plots, prof.name, runs)
        console.print(f"plots written to {args.plots}/")
    console.print("all cases pass" if not failed else f"[bold red]{failed} case run(s) failed[/bold red]")
    return 1 if failed else 0


def _plots(folder: Path, name: str, runs: dict[int, list[Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    folder.mkdir(parents=True, exist_ok=True)
    for number, rs in runs.items():
        fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        for r in rs:
            style = "-" if r.mode == "6dof" else "--"
            axes[0].plot(r.t_s, r.depth_m, style, label=r.mode)
            axes[1].plot(r.t_s, np.degrees(r.pitch_rad), style, label=r.mode)
            axes[2].plot(r.t_s, r.speed_m_s, style, label=r.mode)
        axes[0].invert_yaxis()
        axes[0].set_ylabel("depth m")
        axes[1].set_ylabel("pitch deg (nose up +)")
        axes[2].set_ylabel("speed through water m/s")
        axes[2].set_xlabel("time s")
        for i, ax in enumerate(axes):
            ax.grid(True, alpha=0.3)
            # the repository has the published cases' inputs and run length, not their curves: mark where
            # the published runs end (the checks run at that time and again at STEADY_S)
            ax.axvline(PUBLISHED_S, color="grey", lw=0.8, ls=":",
                       label=f"end of the published {PUBLISHED_S:.0f} s run" if i == 0 else None)
        axes[0].legend(loc="best")
        fig.suptitle(f"{name}: verification case {number}")
        fig.tight_layout()
        fig.savefig(folder / f"case{number}.png", dpi=100)
        plt.close(fig)
