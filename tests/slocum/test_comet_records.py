"""Comet's NSB3 and SPIRAL missions flown from their recorded starts, against its own flight records.

The missions (real .mi/.ma files) run in the interpreter against the 6-DOF ``comet`` vehicle profile
(slocum-hybrid with z_cg fitted to Comet's recorded pitch and N_r to SPIRAL's turn rate: see its
header). The record supplies the start:
first GPS fix, heading, a plane fitted to its m_water_depth, the current Comet itself estimated over the
first segment (the sim's uniform current) and the one it believed at the start (its heading's crab),
and when the 3 h surface timer last fired (``tools/slocum_compare.py`` TIMER_ORIGIN_S). Everything
else is predicted. Tolerances and why (figures measured by ``python tools/slocum_compare.py``):

* dive inflection depth within 3.5 m: Comet inflected 2.8-3.4 m BELOW its 4 m altitude target in both
  records; the interpreter sees the true altitude every cycle, the real one its altimeter's filtered pings
  (their rate and filtering are not public).
* climb inflection depth within 2 m: the overshoot of the 3 m climb target while the pump reverses
  (about 15 s at 0.15 m/s, plus when in the 4 s cycle the target is crossed).
* dive and climb durations within 25% each, the yo period (dive + climb) within 12%: the model's
  water is of constant density; the North Sea in August is stratified by 1-2 kg/m^3, which changes
  a +-230 cc glider's net buoyancy by a quarter or more, differently on the dive and the climb (the
  record's climb/dive ratio is 1.2 on NSB3 and 0.8 on SPIRAL); over a whole yo it largely cancels.
* surface behaviour (start_when 9, every 10800 s) activations within 20 s of the record's
  x_surface_active: the timer's semantics (periodic from the last activation) and the 4 s cycle.
* arrival at the surface within 150 s (was 300 s; measured 13, 121 and 40 s): where in its yo the glider
  is when the timer fires decides how long its last climb is; the sim's yo phase drifts from the
  record's by the dive/climb duration errors above over 10-18 yos.
* the surface's phases (record: x_surface_initial_gps_is_valid, x_in_surface_dialog,
  x_surface_final_gps_is_valid): the wait between the first fix and the dialog (masterdata's
  gps_postfix_wait_time, 60 s) within 8 s of Comet's 64 s (the 4 s cycle rounds it up), the final fix to
  the dive within 15 s. The phases the interpreter cannot know (the GPS's time to a fix, 65-91 s in the
  records and one cycle in this harness; how long the person or dockserver on the Iridium line kept the
  dialog, 476 s where keystroke_wait_time is 300 s; the Iridium hang-up and GPS re-acquisition before the
  final fix, 100 s) are taken out of the record's 748 s, and what is left is the sim's 392 s within 20 s.
  The record's last surfacing in each file is cut by the record's end (208 and 362 s are not durations).
* SPIRAL's heading has no mean: it turns all the way round (resultant length 0.01 in the sim); the
  record's 0.18, and its "mean" of 169 deg, come from a turn rate that varies 2.7x with the heading
  (0.54 deg/s at 135-180 deg, 1.44 at 270-315), which a glider turning at a fixed fin in the water does
  not do: the compass's deviation (heading-dependent error) does. So spiral's mean heading is not
  compared; its turn rate is, and the sim's rate is uniform within 25% across the heading sectors.
* mean heading under water per dive segment within 25 deg of Comet's (NSB3: one waypoint 27 km NNW in a
  cross current stronger than the glider, so the heading is the crab law's answer): a 0.05 m/s error of
  the current estimate is 11 deg of crab at 0.27 m/s, the compass and the fin loop add their wander.
* SPIRAL's turn (fin fixed at 0.2 rad) within 15%: the profile's N_r was fitted to it (with
  slocum-hybrid's N_r the model turned 3.2x faster, 2.67 vs 0.83 deg/s), so this checks the fit holds
  through the interpreter's yos, not the model.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dbdreader", reason="dbdreader reads the Dinkum binary flight records")

TOOLS = Path(__file__).resolve().parents[2] / "tools"
DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "slocum"
if not (DATA / "glidersim" / "comet" / "from-glider").is_dir():
    pytest.skip("the real Slocum data (../shared/data/real/slocum) is not beside the repository",
                allow_module_level=True)


def _tool():
    spec = importlib.util.spec_from_file_location("slocum_compare", TOOLS / "slocum_compare.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules["slocum_compare"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module", params=["nsb3", "spiral"])
def cmp(request):
    return request.param, _tool().compare(request.param, DATA)


def test_flies_without_error_to_the_records_end(cmp):
    _, c = cmp
    assert c.flight.ended is None  # neither mission ends by itself in 3-6 h
    assert not [e for e in c.flight.interpreter.events if e.kind in ("abort", "error")]
    assert c.flight.t_s[-1] >= c.record.t_s[-1]


def test_yo_depth_band_and_inflections(cmp):
    name, c = cmp
    t = c.table()
    rec, sim = t["dive inflection depth (m, median)"]
    assert abs(sim - rec) <= 3.5, (name, rec, sim)
    rec, sim = t["climb inflection depth (m, median)"]
    assert abs(sim - rec) <= 2.0, (name, rec, sim)
    assert sim < 3.0 + 0.5  # the climb target (3 m) is reached, not stopped short of


def test_dive_and_climb_durations(cmp):
    name, c = cmp
    t = c.table()
    rd, sd = t["dive duration (s, median)"]
    rc, sc = t["climb duration (s, median)"]
    assert abs(sd / rd - 1) <= 0.25, (name, rd, sd)
    assert abs(sc / rc - 1) <= 0.25, (name, rc, sc)
    assert abs((sd + sc) / (rd + rc) - 1) <= 0.12, (name, rd + rc, sd + sc)


def test_surfacing_times_and_intervals(cmp):
    name, c = cmp
    rec_on = list(c.record.surface_active_t_s)
    sim_on = [t for t, _ in c.flight.interpreter.surface_starts]
    assert len(sim_on) == len(rec_on), (rec_on, sim_on)
    for r, s in zip(rec_on, sim_on, strict=True):
        assert abs(s - r) <= 20.0, (name, r, s)
    # and it is the same behaviour: Comet's x_surface_active read 4 (the 4th, the every-3-h surface)
    assert all(i + 1 == 4 for _, i in c.flight.interpreter.surface_starts)
    if len(rec_on) > 1:
        assert abs(np.diff(sim_on)[0] - np.diff(rec_on)[0]) <= 20.0
    assert c.rec_open_surfacing is not None
    rec_arr = [t for t, _ in c.rec_surfacings if t > 60] + [c.rec_open_surfacing[0]]
    sim_arr = [t for t, _ in c.sim_surfacings]
    assert rec_arr and len(sim_arr) >= len(rec_arr)
    for r, s in zip(rec_arr, sim_arr, strict=False):
        assert abs(s - r) <= 150.0, (name, r, s)


def test_surface_phases(cmp):
    name, c = cmp
    rows = c.surface_phase_table()
    assert len(rows) == len(c.record.surface_phases) >= 1
    for row in rows:
        rec, sim = row["postfix"]
        assert abs(sim - rec) <= 8.0, (name, row)
        rec, sim = row["to_dive"]
        if math.isfinite(rec):
            assert abs(sim - rec) <= 15.0, (name, row)
    done = [r for r in rows if all(math.isfinite(a) for a, _ in r.values())]
    if name == "nsb3":
        assert len(done) == 1  # the first; the second is cut by the record's end
    for row in done:
        rec_total = sum(a for a, _ in row.values())
        sim_total = sum(b for _, b in row.values())
        # what only the GPS, the Iridium line and its user decide, out of the record's duration
        unknown = (row["to_fix"][0] - row["to_fix"][1]) + (row["dialog"][0] - row["dialog"][1]) \
            + (row["to_final_fix"][0] - row["to_final_fix"][1])
        assert abs((rec_total - unknown) - sim_total) <= 20.0, (name, row)
        surf = [d for t, d in c.rec_surfacings if t > 60]
        assert abs(surf[0] - rec_total) <= 10.0  # the phases add up to the record's surfacing


def test_heading_toward_the_waypoint(cmp):
    name, c = cmp
    if name == "spiral":
        rr, sr = c.rec_heading[1], c.sim_heading[1]
        assert rr > 0.3 and sr > 0.3  # both turn to starboard (c_fin +0.2 rad)
        assert abs(sr / rr - 1) <= 0.15, (rr, sr)
        # no mean heading to compare: the sim turns uniformly, the record's rate depends on the heading
        assert c.sim_heading_r < 0.05 and c.rec_heading_r < 0.3
        sim_by, rec_by = c.sim_turn_by_heading, c.rec_turn_by_heading
        assert sim_by is not None and rec_by is not None
        assert np.nanmax(sim_by) / np.nanmin(sim_by) < 1.25
        assert np.nanmax(rec_by) / np.nanmin(rec_by) > 2.0
        return
    assert len(c.rec_segment_headings) == len(c.sim_segment_headings) == 2
    for r, s in zip(c.rec_segment_headings, c.sim_segment_headings, strict=True):
        assert abs((s - r + 180) % 360 - 180) <= 25.0, (r, s)


def test_plot_written(cmp, tmp_path):
    name, c = cmp
    paths = _tool().plot(c, name, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert not math.isnan(c.table()["yos"][1])
