"""The default rigs fly a glider that pitches and glides like a real Slocum (issue 12).

A Slocum G2 flies at about 20-26 deg of pitch and 0.2-0.3 m/s through the water (the record
slocum-g2 was calibrated on flew c_pitch +-0.43 rad = 24.6 deg). The loopback rigs' glider is
slocum-g2 and their loopback flight computer flies it with the [mission] pump and battery setpoints;
here the 6-DOF model flies those setpoints, imposed, from rest in still water at the middle of the
mission's yo until it settles (sim_core.vehicles.steady.steady_6dof), and the settled glide must be a
Slocum's.

"Full battery travel": the climb uses the battery at the end of its aft travel. The dive cannot: this
glider's battery zero sits 13.7 mm forward of its trim point (fitted), so full forward travel pitches
it to -59 deg; the dive uses the battery 12 mm aft of zero with the pump full heavy, which is the
Slocum's own way (the record's battery sat at -0.45 to -0.76 in on both dive and climb).
"""

from __future__ import annotations

import math

import pytest

from hil_bridge.rig import load_rig
from sim_core.vehicles.profile import load_vehicle_profile
from sim_core.vehicles.steady import steady_6dof


@pytest.mark.parametrize("rig_name", ["loopback", "norkyst"])
def test_the_loopback_glider_glides_like_a_slocum(rig_name: str) -> None:
    rig = load_rig(rig_name)
    assert rig.vehicle_profile == "slocum-g2"
    m = rig.mission
    assert m is not None
    prof = load_vehicle_profile(rig.vehicle_profile)
    mid = 0.5 * (m.dive_depth_m + m.climb_depth_m)
    assert m.climb_battery_m == pytest.approx(prof.actuators.battery_min_m)  # full aft travel
    dive = steady_6dof(prof, m.dive_battery_m, m.dive_pump_cc, depth_m=mid, settle_s=120.0)
    climb = steady_6dof(prof, m.climb_battery_m, m.climb_pump_cc, depth_m=mid, settle_s=120.0)
    for g, sign in ((dive, -1.0), (climb, 1.0)):
        pitch = math.degrees(g.pitch_rad)
        assert 20.0 <= sign * pitch <= 26.0, (g, pitch)
        assert 0.2 <= g.speed_m_s <= 0.3, g
        # flying forward along its nose: the path angle within a few degrees of the pitch
        assert abs(math.degrees(g.alpha_rad)) < 3.0, g
    # the dead reckoning's assumed attack angle is the one these glides fly at
    assert m.assumed_attack_deg == pytest.approx(abs(math.degrees(dive.alpha_rad)), abs=0.5)
    assert m.assumed_attack_deg == pytest.approx(abs(math.degrees(climb.alpha_rad)), abs=0.5)


def test_full_forward_battery_is_not_a_slocum_dive_for_this_glider() -> None:
    """Why the dive does not use full forward travel: slocum-g2's battery zero is forward of trim."""
    prof = load_vehicle_profile("slocum-g2")
    g = steady_6dof(prof, prof.actuators.battery_max_m, prof.actuators.pump_min_cc, depth_m=22.0, settle_s=120.0)
    assert math.degrees(g.pitch_rad) < -45.0
