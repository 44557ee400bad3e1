"""The body-to-NED rotation (zyx Euler angles, Fossen 2011 eq. 2.18), once for the whole package.

``R_nb(phi, theta, psi)`` takes a vector from body axes (x forward, y starboard, z down) to NED.
The numba kernels (:mod:`sim_core.vehicles._kernels`, :mod:`sim_core.sensors._kernels`) inline the
same matrix in compiled code, where a Python call cannot go; tests check them against this one.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = ["body_to_ned", "rotation_body_to_ned", "rotation_matrix"]

FloatArray = npt.NDArray[np.float64]


def rotation_matrix(phi: float, theta: float, psi: float) -> FloatArray:
    """R_nb for one attitude (roll, pitch, yaw rad): a 3x3 array."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ])


def rotation_body_to_ned(att: FloatArray) -> FloatArray:
    """R_nb for each row of ``att`` [m, 3] (roll, pitch, yaw rad): [m, 3, 3]."""
    phi, th, psi = att[:, 0], att[:, 1], att[:, 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(th), np.sin(th)
    cp, sp = np.cos(psi), np.sin(psi)
    r = np.empty((att.shape[0], 3, 3))
    r[:, 0, 0] = cp * ct
    r[:, 0, 1] = -sp * cf + cp * st * sf
    r[:, 0, 2] = sp * sf + cp * cf * st
    r[:, 1, 0] = sp * ct
    r[:, 1, 1] = cp * cf + sf * st * sp
    r[:, 1, 2] = -cp * sf + st * sp * cf
    r[:, 2, 0] = -st
    r[:, 2, 1] = ct * sf
    r[:, 2, 2] = ct * cf
    return r


def body_to_ned(att: FloatArray, vec: FloatArray) -> FloatArray:
    """Body-axis vectors ``vec`` [m, 3] rotated to NED, row by row, for attitudes ``att`` [m, 3] (rad)."""
    phi, th, psi = att[:, 0], att[:, 1], att[:, 2]
    u, v, w = vec[:, 0], vec[:, 1], vec[:, 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(th), np.sin(th)
    cp, sp = np.cos(psi), np.sin(psi)
    n = cp * ct * u + (cp * st * sf - sp * cf) * v + (cp * st * cf + sp * sf) * w
    e = sp * ct * u + (sp * st * sf + cp * cf) * v + (sp * st * cf - cp * sf) * w
    d = -st * u + ct * sf * v + ct * cf * w
    return np.column_stack([n, e, d])
