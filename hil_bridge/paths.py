"""Where the project's data files live."""

from __future__ import annotations

from pathlib import Path

import device_profiles

__all__ = ["PROFILES_DIR", "resolve_profile"]

PROFILES_DIR = Path(device_profiles.__file__).resolve().parent


def resolve_profile(name_or_path: str | Path, kind: str) -> Path:
    """A profile given by name (``slocum-g3``) or by path, as a path.

    ``kind`` is the folder under ``device_profiles/`` (``vehicles``, ``instruments``, ``rigs``,
    ``flight_computers``). A name is looked up as ``<kind>/<name>.toml``.
    """
    p = Path(name_or_path)
    if p.suffix or p.exists() or "/" in str(name_or_path):
        return p
    return PROFILES_DIR / kind / f"{name_or_path}.toml"
