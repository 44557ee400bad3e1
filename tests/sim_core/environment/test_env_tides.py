"""Tides: harmonic prediction against utide.reconstruct, and the predictions-file current through its events."""

from __future__ import annotations

import math
from datetime import UTC, datetime

import numpy as np
import pytest
from utide import reconstruct
from utide._ut_constants import ut_constants
from utide.utilities import Bunch

from sim_core.environment.tides import (
    HarmonicTide,
    PredictionsTide,
    TidalConstituent,
    read_predictions,
    utc_datenum,
)
from sim_core.errors import ProfileError

S = 1_000_000_000
START = datetime(2024, 6, 1, 0, 0, tzinfo=UTC)
LAT = 47.5
CONSTITUENTS = [
    TidalConstituent("M2", 0.50, 0.10, 30.0, 110.0, speed_deg_h=28.9841042),
    TidalConstituent("S2", 0.20, -0.05, 40.0, 150.0),
    TidalConstituent("N2", 0.10, 0.01, 35.0, 80.0),
    TidalConstituent("K2", 0.05, 0.0, 38.0, 155.0),
    TidalConstituent("K1", 0.10, 0.02, -20.0, 200.0),
    TidalConstituent("O1", 0.08, 0.0, 10.0, 300.0),
    TidalConstituent("P1", 0.03, 0.0, -15.0, 195.0),
    TidalConstituent("M4", 0.03, 0.01, 0.0, 45.0),
]


