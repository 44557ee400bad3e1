"""Layout of the flat parameter vector the compiled kernels read (one float64 array, no dicts).

One index per name in :data:`PARAM_NAMES`; :func:`sim_core.vehicles.params.pack` fills it from a profile.
Changing this layout invalidates the numba cache of :mod:`sim_core.vehicles._kernels` only if that file
changes too: bump ``LAYOUT_VERSION`` there (numba keys its cache on the kernel file, not on imports).
"""

from __future__ import annotations

__all__ = [
    "N_PARAMS",
    "PARAM_NAMES",
    "P_A",
    "P_A_P",
    "P_A_Q",
    "P_A_R",
    "P_A_U",
    "P_A_V",
    "P_A_W",
    "P_B",
    "P_BALLAST_AREA",
    "P_BALLAST_CENTROID_FACTOR",
    "P_BATTERY_ZERO",
    "P_CD0",
    "P_CD2",
    "P_CL1",
    "P_CL2",
    "P_CM1",
    "P_COMPRESSIBILITY",
    "P_DAMPING_ON",
    "P_D_P",
    "P_D_Q",
    "P_D_R",
    "P_D_U",
    "P_D_V",
    "P_D_W",
    "P_G",
    "P_HULL_AREA",
    "P_HYDRO_ON",
    "P_KIN_CD0",
    "P_KIN_CD1",
    "P_KIN_FLOAT_Z",
    "P_KIN_LIFT",
    "P_KIN_PITCH0",
    "P_KIN_PITCH_B",
    "P_KIN_PITCH_P",
    "P_KIN_PITCH_TAU",
    "P_KIN_S",
    "P_KIN_TURN",
    "P_K_IXX",
    "P_K_IYY",
    "P_L_REF",
    "P_M_H",
    "P_M_S",
    "P_M_W0",
    "P_RHO",
    "P_RUD_AREA",
    "P_RUD_CD0",
    "P_RUD_SLOPE",
    "P_RUD_X",
    "P_RUD_Z",
    "P_SURFACE_ON",
    "P_THERMAL_EXPANSION",
    "P_THR_A",
    "P_THR_B",
    "P_THR_C",
    "P_THR_DISK_AREA",
    "P_THR_ETA",
    "P_T_REF",
    "P_V_HULL",
    "P_WING_AREA",
    "P_WING_CD0",
    "P_WING_CD2",
    "P_WING_ROLL",
    "P_WING_SLOPE",
    "P_WING_X",
    "P_X_CB",
    "P_X_H",
    "P_X_S0",
    "P_X_W0",
    "P_Y_CB",
    "P_Y_CG",
    "P_Z_CB",
    "P_Z_CG",
]
PARAM_NAMES: tuple[str, ...] = (
    "g",
    "rho",
    "m_h",
    "m_s",
    "m_w0",
    "x_h",
    "x_s0",
    "x_w0",
    "ballast_area",
    "ballast_centroid_factor",
    "z_cg",
    "x_cb",
    "y_cb",
    "z_cb",
    "v_hull",
    "compressibility",
    "k_ixx",
    "k_iyy",
    "a",
    "b",
    "A_u",
    "A_v",
    "A_w",
    "A_p",
    "A_q",
    "A_r",
    "D_u",
    "D_v",
    "D_w",
    "D_p",
    "D_q",
    "D_r",
    "hull_area",
    "cd0",
    "cd2",
    "cl1",
    "cl2",
    "cm1",
    "l_ref",
    "wing_area",
    "wing_slope",
    "wing_cd0",
    "wing_cd2",
    "wing_x",
    "rud_area",
    "rud_slope",
    "rud_cd0",
    "rud_x",
    "rud_z",
    "thr_a",
    "thr_b",
    "thr_c",
    "thr_eta",
    "thr_disk_area",
    "hydro_on",
    "damping_on",
    "surface_on",
    "kin_pitch_b",
    "kin_pitch_p",
    "kin_pitch0",
    "kin_S",
    "kin_lift",
    "kin_cd0",
    "kin_cd1",
    "kin_turn",
    "kin_float_z",
    "wing_roll",
    "y_cg",
    "battery_zero",
    "thermal_expansion",
    "t_ref",
    "kin_pitch_tau",
)

P_G = 0
P_RHO = 1
P_M_H = 2
P_M_S = 3
P_M_W0 = 4
P_X_H = 5
P_X_S0 = 6
P_X_W0 = 7
P_BALLAST_AREA = 8
P_BALLAST_CENTROID_FACTOR = 9
P_Z_CG = 10
P_X_CB = 11
P_Y_CB = 12
P_Z_CB = 13
P_V_HULL = 14
P_COMPRESSIBILITY = 15
P_K_IXX = 16
P_K_IYY = 17
P_A = 18
P_B = 19
P_A_U = 20
P_A_V = 21
P_A_W = 22
P_A_P = 23
P_A_Q = 24
P_A_R = 25
P_D_U = 26
P_D_V = 27
P_D_W = 28
P_D_P = 29
P_D_Q = 30
P_D_R = 31
P_HULL_AREA = 32
P_CD0 = 33
P_CD2 = 34
P_CL1 = 35
P_CL2 = 36
P_CM1 = 37
P_L_REF = 38
P_WING_AREA = 39
P_WING_SLOPE = 40
P_WING_CD0 = 41
P_WING_CD2 = 42
P_WING_X = 43
P_RUD_AREA = 44
P_RUD_SLOPE = 45
P_RUD_CD0 = 46
P_RUD_X = 47
P_RUD_Z = 48
P_THR_A = 49
P_THR_B = 50
P_THR_C = 51
P_THR_ETA = 52
P_THR_DISK_AREA = 53
P_HYDRO_ON = 54
P_DAMPING_ON = 55
P_SURFACE_ON = 56
P_KIN_PITCH_B = 57
P_KIN_PITCH_P = 58
P_KIN_PITCH0 = 59
P_KIN_S = 60
P_KIN_LIFT = 61
P_KIN_CD0 = 62
P_KIN_CD1 = 63
P_KIN_TURN = 64
P_KIN_FLOAT_Z = 65
P_WING_ROLL = 66
P_Y_CG = 67
P_BATTERY_ZERO = 68
P_THERMAL_EXPANSION = 69
P_T_REF = 70
P_KIN_PITCH_TAU = 71
N_PARAMS = 72
