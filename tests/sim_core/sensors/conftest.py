"""Synthetic blocks of vehicle states for the sensor tests (no vehicle model needed)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from sim_core.environment.geodesy import LocalFrame
from sim_core.sensors.base import BlockView

FRAME = LocalFrame(47.5, -53.0)


def _view(
    t_s: Any,
    eta: Any,
    nu: Any = None,
    nu_dot: Any = None,
    current: Any = None,
    **kw: Any,
) -> BlockView:
    t_ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
    n = t_ns.shape[0]
    eta = np.broadcast_to(np.asarray(eta, dtype=float), (n, 6)).copy()
    nu = np.zeros((n, 6)) if nu is None else np.broadcast_to(np.asarray(nu, dtype=float), (n, 6)).copy()
    nu_dot = np.zeros((n, 6)) if nu_dot is None else np.broadcast_to(np.asarray(nu_dot, dtype=float), (n, 6)).copy()
    cur = np.zeros((n, 3)) if current is None else np.broadcast_to(np.asarray(current, dtype=float), (n, 3)).copy()
    kw.setdefault("utc0_ns", 1_700_000_000 * 10**9)
    return BlockView("glider", t_ns, eta, nu, nu_dot, cur, FRAME, **kw)


@pytest.fixture
def make_view() -> Callable[..., BlockView]:
    """``make_view(t_s, eta, nu=None, nu_dot=None, current=None, **BlockView fields)``; rows broadcast."""
    return _view
