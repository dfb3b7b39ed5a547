"""The controller model's H(θ), V_cc(θ, θ̇) and G(θ) of a serial chain as one compiled kernel.

The chain is the serial-chain kernel's (:mod:`rrc_drake.kernels.chain`): body i is the frame C_i reached
after joint i, X_{C_{i−1} C_i}(q_i) = X_pre[i] · X_{F_i M_i}(q_i) · X_post[i] (C_{−1} = W). Each C_i carries
one rigid body, the joint's child body with every body welded to it, given by its spatial inertia about
C_i's origin, expressed in C_i: ``inertia[i]`` = [m, m c (3), I_xx, I_yy, I_zz, I_xy, I_xz, I_yz] (c the
centre of mass, I the rotational inertia about C_i's origin; built by
:func:`rrc_drake.systems.dynamics_model.read_dynamics_constants`).

Spatial vectors are [angular; linear] in C_i about its origin (Featherstone's). With E = R_{C_{i−1}C_i}ᵀ and
r = p_{C_{i−1}C_i}, a motion vector is carried from C_{i−1} to C_i as [E ω; E(u − r × ω)] and a force back as
[Eᵀn + r × Eᵀf; Eᵀf]. Joint i's motion subspace in C_i is s_i = [â; o × â] (revolute, o the joint's origin
in C_i) or [0; â] (prismatic), with â the axis in C_i.

- H: the composite-rigid-body algorithm, plus the rotors' reflected inertia on the diagonal;
- V_cc = C(θ, θ̇)θ̇: recursive Newton–Euler with θ̈ = 0 and no gravity (Drake's CalcBiasTerm);
- G: recursive Newton–Euler with θ̇ = θ̈ = 0 and the base accelerating at −g, the torque that holds the arm
  still (−CalcGravityGeneralizedForces).
"""

import numpy as np
from numba import njit

from rrc_drake.kernels.chain import _joint_motion, _mul4


@njit(cache=True, inline="always")
def _motion_in(E, r, w0, w1, w2, u0, u1, u2):  # pragma: no cover (compiled)
    """[E ω; E(u − r × ω)]: a spatial motion of the parent, in the child's coordinates."""
    d0 = u0 - (r[1] * w2 - r[2] * w1)
    d1 = u1 - (r[2] * w0 - r[0] * w2)
    d2 = u2 - (r[0] * w1 - r[1] * w0)
    return (
        E[0, 0] * w0 + E[0, 1] * w1 + E[0, 2] * w2,
        E[1, 0] * w0 + E[1, 1] * w1 + E[1, 2] * w2,
        E[2, 0] * w0 + E[2, 1] * w1 + E[2, 2] * w2,
        E[0, 0] * d0 + E[0, 1] * d1 + E[0, 2] * d2,
        E[1, 0] * d0 + E[1, 1] * d1 + E[1, 2] * d2,
        E[2, 0] * d0 + E[2, 1] * d1 + E[2, 2] * d2,
    )


@njit(cache=True)
def _force_to_parent(E, r, f, i, out, k):  # pragma: no cover
    """out[k] += [Eᵀn + r × Eᵀf; Eᵀf] of the child's force f[i] = [n; f]."""
    n0 = E[0, 0] * f[i, 0] + E[1, 0] * f[i, 1] + E[2, 0] * f[i, 2]
    n1 = E[0, 1] * f[i, 0] + E[1, 1] * f[i, 1] + E[2, 1] * f[i, 2]
    n2 = E[0, 2] * f[i, 0] + E[1, 2] * f[i, 1] + E[2, 2] * f[i, 2]
    g0 = E[0, 0] * f[i, 3] + E[1, 0] * f[i, 4] + E[2, 0] * f[i, 5]
    g1 = E[0, 1] * f[i, 3] + E[1, 1] * f[i, 4] + E[2, 1] * f[i, 5]
    g2 = E[0, 2] * f[i, 3] + E[1, 2] * f[i, 4] + E[2, 2] * f[i, 5]
    out[k, 0] += n0 + r[1] * g2 - r[2] * g1
    out[k, 1] += n1 + r[2] * g0 - r[0] * g2
    out[k, 2] += n2 + r[0] * g1 - r[1] * g0
    out[k, 3] += g0
    out[k, 4] += g1
    out[k, 5] += g2


