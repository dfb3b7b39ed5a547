"""Forward kinematics of a serial chain as a compiled kernel: the tip pose, its Jacobians, J̇θ̇, and the
task coordinates in the constraint frame.

The chain is described by constants read off a MultibodyPlant once (:class:`~rrc_drake.kinematics.
TaskKinematics` does it and checks the result against Drake): for joint i, X_pre[i] = X_{C_{i−1} F_i}, the
pose of the joint's parent frame F_i in the previous joint's child body C_{i−1} (the world for i = 0, welds
folded in); its axis â_i in F_i and its kind (0 revolute, 1 prismatic); X_post[i] = X_{M_i C_i}, the child
body in the joint's child frame M_i; and X_tip = X_{C_{n−1} E}. With X_{F M}(q) the joint's motion::

    X_WE = Π_i (X_pre[i] · X_{F_i M_i}(q_i) · X_post[i]) · X_tip
    revolute:  Jv_i = a_i × (p_WE − o_i),  Jw_i = a_i      (a_i, o_i: the joint's axis and origin in W)
    prismatic: Jv_i = a_i,                 Jw_i = 0

J̇θ̇ (translational, revolute joints) = Σ_k Σ_l θ̇_k θ̇_l ∂J_k/∂θ_l with ∂J_k/∂θ_l = a_min(k,l) × J_max(k,l)
(:mod:`rrc_drake.objectives.tensors`), and for the angular rows Σ_{l<k} θ̇_l θ̇_k a_l × a_k.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _mul4(A, B, out):  # pragma: no cover (compiled)
    for r in range(4):
        for c in range(4):
            acc = 0.0
            for k in range(4):
                acc += A[r, k] * B[k, c]
            out[r, c] = acc


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):  # pragma: no cover
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _joint_motion(kind, axis, q, out):  # pragma: no cover
    """X_FM(q): a rotation by q about ``axis`` (Rodrigues) or a translation q·axis."""
    for r in range(4):
        for c in range(4):
            out[r, c] = 1.0 if r == c else 0.0
    if kind == 1:
        for r in range(3):
            out[r, 3] = axis[r] * q
        return
    x, y, z = axis[0], axis[1], axis[2]
    c, s = math.cos(q), math.sin(q)
    t = 1.0 - c
    out[0, 0], out[0, 1], out[0, 2] = c + x * x * t, x * y * t - z * s, x * z * t + y * s
    out[1, 0], out[1, 1], out[1, 2] = y * x * t + z * s, c + y * y * t, y * z * t - x * s
    out[2, 0], out[2, 1], out[2, 2] = z * x * t - y * s, z * y * t + x * s, c + z * z * t


@njit(cache=True)
def chain_kinematics(q, X_pre, axes, kinds, X_post, X_tip, X_WE, Jv, Jw, a, o):  # pragma: no cover
    """X_WE (4×4), Jv, Jw (3×n) and the world joint axes a, origins o (n×3) at θ = q (module docstring)."""
    n = q.shape[0]
    T = np.eye(4)
    tmp = np.empty((4, 4))
    motion = np.empty((4, 4))
    for i in range(n):
        _mul4(T, X_pre[i], tmp)
        for r in range(3):
            o[i, r] = tmp[r, 3]
            a[i, r] = tmp[r, 0] * axes[i, 0] + tmp[r, 1] * axes[i, 1] + tmp[r, 2] * axes[i, 2]
        _joint_motion(kinds[i], axes[i], q[i], motion)
        _mul4(tmp, motion, T)
        _mul4(T, X_post[i], tmp)
        for r in range(4):  # loops, not T[:, :] = tmp: its shape check compiles numba's string formatting
            for c in range(4):
                T[r, c] = tmp[r, c]
    _mul4(T, X_tip, X_WE)
    p0, p1, p2 = X_WE[0, 3], X_WE[1, 3], X_WE[2, 3]
    for i in range(n):
        if kinds[i] == 1:
            Jv[0, i], Jv[1, i], Jv[2, i] = a[i, 0], a[i, 1], a[i, 2]
            Jw[0, i] = Jw[1, i] = Jw[2, i] = 0.0
        else:
            c0, c1, c2 = _cross(a[i, 0], a[i, 1], a[i, 2], p0 - o[i, 0], p1 - o[i, 1], p2 - o[i, 2])
            Jv[0, i], Jv[1, i], Jv[2, i] = c0, c1, c2
            Jw[0, i], Jw[1, i], Jw[2, i] = a[i, 0], a[i, 1], a[i, 2]


@njit(cache=True)
def bias_acceleration(a, Jv, v, out_v, out_w):  # pragma: no cover
    """J̇θ̇ of the tip, translational (out_v) and angular (out_w), for a chain of revolute joints."""
    n = v.shape[0]
    out_v[:] = 0.0
    out_w[:] = 0.0
    for k in range(n):
        for l in range(n):
            i, j = (k, l) if k <= l else (l, k)
            c0, c1, c2 = _cross(a[i, 0], a[i, 1], a[i, 2], Jv[0, j], Jv[1, j], Jv[2, j])
            w = v[k] * v[l]
            out_v[0] += w * c0
            out_v[1] += w * c1
            out_v[2] += w * c2
            if l < k:
                d0, d1, d2 = _cross(a[l, 0], a[l, 1], a[l, 2], a[k, 0], a[k, 1], a[k, 2])
                out_w[0] += w * d0
                out_w[1] += w * d1
                out_w[2] += w * d2


@njit(cache=True)
def rotation_vector(R, out):  # pragma: no cover
    """The rotation vector (axis·angle, angle ∈ [0, π]) of the rotation matrix R (3×3).

    angle = atan2(½‖w‖, ½(tr R − 1)) with w the axial vector of R − Rᵀ (sin angle = ½‖w‖): accurate at
    every angle, unlike acos near 0 and π; v = angle·w/‖w‖, and near π the axis from R + I = 2ûûᵀ.
    """
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    w0, w1, w2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    angle = math.atan2(0.5 * wn, c)
    if wn < 1e-300:  # the identity (or exactly π, handled below)
        if c > 0.0:
            out[0] = out[1] = out[2] = 0.0
            return
    elif angle < math.pi - 1e-4:
        f = angle / wn if angle > 1e-12 else 0.5  # angle/(2 sin angle) → ½ at 0
        out[0], out[1], out[2] = f * w0, f * w1, f * w2
        return
    # angle near π: the axis from the symmetric part, R + I = 2 ûûᵀ (up to sin terms), sign from w.
    k = 0
    if R[1, 1] > R[k, k]:
        k = 1
    if R[2, 2] > R[k, k]:
        k = 2
    u = np.empty(3)
    u[k] = math.sqrt(max(0.0, 0.5 * (R[k, k] + 1.0)))
    for j in range(3):
        if j != k:
            u[j] = 0.25 * (R[j, k] + R[k, j]) / u[k]
    norm = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    sign = 1.0 if u[0] * w0 + u[1] * w1 + u[2] * w2 >= 0.0 else -1.0
    for j in range(3):
        out[j] = sign * angle * u[j] / norm


@njit(cache=True)
def task_coordinates(X_WE, Jv, Jw, R_CW, p_WCo, R_OW, R_d, l_p, y, J):  # pragma: no cover
    """y = [R_p(p − o); R_OW·rotvec(R R_dᵀ); R_f(p − o)] and J = [R_p Jv; R_OW Jw; R_f Jv] (rows
    [x_p | x_o | z]); R_CW holds the l_p position rows then the j force rows."""
    t = R_CW.shape[0]
    l_o = R_OW.shape[0]
    n = Jv.shape[1]
    d0, d1, d2 = X_WE[0, 3] - p_WCo[0], X_WE[1, 3] - p_WCo[1], X_WE[2, 3] - p_WCo[2]
    for row in range(t):
        out = row if row < l_p else row + l_o
        y[out] = R_CW[row, 0] * d0 + R_CW[row, 1] * d1 + R_CW[row, 2] * d2
        for i in range(n):
            J[out, i] = R_CW[row, 0] * Jv[0, i] + R_CW[row, 1] * Jv[1, i] + R_CW[row, 2] * Jv[2, i]
    if l_o == 0:
        return
    Rerr = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Rerr[r, c] = X_WE[r, 0] * R_d[c, 0] + X_WE[r, 1] * R_d[c, 1] + X_WE[r, 2] * R_d[c, 2]
    v = np.empty(3)
    rotation_vector(Rerr, v)
    for row in range(l_o):
        y[l_p + row] = R_OW[row, 0] * v[0] + R_OW[row, 1] * v[1] + R_OW[row, 2] * v[2]
        for i in range(n):
            J[l_p + row, i] = R_OW[row, 0] * Jw[0, i] + R_OW[row, 1] * Jw[1, i] + R_OW[row, 2] * Jw[2, i]
