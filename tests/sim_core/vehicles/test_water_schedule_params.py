"""The calibration API of sim_core.vehicles: water table, per-step schedule, imposed kinematic pitch,
battery zero, lateral CG, validated parameter changes, Trajectory vertical speed."""

from __future__ import annotations

import numpy as np
import pytest

from sim_core.errors import ProfileError, SimCoreError
from sim_core.vehicles import (
    ActuatorSetpoints,
    InitialState,
    Trajectory,
    WaterTable,
    build_vehicle,
    load_vehicle_profile,
)
from sim_core.vehicles.steady import with_params


def _fly(mode: str, water: WaterTable | None = None, profile: object = "slocum-hybrid", n: int = 1500) -> Trajectory:
    v = build_vehicle(profile, mode=mode, initial=InitialState(depth_m=20.0))  # type: ignore[arg-type]
    v.set_water(water)
    v.set_setpoints(ActuatorSetpoints(pump_cc=-150.0, battery_m=0.01))
    out = Trajectory(n)
    v.advance(n, out)
    return out


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_a_constant_water_table_at_the_profiles_density_is_bit_for_bit_the_default(mode: str) -> None:
    p = load_vehicle_profile("slocum-hybrid")
    rho, t_ref = p.environment.rho_kg_m3, p.geometry.reference_temperature_c
    table = WaterTable(np.array([0.0]), np.array([rho]), np.array([t_ref]))
    a, b = _fly(mode), _fly(mode, table)
    assert np.array_equal(a.eta, b.eta) and np.array_equal(a.nu, b.nu)


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_denser_water_at_depth_makes_a_neutral_glider_rise_there(mode: str) -> None:
    # neutral at 1025 kg/m^3; the table is 1025 at the surface and 1027 from 10 m down
    table = WaterTable(np.array([0.0, 10.0, 100.0]), np.array([1025.0, 1027.0, 1027.0]), np.array([10.0, 10.0, 10.0]))
    v = build_vehicle("slocum-hybrid", mode=mode, initial=InitialState(depth_m=50.0, pitch_rad=0.4))  # type: ignore[arg-type]
    v.set_water(table)
    v.set_setpoints(ActuatorSetpoints(pump_cc=0.0, battery_m=-0.01))
    out = Trajectory(1500)
    v.advance(1500, out)
    assert out.vertical_speed_m_s[-1] > 0.02  # 2 kg/m^3 over 63 L: 1.2 N of lift, climbing
    assert out.eta[-1, 2] < 50.0


def test_compressibility_acts_against_the_water_table_density() -> None:
    p = load_vehicle_profile("slocum-hybrid").with_params({"geometry.compressibility_per_pa": 1e-9})
    table = WaterTable(np.array([0.0]), np.array([1025.0]), np.array([10.0]))
    w_comp = _fly("kinematic", table, p).vertical_speed_m_s[-1]
    w_rigid = _fly("kinematic", table).vertical_speed_m_s[-1]
    assert w_comp < w_rigid < 0.0  # the squeezed hull is heavier: it dives faster


def test_thermal_expansion_makes_the_hull_lighter_in_warmer_water() -> None:
    p = load_vehicle_profile("slocum-hybrid").with_params(
        {"geometry.thermal_expansion_per_k": 7e-5, "geometry.reference_temperature_c": 10.0}
    )
    warm = WaterTable(np.array([0.0]), np.array([1025.0]), np.array([15.0]))
    cold = WaterTable(np.array([0.0]), np.array([1025.0]), np.array([10.0]))
    assert _fly("kinematic", warm, p).vertical_speed_m_s[-1] > _fly("kinematic", cold, p).vertical_speed_m_s[-1]


def test_water_table_from_the_teos10_water_column() -> None:
    from sim_core.environment.seawater import WaterColumn

    col = WaterColumn(np.array([0.0, 50.0]), np.array([15.0, 5.0]), np.array([32.0, 34.0]))
    t = WaterTable.from_water_column(col)
    assert t.depth_m[0] == 0.0 and t.depth_m[-1] == 50.0
    assert np.all(np.diff(t.rho_kg_m3) > 0.0)  # colder, saltier, deeper: denser
    assert t.temperature_c[-1] == pytest.approx(5.0)
    v = build_vehicle("slocum-hybrid", mode="6dof")
    v.set_water(col)  # a WaterColumn is accepted as such


def test_water_table_rejects_bad_rows() -> None:
    with pytest.raises(SimCoreError, match="ascending"):
        WaterTable(np.array([0.0, 0.0]), np.array([1025.0, 1025.0]), np.array([5.0, 5.0]))
    with pytest.raises(SimCoreError, match=r"900\.\.1100"):
        WaterTable(np.array([0.0]), np.array([np.nan]), np.array([5.0]))


