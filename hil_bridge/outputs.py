"""Output paths checked before a run simulates anything: a bad path is one line at start, not a lost run."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hil_bridge.errors import ConfigError

__all__ = ["check_output_dir", "check_output_file"]


def check_output_dir(path: str | Path, what: str) -> Path:
    """``path`` as a folder that exists (made if needed) and takes files; one-line :class:`ConfigError` if not."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=p, prefix=".hil-bridge-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot write there ({exc.strerror or exc})") from None
    return p


def check_output_file(path: str | Path, what: str) -> Path:
    """``path`` as a file that can be written (its folder made if needed); one-line :class:`ConfigError` if not."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{what} {path}: is a folder, expected a file name")
    try:
        check_output_dir(p.parent if str(p.parent) else Path("."), what)
    except ConfigError as exc:
        raise ConfigError(str(exc).replace(f"{what} {p.parent}:", f"{what} {path}:", 1)) from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{what} {path}: the file exists and cannot be written")
    return p
