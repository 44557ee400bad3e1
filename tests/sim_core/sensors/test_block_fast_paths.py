"""The per-block fast paths give the same numbers as the general code they stand in for, to the bit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim_core.environment.geodesy import LocalFrame
from sim_core.sensors import _kernels
from sim_core.sensors.base import _SCALAR_GEODESY_MAX, BlockView, rotation_body_to_ned


def test_scalar_geodesy_matches_the_array_path(make_view: Callable[..., BlockView]) -> None:
    frame = LocalFrame(47.5, -53.0)
    view = make_view([0.0, 1.0], [0.0] * 6)
    rng = np.random.default_rng(7)
    for m in range(1, _SCALAR_GEODESY_MAX + 1):  # every size that takes the scalar path
        n, e = rng.uniform(-20_000.0, 20_000.0, (2, m))
        lat, lon = view.geodetic(n, e)
        ref_lat, ref_lon, _ = frame.to_geodetic(n, e, 0.0)
        # identical bits: the same PROJ transform per point, only pyproj's buffer handling differs
        assert np.array_equal(lat, ref_lat) and np.array_equal(lon, ref_lon)
    # past the threshold the array path runs: the same again
    n, e = rng.uniform(-5000.0, 5000.0, (2, 40))
    lat, lon = view.geodetic(n, e)
    assert np.array_equal(lat, frame.to_geodetic(n, e, 0.0)[0])


def test_compiled_rotations_match_numpy() -> None:
    rng = np.random.default_rng(3)
    att = rng.uniform(-7.0, 7.0, (5000, 3))  # beyond +-2 pi too: no range reduction assumed
    assert np.array_equal(_kernels.rotations(att), rotation_body_to_ned(att))
    # a strided view (as BlockView passes eta[:, 3:6]) gives the same
    eta = rng.uniform(-3.0, 3.0, (11, 6))
    assert np.array_equal(_kernels.rotations(eta[:, 3:6]), rotation_body_to_ned(eta[:, 3:6]))


def test_view_rotation_is_the_numpy_rotation(make_view: Callable[..., BlockView]) -> None:
    eta = np.zeros((5, 6))
    eta[:, 3:6] = np.random.default_rng(1).uniform(-1.0, 1.0, (5, 3))
    view = make_view(np.arange(5.0), eta)
    rows = np.array([4, 0, 2], dtype=np.intp)
    assert np.array_equal(view.rotation(rows), rotation_body_to_ned(eta[rows, 3:6]))
