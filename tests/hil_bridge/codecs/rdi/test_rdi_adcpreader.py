"""An independent RDI reader (adcpreader, from the glider community) reads a PD0 file we wrote.

adcpreader runs in a subprocess with a timeout: on a checksum mismatch it loops forever (it ``continue``s
without advancing), so only clean ensembles are given to it, and a hang fails the test instead of CI.
It reads velocities in m/s, bottom-track ranges in m (low 16 bits only: the ranges here stay below
655.35 m), bottom-track velocity in m/s and attitude in degrees; we compare those with the samples.
Its transducer depth is skipped: it scales the dm field by 0.01 (a bug of its own).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from hil_bridge.codecs import rdi_pd0
from sim_core.samples import DvlSample

READER = r"""
import json, sys
from adcpreader.rdi_reader import PD0
out = []
for ens in PD0().ensemble_generator_per_file(sys.argv[1]):
    vl, bt, vel = ens["variable_leader"], ens["bottom_track"], ens["velocity"]
    out.append({
        "ensnum": vl["Ensnum"], "heading": vl["Heading"], "pitch": vl["Pitch"], "roll": vl["Roll"],
        "velocity": [list(map(float, vel["Velocity%d" % b])) for b in (1, 2, 3, 4)],
        "ranges": [bt["Range%d" % b] for b in (1, 2, 3, 4)],
        "btvel": [bt["BTVel%d" % b] for b in (1, 2, 3, 4)],
        "cells": ens["fixed_leader"]["N_Cells"],
    })
print(json.dumps(out))
"""


def _samples(n: int) -> list[DvlSample]:
    rng = np.random.default_rng(42)
    out = []
    for k in range(n):
        cells = tuple(tuple(float(x) for x in rng.uniform(-1.0, 1.0, 4)) for _ in range(20))
        if k % 2:  # some bad cells at the far end
            cells = cells[:15] + ((math.nan,) * 4,) * 5
        out.append(DvlSample(
            t_ns=k * 10**9, utc_ns=1_700_000_000_000_000_000 + k * 10**9, ensemble=k + 1, bottom_valid=True,
            beam_ranges_m=tuple(float(x) for x in rng.uniform(5.0, 600.0, 4)),
            bt_vel_earth=tuple(float(x) for x in rng.uniform(-2.0, 2.0, 4)),
            cell_frame="earth", cell_velocities=cells,
            heading_deg=float(rng.uniform(0, 360)), pitch_deg=float(rng.uniform(-30, 30)),
            roll_deg=float(rng.uniform(-30, 30)), depth_m=50.0, temperature_c=10.0,
        ))
    return out


def test_adcpreader_reads_our_pd0(tmp_path: Path) -> None:
    samples = _samples(6)
    o = rdi_pd0.Options(variant="workhorse", cells=20, coord_frame="earth")
    path = tmp_path / "ours.pd0"
    path.write_bytes(b"".join(rdi_pd0.encode_pd0(s, o) for s in samples))
    proc = subprocess.run([sys.executable, "-c", READER, str(path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert len(got) == len(samples)
    for g, s in zip(got, samples, strict=True):
        assert g["ensnum"] == s.ensemble and g["cells"] == 20
        # attitude: 0.01 deg on the wire -> within half a step
        assert abs(g["heading"] - s.heading_deg) <= 0.005 + 1e-9
        assert abs(g["pitch"] - s.pitch_deg) <= 0.005 + 1e-9
        assert abs(g["roll"] - s.roll_deg) <= 0.005 + 1e-9
        for b in range(4):
            for c, cell in enumerate(s.cell_velocities):
                want = cell[b]
                if math.isnan(want):
                    assert g["velocity"][b][c] == -32.768  # adcpreader leaves the bad marker scaled
                else:
                    assert abs(g["velocity"][b][c] - want) <= 0.0005 + 1e-9
            assert abs(g["ranges"][b] - s.beam_ranges_m[b]) <= 0.005 + 1e-9
            # PD0 bottom track is the bottom's motion: the vehicle velocity negated
            assert abs(g["btvel"][b] + s.bt_vel_earth[b]) <= 0.0005 + 1e-9
