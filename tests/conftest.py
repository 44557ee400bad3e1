"""Shared test fixtures: where the real captures and specs are."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REAL_DATA = SHARED / "data" / "real"


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The folder of real instrument captures (``../shared/data/real``), read-only."""
    if not REAL_DATA.is_dir():
        pytest.fail(f"real captures not found at {REAL_DATA}: the repository expects ../shared beside it")
    return REAL_DATA