@njit(cache=True, inline="always")
def _inertia_times(P, w0, w1, w2, u0, u1, u2):  # pragma: no cover
    """I·[ω; u] = [I_o ω + h × u; m u − h × ω] of the spatial inertia P = [m, h (3), I_o (6)]."""
    m, h0, h1, h2 = P[0], P[1], P[2], P[3]
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = P[4], P[5], P[6], P[7], P[8], P[9]
    return (
        Ixx * w0 + Ixy * w1 + Ixz * w2 + h1 * u2 - h2 * u1,
        Ixy * w0 + Iyy * w1 + Iyz * w2 + h2 * u0 - h0 * u2,
        Ixz * w0 + Iyz * w1 + Izz * w2 + h0 * u1 - h1 * u0,
        m * u0 - (h1 * w2 - h2 * w1),
        m * u1 - (h2 * w0 - h0 * w2),
        m * u2 - (h0 * w1 - h1 * w0),
    )


@njit(cache=True)
def _inertia_to_parent(E, r, P, i, out, k):  # pragma: no cover
    """out[k] += P[i] (about C_i's origin, in C_i) re-expressed in the parent and shifted to its origin:
    m' = m, h' = R h + m r, I' = R I Rᵀ − m [r]×² − [r]×[Rh]× − [Rh]×[r]× (R = Eᵀ)."""
    m = P[i, 0]
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = P[i, 4], P[i, 5], P[i, 6], P[i, 7], P[i, 8], P[i, 9]
    # J = R I Rᵀ (R = Eᵀ): J_ab = Σ_c E[c, a] (I E)_cb, with x, y, z the columns of I E
    x0 = Ixx * E[0, 0] + Ixy * E[1, 0] + Ixz * E[2, 0]
    x1 = Ixy * E[0, 0] + Iyy * E[1, 0] + Iyz * E[2, 0]
    x2 = Ixz * E[0, 0] + Iyz * E[1, 0] + Izz * E[2, 0]
    y0 = Ixx * E[0, 1] + Ixy * E[1, 1] + Ixz * E[2, 1]
    y1 = Ixy * E[0, 1] + Iyy * E[1, 1] + Iyz * E[2, 1]
    y2 = Ixz * E[0, 1] + Iyz * E[1, 1] + Izz * E[2, 1]
    z0 = Ixx * E[0, 2] + Ixy * E[1, 2] + Ixz * E[2, 2]
    z1 = Ixy * E[0, 2] + Iyy * E[1, 2] + Iyz * E[2, 2]
    z2 = Ixz * E[0, 2] + Iyz * E[1, 2] + Izz * E[2, 2]
    J00 = E[0, 0] * x0 + E[1, 0] * x1 + E[2, 0] * x2
    J11 = E[0, 1] * y0 + E[1, 1] * y1 + E[2, 1] * y2
    J22 = E[0, 2] * z0 + E[1, 2] * z1 + E[2, 2] * z2
    J01 = E[0, 0] * y0 + E[1, 0] * y1 + E[2, 0] * y2
    J02 = E[0, 0] * z0 + E[1, 0] * z1 + E[2, 0] * z2
    J12 = E[0, 1] * z0 + E[1, 1] * z1 + E[2, 1] * z2
    g0 = E[0, 0] * P[i, 1] + E[1, 0] * P[i, 2] + E[2, 0] * P[i, 3]  # R h
    g1 = E[0, 1] * P[i, 1] + E[1, 1] * P[i, 2] + E[2, 1] * P[i, 3]
    g2 = E[0, 2] * P[i, 1] + E[1, 2] * P[i, 2] + E[2, 2] * P[i, 3]
    r0, r1, r2 = r[0], r[1], r[2]
    rr = r0 * r0 + r1 * r1 + r2 * r2
    rg = r0 * g0 + r1 * g1 + r2 * g2
    # −m[r]×² = m(|r|² 1 − r rᵀ); −[r]×[g]× − [g]×[r]× = 2(r·g) 1 − r gᵀ − g rᵀ
    out[k, 0] += m
    out[k, 1] += g0 + m * r0
    out[k, 2] += g1 + m * r1
    out[k, 3] += g2 + m * r2
    out[k, 4] += J00 + m * (rr - r0 * r0) + 2.0 * (rg - r0 * g0)
    out[k, 5] += J11 + m * (rr - r1 * r1) + 2.0 * (rg - r1 * g1)
    out[k, 6] += J22 + m * (rr - r2 * r2) + 2.0 * (rg - r2 * g2)
    out[k, 7] += J01 - m * r0 * r1 - (r0 * g1 + g0 * r1)
    out[k, 8] += J02 - m * r0 * r2 - (r0 * g2 + g0 * r2)
    out[k, 9] += J12 - m * r1 * r2 - (r1 * g2 + g1 * r2)