@pytest.mark.parametrize("mode", ["6dof", "kinematic"])
def test_a_direct_schedule_equals_imposing_each_step_by_hand(mode: str) -> None:
    n = 300
    k = np.arange(n)
    sched = np.column_stack([-100.0 - 0.3 * k, 0.01 * np.sin(k / 40.0), 0.05 * np.cos(k / 30.0)])
    a = build_vehicle("slocum-hybrid", mode=mode, initial=InitialState(depth_m=10.0))  # type: ignore[arg-type]
    a.impose(pump_cc=sched[0, 0], battery_m=sched[0, 1], rudder_rad=sched[0, 2])
    ta = Trajectory(n)
    a.advance(n, ta, schedule=sched)
    b = build_vehicle("slocum-hybrid", mode=mode, initial=InitialState(depth_m=10.0))  # type: ignore[arg-type]
    tb = Trajectory(n)
    for i in range(n):
        b.impose(pump_cc=sched[i, 0], battery_m=sched[i, 1], rudder_rad=sched[i, 2])
        b.advance(1, tb)
    assert np.array_equal(ta.eta, tb.eta) and np.array_equal(ta.actuators, tb.actuators)


def test_a_schedule_through_the_rate_limits_is_rate_limited() -> None:
    v = build_vehicle("slocum-hybrid", mode="6dof")
    sched = np.tile([-233.0, 0.0, 0.0], (20, 1))
    out = Trajectory(20)
    v.advance(20, out, schedule=sched)
    rate = load_vehicle_profile("slocum-hybrid").actuators.pump_rate_cc_s
    assert out.actuators[-1, 0] == pytest.approx(-rate * 20 * 0.2)  # 128 cc of the 233 asked for


def test_schedule_shape_is_checked() -> None:
    v = build_vehicle("slocum-hybrid", mode="kinematic")
    with pytest.raises(SimCoreError, match="schedule"):
        v.advance(10, None, schedule=np.zeros((9, 3)))


def test_kinematic_pitch_can_be_imposed_and_nan_means_the_battery_map() -> None:
    n = 200
    sched = np.column_stack([np.full(n, -150.0), np.zeros(n), np.zeros(n), np.full(n, -0.4)])
    sched[100:, 3] = np.nan
    v = build_vehicle("slocum-hybrid", mode="kinematic", initial=InitialState(depth_m=10.0))
    v.impose(pump_cc=-150.0)
    out = Trajectory(n)
    v.advance(n, out, schedule=sched)
    assert np.all(out.eta[:100, 4] == -0.4)
    k = load_vehicle_profile("slocum-hybrid").kinematic
    assert out.eta[150, 4] == pytest.approx(k.pitch_per_pump_rad_cc * -150.0 + k.pitch_offset_rad)


def test_battery_zero_is_a_battery_offset_in_6dof() -> None:
    p = load_vehicle_profile("slocum-hybrid")
    shifted = p.with_params({"geometry.battery_zero_m": 0.01})
    a = build_vehicle(shifted, initial=InitialState(depth_m=30.0))
    a.impose(pump_cc=-150.0, battery_m=0.0)
    b = build_vehicle(p, initial=InitialState(depth_m=30.0))
    b.impose(pump_cc=-150.0, battery_m=0.01)
    a.advance(1000)
    b.advance(1000)
    assert np.array_equal(a.eta, b.eta)


def test_a_lateral_cg_gives_a_list_to_that_side() -> None:
    p = load_vehicle_profile("slocum-hybrid").with_params({"geometry.y_cg_m": 0.002})
    v = build_vehicle(p, initial=InitialState(depth_m=30.0))
    v.impose(pump_cc=-150.0, battery_m=0.01)
    v.advance(2000)
    assert v.eta[3] > 0.05  # starboard-heavy rolls starboard down (phi > 0)


def test_vertical_speed_is_the_depth_rate() -> None:
    out = _fly("kinematic")
    dz = np.diff(out.eta[:, 2]) / 0.2
    assert np.allclose(out.vertical_speed_m_s[1:], -dz, atol=1e-9)


def test_with_params_validates_and_names_the_field() -> None:
    p = load_vehicle_profile("slocum-hybrid")
    assert p.with_params({"hull.cd0": 0.3}).hull.cd0 == 0.3
    with pytest.raises(ProfileError, match=r"hull\.cd0"):
        p.with_params({"hull.cd0": -0.1})
    with pytest.raises(ProfileError, match=r"hull\.nope"):
        p.with_params({"hull.nope": 1.0})
    with pytest.raises(ProfileError, match=r"section\.key"):
        p.with_params({"cd0": 1.0})


def test_the_kinematic_section_follows_a_6dof_change() -> None:
    p = load_vehicle_profile("slocum-hybrid")
    stiffer = with_params(p, {"geometry.z_cg_m": 2 * p.geometry.z_cg_m})
    # twice the pitch stiffness: about half the pitch per battery travel
    ratio = stiffer.kinematic.pitch_per_battery_rad_m / p.kinematic.pitch_per_battery_rad_m
    assert 0.4 < ratio < 0.65
    kept = with_params(p, {"geometry.z_cg_m": 0.01}, refit_kinematic=False)
    assert kept.kinematic == p.kinematic
