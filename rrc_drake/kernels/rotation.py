"""Quaternions and the two orientation errors of the baseline controllers (compiled).

Quaternions are [w, x, y, z] (Hamilton, Eigen's and Drake's convention). The rotation matrix of a frame
F in world, R_WF, has the quaternion q_WF.

- Isaac Lab (``isaaclab/utils/math.py``: ``compute_pose_error(..., rot_error_type="axis_angle")`` and
  ``axis_angle_from_quat``): e_o = axis-angle of q_d ⊗ q⁻¹ (world frame), the quaternion taken in the
  hemisphere w ≥ 0, its size the angle θ ∈ [0, π]: the rotation vector of R_d Rᵀ.
- franka_ros (``cartesian_impedance_example_controller.cpp``): q flipped to the hemisphere of q_d, then
  e_o = −R · vec(q⁻¹ ⊗ q_d), vec the quaternion's vector part: size sin(θ/2), sign "current minus desired".
"""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def quaternion_from_matrix(R, q):  # pragma: no cover (compiled)
    """q (4, [w, x, y, z]) of the rotation matrix R (Shepperd's method: the largest of the four squares)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s


@njit(cache=True)
def quaternion_product(a, b, out):  # pragma: no cover
    """out = a ⊗ b (Hamilton product, [w, x, y, z])."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@njit(cache=True)
def isaac_orientation_error(R_d, R, e):  # pragma: no cover
    """Isaac Lab's axis-angle error e (3) of q_d ⊗ q⁻¹ (module docstring), with its small-angle series."""
    qd, qc, qe = np.empty(4), np.empty(4), np.empty(4)
    quaternion_from_matrix(R_d, qd)
    quaternion_from_matrix(R, qc)
    qc[1], qc[2], qc[3] = -qc[1], -qc[2], -qc[3]  # the inverse of a unit quaternion
    quaternion_product(qd, qc, qe)
    if qe[0] < 0.0:
        for i in range(4):
            qe[i] = -qe[i]
    mag = math.sqrt(qe[1] * qe[1] + qe[2] * qe[2] + qe[3] * qe[3])
    half = math.atan2(mag, qe[0])
    angle = 2.0 * half
    ratio = math.sin(half) / angle if abs(angle) > 1e-6 else 0.5 - angle * angle / 48.0
    for i in range(3):
        e[i] = qe[1 + i] / ratio


@njit(cache=True)
def franka_orientation_error(R_d, R, e):  # pragma: no cover
    """franka_ros's e (3) = −R · vec(q⁻¹ ⊗ q_d), q in q_d's hemisphere (module docstring)."""
    qd, qc, qe = np.empty(4), np.empty(4), np.empty(4)
    quaternion_from_matrix(R_d, qd)
    quaternion_from_matrix(R, qc)
    if qd[0] * qc[0] + qd[1] * qc[1] + qd[2] * qc[2] + qd[3] * qc[3] < 0.0:
        for i in range(4):
            qc[i] = -qc[i]
    qc[1], qc[2], qc[3] = -qc[1], -qc[2], -qc[3]
    quaternion_product(qc, qd, qe)
    for r in range(3):
        e[r] = -(R[r, 0] * qe[1] + R[r, 1] * qe[2] + R[r, 2] * qe[3])
