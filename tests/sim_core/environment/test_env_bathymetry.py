"""Tiled bathymetry: exact at nodes, bilinear between, exact ray-casts, bounded memory along a long track."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from sim_core.environment.bathymetry import ArrayTileSource, TiledBathymetry, TileGrid
from sim_core.fields import PlaneSeabed, Seabed, SeabedGrid

# Spacing and origin are powers of two times small integers, so node coordinates and the index
# arithmetic (n - north0) / dn are exact in binary floating point: "exact at nodes" can be asserted
# with ==, not a tolerance.
DN = 25.0
DE = 50.0
N0 = -2000.0
E0 = -3000.0


def _rough(ni: int, nj: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return 60.0 + 30.0 * rng.random((ni, nj))


def _bathy(z: np.ndarray, *, tile_m: float = 500.0, overlap_m: float = 50.0, max_tiles: int = 9) -> TiledBathymetry:
    return TiledBathymetry(ArrayTileSource(z, N0, E0, DN, DE, tile_size_m=tile_m, overlap_m=overlap_m), max_tiles)


def _node_n(i: np.ndarray | int) -> np.ndarray:
    return N0 + np.asarray(i) * DN


def _node_e(j: np.ndarray | int) -> np.ndarray:
    return E0 + np.asarray(j) * DE


def test_is_a_seabed() -> None:
    assert isinstance(_bathy(_rough(10, 10)), Seabed)


def test_depth_exact_at_every_grid_node() -> None:
    z = _rough(90, 70)
    b = _bathy(z)
    ii, jj = np.meshgrid(np.arange(90), np.arange(70), indexing="ij")
    got = b.depth_many(_node_n(ii), _node_e(jj))
    assert np.array_equal(got, z)
    # the scalar path too, including nodes on tile edges (tiles of 10 x 10 cells here)
    for i, j in [(0, 0), (20, 10), (40, 30), (89, 69), (19, 9), (21, 11), (60, 50)]:
        assert b.depth(float(_node_n(i)), float(_node_e(j))) == z[i, j]


def test_depth_bilinear_between_nodes_against_scipy() -> None:
    z = _rough(90, 70)
    b = _bathy(z)
    ref = RegularGridInterpolator((_node_n(np.arange(90)), _node_e(np.arange(70))), z, method="linear")
    rng = np.random.default_rng(7)
    n = N0 + rng.random(5000) * 89 * DN
    e = E0 + rng.random(5000) * 69 * DE
    want = ref(np.column_stack([n, e]))
    # 1e-9 m: both are the same bilinear formula; only rounding differs
    assert np.max(np.abs(b.depth_many(n, e) - want)) < 1e-9
    for k in range(0, 5000, 97):
        assert abs(b.depth(float(n[k]), float(e[k])) - want[k]) < 1e-9
    # and along a cell edge it is linear: the midpoint of two nodes is their mean
    assert b.depth(float(_node_n(5) + DN / 2), float(_node_e(7))) == pytest.approx(0.5 * (z[5, 7] + z[6, 7]), abs=1e-12)


def test_off_grid_and_no_data_cells_have_no_seabed() -> None:
    z = _rough(40, 40)
    z[10, 10] = np.nan
    b = _bathy(z)
    assert math.isnan(b.depth(N0 - 1.0, E0))
    assert math.isnan(b.depth(N0, E0 + 40 * DE))
    # the four cells around a nan node are no-data
    assert math.isnan(b.depth(float(_node_n(10)) - 1.0, float(_node_e(10)) + 1.0))
    assert not math.isnan(b.depth(float(_node_n(12)), float(_node_e(12))))


def _plane_grid(p: PlaneSeabed, ni: int, nj: int) -> np.ndarray:
    n = _node_n(np.arange(ni))
    e = _node_e(np.arange(nj))
    return p.depth0_m + p.slope_north * n[:, None] + p.slope_east * e[None, :]


def _random_rays(
    rng: np.random.Generator, k: int, depth_lo: float, depth_hi: float, *, north_hi: float = 1000.0,
    east_hi: float = 1500.0,
) -> tuple[np.ndarray, np.ndarray]:
    o = np.column_stack(
        [rng.uniform(-1000, north_hi, k), rng.uniform(-1500, east_hi, k), rng.uniform(depth_lo, depth_hi, k)]
    )
    # downward-looking beams up to 70 deg off vertical in every azimuth (DVL beams are ~30 deg)
    off = rng.uniform(0, math.radians(70), k)
    az = rng.uniform(0, 2 * math.pi, k)
    d = np.column_stack([np.sin(off) * np.cos(az), np.sin(off) * np.sin(az), np.cos(off)])
    return o, d


@pytest.mark.parametrize("plane", [PlaneSeabed(80.0), PlaneSeabed(80.0, 0.02, -0.03), PlaneSeabed(120.0, -0.1, 0.05)])
def test_raycast_exact_against_analytic_planes(plane: PlaneSeabed) -> None:
    b = _bathy(_plane_grid(plane, 200, 120))
    rng = np.random.default_rng(11)
    o, d = _random_rays(rng, 400, 0.0, 40.0)
    got = b.raycast_many(o, d, 400.0)
    want = np.array([plane.raycast(o[k], d[k], 400.0) for k in range(len(o))])
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.sum(~np.isnan(got)) > 300  # most rays hit: the comparison is not vacuous
    # 1e-7 m: exact up to rounding in the cell walk (ranges are ~100 m, crossing up to 20 cells)
    assert np.nanmax(np.abs(got - want)) < 1e-7
    # the scalar form is the same computation
    for k in range(0, 400, 37):
        s = b.raycast(o[k], d[k], 400.0)
        assert (math.isnan(s) and math.isnan(want[k])) or abs(s - want[k]) < 1e-7


def test_raycast_misses_beyond_range_upwards_and_from_below() -> None:
    plane = PlaneSeabed(80.0)
    b = _bathy(_plane_grid(plane, 100, 100))
    assert math.isnan(b.raycast([0.0, 0.0, 10.0], [0.0, 0.0, 1.0], 69.0))  # bottom at 70 m range
    assert b.raycast([0.0, 0.0, 10.0], [0.0, 0.0, 1.0], 71.0) == pytest.approx(70.0, abs=1e-9)
    assert math.isnan(b.raycast([0.0, 0.0, 10.0], [0.0, 0.6, -0.8], 500.0))  # looking up
    assert math.isnan(b.raycast([0.0, 0.0, 85.0], [0.0, 0.0, 1.0], 500.0))  # origin under the seabed
    # a beam leaving the DEM finds no seabed (deep water) rather than a wrong one
    assert math.isnan(b.raycast([float(_node_n(99)) - 1.0, 0.0, 10.0], [0.8, 0.0, 0.6], 500.0))


def test_raycast_on_a_curved_bilinear_surface_hits_the_surface_first() -> None:
    z = _rough(120, 80, seed=5)
    b = _bathy(z)
    rng = np.random.default_rng(2)
    # origins over the DEM (it ends at north 975 m, east 950 m); some beams leave it and miss
    o, d = _random_rays(rng, 300, 0.0, 50.0, north_hi=900.0, east_hi=900.0)
    r = b.raycast_many(o, d, 300.0)
    hit = ~np.isnan(r)
    assert hit.sum() > 200
    # every miss really is a miss: sampled along its full range it is never under the seabed
    s_miss = np.linspace(0.0, 300.0, 3000)[None, :, None]
    pm = o[~hit, None, :] + s_miss * d[~hit, None, :]
    gap_m = b.depth_many(pm[..., 0], pm[..., 1]) - pm[..., 2]
    assert not np.any(gap_m < 0)  # nan (off the DEM) compares False
    p = o[hit] + r[hit, None] * d[hit]
    # the hit point lies on the bilinear surface (1e-7 m)...
    assert np.max(np.abs(b.depth_many(p[:, 0], p[:, 1]) - p[:, 2])) < 1e-7
    # ...and nothing before it is under the seabed: sample each ray densely up to the hit
    s = np.linspace(0.0, 1.0, 400)[None, :, None] * r[hit, None, None]
    pts = o[hit, None, :] + s * d[hit, None, :]
    gap = b.depth_many(pts[..., 0], pts[..., 1]) - pts[..., 2]
    assert np.all(gap[:, :-1] > -1e-7)


def test_beam_from_off_the_dem_meets_its_edge_as_a_wall() -> None:
    plane = PlaneSeabed(80.0)
    b = _bathy(_plane_grid(plane, 100, 100))
    # from 10 m east of the DEM's east edge at 90 m depth (below the 80 m seabed), looking west
    edge_e = float(_node_e(99))
    r = b.raycast([0.0, edge_e + 10.0, 90.0], [0.0, -1.0, 0.0], 100.0)
    assert r == pytest.approx(10.0, abs=1e-9)
    # the same beam 5 m higher than the seabed passes over the edge and never meets it
    assert math.isnan(b.raycast([0.0, edge_e + 10.0, 75.0], [0.0, -1.0, 0.0], 100.0))


def test_raycast_passes_through_no_data_holes() -> None:
    plane = PlaneSeabed(80.0)
    z = _plane_grid(plane, 100, 100)
    z[45:55, 45:55] = np.nan  # cells 44..54 touch a nan node: no data from east -550 m to -250 m
    b = _bathy(z)
    o = [float(_node_n(50)), float(_node_e(50)), 1.0]
    assert math.isnan(b.raycast(o, [0.0, 0.0, 1.0], 500.0))
    # a shallow beam leaves the hole above the seabed and meets the plane beyond it
    d = np.array([0.0, 0.97, 0.243]) / np.linalg.norm([0.0, 0.97, 0.243])
    r = b.raycast(o, d, 2000.0)
    assert r == pytest.approx(plane.raycast(o, d, 2000.0), abs=1e-7)
    assert (o[1] + r * d[1]) > float(_node_e(55))
    # a steep one leaves it below the seabed: it meets the hole's wall where the data starts
    d2 = np.array([0.0, 0.9, 0.3]) / np.linalg.norm([0.0, 0.9, 0.3])
    r2 = b.raycast(o, d2, 2000.0)
    assert o[1] + r2 * d2[1] == pytest.approx(float(_node_e(55)), abs=1e-7)


def test_local_grid_matches_depth_across_tile_boundaries() -> None:
    z = _rough(90, 70)
    b = _bathy(z, tile_m=500.0, overlap_m=25.0)  # tiles of 10 x 10 cells (250 m x 500 m), one-node overlap
    for centre in [(0.0, 0.0), (float(_node_n(20)), float(_node_e(10))), (float(_node_n(40)) + 3.0, 17.0)]:
        g = b.local_grid(centre[0], centre[1], 300.0)
        assert isinstance(g, SeabedGrid)
        # it covers the requested window
        assert g.north0_m <= centre[0] - 300.0 and g.north0_m + (g.depth_m.shape[0] - 1) * g.dn_m >= centre[0] + 300.0
        assert g.east0_m <= centre[1] - 300.0 and g.east0_m + (g.depth_m.shape[1] - 1) * g.de_m >= centre[1] + 300.0
        rng = np.random.default_rng(1)
        for _ in range(200):
            n = centre[0] + rng.uniform(-300, 300)
            e = centre[1] + rng.uniform(-300, 300)
            assert g.depth(n, e) == pytest.approx(b.depth(n, e), abs=1e-9, nan_ok=True)  # nan off the DEM


def test_local_grid_reused_while_the_vehicle_stays_in_the_same_cells() -> None:
    b = _bathy(_rough(90, 70))
    g1 = b.local_grid(100.0, 100.0, 200.0)
    assert b.local_grid(101.0, 100.5, 200.0) is g1  # same node window: same object, no work
    assert b.local_grid(100.0 + 2 * DN, 100.0, 200.0) is not g1


def test_local_grid_off_the_dem_is_all_no_seabed() -> None:
    b = _bathy(_rough(20, 20))
    g = b.local_grid(1e6, 1e6, 100.0)
    assert np.all(np.isnan(g.depth_m))
    assert math.isnan(g.depth(1e6, 1e6))


def test_tiling_geometry_covers_every_cell_once() -> None:
    g = TileGrid.for_array((101, 57), 0.0, 0.0, 10.0, 10.0, tile_size_m=200.0, overlap_m=30.0)
    assert g.tile_nodes == 20 and g.overlap_nodes == 3
    nti, ntj = g.n_tiles
    assert (nti, ntj) == (5, 3)
    for i in range(g.ni - 1):
        ti, _ = g.tile_of_node(i, 0)
        r0, r1 = g.tile_rows(ti)
        assert r0 <= i and i + 1 < r1  # both nodes of the cell are in the tile


def test_memory_stays_bounded_along_a_100_km_track_and_no_query_misses() -> None:
    # 110 km x 6 km at 50 m: a smooth shelf (plane + waves), tiles of 1500 m (30 cells)
    ni, nj = 2201, 121
    n = np.arange(ni) * 50.0
    e = np.arange(nj) * 50.0
    z = 50.0 + 0.001 * n[:, None] + 10.0 * np.sin(n[:, None] / 700.0) * np.cos(e[None, :] / 400.0)
    src = ArrayTileSource(z, 0.0, 0.0, 50.0)
    b = TiledBathymetry(src, max_tiles=6)
    ref = RegularGridInterpolator((n, e), z)
    # a gently weaving 100 km track, queried every 20 m (depth, local grid, a 4-beam ping every 100 m)
    s = np.arange(0.0, 100_000.0, 20.0)
    tn = 1000.0 + s
    te = 3000.0 + 2000.0 * np.sin(s / 9000.0)
    got = np.empty_like(s)
    held = 0
    for k in range(s.size):
        got[k] = b.depth(tn[k], te[k])
        if k % 5 == 0:
            g = b.local_grid(tn[k], te[k], 100.0)
            assert not np.any(np.isnan(g.depth_m))
            o = np.array([[tn[k], te[k], 20.0]] * 4)
            c = math.cos(math.radians(30.0))
            sn = math.sin(math.radians(30.0))
            d = np.array([[sn, 0, c], [-sn, 0, c], [0, sn, c], [0, -sn, c]])
            assert not np.any(np.isnan(b.raycast_many(o, d, 200.0)))
        held = max(held, b.tiles_in_memory)
    # no query misses: every depth is the DEM's (1e-9 m)
    assert np.max(np.abs(got - ref(np.column_stack([tn, te])))) < 1e-9
    # memory bounded by the configured number of tiles, and the cache was actually exercised
    assert held <= 6 and b.stats.max_tiles_held <= 6
    assert b.stats.tile_evictions > 50
    # a forward track loads each tile about once: at most the tiles of the whole DEM plus a margin
    nti, ntj = src.grid.n_tiles
    assert b.stats.tile_loads <= nti * ntj
    assert b.bytes_in_memory <= 6 * (30 + 1 + 2 * 2) ** 2 * 8


_PLANE_NODES = (160, 100)


@settings(max_examples=100, deadline=None)
@given(
    depth0=st.floats(20.0, 300.0),
    sn=st.floats(-0.2, 0.2),
    se=st.floats(-0.2, 0.2),
    on=st.floats(-1500.0, 1500.0),
    oe=st.floats(-2500.0, 1500.0),
    od=st.floats(0.0, 15.0),
    off_deg=st.floats(0.0, 80.0),
    az_deg=st.floats(0.0, 360.0),
)
def test_property_raycast_equals_the_plane_intersection(  # noqa: PLR0917 (hypothesis draws by keyword)
    depth0: float, sn: float, se: float, on: float, oe: float, od: float, off_deg: float, az_deg: float
) -> None:
    plane = PlaneSeabed(depth0, sn, se)
    b = _bathy(_plane_grid(plane, *_PLANE_NODES))
    off, az = math.radians(off_deg), math.radians(az_deg)
    d = np.array([math.sin(off) * math.cos(az), math.sin(off) * math.sin(az), math.cos(off)])
    o = np.array([on, oe, od])
    got = b.raycast(o, d, 600.0)
    want = plane.raycast(o, d, 600.0)
    end = o + (want if not math.isnan(want) else 600.0) * d
    inside = N0 <= end[0] <= float(_node_n(_PLANE_NODES[0] - 1)) and E0 <= end[1] <= float(_node_e(_PLANE_NODES[1] - 1))
    if not inside or plane.depth(on, oe) < od:
        return  # the beam leaves the DEM (no seabed there) or starts under the seabed: compared elsewhere
    if math.isnan(want):
        assert math.isnan(got)
    else:
        # relative 1e-9 of the range plus 1e-7 m: exact up to rounding
        assert abs(got - want) <= 1e-7 + 1e-9 * want


def test_prefetch_loads_the_tiles_around_a_vehicle() -> None:
    b = _bathy(_rough(90, 70), tile_m=500.0, overlap_m=25.0, max_tiles=20)  # tiles of 10 x 10 cells
    b.prefetch(float(_node_n(30)), float(_node_e(30)), 300.0)
    # +-300 m spans rows 18..43 (tile rows 1..4) and columns 24..37 (tile columns 2..3): 4 x 2 tiles
    assert b.tiles_in_memory == 8
    loads = b.stats.tile_loads
    b.depth(float(_node_n(30)), float(_node_e(30)))
    b.local_grid(float(_node_n(30)), float(_node_e(30)), 200.0)
    assert b.stats.tile_loads == loads  # everything near the vehicle was already in memory
