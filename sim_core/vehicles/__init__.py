"""Vehicle models behind one interface (:class:`sim_core.vehicles.base.Vehicle`).

The hybrid glider in two modes from one profile: :func:`build_vehicle` (see
:mod:`sim_core.vehicles.glider` for the API), profiles from :func:`load_vehicle_profile`. Importing
this package does not import numba; the compiled kernels load when the first vehicle is built.
"""

from sim_core.errors import ProfileError
from sim_core.vehicles.base import ACTUATOR_FIELDS, ActuatorSetpoints, Trajectory, Vehicle
from sim_core.vehicles.glider import (
    DEFAULT_DT_S,
    Glider6DOF,
    GliderBase,
    InitialState,
    KinematicGlider,
    build_vehicle,
)
from sim_core.vehicles.params import ModelOptions
from sim_core.vehicles.profile import (
    VehicleProfile,
    load_vehicle_profile,
    profile_from_dict,
    profile_to_dict,
    vehicle_profile_names,
)
from sim_core.vehicles.water import WaterTable

__all__ = [
    "ACTUATOR_FIELDS",
    "DEFAULT_DT_S",
    "ActuatorSetpoints",
    "Glider6DOF",
    "GliderBase",
    "InitialState",
    "KinematicGlider",
    "ModelOptions",
    "ProfileError",
    "Trajectory",
    "Vehicle",
    "VehicleProfile",
    "WaterTable",
    "build_vehicle",
    "load_vehicle_profile",
    "profile_from_dict",
    "profile_to_dict",
    "vehicle_profile_names",
]
