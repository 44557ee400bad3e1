"""Calibration speed on the real amadeus Slocum record (``../shared/data/real/slocum-dbd/``).

* ``calibrate_s``: wall time of ``hil-bridge calibrate`` on the 1.2 h record, both models, fit on the
  first half and checked on the second (read, fit, profile written; no report). Goal: under 60 s.
* ``flight_replay_rtf_6dof``, ``flight_replay_rtf_kinematic``: record seconds replayed per wall second
  (the whole record, resets included, the CTD's water table, sampling at every record time).
* ``calibrate_check_w_rms_cm_s``, ``calibrate_check_pitch_rms_deg``: the 6-DOF held-out figures of
  that run (a sanity check that the timed run did the real work).

Skipped (empty result) when the shared real data is not beside the repository.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["run"]

_REC = "data/real/slocum-dbd/amadeus-2014-204-05-000"


def _record() -> Path | None:
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent.parent / "shared" / _REC
        if cand.is_dir():
            return cand
    return None


def run(quick: bool) -> dict[str, Any]:
    d = _record()
    if d is None:
        return {}
    from hil_bridge.calibrate.records import read_records
    from hil_bridge.calibrate.replay import replay
    from hil_bridge.commands.calibrate import calibrate
    from sim_core.vehicles import load_vehicle_profile

    files = [str(d / "amadeus-2014-204-05-000.dbd"), str(d / "amadeus-2014-204-05-000.ebd")]
    rec = read_records(files, d / "cac")
    prof = load_vehicle_profile("slocum-g2")
    out: dict[str, Any] = {}
    for mode in ("6dof", "kinematic"):
        replay(prof, rec, mode)  # compile / load the kernels
        n = 2 if quick else 5
        t = time.perf_counter()
        for _ in range(n):
            replay(prof, rec, mode)
        out[f"flight_replay_rtf_{mode}"] = round(n * rec.duration_s / (time.perf_counter() - t))
    with tempfile.TemporaryDirectory() as tmp:
        args = argparse.Namespace(
            records=files, cache=str(d / "cac"), fit_window="0:0.5", check_window=None, mode="both",
            base="slocum-hybrid", name="bench", out=str(Path(tmp) / "bench.toml"), report=None, no_plots=True,
        )
        t = time.perf_counter()
        summary = calibrate(args)
        out["calibrate_s"] = round(time.perf_counter() - t, 2)
    chk = summary["fits"]["6dof"]["check"]  # type: ignore[index]
    out["calibrate_check_w_rms_cm_s"] = chk["w_rms_cm_s"]
    out["calibrate_check_pitch_rms_deg"] = chk["pitch_rms_deg"]
    return out
