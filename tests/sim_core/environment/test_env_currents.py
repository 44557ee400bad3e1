"""Stratified currents: table interpolation, the richer time-varying format, Gauss-Markov statistics, windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.environment.currents import (
    CurrentModel,
    GaussMarkov,
    StratifiedProfile,
    read_current_csv,
    read_current_series,
)
from sim_core.errors import ProfileError
from sim_core.fields import CurrentProfile

CSV = """# Conception Bay test profile
# three header lines of any content
north_m_s,east_m_s,depth_m
0.20,0.10,0
0.10,-0.05,20
0.02,0.00,100
"""

SERIES = """# glider-current-series/1
# two snapshots an hour apart; the second has an extra depth
time_s,depth_m,north_m_s,east_m_s,down_m_s
0,0,0.10,0.00,0.0
0,100,0.00,0.00,0.0
3600,0,0.30,0.20,0.01
3600,50,0.10,0.10,0.0
3600,100,0.00,-0.10,0.0
"""

S = 1_000_000_000


def test_csv_exact_at_rows_linear_between_held_beyond() -> None:
    p = read_current_csv("test.csv", text=CSV)
    rows = [(0.0, 0.20, 0.10), (20.0, 0.10, -0.05), (100.0, 0.02, 0.00)]
    for d, n, e in rows:
        assert p.at(d) == (n, e, 0.0)  # exact at rows (==: np.interp returns the node value)
    # linear between: a quarter of the way from 20 m to 100 m
    n, e, _ = p.at(40.0)
    assert n == pytest.approx(0.10 + 0.25 * (0.02 - 0.10), abs=1e-15)
    assert e == pytest.approx(-0.05 + 0.25 * (0.05), abs=1e-15)
    assert p.at(500.0)[:2] == (0.02, 0.00)  # held below the last row


def test_csv_optional_vertical_column() -> None:
    p = read_current_csv("w.csv", text="a\nb\nc\n0.1,0.0,0,0.01\n0.0,0.0,10,-0.01\n")
    assert p.at(5.0)[2] == pytest.approx(0.0, abs=1e-15)
    assert p.at(0.0)[2] == 0.01


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ("a\nb\nc\n0.1,0.2,10\n0.1,0.2,5\n", "line 5: depth_m"),  # depth not ascending
        ("a\nb\nc\n0.1,zz,10\n", "line 4"),  # not a number
        ("a\nb\nc\n0.1,0.2\n", "line 4"),  # two columns
        ("a\nb\n", "rows"),  # headers only
        ("a\nb\nc\n55,0.0,10\n", "line 4"),  # 55 m/s is not a current
    ],
)
def test_bad_csv_gives_one_line_error_naming_file_and_field(body: str, field: str) -> None:
    with pytest.raises(ProfileError) as ei:
        read_current_csv("bad_currents.csv", text=body)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("bad_currents.csv: ") and field in msg


def test_missing_file_is_a_profile_error(tmp_path: object) -> None:
    with pytest.raises(ProfileError, match=r"nope\.csv: file"):
        read_current_csv("/nonexistent/nope.csv")


def test_series_exact_at_snapshots_linear_in_time_and_held_outside() -> None:
    s = read_current_series("series.csv", text=SERIES)
    assert list(s.depth_m) == [0.0, 50.0, 100.0]  # union of the snapshots' depths
    assert s.at(0.0, 0) == (0.10, 0.00, 0.0)
    assert s.at(50.0, 0) == pytest.approx((0.05, 0.0, 0.0), abs=1e-15)  # the first snapshot, linear in depth
    assert s.at(0.0, 3600 * S) == (0.30, 0.20, 0.01)
    # half way in time: the mean of the two snapshots
    n, e, d = s.at(0.0, 1800 * S)
    assert (n, e, d) == pytest.approx((0.20, 0.10, 0.005), abs=1e-15)
    assert s.at(100.0, -5 * S) == s.at(100.0, 0)
    assert s.at(100.0, 10 * 3600 * S) == (0.0, -0.10, 0.0)


def test_series_format_errors() -> None:
    with pytest.raises(ProfileError, match=r"s\.csv: line 1"):
        read_current_series("s.csv", text=SERIES.replace("/1", "/9"))
    with pytest.raises(ProfileError, match=r"s\.csv: header"):
        read_current_series("s.csv", text=SERIES.replace("north_m_s", "n"))
    bad = SERIES.replace("3600,50,", "3600,150,")  # 150 then 100 inside one snapshot
    with pytest.raises(ProfileError, match=r"s\.csv: time_s 3600: depth_m"):
        read_current_series("s.csv", text=bad)


def test_shipped_example_files_load(tmp_path: object) -> None:
    from hil_bridge.paths import PROFILES_DIR

    p = read_current_csv(PROFILES_DIR / "environments" / "currents_conception_bay.csv")
    assert p.table.depth_m.size >= 3
    s = read_current_series(PROFILES_DIR / "environments" / "currents_series_example.csv")
    assert s.times_s.size >= 2


# --- Gauss-Markov -------------------------------------------------------------------------------------
SIGMA = 0.05
TAU = 100.0
N_KNOTS = 2_000_000  # 1 s knots: 20,000 correlation times


def test_gauss_markov_mean_variance_and_correlation_time() -> None:
    gm = GaussMarkov([SIGMA, SIGMA, 0.0], TAU, np.random.default_rng(20240601))
    x = gm.knots(0, N_KNOTS)[:, 0]
    # Standard errors of an AR(1) with ~tau/dt = 100 correlated samples: the sample mean has
    # SE = sigma*sqrt(2 tau / T) = 5e-4 m/s, the variance a relative SE of sqrt(2 tau / T) = 1.4 %.
    # Tolerances are ~4 SE so the test fails only on a real error (seeded: it is deterministic anyway).
    assert abs(x.mean()) < 2e-3
    assert x.var() == pytest.approx(SIGMA**2, rel=0.06)
    # correlation time from the autocorrelation at lags tau/2, tau, 2 tau (SE of rho ~ 0.01-0.02)
    xc = x - x.mean()
    for lag in (50, 100, 200):
        rho = float(np.dot(xc[:-lag], xc[lag:]) / np.dot(xc, xc))
        assert rho == pytest.approx(math.exp(-lag / TAU), abs=0.03)
        assert -lag / math.log(rho) == pytest.approx(TAU, rel=0.10)
    # a zero sigma component stays exactly at its mean
    assert np.all(gm.knots(N_KNOTS, N_KNOTS + 10)[:, 2] == 0.0)


def test_gauss_markov_limits_mean_and_seed() -> None:
    gm = GaussMarkov(SIGMA, TAU, np.random.default_rng(1), mean_m_s=[0.1, 0.0, 0.0], limit_m_s=0.14)
    x = gm.knots(0, 200_000)
    assert np.all(np.abs(x) <= 0.14)
    assert np.mean(x[:, 0] >= 0.14 - 1e-15) > 0.05  # the limit was reached: it did something
    assert x[:, 1].mean() == pytest.approx(0.0, abs=0.01)
    a = GaussMarkov(SIGMA, TAU, np.random.default_rng(9)).knots(0, 1000)
    b = GaussMarkov(SIGMA, TAU, np.random.default_rng(9)).knots(0, 1000)
    assert np.array_equal(a, b)


def test_gauss_markov_path_does_not_depend_on_query_pattern() -> None:
    a = GaussMarkov(SIGMA, TAU, np.random.default_rng(4))
    b = GaussMarkov(SIGMA, TAU, np.random.default_rng(4))
    fine = [a.value_at(k * S // 10) for k in range(0, 50_000)]
    coarse = {k: b.value_at(k * S // 10) for k in range(0, 50_000, 70)}
    for k, v in coarse.items():
        assert np.array_equal(v, fine[k])
    # linear between knots: half way between knots 3 and 4
    c = GaussMarkov(SIGMA, TAU, np.random.default_rng(4))
    k3, k4 = c.knots(3, 5)
    assert np.allclose(c.value_at(3 * S + S // 2), 0.5 * (k3 + k4), atol=1e-15)


def test_gauss_markov_refuses_to_go_far_back() -> None:
    gm = GaussMarkov(SIGMA, TAU, np.random.default_rng(4))
    gm.value_at(5 * GaussMarkov.CHUNK * S)
    with pytest.raises(ValueError, match="back"):
        gm.value_at(0)


# --- the model ------------------------------------------------------------------------------------------
class _ConstTide:
    def velocity_ne(self, t_ns: int) -> tuple[float, float]:
        return (0.3, -0.1)

    def velocity_ne_many(self, t_ns: object) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


def test_model_sums_table_tide_offset_and_windows() -> None:
    p = read_current_csv("t.csv", text=CSV)
    m = CurrentModel(p, tide=_ConstTide(), offset_ned_m_s=(0.01, 0.0, 0.0))
    cp = m.profile_at(0)
    assert isinstance(cp, CurrentProfile)
    assert np.array_equal(cp.depth_m, p.table.depth_m)
    assert cp.offset_ned_m_s.tolist() == pytest.approx([0.31, -0.1, 0.0])
    assert m.velocity_at(0, 20.0) == pytest.approx((0.41, -0.15, 0.0))
    # a window from 100 s to 200 s: a uniform 1 m/s current replaces the table, plus an offset east
    w = m.add_window(100 * S, 200 * S, profile=StratifiedProfile.uniform(1.0, 0.0), offset_ned_m_s=(0.0, 0.5, 0.0))
    assert m.velocity_at(99 * S, 20.0) == pytest.approx((0.41, -0.15, 0.0))
    assert m.velocity_at(100 * S, 20.0) == pytest.approx((1.31, 0.4, 0.0))
    assert m.velocity_at(200 * S, 20.0) == pytest.approx((0.41, -0.15, 0.0))  # end is exclusive
    m.remove_window(w)
    assert m.velocity_at(150 * S, 20.0) == pytest.approx((0.41, -0.15, 0.0))
    # on-the-fly changes
    m.set_profile(StratifiedProfile.uniform(0.0, 0.0))
    m.set_offset((0.0, 0.0, 0.0))
    assert m.velocity_at(0, 50.0) == pytest.approx((0.3, -0.1, 0.0))


def test_model_reuses_the_static_table_arrays_between_blocks() -> None:
    p = read_current_csv("t.csv", text=CSV)
    m = CurrentModel(p, noise=GaussMarkov(0.02, 60.0, np.random.default_rng(0)))
    a = m.profile_at(0)
    b = m.profile_at(30 * S)
    assert a.north_m_s is b.north_m_s and a.depth_m is b.depth_m  # no per-block copies of the table
    assert not np.array_equal(a.offset_ned_m_s, b.offset_ned_m_s)  # the noise moved on


def test_model_with_time_varying_series() -> None:
    m = CurrentModel(read_current_series("s.csv", text=SERIES))
    assert m.velocity_at(1800 * S, 0.0) == pytest.approx((0.20, 0.10, 0.005))
