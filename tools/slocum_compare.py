"""Fly Comet's NSB3 and SPIRAL missions from their recorded starts and compare with its flight records.

    python tools/slocum_compare.py [--data ../shared/data/real/slocum] [--plots DIR]

Prints, per mission, each metric for the record and the simulation (yo depth band and inflection
depths, dive and climb durations, surfacings, heading under water); ``--plots`` writes
``<mission>_depth.png`` (both depth-time profiles) and ``<mission>_heading.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil_bridge.slocum.interpreter import SlocumConfig
from hil_bridge.slocum.records import Comparison, compare_with_record, read_record

HERE = Path(__file__).resolve().parent
DEFAULT_DATA = HERE.parent.parent / "shared" / "data" / "real" / "slocum"

FLIGHTS = {
    # mission: record files (README: 218-00-034 = SPIRAL.MI, 222-02-154..156 = NSB3.MI)
    "nsb3": ("comet-2019-222-02-154.dbd", "comet-2019-222-02-155.dbd", "comet-2019-222-02-156.dbd"),
    "spiral": ("comet-2019-218-00-034.dbd",),
}
TIMER_ORIGIN_S = {
    # When the 3 h surface (start_when 9) last fired before the record starts: the missions had been
    # running for days. From the record: its x_surface_active (= 4, that behaviour) came on at 9827 s
    # (nsb3) and 10193 s (spiral) after the start, so the previous firing was when_secs (10800 s) before.
    # The first surfacing's *time* is thus taken from the record; its climb, the dialog, the interval to
    # the next one (nsb3) and everything else are predicted.
    "nsb3": 9827.0 - 10800.0,
    "spiral": 10193.0 - 10800.0,
}

COMET = SlocumConfig(battpos_trim_in=0.41, surface_battpos_in=1.21)
"""Comet's yos held its battery at 0.41 in (its trim: the record's m_battpos) and 1.21 in at the surface."""


def compare(name: str, data: Path = DEFAULT_DATA) -> Comparison:
    comet = data / "glidersim" / "comet"
    files = [comet / "from-glider" / f for f in FLIGHTS[name]]
    rec = read_record(files, comet / "cac")
    return compare_with_record(comet / name / "missions" / f"{name}.mi", rec, vehicle="comet", config=COMET,
                               timer_origin_s=TIMER_ORIGIN_S[name], extra_s=900.0)


def plot(c: Comparison, name: str, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(12, 4))
    ax.plot(c.record.t_s / 3600, c.record.depth_m, lw=0.8, label=f"Comet record ({c.record.mission_name})")
    ax.plot(c.flight.t_s / 3600, c.flight.depth_m, lw=0.8, label="simulation (interpreter + 6-DOF comet)")
    ax.plot(c.rec_yo.bottom_t_s / 3600, c.rec_yo.bottoms_m, "v", ms=3, color="C0")
    ax.plot(c.sim_yo.bottom_t_s / 3600, c.sim_yo.bottoms_m, "v", ms=3, color="C1")
    ax.invert_yaxis()
    ax.set_xlabel("hours from the recorded start")
    ax.set_ylabel("depth (m)")
    ax.set_title(f"{name}: depth")
    ax.legend(loc="lower right")
    p1 = out / f"{name}_depth.png"
    fig.savefig(p1, dpi=110, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(12, 3))
    ax.plot(c.record.heading_t_s / 3600, np.degrees(c.record.heading_rad) % 360, ".", ms=1, label="record")
    ax.plot(c.flight.t_s / 3600, np.degrees(c.flight.heading_rad) % 360, ".", ms=1, label="simulation")
    ax.set_xlabel("hours from the recorded start")
    ax.set_ylabel("heading (deg)")
    ax.set_title(f"{name}: heading")
    ax.legend(loc="upper right", markerscale=8)
    p2 = out / f"{name}_heading.png"
    fig.savefig(p2, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return [p1, p2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--plots", type=Path)
    ap.add_argument("missions", nargs="*", default=list(FLIGHTS))
    a = ap.parse_args(argv)
    for name in a.missions:
        c = compare(name, a.data)
        sb = c.record.seabed
        print(f"{name}: start {c.record.lat_deg:.5f} {c.record.lon_deg:.5f}, seabed {sb.depth0_m:.1f} m "
              f"{sb.slope_north * 1000:+.2f} m/km N {sb.slope_east * 1000:+.2f} m/km E, "
              f"current N {c.record.current_ne[0]:+.3f} E {c.record.current_ne[1]:+.3f} m/s")
        for k, (r, s) in c.table().items():
            print(f"  {k:38s} record {r:9.2f}   sim {s:9.2f}")
        print("  surfacings (start s, duration s): record", [(round(t), round(d)) for t, d in c.rec_surfacings],
              "" if c.rec_open_surfacing is None else
              f"+ ({c.rec_open_surfacing[0]:.0f}, >= {c.rec_open_surfacing[1]:.0f}: the record ends at the surface)")
        print("                                    sim   ", [(round(t), round(d)) for t, d in c.sim_surfacings])
        for k, row in enumerate(c.surface_phase_table()):
            print(f"  surfacing {k + 1} phases (s, record/sim):",
                  ", ".join(f"{n} {r:.0f}/{s_:.0f}" for n, (r, s_) in row.items()))
        fmt = lambda a: "[" + " ".join(f"{x:.2f}" for x in a) + "]"  # noqa: E731
        if c.rec_turn_by_heading is not None and c.sim_turn_by_heading is not None:
            print("  turn rate by heading sector (deg/s, 0-45 ... 315-360): record", fmt(c.rec_turn_by_heading),
                  "sim", fmt(c.sim_turn_by_heading))
        print("  mean heading per dive segment (deg): record", [round(x) for x in c.rec_segment_headings],
              "sim", [round(x) for x in c.sim_segment_headings])
        print("  surface behaviour active at (s): record", [round(t) for t in c.record.surface_active_t_s],
              "sim", [round(t) for t, _ in c.flight.interpreter.surface_starts])
        if a.plots:
            for p in plot(c, name, a.plots):
                print("  wrote", p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