@njit(cache=True)
def dynamics_terms(q, v, X_pre, axes, kinds, X_post, inertia, rotor, gravity, H, V_cc, G):  # pragma: no cover
    """H (n×n), V_cc (n,) and G (n,) at θ = q, θ̇ = v (module docstring); ``rotor`` (n,) the reflected
    inertias [kg·m²], ``gravity`` (3,) the gravity vector in W [m/s²]."""
    n = q.shape[0]
    work = np.empty(n * 46 + 48)  # one allocation, viewed as the arrays below
    E = work[: 9 * n].reshape((n, 3, 3))  # R_{C_{i−1}C_i}ᵀ
    r = work[9 * n : 12 * n].reshape((n, 3))  # p_{C_{i−1}C_i}
    S = work[12 * n : 18 * n].reshape((n, 6))  # motion subspaces, in C_i
    f = work[18 * n : 24 * n].reshape((n, 6))  # the bodies' forces (bias, gravity)
    fg = work[24 * n : 30 * n].reshape((n, 6))
    Ic = work[30 * n : 40 * n].reshape((n, 10))  # composite inertias
    F = work[40 * n : 46 * n].reshape((n, 6))
    tmp = work[46 * n : 46 * n + 16].reshape((4, 4))
    motion = work[46 * n + 16 : 46 * n + 32].reshape((4, 4))
    T = work[46 * n + 32 : 46 * n + 48].reshape((4, 4))
    for i in range(n):
        _joint_motion(kinds[i], axes[i], q[i], motion)
        _mul4(X_pre[i], motion, tmp)
        _mul4(tmp, X_post[i], T)
        for a in range(3):
            r[i, a] = T[a, 3]
            for b in range(3):
                E[i, a, b] = T[b, a]
        # the axis and the joint's origin in C_i: X_{C_i M_i} = X_postⁱ⁻¹ (rotation Rᵀ, origin −Rᵀp)
        P = X_post[i]
        a0 = P[0, 0] * axes[i, 0] + P[1, 0] * axes[i, 1] + P[2, 0] * axes[i, 2]
        a1 = P[0, 1] * axes[i, 0] + P[1, 1] * axes[i, 1] + P[2, 1] * axes[i, 2]
        a2 = P[0, 2] * axes[i, 0] + P[1, 2] * axes[i, 1] + P[2, 2] * axes[i, 2]
        if kinds[i] == 1:
            S[i, 0] = S[i, 1] = S[i, 2] = 0.0
            S[i, 3], S[i, 4], S[i, 5] = a0, a1, a2
        else:
            o0 = -(P[0, 0] * P[0, 3] + P[1, 0] * P[1, 3] + P[2, 0] * P[2, 3])
            o1 = -(P[0, 1] * P[0, 3] + P[1, 1] * P[1, 3] + P[2, 1] * P[2, 3])
            o2 = -(P[0, 2] * P[0, 3] + P[1, 2] * P[1, 3] + P[2, 2] * P[2, 3])
            S[i, 0], S[i, 1], S[i, 2] = a0, a1, a2
            S[i, 3], S[i, 4], S[i, 5] = o1 * a2 - o2 * a1, o2 * a0 - o0 * a2, o0 * a1 - o1 * a0

    # Newton–Euler, forward: velocities V, bias accelerations A (no gravity), gravity accelerations Ag.
    # Body forces: f = I A + V ×* (I V) (bias) and fg = I Ag (gravity).
    w0 = w1 = w2 = u0 = u1 = u2 = 0.0  # the parent's velocity (the world at rest)
    b0 = b1 = b2 = c0 = c1 = c2 = 0.0  # the parent's bias acceleration
    # the world's acceleration −g makes gravity: Ag_{−1} = [0; −g]
    g0, g1, g2, h0, h1, h2 = 0.0, 0.0, 0.0, -gravity[0], -gravity[1], -gravity[2]
    for i in range(n):
        Ei, ri = E[i], r[i]
        w0, w1, w2, u0, u1, u2 = _motion_in(Ei, ri, w0, w1, w2, u0, u1, u2)
        b0, b1, b2, c0, c1, c2 = _motion_in(Ei, ri, b0, b1, b2, c0, c1, c2)
        g0, g1, g2, h0, h1, h2 = _motion_in(Ei, ri, g0, g1, g2, h0, h1, h2)
        qd = v[i]
        s0, s1, s2, s3, s4, s5 = (
            S[i, 0] * qd,
            S[i, 1] * qd,
            S[i, 2] * qd,
            S[i, 3] * qd,
            S[i, 4] * qd,
            S[i, 5] * qd,
        )
        # A_i = X A + V_i ×(s q̇) with V_i = X V + s q̇ (the s q̇ × s q̇ term vanishes: use X V)
        b0 += w1 * s2 - w2 * s1
        b1 += w2 * s0 - w0 * s2
        b2 += w0 * s1 - w1 * s0
        c0 += w1 * s5 - w2 * s4 + u1 * s2 - u2 * s1
        c1 += w2 * s3 - w0 * s5 + u2 * s0 - u0 * s2
        c2 += w0 * s4 - w1 * s3 + u0 * s1 - u1 * s0
        w0, w1, w2, u0, u1, u2 = w0 + s0, w1 + s1, w2 + s2, u0 + s3, u1 + s4, u2 + s5
        Pi = inertia[i]
        k0, k1, k2, l0, l1, l2 = _inertia_times(Pi, w0, w1, w2, u0, u1, u2)  # I V
        f0, f1, f2, f3, f4, f5 = _inertia_times(Pi, b0, b1, b2, c0, c1, c2)  # I A
        # V ×* (I V) = [ω × k + u × l; ω × l]
        f[i, 0] = f0 + w1 * k2 - w2 * k1 + u1 * l2 - u2 * l1
        f[i, 1] = f1 + w2 * k0 - w0 * k2 + u2 * l0 - u0 * l2
        f[i, 2] = f2 + w0 * k1 - w1 * k0 + u0 * l1 - u1 * l0
        f[i, 3] = f3 + w1 * l2 - w2 * l1
        f[i, 4] = f4 + w2 * l0 - w0 * l2
        f[i, 5] = f5 + w0 * l1 - w1 * l0
        e0, e1, e2, e3, e4, e5 = _inertia_times(Pi, g0, g1, g2, h0, h1, h2)
        fg[i, 0], fg[i, 1], fg[i, 2], fg[i, 3], fg[i, 4], fg[i, 5] = e0, e1, e2, e3, e4, e5

    # Composite inertias, the same backward pass: Ic[i] = body i and all its descendants, in C_i.
    for i in range(n):
        for k in range(10):
            Ic[i, k] = inertia[i, k]
    for i in range(n - 1, -1, -1):
        V_cc[i] = S[i, 0] * f[i, 0] + S[i, 1] * f[i, 1] + S[i, 2] * f[i, 2]
        V_cc[i] += S[i, 3] * f[i, 3] + S[i, 4] * f[i, 4] + S[i, 5] * f[i, 5]
        G[i] = S[i, 0] * fg[i, 0] + S[i, 1] * fg[i, 1] + S[i, 2] * fg[i, 2]
        G[i] += S[i, 3] * fg[i, 3] + S[i, 4] * fg[i, 4] + S[i, 5] * fg[i, 5]
        if i > 0:
            _force_to_parent(E[i], r[i], f, i, f, i - 1)
            _force_to_parent(E[i], r[i], fg, i, fg, i - 1)
            _inertia_to_parent(E[i], r[i], Ic, i, Ic, i - 1)

    # H: F = Ic_i s_i carried down the chain, H_ji = s_j · F.
    for i in range(n):
        F0, F1, F2, F3, F4, F5 = _inertia_times(Ic[i], S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5])
        F[i, 0], F[i, 1], F[i, 2], F[i, 3], F[i, 4], F[i, 5] = F0, F1, F2, F3, F4, F5
        j = i
        while True:
            h = S[j, 0] * F[j, 0] + S[j, 1] * F[j, 1] + S[j, 2] * F[j, 2]
            h += S[j, 3] * F[j, 3] + S[j, 4] * F[j, 4] + S[j, 5] * F[j, 5]
            H[i, j] = h
            H[j, i] = h
            if j == 0:
                break
            for k in range(6):
                F[j - 1, k] = 0.0
            _force_to_parent(E[j], r[j], F, j, F, j - 1)
            j -= 1
        H[i, i] += rotor[i]