def _utide(cons: list[TidalConstituent], t_s: np.ndarray, *, nodal: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """utide's reconstruction from a hand-built coefficient structure: (north = v, east = u)."""
    names = [str(n) for n in ut_constants.const.name]
    lind = np.array([names.index(c.name) for c in cons])
    coef = Bunch(
        name=np.array([c.name for c in cons]),
        Lsmaj=np.array([c.major_m_s for c in cons]),
        Lsmin=np.array([c.minor_m_s for c in cons]),
        theta=np.array([c.theta_deg for c in cons]),
        g=np.array([c.g_deg for c in cons]),
        umean=0.0,
        vmean=0.0,
        aux=Bunch(
            reftime=utc_datenum(START), lat=LAT, frq=ut_constants.const.freq[lind], lind=lind,
            opt=Bunch(twodim=True, nodsatlint=False, nodsatnone=not nodal, gwchlint=False, gwchnone=False,
                      prefilt=[], notrend=True, nodiagn=True),
        ),
    )
    r = reconstruct(utc_datenum(START) + t_s / 86400.0, coef, epoch="python", verbose=False, min_SNR=0, min_PE=0)
    return np.asarray(r.v), np.asarray(r.u)


def test_harmonic_matches_utide_reconstruct_within_1_mm_s() -> None:
    tide = HarmonicTide(CONSTITUENTS, START, LAT)
    # 70 days at 7-minute steps: crosses several 32-day nodal knot batches and a month boundary
    t_s = np.arange(0.0, 70 * 86400.0, 420.0)
    want_n, want_e = _utide(CONSTITUENTS, t_s)
    got_n, got_e = tide.velocity_ne_many((t_s * S).astype(np.int64))
    assert np.max(np.abs(got_n - want_n)) < 1e-3
    assert np.max(np.abs(got_e - want_e)) < 1e-3
    assert np.max(np.hypot(want_n, want_e)) > 0.5  # a real current, not a vacuous comparison
    # the per-block scalar path (60 s samples, linear between) at times off the sample grid
    for k in range(0, t_s.size, 211):
        n, e = tide.velocity_ne(int(t_s[k] * S) + 17 * S)
        wn, we = _utide(CONSTITUENTS, np.array([t_s[k] + 17.0]))
        assert abs(n - wn[0]) < 1e-3 and abs(e - we[0]) < 1e-3


def test_nodal_corrections_are_applied() -> None:
    # without F and U the prediction differs by centimetres: ours must follow the corrected one
    t_s = np.arange(0.0, 3 * 86400.0, 600.0)
    with_nodal = _utide(CONSTITUENTS, t_s)
    without = _utide(CONSTITUENTS, t_s, nodal=False)
    assert np.max(np.abs(with_nodal[0] - without[0])) > 0.01
    got = HarmonicTide(CONSTITUENTS, START, LAT).velocity_ne_many((t_s * S).astype(np.int64))
    assert np.max(np.abs(got[0] - with_nodal[0])) < 1e-3


def test_component_form_is_the_same_current() -> None:
    # north = A_n F cos(V+U - g_n), east = A_e F cos(V+U - g_e) for a single M2
    c = TidalConstituent.from_components("M2", 0.3, 40.0, 0.2, 100.0)
    tide = HarmonicTide([c], START, LAT)
    t_s = np.arange(0.0, 2 * 86400.0, 900.0)
    from utide.harmonics import FUV

    names = [str(n) for n in ut_constants.const.name]
    lind = np.array([names.index("M2")])
    F, U, V = FUV(utc_datenum(START) + t_s / 86400.0, utc_datenum(START), lind, LAT, [False] * 4)
    arg = 2 * math.pi * (U[:, 0] + V[:, 0])
    want_n = 0.3 * F[:, 0] * np.cos(arg - math.radians(40.0))
    want_e = 0.2 * F[:, 0] * np.cos(arg - math.radians(100.0))
    n, e = tide.velocity_ne_many((t_s * S).astype(np.int64))
    assert np.max(np.abs(n - want_n)) < 1e-6 and np.max(np.abs(e - want_e)) < 1e-6


def test_bad_constituents_are_profile_errors() -> None:
    with pytest.raises(ProfileError, match=r"tides\.toml: constituent XX9"):
        HarmonicTide([TidalConstituent("XX9", 0.1)], START, LAT, source="tides.toml")
    with pytest.raises(ProfileError, match="speed_deg_h"):
        HarmonicTide([TidalConstituent("M2", 0.1, speed_deg_h=30.0)], START, LAT)


# --- predictions file ----------------------------------------------------------------------------------
PRED = """Date_Time (GMT), Event, Speed (cm/sec)
2020-01-01 03:29, flood,39
2020-01-01 06:41, slack,0
2020-01-01 09:52, ebb,45
2020-01-01 13:02, slack,0
2020-01-01 15:50, flood,33
2020-01-01 22:10, ebb,40
2020-01-02 01:20, slack,0
"""
P_START = datetime(2020, 1, 1, 0, 0, tzinfo=UTC)
FLOOD_DIR = 60.0


def test_predictions_pass_through_every_event_with_the_right_sign() -> None:
    events = read_predictions("pred.csv", text=PRED)
    tide = PredictionsTide(events, P_START, FLOOD_DIR)
    fn, fe = math.cos(math.radians(FLOOD_DIR)), math.sin(math.radians(FLOOD_DIR))
    for ev in events:
        t_ns = int((ev.when_utc - P_START).total_seconds()) * S
        n, e = tide.velocity_ne_many(np.array([t_ns]))
        along_flood = n[0] * fn + e[0] * fe
        want = {"flood": ev.speed_m_s, "ebb": -ev.speed_m_s, "slack": 0.0}[ev.kind]
        assert along_flood == pytest.approx(want, abs=1e-9)
        # no cross-flood component: ebb is exactly opposite to flood by default
        assert -n[0] * fe + e[0] * fn == pytest.approx(0.0, abs=1e-12)
        # the per-block path: events are on whole minutes, on its 60 s sample grid
        sn, se = tide.velocity_ne(t_ns)
        assert sn * fn + se * fe == pytest.approx(want, abs=1e-9)
    # the ebb really flows the other way (the published simulator's defect: both pushed one way)
    n, e = tide.velocity_ne(int((events[2].when_utc - P_START).total_seconds()) * S)
    assert (n * fn + e * fe) < -0.4


def test_predictions_curve_is_smooth_bounded_and_reverses_only_between_events() -> None:
    events = read_predictions("pred.csv", text=PRED)
    tide = PredictionsTide(events, P_START, FLOOD_DIR)
    t = np.arange(3 * 3600 + 29 * 60, 25 * 3600 + 20 * 60, 30.0)
    s = tide.signed_speed_many(t)
    # beyond the file the tide runs on at the mean rate: still smooth through the first and last events
    outside = tide.signed_speed_many(np.arange(0.0, 30 * 3600.0, 30.0))
    assert np.max(np.abs(np.diff(outside, 2))) < 1e-4
    # 3.5 h before the first flood the phase has run back past the slack (~3.1 h at the mean rate): ebbing
    assert outside[0] < 0.0
    assert np.max(np.abs(s)) <= 0.45 + 1e-12  # never beyond the largest listed speed
    # one reversal between each flood and ebb: flood->ebb->flood->ebb across the file (the last pair
    # has no slack listed between them, and still reverses once), then a closing slack
    changes = np.sum(np.diff(np.sign(s[np.abs(s) > 1e-6])) != 0)
    assert changes == 3
    # continuous slope: second differences stay small everywhere (no kinks larger than rounding)
    d2 = np.abs(np.diff(s, 2))
    assert np.max(d2) < 1e-4  # m/s over 30 s steps; a kink of 1 cm/s per step would show as ~1e-2


def test_predictions_explicit_ebb_direction() -> None:
    tide = PredictionsTide(read_predictions("p", text=PRED), P_START, 90.0, ebb_dir_deg=250.0)
    t_ebb = (9 * 3600 + 52 * 60) * S
    n, e = tide.velocity_ne_many(np.array([t_ebb]))
    assert math.degrees(math.atan2(e[0], n[0])) % 360 == pytest.approx(250.0, abs=1e-9)
    assert math.hypot(n[0], e[0]) == pytest.approx(0.45, abs=1e-9)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("Date,Event,Speed\n", "header"),
        (PRED.replace("flood,39", "flod,39"), "line 2: Event"),
        (PRED.replace("2020-01-01 06:41", "2020-13-01 06:41"), "line 3: Date_Time"),
        (PRED.replace("ebb,45", "ebb,fast"), "line 4: Speed"),
        (PRED.replace("2020-01-01 13:02", "2020-01-01 09:00"), "line 5: Date_Time"),
        (PRED.replace("flood,39", "flood,39,7"), "line 2"),
    ],
)
def test_bad_predictions_file_gives_one_line_error(text: str, field: str) -> None:
    with pytest.raises(ProfileError) as ei:
        read_predictions("tides_bad.csv", text=text)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("tides_bad.csv: ") and field in msg


def test_shipped_predictions_example_loads() -> None:
    from hil_bridge.paths import PROFILES_DIR

    events = read_predictions(PROFILES_DIR / "environments" / "tide_predictions_example.csv")
    assert {e.kind for e in events} == {"flood", "ebb", "slack"}


def test_predictions_in_knots_with_a_byte_order_mark() -> None:
    text = (
        "\ufeffDate_Time (UTC), Event, Speed (knots)\n2020-01-01 03:29, max flood,1.0\n2020-01-01 09:52, max ebb,-0.5\n"
    )
    events = read_predictions("k.csv", text=text)
    assert [e.kind for e in events] == ["flood", "ebb"]
    assert events[0].speed_m_s == pytest.approx(1852.0 / 3600.0)  # one knot
    assert events[1].speed_m_s == pytest.approx(0.5 * 1852.0 / 3600.0)  # the sign in the file is ignored
