"""``hil-bridge env sample`` from outside: CSV in, the values the simulation uses out, bad input in one line."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.cli import main
from hil_bridge.environment.ocean_model import grid_x_axis_angle_rad, open_ocean_model

NC = "ocean-models/norkyst800-z-2016-01-14/NorKyst-800m_ZDEPTHS_his_00_3Dsubset.nc"


def _run(tmp_path: Path, source: str, text: str,
         capsys: pytest.CaptureFixture[str]) -> tuple[int, list[dict[str, str]], str]:
    pts = tmp_path / "p.csv"
    pts.write_text(text)
    out = tmp_path / "o.csv"
    rc = main(["env", "sample", source, "--points", str(pts), "--out", str(out)])
    err = capsys.readouterr().err
    rows = list(csv.DictReader(out.open())) if rc == 0 else []
    return rc, rows, err


def test_samples_the_file_at_a_node_and_on_land(tmp_path: Path, real_data: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    src = open_ocean_model(real_data / NC)
    j, i = 108, 222
    lat, lon = float(src.ds.lat.values[j, i]), float(src.ds.lon.values[j, i])
    u = float(src.ds.u.isel(time=1, depth=2, Y=j, X=i).values)  # 10 m at 01:00
    v = float(src.ds.v.isel(time=1, depth=2, Y=j, X=i).values)
    a = float(grid_x_axis_angle_rad(src._to_geo, np.array([float(src.ds.X.values[i])]),
                                    np.array([float(src.ds.Y.values[j])]))[0])
    temp = float(src.ds.temperature.isel(time=1, depth=2, Y=j, X=i).values)
    text = ("lat_deg,lon_deg,depth_m,time,name\n"
            f"{lat!r},{lon!r},10,2016-01-14T01:00:00Z,node\n"
            "62.0,6.6,5,2016-01-14T01:00:00Z,inland\n")
    rc, rows, err = _run(tmp_path, str(real_data / NC), text, capsys)
    assert rc == 0 and "1 on land" in err
    assert list(rows[0]) == ["lat_deg", "lon_deg", "depth_m", "time", "east_m_s", "north_m_s", "temperature_c",
                             "salinity"]
    assert float(rows[0]["east_m_s"]) == pytest.approx(u * math.cos(a) - v * math.sin(a), abs=2e-5)
    assert float(rows[0]["north_m_s"]) == pytest.approx(u * math.sin(a) + v * math.cos(a), abs=2e-5)
    assert float(rows[0]["temperature_c"]) == pytest.approx(temp, abs=1e-4)
    assert rows[1]["east_m_s"] == "0.00000" and rows[1]["temperature_c"] == "" and rows[1]["salinity"] == ""
    # a profile without an ocean model: its own current model and water column, in the input's order
    rc, rows, _ = _run(tmp_path, "conception_bay", text.replace("2016-01-14T01", "2024-06-01T13"), capsys)
    assert rc == 0 and len(rows) == 2 and rows[0]["lat_deg"] == repr(lat) and rows[0]["temperature_c"] != ""


@pytest.mark.parametrize(("text", "message"), [
    ("lat,lon\n1,2\n", "expected the columns lat_deg,lon_deg,depth_m,time, missing lat_deg"),
    ("lat_deg,lon_deg,depth_m,time\n62,5,x,2016-01-14T00:00:00Z\n", "line 2: expected numbers"),
    ("lat_deg,lon_deg,depth_m,time\n62,5,1,14/01/2016\n", "line 2: time: expected ISO 8601 UTC"),
    ("lat_deg,lon_deg,depth_m,time\n62,5,1,2016-01-14T00:00:00\n", "expected a UTC time"),
    ("lat_deg,lon_deg,depth_m,time\n62.5,5.7,1,2016-01-20T00:00:00Z\n", "outside the model's fields"),
])
def test_bad_input_is_one_line(tmp_path: Path, real_data: Path, capsys: pytest.CaptureFixture[str], text: str,
                               message: str) -> None:
    rc, _, err = _run(tmp_path, str(real_data / NC), text, capsys)
    assert rc == 2 and message in err and err.count("\n") == 1
