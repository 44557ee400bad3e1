"""Environment profiles: the shipped default loads and builds every model; bad profiles name file and key."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.paths import PROFILES_DIR
from sim_core.environment.currents import CurrentModel
from sim_core.environment.magnetic import DipoleDeclination, FixedDeclination
from sim_core.environment.profile import load_environment
from sim_core.environment.tides import HarmonicTide, PredictionsTide
from sim_core.errors import ProfileError

DEFAULT = PROFILES_DIR / "environments" / "conception_bay.toml"
S = 1_000_000_000


def test_shipped_default_environment_builds_every_model() -> None:
    prof = load_environment(DEFAULT)
    assert prof.origin == (47.5, -53.0, 0.0)
    assert prof.start_utc == datetime(2024, 6, 1, 12, tzinfo=UTC)
    m = prof.current_model(np.random.default_rng(0))
    assert isinstance(m, CurrentModel) and isinstance(m.tide, HarmonicTide)
    # surface current: table (0.08, -0.06) plus a few cm/s of tide and noise
    n, e, _ = m.velocity_at(3600 * S, 0.0)
    assert abs(n - 0.08) < 0.15 and abs(e + 0.06) < 0.15
    assert prof.water_column().at(100.0)[0] == pytest.approx(-1.0)
    assert prof.declination() == FixedDeclination(-17.0)
    assert prof.seabed is not None and prof.seabed.path.exists() and prof.seabed.max_tiles == 16

    from hil_bridge.environment.dem import open_profile_seabed

    seabed = open_profile_seabed(prof)
    assert seabed is not None and 20.0 < seabed.depth(0.0, 0.0) < 60.0


def _write(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "env.toml"
    p.write_text(body)
    return p


def test_predictions_tide_and_dipole_from_a_profile(tmp_path: Path) -> None:
    src = PROFILES_DIR / "environments" / "tide_predictions_example.csv"
    p = _write(tmp_path, f"""
start_utc = "2024-06-01T00:00:00Z"
[tide]
kind = "predictions"
file = "{src}"
flood_dir_deg = 200.0
[magnetic]
model = "dipole"
""")
    prof = load_environment(p)
    m = prof.current_model(np.random.default_rng(1))
    assert isinstance(m.tide, PredictionsTide)
    # 04:20 UTC is a 24 cm/s flood towards 200 deg true
    n, e = m.tide.velocity_ne((4 * 3600 + 20 * 60) * S)
    assert np.hypot(n, e) == pytest.approx(0.24, abs=1e-9)
    assert isinstance(prof.declination(), DipoleDeclination)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ("[origin]\nlat_deg = 47.5\nlon_deg = -53.0\nheight = 3\n", "origin.height"),
        ("[origin]\nlat_deg = 147.5\nlon_deg = -53.0\n", "origin.lat_deg"),
        ("colour = 'blue'\n", "colour"),
        ("[current]\nprofle = 'x.csv'\n", "current.profle"),
        ("[current]\nprofile = 'missing.csv'\n", "missing.csv: file"),
        ("[current.noise]\nsigma_m_s = [0.1, 0.1]\ntau_s = 10\n", "current.noise.sigma_m_s"),
        ("[tide]\nkind = 'harmonic'\n[[tide.constituent]]\nname = 'M2'\nmajor_m_s = 0.1\n", "start_utc"),
        ("start_utc = '2024-06-01T00:00:00'\n", "start_utc"),
        ("start_utc = 'noon'\n", "start_utc"),
        ("start_utc = 2024-06-01T00:00:00Z\n[tide]\nkind = 'harmonic'\n", "tide.constituent"),
        ("start_utc = 2024-06-01T00:00:00Z\n[tide]\nkind = 'spring'\n", "tide.kind"),
        ("[magnetic]\nmodel = 'wmm'\n", "magnetic.model"),
        ("[seabed]\nspacing_m = 50\n", "seabed.dem"),
        ("[water]\ntemperature_c = 99\n", "water.temperature_c"),
        ("this is not toml\n", "toml"),
    ],
)
def test_bad_profiles_give_one_line_errors_naming_file_and_key(tmp_path: Path, body: str, field: str) -> None:
    p = _write(tmp_path, body)
    with pytest.raises(ProfileError) as ei:
        prof = load_environment(p)
        # some checks need the files or the models: build them all
        prof.current_model(np.random.default_rng(0))
        prof.water_column()
    msg = str(ei.value)
    assert "\n" not in msg and field in msg, msg
