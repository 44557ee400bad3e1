"""build_world: an environment with an ocean model gives every vehicle the model's current at its position.

In process (no ports, no flight computer): the norkyst rig's world is built and flown for ten
minutes with the glider afloat; the current each vehicle feels (its truth's ``current_ned_m_s``) is
the NorKyst-800m field at its own position, depth and time, as a second :class:`OceanField` opened
on the same file gives it (within 2 mm/s: the world takes each block's profile at the block's start,
4 s and a few decimetres of drift earlier). A rig without an ocean model keeps its CurrentModel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_bridge.environment.ocean_model import profile_ocean_field
from hil_bridge.paths import PROFILES_DIR
from hil_bridge.rig import load_rig
from hil_bridge.run.build import GLIDER, VESSEL, build_world
from hil_bridge.run.options import RunOptions
from hil_bridge.timing import Mode
from sim_core.environment.currents import CurrentModel
from sim_core.environment.ocean_field import OceanCurrentSource
from sim_core.environment.profile import load_environment


def test_every_vehicle_flies_in_the_ocean_model_at_its_own_position(monkeypatch: pytest.MonkeyPatch,
                                                                   real_data: Path) -> None:
    monkeypatch.setenv("HIL_BRIDGE_SHARED", str(real_data.parent.parent))
    rig = load_rig("norkyst")
    source, start = build_world(rig, RunOptions(Mode.MAX), seed=1, period_s=4.0)
    world = source.world
    assert {s.current.__class__ for s in world._slots.values()} == {OceanCurrentSource}
    assert world._slots[GLIDER].current.field is world._slots[VESSEL].current.field  # the file opened once
    source.advance(600 * 10**9)
    field = profile_ocean_field(load_environment(PROFILES_DIR / "environments" / "norkyst_western_norway.toml"))
    assert field is not None
    t_utc = int(start.timestamp()) * 10**9 + world.t_ns
    felt = {}
    for name in (GLIDER, VESSEL):
        tr = world.truth(name)
        want = field.sample(t_utc, tr.lat_deg, tr.lon_deg, max(tr.position_ned_m[2], 0.0))
        felt[name] = np.array(tr.current_ned_m_s[:2])
        assert felt[name] == pytest.approx([want.north_m_s[0], want.east_m_s[0]], abs=2e-3)
        assert np.hypot(*felt[name]) > 0.05
    # 300 m apart, the two vehicles feel different water (the field varies in space)
    assert not np.allclose(felt[GLIDER], felt[VESSEL], atol=1e-3)


def test_a_rig_without_an_ocean_model_keeps_its_current_model() -> None:
    source, _ = build_world(load_rig("loopback"), RunOptions(Mode.MAX), seed=1, period_s=4.0)
    assert all(isinstance(s.current, CurrentModel) for s in source.world._slots.values())
