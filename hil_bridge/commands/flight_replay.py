"""``hil-bridge flight-replay RECORD... --profile P --mode 6dof|kinematic --csv OUT.csv``.

Drives the model with the record's recorded pump volume, battery position and fin, step by step, in
the water column the record's CTD measured, and writes at each flight-computer time
(``m_present_time``, unix s) the model's depth (m), vertical speed w (m/s, positive up) and pitch
(deg, positive nose up) beside the measured ones (w: the 20 s centred least-squares slope of the CTD
depth; ``compared`` marks the samples the RMS uses: deeper than 3 m, |pitch| >= 10 deg, |pump| >=
100 cc, not within 30 s after the pump moved). Prints w and pitch RMS over the window.

When the state is reset from the measurement (at most once per dive or climb): at the window start,
and at the start of each dive and climb (the first sample where the pumped volume's sign flips beyond
50 cc); a reset sets depth, pitch, roll and heading, and keeps the model's velocity (the measured one
at the window start). In between, depth, w and pitch are free predictions of the model.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "replay a real Slocum record's actuators through the model and compare depth, w and pitch"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("records", nargs="+", metavar="RECORD", help="Slocum .dbd/.ebd (.sbd/.tbd) files of one glider")
    p.add_argument("--cache", default=None, metavar="DIR", help="folder of the sensor-list caches (.cac)")
    p.add_argument("--profile", required=True, help="vehicle profile name or path")
    p.add_argument("--mode", choices=("6dof", "kinematic"), default="6dof")
    p.add_argument("--csv", required=True, metavar="OUT.csv", help="per-sample model and measurement")
    p.add_argument("--window", default=None, metavar="A:B", help="fractions (0.5:1) or unix times (default all)")
    p.add_argument("--plots", default=None, metavar="DIR", help="write a plot of depth, w and pitch")


def run(args: argparse.Namespace) -> int:
    from hil_bridge.calibrate.records import parse_window, read_records
    from hil_bridge.calibrate.replay import replay
    from hil_bridge.calibrate.report import replay_csv, replay_plots, replay_stats
    from hil_bridge.errors import ConfigError
    from sim_core.vehicles import load_vehicle_profile

    prof = load_vehicle_profile(args.profile)
    rec = read_records(args.records, args.cache)
    win = parse_window(args.window, float(rec.t_s[0]), float(rec.t_s[-1]), "--window")
    rp = replay(prof, rec, args.mode, win)
    out = Path(args.csv)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        replay_csv(rp, out)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write ({exc.strerror or exc})") from None
    if args.plots:
        replay_plots(rp, Path(args.plots), f"{prof.name}-{args.mode}")
    s = replay_stats(rp)
    print(
        f"{prof.name} {args.mode}: w RMS {s['w_rms_cm_s']:.2f} cm/s, pitch RMS {s['pitch_rms_deg']:.2f} deg "
        f"over {s['samples_compared']} samples (unix {win[0]:.0f}..{win[1]:.0f}, {s['resets']} resets)"
    )
    return 0
