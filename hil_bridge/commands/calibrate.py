"""``hil-bridge calibrate RECORD...``: fit the glider model to a real Slocum dive record.

Reads the flight computer's and the science computer's files (``.dbd`` + ``.ebd``, or ``.sbd`` +
``.tbd``; ``--cache DIR`` holds their sensor-list caches) with dbdreader, derives the in-situ density
from the CTD (gsw), and fits the physical parameters of :mod:`hil_bridge.calibrate.fit` on
``--fit-window`` (fractions of the record, ``0:0.5``, or unix times). Writes the profile
(``--out``: every fitted value with its 1-sigma and the record and window in comments) and, with
``--report DIR``, ``fit.json`` (parameters, fit statistics, the held-out check), one CSV and one
plot per replay. The held-out check (``--check-window``, default: the rest of the record) replays
the fitted profile where it was not fitted.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

HELP = "fit the glider model (6-DOF and kinematic) to a real Slocum dive record and write a vehicle profile"

__all__ = ["HELP", "add_arguments", "calibrate", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("records", nargs="+", metavar="RECORD", help="Slocum .dbd/.ebd (.sbd/.tbd) files of one glider")
    p.add_argument("--cache", default=None, metavar="DIR", help="folder of the sensor-list caches (.cac)")
    p.add_argument("--fit-window", default="0:1", metavar="A:B", help="fractions (0:0.5) or unix times (default 0:1)")
    p.add_argument("--check-window", default=None, metavar="A:B", help="held-out window (default: the rest)")
    p.add_argument("--mode", choices=("6dof", "kinematic", "both"), default="both", help="which model to fit")
    p.add_argument("--base", default="slocum-hybrid", metavar="PROFILE", help="profile the unfitted values come from")
    p.add_argument("--name", default=None, help="vehicle name in the profile (default: the --out file's stem)")
    p.add_argument("--out", required=True, metavar="PROFILE.toml", help="where to write the fitted profile")
    p.add_argument("--report", default=None, metavar="DIR", help="fit statistics, CSVs and plots")
    p.add_argument("--no-plots", action="store_true", help="with --report: no plots (no matplotlib)")


def _complement(rec_t0: float, rec_t1: float, fit: tuple[float, float]) -> tuple[float, float] | None:
    before = fit[0] - rec_t0
    after = rec_t1 - fit[1]
    if max(before, after) < 600.0:
        return None
    return (fit[1], rec_t1) if after >= before else (rec_t0, fit[0])


def calibrate(args: argparse.Namespace) -> dict[str, object]:
    """Everything ``run`` does, returning the summary (for the benchmark)."""
    from hil_bridge.calibrate.fit import fit_kinematic_record, fit_six_dof
    from hil_bridge.calibrate.records import parse_window, read_records
    from hil_bridge.calibrate.replay import replay
    from hil_bridge.calibrate.report import profile_toml, replay_stats, write_report
    from hil_bridge.errors import ConfigError
    from sim_core.vehicles import load_vehicle_profile

    out = Path(args.out)
    name = args.name or out.stem
    base = load_vehicle_profile(args.base)
    rec = read_records(args.records, args.cache)
    t0, t1 = float(rec.t_s[0]), float(rec.t_s[-1])
    fit_w = parse_window(args.fit_window, t0, t1, "--fit-window")
    check_w: tuple[float, float] | None
    if args.check_window:
        check_w = parse_window(args.check_window, t0, t1, "--check-window")
    else:
        check_w = _complement(t0, t1, fit_w)
    desc = f"calibrated from {Path(args.records[0]).name}"
    prof = base.with_params({"vehicle.name": name, "vehicle.description": desc})
    fits = []
    notes: list[str] = []
    if args.mode in ("6dof", "both"):
        f6 = fit_six_dof(prof, rec, fit_w)
        fits.append(f6)
        prof = f6.profile
    if args.mode in ("kinematic", "both"):
        fk = fit_kinematic_record(prof, rec, fit_w, with_hull=args.mode == "kinematic")
        fits.append(fk)
        prof = fk.profile
    for f in fits:
        notes += [f"{f.mode}: {n}" for n in f.notes]
    replays = {}
    summary: dict[str, object] = {
        "records": [str(p) for p in args.records],
        "fit_window_s": list(fit_w),
        "check_window_s": list(check_w) if check_w else None,
        "base_profile": base.name,
        "notes": notes,
        "fits": {},
    }
    for f in fits:
        entry: dict[str, object] = {
            "evaluations": f.n_evaluations,
            "params": {
                p.name: {"value": p.value, "sigma": p.sigma, "start": p.start, "bounded": p.at_bound} for p in f.params
            },
            "fit": replay_stats(f.fit),
        }
        replays[f"{f.mode}-fit"] = f.fit
        if check_w:
            rp = replay(prof, rec, f.mode, check_w)
            replays[f"{f.mode}-check"] = rp
            entry["check"] = replay_stats(rp)
        summary["fits"][f.mode] = entry  # type: ignore[index]
    cmd = ""
    if sys.argv[1:2] == ["calibrate"]:
        cmd = "hil-bridge calibrate " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    header = [
        f"{name}: a Slocum glider profile calibrated by `hil-bridge calibrate` against a real dive record.",
        f"Record: {', '.join(Path(p).name for p in args.records)} ({rec.duration_s / 3600:.2f} h, "
        f"{rec.lat_deg:.3f} N {rec.lon_deg:.3f} E)",
        f"Fit window: unix {fit_w[0]:.0f}..{fit_w[1]:.0f}; models fitted: {', '.join(f.mode for f in fits)}; "
        f"water: the record's CTD (TEOS-10 in-situ density); base profile: {base.name}.",
        "Lines marked 'fitted' give the 1-sigma of the fit (Jacobian, inflated for autocorrelated residuals);",
        f"every other value comes from {base.name} unchanged, but the nominal water (the record's CTD, marked).",
        "The method (what is fitted and why, the physical bounds): hil_bridge/calibrate/fit.py.",
    ]
    for f in fits:
        s = replay_stats(f.fit)
        header.append(f"{f.mode} on the fit window: w RMS {s['w_rms_cm_s']} cm/s, pitch RMS {s['pitch_rms_deg']} deg")
        chk = summary["fits"][f.mode].get("check")  # type: ignore[index]
        if chk and check_w:
            header.append(
                f"{f.mode} held out (unix {check_w[0]:.0f}..{check_w[1]:.0f}): "
                f"w RMS {chk['w_rms_cm_s']} cm/s, pitch RMS {chk['pitch_rms_deg']} deg"
            )
    header += [f"NOTE {n}" for n in notes if "bounded" in n]  # the rest (start values) go to stderr and fit.json
    if cmd:
        header.append(f"Command: {cmd}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(profile_toml(prof, fits, header, base.name), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write the profile ({exc.strerror or exc})") from None
    load_vehicle_profile(out)  # what was written must load back
    if args.report:
        write_report(Path(args.report), summary, replays, plots=not args.no_plots)
    return summary


def run(args: argparse.Namespace) -> int:
    summary = calibrate(args)
    for note in summary["notes"]:  # type: ignore[attr-defined]
        print(f"note: {note}", file=sys.stderr)
    for mode, entry in summary["fits"].items():  # type: ignore[attr-defined]
        for part in ("fit", "check"):
            s = entry.get(part)
            if s:
                print(
                    f"{mode:9s} {part:5s} w RMS {s['w_rms_cm_s']:.2f} cm/s  pitch RMS {s['pitch_rms_deg']:.2f} deg  "
                    f"({s['samples_compared']} samples, {s['resets']} resets)"
                )
    print(f"profile written to {args.out}")
    return 0
