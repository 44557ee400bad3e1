"""Batches: runs whose gliders step together through the fleet kernel have the rows they have alone.

Every numeric field of every row (and the track) of a batched run equals the unbatched run's exactly,
in 6-DOF and kinematic, for batches of 3 and of 1, with runs of one batch ending at different times
(a waypoint radius that ends the mission at once for some draws, the duration for the others).
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Callable
from functools import partial

import numpy as np
import pytest

from hil_bridge.campaign.batch import FleetStepper
from hil_bridge.campaign.execute import batches, run_serial
from hil_bridge.campaign.spec import spec_from_dict
from hil_bridge.errors import ConfigError
from sim_core.fields import CurrentProfile
from sim_core.vehicles import build_vehicle
from sim_core.vehicles.base import ActuatorSetpoints, Trajectory
from sim_core.vehicles.glider import GliderBase, InitialState
from tests.hil_bridge.campaign.test_campaign import _same

SPEC = """
name = "b"
rig = "loopback"
runs = 4
seed = 11
duration = "6m"
[vary]
tide_phase_deg = [0, 360]
start_sigma_m = 20
[vary.vehicle]
"hull.cd0" = 0.02
[vary.mission]
waypoint_radius_m = {choices = [60, 3000]}
dive_depth_m = [20, 30]
"""


@pytest.mark.parametrize("model", ["6dof", "kinematic"])
def test_batched_rows_equal_unbatched_rows(model: str) -> None:
    spec = dataclasses.replace(spec_from_dict(tomllib.loads(SPEC), "b.toml"), model=model)
    alone = run_serial(spec)
    together = run_serial(dataclasses.replace(spec, batch=3))  # batches [0, 1, 2] and [3]
    assert all(r["row"]["error"] is None for r in alone.values()), [r["row"]["error"] for r in alone.values()]
    _same(alone, together)
    times = {i: r["row"]["mission_time_s"] for i, r in together.items()}
    first = [times[i] for i in (0, 1, 2)]
    assert len(set(first)) > 1, times  # the batch's runs ended at different times
    assert min(first) < 360.0 <= max(first)
    b = together[0]["batch"]
    # the batch's gliders went through the fleet together: fewer calls than glider blocks
    assert b["runs"] == 3 and 0 < b["fleet_calls"] < b["glider_blocks"]
    assert b["glider_blocks"] == sum(round(t / 4.0) for t in first)  # one block per 4 s control cycle
    assert "batch" not in alone[0] and "batch" not in together[3]  # a batch of one is the run alone


def test_fleet_stepper_steps_the_group_together_and_lets_ended_ones_go() -> None:
    """Four tasks stepping their own glider different numbers of blocks and steps; one never submits."""
    plans = {0: [20] * 5, 1: [20, 20, 7], 2: [20] * 8, 3: []}
    stepper = FleetStepper()

    def glider(i: int) -> GliderBase:
        v = build_vehicle("slocum-g2", "6dof" if i % 2 == 0 else "kinematic", initial=InitialState(depth_m=5.0 + i))
        v.set_setpoints(ActuatorSetpoints(pump_cc=-200.0, battery_m=0.01, rudder_rad=0.05 * i))
        return v

    def fly(i: int, step: Callable[[GliderBase, int, Trajectory], None]) -> list[np.ndarray]:
        v = glider(i)
        rows = []
        for b, n in enumerate(plans[i]):
            v.set_environment(CurrentProfile.uniform(0.05 * b, -0.02 * i))
            tr = Trajectory(n + 1)
            tr.length = 1
            step(v, n, tr)
            rows.append(tr.eta[1 : tr.length].copy())
        return rows

    got = stepper.run([partial(fly, i, stepper) for i in plans])
    for i in plans:
        ref = fly(i, lambda v, n, tr: v.advance(n, tr))
        assert len(got[i][0]) == len(ref)
        for a, b in zip(got[i][0], ref, strict=True):
            assert np.array_equal(a, b), i
    # one call per block of the longest run, each with every glider still flying
    assert stepper.calls == 8 and stepper.glider_blocks == 5 + 3 + 8
    # outside a batch the stepper is the glider's own advance
    v = glider(0)
    tr = Trajectory(3)
    stepper(v, 2, tr)
    assert tr.length == 2 and stepper.calls == 8


def test_batch_option() -> None:
    assert batches(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    with pytest.raises(ConfigError, match="batch: expected an integer"):
        spec_from_dict({"rig": "loopback", "runs": 2, "batch": 0})
