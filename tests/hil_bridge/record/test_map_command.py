"""``hil-bridge map``: a multibeam capture gridded and checked against the DEM; numbers by hand; bad input."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.cli import main
from hil_bridge.paths import PROFILES_DIR
from hil_bridge.record.mapping import Soundings, grid_soundings

DEM = PROFILES_DIR / "bathymetry" / "conception_bay_shelf.nc"


def _capture(folder: Path, seconds: float = 600.0) -> int:
    from hil_bridge.emit.canned_dive import DiveSpec, dive_truth
    from hil_bridge.instruments import load_instrument
    from hil_bridge.record.kmall import KmallWriter
    from sim_core.sensors.multibeam import MultibeamSensor

    folder.mkdir()
    prof = load_instrument("glider-mbes-kmall")
    truth = dive_truth(DiveSpec(), seconds)
    s = MultibeamSensor("mb", prof.sensor_config, np.random.default_rng(0))
    s.start(0)
    pings = list(s.sample_block(truth.block_view()))[::4]
    with KmallWriter(str(folder / "multibeam.kmall"), prof.options) as w:
        for p in pings:
            w.write(p)
    with (folder / "truth.csv").open("w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["t_s", "lat_deg", "lon_deg", "depth_m"])
        for k in range(0, len(truth.t_s), 10):
            wr.writerow([truth.t_s[k], truth.lat_deg[k], truth.lon_deg[k], truth.ned_m[k, 2]])
    return sum(p.n_valid for p in pings)


def test_map_of_a_multibeam_capture_matches_the_dem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import rasterio

    from hil_bridge.environment.dem import open_seabed
    from sim_core.environment.geodesy import LocalFrame

    n_valid = _capture(tmp_path / "cap")
    assert main(["map", str(tmp_path / "cap"), "--dem", str(DEM), "--cell-m", "2"]) == 0
    numbers = json.loads(capsys.readouterr().out)
    out = tmp_path / "cap" / "map"
    assert numbers == json.loads((out / "map.json").read_text())
    assert numbers["soundings"] == n_valid and numbers["crs"] == "EPSG:32622"  # UTM 22N off Newfoundland
    with rasterio.open(out / "coverage.tif") as cov, rasterio.open(out / "bathymetry.tif") as bat:
        assert cov.crs.to_epsg() == 32622 and bat.crs == cov.crs and cov.res == (2.0, 2.0)
        count = cov.read(1)
        depth = bat.read(1)
        transform = bat.transform
    assert int(count.sum()) == n_valid
    assert numbers["coverage_km2"] == pytest.approx(np.count_nonzero(count) * 4e-6, abs=1e-6)
    assert numbers["sounding_density_per_m2"] == pytest.approx(n_valid / (np.count_nonzero(count) * 4.0), rel=1e-3)
    # the gridded depth against the DEM at the cell centres: the shelf, within the beam noise
    rows, cols = np.nonzero(count >= 5)
    x, y = transform @ (cols + 0.5, rows + 0.5)
    from pyproj import Transformer

    lon, lat = Transformer.from_crs("EPSG:32622", "EPSG:4326", always_xy=True).transform(x, y)
    frame = LocalFrame(47.5, -53.0)
    n, e, _ = frame.to_ned(lat, lon, 0.0)
    dem = open_seabed(DEM, frame).depth_many(n, e)
    err = depth[rows, cols] - dem
    assert abs(err.mean()) < 0.02 and err.std() < 0.08
    d = numbers["difference_to_dem"]
    assert abs(d["mean_m"]) < 0.02 and 0.02 < d["std_m"] < 0.15 and d["p95_abs_m"] < 0.3
    assert (out / "map.png").stat().st_size > 10_000


def test_grid_numbers_by_hand() -> None:
    s = Soundings()
    # three soundings in one 10 m cell, one in another, about 100 m east (UTM 31N, near the equator)
    s.add("x", np.array([0.0001, 0.00011, 0.00012, 0.0001]), np.array([3.0001, 3.00011, 3.00012, 3.0011]),
          np.array([10.0, 11.0, 12.0, 20.0]))
    g = grid_soundings(s, 10.0)
    assert g.crs_epsg == 32631
    assert int(g.count.sum()) == 4 and np.count_nonzero(g.count) == 2
    assert g.covered_km2 == pytest.approx(200e-6)
    assert sorted(g.mean_depth[g.count > 0].tolist()) == [11.0, 20.0]


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["map", str(empty), "--dem", str(DEM)]) == 2
    assert "no soundings" in capsys.readouterr().err
    assert main(["map", str(tmp_path / "absent")]) == 2
    assert "not a capture folder" in capsys.readouterr().err
    # soundings off Newfoundland against a DEM far from them
    far = tmp_path / "far"
    far.mkdir()
    (far / "truth.csv").write_text("t_s,lat_deg,lon_deg,depth_m\n0,10.0,10.0,5\n100,10.0,10.001,5\n")
    (far / "samples_alt.csv").write_text("deliver_t_s,t_ns,range_m,valid,transducer_depth_m\n"
                                         "0,0,10.0,True,5.0\n1,50000000000,11.0,True,5.0\n")
    assert main(["map", str(far), "--dem", str(DEM)]) == 2
    err = capsys.readouterr().err
    assert "the DEM does not cover the track: 100.0 % of the 2 soundings" in err and err.count("\n") == 1


def test_map_of_a_loopback_run_capture(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A real run's capture (the loopback mission, 10 min): DVL altitudes and altimeter ranges on its truth."""
    cap = tmp_path / "cap"
    assert main(["run", "--duration", "10m", "--capture", str(cap)]) == 0
    capsys.readouterr()
    assert main(["map", str(cap), "--cell-m", "5"]) == 0
    numbers = json.loads(capsys.readouterr().out)
    by = numbers["difference_to_dem"]["by_source"]
    assert set(by) == {"dvl", "altimeter"} and numbers["coverage_km2"] > 0
    # the DVL's altitude is vertical, the altimeter's range along the attitude's body z: both land on the
    # DEM (95 % within 10 cm; the std is left to the few soundings taken while the glider swings at the
    # surface, where the 1 s truth rows lag its attitude)
    for src in ("dvl", "altimeter"):
        assert abs(by[src]["mean_m"]) < 0.05 and by[src]["p95_abs_m"] < 0.1, (src, by[src])
