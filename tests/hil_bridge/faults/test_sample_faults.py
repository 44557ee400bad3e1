"""Sample-level faults through the run's sample hook: each changes exactly the samples of its window, of
its instrument, in the way the catalog says; one seed, one injection."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from hil_bridge.faults.catalog import FAULTS
from hil_bridge.faults.sample import SampleFaults
from hil_bridge.run.peer import Delivered
from sim_core.samples import AltimeterSample, DvlSample, GpsSample, PressureSample, UsblSample

from .conftest import NS, new_log, script_of

AT, FOR, N = 10, 5, 30
UTC0 = 1_717_243_200 * NS


def samples(sensor: str) -> list[Delivered]:
    out = []
    for i in range(N):
        t = i * NS
        s: Any
        if sensor == "gps":
            s = GpsSample(t, UTC0 + t, 47.5 + i * 1e-5, -53.0, fix_quality=1, num_sats=9, hdop=0.9)
        elif sensor == "dvl":
            s = DvlSample(t, UTC0 + t, i, True, beam_ranges_m=(30.0,) * 4, bt_vel_earth=(0.1, 0.2, 0.0, 0.0),
                          altitude_m=30.0 - i * 0.1, water_valid=True, wt_vel_earth=(0.05, 0.1, 0.0, 0.0))
        elif sensor == "altimeter":
            s = AltimeterSample(t, 20.0 + i * 0.1)
        elif sensor == "usbl":
            s = UsblSample(t, UTC0 + t, 1, True, 300.0, 45.0, 10.0, (200.0, 200.0, 30.0), (200.0, 200.0, 30.0),
                           47.502, -52.997, 30.0, 1.0)
        else:
            s = PressureSample(t, 10.0 + i, (10.0 + i) * 0.99)
        out.append(Delivered(t, "glider", sensor, s))
    return out


def run(fault: str, sensor: str, seed: int = 1, **params: Any) -> tuple[list[Delivered | None], Any]:
    script = script_of({"at": AT, "for": FOR, "on": sensor, "fault": fault, **params})
    log = new_log(script)
    hook = SampleFaults(script, log, seed=seed)
    return [hook(d) for d in samples(sensor)], log


def changed(sensor: str, out: list[Delivered | None]) -> set[int]:
    return {i for i, (a, b) in enumerate(zip(samples(sensor), out, strict=True)) if b is None or b != a}


SENSOR_OF = {"gps_denial": "gps", "gps_clock_jump": "gps", "dvl_bottom_loss": "dvl", "dvl_false_bottom": "dvl",
             "altimeter_false_bottom": "altimeter", "altimeter_multipath": "altimeter", "usbl_outage": "usbl",
             "pressure_offset": "pressure", "dropout": "pressure", "stuck": "pressure", "bias": "pressure",
             "noise": "pressure"}
PARAMS: dict[str, dict[str, Any]] = {"bias": {"step": 0.5, "drift_per_s": 0.1}, "noise": {"sigma": 0.3}}


def test_every_sample_fault_is_tested() -> None:
    assert set(SENSOR_OF) == {n for n, k in FAULTS.items() if k.level == "sample"}


@pytest.mark.parametrize("fault", sorted(SENSOR_OF))
def test_each_fault_changes_exactly_its_window(fault: str) -> None:
    sensor = SENSOR_OF[fault]
    out, log = run(fault, sensor, **PARAMS.get(fault, {}))
    hit = changed(sensor, out)
    window = set(range(AT, AT + FOR))
    # stuck passes its first sample as it is; the others change every sample of the window
    assert hit == (window - {AT} if fault == "stuck" else window)
    assert [round(e.t_ns / NS) for e in log.events] == sorted(hit)
    # another instrument's samples pass untouched
    other = "gps" if sensor != "gps" else "pressure"
    script = script_of({"at": AT, "for": FOR, "on": sensor, "fault": fault, **PARAMS.get(fault, {})})
    hook = SampleFaults(script, new_log(script), seed=1)
    assert all(hook(d) is d for d in samples(other))


def test_what_each_fault_does() -> None:
    g, _ = run("gps_denial", "gps")
    s = g[AT].sample  # type: ignore[union-attr]
    assert s.fix_quality == 0 and math.isnan(s.lat_deg) and s.num_sats == 0
    j, _ = run("gps_clock_jump", "gps", jump_s=-7200)
    assert j[AT].sample.utc_ns == UTC0 + AT * NS - 7200 * NS  # type: ignore[union-attr]
    d, _ = run("dvl_bottom_loss", "dvl")
    s = d[AT].sample  # type: ignore[union-attr]
    assert not s.bottom_valid and math.isnan(s.bt_vel_earth[0]) and s.water_valid and s.wt_vel_earth[0] == 0.05
    fb, _ = run("dvl_false_bottom", "dvl", range_m=4.0)
    assert fb[AT].sample.altitude_m == 4.0 and fb[AT].sample.beam_ranges_m == (4.0,) * 4  # type: ignore[union-attr]
    a, _ = run("altimeter_false_bottom", "altimeter", range_m=2.5)
    assert a[AT].sample.range_m == 2.5  # type: ignore[union-attr]
    m, _ = run("altimeter_multipath", "altimeter", factor=2.0)
    assert m[AT].sample.range_m == pytest.approx(2 * (20.0 + AT * 0.1))  # type: ignore[union-attr]
    u, _ = run("usbl_outage", "usbl")
    assert not u[AT].sample.valid  # type: ignore[union-attr]
    p, _ = run("pressure_offset", "pressure", offset_dbar=2.0)
    assert p[AT].sample.pressure_dbar == 12.0 + AT  # type: ignore[union-attr]
    assert p[AT].sample.depth_m == pytest.approx((10.0 + AT) * 0.99 + 2.0 * 0.99)  # type: ignore[union-attr]
    b, _ = run("bias", "pressure", step=0.5, drift_per_s=0.1)
    assert [b[i].sample.pressure_dbar - (10.0 + i) for i in range(AT, AT + FOR)] == pytest.approx(  # type: ignore[union-attr]
        [0.5 + 0.1 * k for k in range(FOR)])
    st, _ = run("stuck", "pressure")
    assert {st[i].sample.pressure_dbar for i in range(AT, AT + FOR)} == {10.0 + AT}  # type: ignore[union-attr]
    assert [st[i].sample.t_ns for i in range(N)] == [i * NS for i in range(N)]  # type: ignore[union-attr]
    dr, _ = run("dropout", "pressure")
    assert [i for i, x in enumerate(dr) if x is None] == list(range(AT, AT + FOR))
    bf, _ = run("bias", "gps", field="lon_deg", step=0.01)
    assert bf[AT].sample.lon_deg == pytest.approx(-52.99)  # type: ignore[union-attr]


def test_one_seed_one_injection() -> None:
    a, la = run("noise", "pressure", seed=5, sigma=1.0)
    b, lb = run("noise", "pressure", seed=5, sigma=1.0)
    c, _ = run("noise", "pressure", seed=6, sigma=1.0)
    assert a == b and [e.detail for e in la.events] == [e.detail for e in lb.events]
    assert a != c
    d1, _ = run("dropout", "pressure", seed=5, prob=0.5)
    d2, _ = run("dropout", "pressure", seed=5, prob=0.5)
    assert d1 == d2


def test_a_repeating_timeline_injects_every_period() -> None:
    script = script_of({"at": 2, "for": 1, "on": "pressure", "fault": "dropout"}, repeat_s=10.0)
    log = new_log(script)
    hook = SampleFaults(script, log, seed=1)
    out = [hook(d) for d in samples("pressure")]
    assert [i for i, x in enumerate(out) if x is None] == [2, 12, 22]
    assert [e.window for e in log.events] == [0, 1, 2]
    summary = log.summary(30.0)
    assert [(w["at_s"], w["injected"]) for w in summary["windows"]] == [(2.0, 1), (12.0, 1), (22.0, 1)]


def test_samples_are_frozen_dataclasses_the_hook_copies() -> None:
    out, _ = run("pressure_offset", "pressure")
    assert dataclasses.is_dataclass(out[AT].sample)  # type: ignore[union-attr]
    assert samples("pressure")[AT].sample.pressure_dbar == 10.0 + AT
