"""The fused configuration's whole controller update as ONE compiled call per sample.

:func:`control_step` composes the kernels of the other modules in the order of the modular configuration's
data flow (no equation is written here a second time):

    y, J (chain)  →  ẏ = J θ̇  →  P (τ_c, eq. below, or given)  →  x_d, ẋ_d, ẍ_d, P_d (profile)
    →  laws (4) [position, orientation], (5)  →  [(19) on ψ, ψ̇ = ∂g/∂θ θ̇]  →  map (16)/(18)/(8)/(15)/(27)
    [+ G]  →  clip  →  monitor check

with ψ = g and ∂g/∂θ (23) of map (18) computed just before by :func:`constraint_step`, a second compiled call
that only runs of map (18) compile.

Everything constant is packed at build time into one float array ``cf`` and one int array ``ci``, whose
layout (the ``I_*`` header indices, the ``B_*`` float blocks) and status codes are named in
:mod:`rrc_drake.kernels.layout`, with their writer, :class:`~rrc_drake.kernels.layout.StepConstants`. The
per-sample inputs are the plant's vectors as Drake gives them; the new discrete state is written into
``x_new`` in place, in the layout of :class:`~rrc_drake.systems.fused.FusedControlSystem`.

The contact force from the generalized contact forces (force mode 0): τ_c = J_cᵀ f with f the force on the
tip body at its contact sphere's centre (a frictionless sphere's normal force passes through it) and
J_c = R_c J_v, R_c (k×3) the orthonormal rows spanning the tip's translational motion (k = 2 for a planar
arm, 3 otherwise), so f_c = (J_c J_cᵀ)⁻¹ J_c τ_c, f_W = R_cᵀ f_c and P = R_f(−f_W) (the force the tip exerts,
as :class:`~rrc_drake.systems.sensors.ContactForceSensor` reads it from the contact results).

Status (:mod:`rrc_drake.kernels.layout`): STATUS_OK; STATUS_JOINT_SPEED, STATUS_TORQUE_NORM,
STATUS_CONTACT_FORCE: the monitor's limit passed; STATUS_NOT_FINITE: the joint state is not finite;
STATUS_MAP_FAILED + s: a model-based map's kernel failed with status s (:mod:`rrc_drake.kernels.maps`);
STATUS_CHATTER · kind + joint: the chatter check (:mod:`rrc_drake.kernels.monitor`) stopped it.
"""

import numpy as np
from numba import njit

from rrc_drake.kernels import maps
from rrc_drake.kernels.chain import chain_kinematics, task_coordinates
from rrc_drake.kernels.constraint import optimality_constraint_terms
from rrc_drake.kernels.laws import force_law, tracking_law
from rrc_drake.kernels.layout import (
    B_AXES,
    B_CHATTER,
    B_CON_B,
    B_CON_MAXCOND,
    B_CON_SV,
    B_CON_SW,
    B_CON_TERMS,
    B_EFFORT,
    B_LAW_C,
    B_LAW_F,
    B_LAW_O,
    B_LAW_P,
    B_LIMITS,
    B_PD0,
    B_PDOT,
    B_PWC,
    B_RC,
    B_RCW,
    B_RD,
    B_RF,
    B_RHO,
    B_ROW,
    B_TRAJ,
    B_XPOST,
    B_XPRE,
    B_XTIP,
    HEADER,
    I_CHAIN,
    I_CIRCLE_A,
    I_CIRCLE_B,
    I_CLIP,
    I_CON,
    I_CON_NULL,
    I_CON_ORIENT,
    I_CON_TERMS,
    I_CTRL,
    I_FORCE,
    I_GRAVITY,
    I_J,
    I_K,
    I_KINDS,
    I_LO,
    I_LP,
    I_M,
    I_MAP,
    I_MEASURED,
    I_MON,
    I_N,
    I_NOISE,
    I_P,
    I_PSI,
    I_R,
    I_TRAJ,
    I_Y,
    I_YDOT,
    MAP_CONSTRAINED,
    MAP_JT,
    MAP_MIN_KE,
    MAP_MIN_TORQUE,
    STATUS_CHATTER,
    STATUS_CONTACT_FORCE,
    STATUS_JOINT_SPEED,
    STATUS_MAP_FAILED,
    STATUS_NOT_FINITE,
    STATUS_OK,
    STATUS_TORQUE_NORM,
    TRAJ_CIRCLE,
    TRAJ_COSINE,
    TRAJ_WAYPOINTS,
)
from rrc_drake.kernels.linalg import cholesky_solve, matvec, put
from rrc_drake.kernels.monitor import chatter_step, worst_sample
from rrc_drake.kernels.trajectory import circle_profile, cosine_profile


# inline="always" (numba IR): called with a constant b, a compiled callee would be specialized (compiled
# again) for each literal value; inlined, it is typed in place.
@njit(cache=True, inline="always")
def _block(cf, ci, b):  # pragma: no cover (compiled)
    o = ci[HEADER + 2 * b]
    return cf[o : o + ci[HEADER + 2 * b + 1]]


@njit(cache=True)
def force_from_generalized(Jv, R_c, R_f, tau, P):  # pragma: no cover
    """P = R_f(−R_cᵀ f_c), f_c = (J_c J_cᵀ)⁻¹ J_c τ_c, J_c = R_c J_v (module docstring); False if J_c J_cᵀ is
    singular (the tip cannot move along R_c)."""
    k, n = R_c.shape[0], Jv.shape[1]
    Jc = np.zeros((k, n))
    for a in range(k):
        for i in range(n):
            Jc[a, i] = R_c[a, 0] * Jv[0, i] + R_c[a, 1] * Jv[1, i] + R_c[a, 2] * Jv[2, i]
    A = np.empty((k, k))
    b = np.empty((k, 1))
    for a in range(k):
        for c in range(k):
            acc = 0.0
            for i in range(n):
                acc += Jc[a, i] * Jc[c, i]
            A[a, c] = acc
        acc = 0.0
        for i in range(n):
            acc += Jc[a, i] * tau[i]
        b[a, 0] = acc
    f = np.empty((k, 1))
    if not cholesky_solve(A, b, f):
        return False
    for row in range(R_f.shape[0]):
        acc = 0.0
        for c in range(3):
            f_W = 0.0
            for a in range(k):
                f_W += R_c[a, c] * f[a, 0]
            acc -= R_f[row, c] * f_W
        P[row] = acc
    return True


@njit(cache=True, inline="always")
def _kinematics(q, cf, ci, y, J, Jv, Jw):  # pragma: no cover
    """y, J (task rows) and the world translational and angular Jacobians Jv, Jw (whose columns are the
    world joint axes) at θ = q (the serial-chain kernel)."""
    n = ci[I_N]
    X_WE = np.empty((4, 4))
    a = np.empty((n, 3))
    o = np.empty((n, 3))
    kinds = ci[ci[I_KINDS] : ci[I_KINDS] + n]
    chain_kinematics(
        q,
        _block(cf, ci, B_XPRE).reshape((n, 4, 4)),
        _block(cf, ci, B_AXES).reshape((n, 3)),
        kinds,
        _block(cf, ci, B_XPOST).reshape((n, 4, 4)),
        _block(cf, ci, B_XTIP).reshape((4, 4)),
        X_WE,
        Jv,
        Jw,
        a,
        o,
    )
    l_p, l_o, j = ci[I_LP], ci[I_LO], ci[I_J]
    task_coordinates(
        X_WE,
        Jv,
        Jw,
        _block(cf, ci, B_RCW).reshape((l_p + j, 3)),
        _block(cf, ci, B_PWC),
        _block(cf, ci, B_ROW).reshape((l_o, 3)),
        _block(cf, ci, B_RD).reshape((3, 3)),
        l_p,
        y,
        J,
    )


@njit(cache=True, inline="always")
def _motion(s, cf, ci, kin_in, y, ydot, J, Jv):  # pragma: no cover
    """y, ẏ, J and the world translational Jacobian Jv at the joint state s."""
    n, m = ci[I_N], ci[I_M]
    if ci[I_CHAIN]:
        _kinematics(s[:n], cf, ci, y, J, Jv, np.empty((3, n)))
    else:  # Drake's kinematics, evaluated by the caller: [y | J | Jv]
        put(y, 0, kin_in[:m])
        put(J.reshape(m * n), 0, kin_in[m : m + m * n])
        put(Jv.reshape(3 * n), 0, kin_in[m + m * n : m + m * n + 3 * n])
    matvec(J, s[n:], ydot)


@njit(cache=True, inline="always")
def _force(cf, ci, Jv, tau, P):  # pragma: no cover
    """P from ``tau``: τ_c (force mode 0, :func:`force_from_generalized`), or P itself (mode 1)."""
    j = ci[I_J]
    if j == 0:
        return True
    if ci[I_FORCE] == 0:
        k = ci[I_K]
        return force_from_generalized(
            Jv, _block(cf, ci, B_RC).reshape((k, 3)), _block(cf, ci, B_RF).reshape((j, 3)), tau, P
        )
    put(P, 0, tau[:j])
    return True


@njit(cache=True, inline="always")
def _trajectory(t, cf, ci, x_d, xdot_d, xddot_d, P_d):  # pragma: no cover
    """x_d, ẋ_d, ẍ_d (cosine or circle profile; 2: given in x_d… by the caller) and P_d = P_d0 + Ṗ_d t."""
    l_p = ci[I_LP]
    data = _block(cf, ci, B_TRAJ)
    if ci[I_TRAJ] == TRAJ_COSINE:
        cosine_profile(t, data[:l_p], data[l_p : 2 * l_p], data[2 * l_p : 3 * l_p], x_d, xdot_d, xddot_d)
    elif ci[I_TRAJ] == TRAJ_CIRCLE:
        c = data[l_p:]
        circle_profile(
            t,
            data[:l_p],
            ci[I_CIRCLE_A],
            ci[I_CIRCLE_B],
            c[0],
            c[1],
            c[2],
            c[3],
            c[4],
            c[5],
            x_d,
            xdot_d,
            xddot_d,
        )
    P_d0, P_dot = _block(cf, ci, B_PD0), _block(cf, ci, B_PDOT)
    for i in range(P_d.shape[0]):
        P_d[i] = P_d0[i] + P_dot[i] * t


@njit(cache=True, inline="always")
def _law_args(d, size, p):  # pragma: no cover
    """(W_1, W_2, G0 (size×p), k1, k2, decay, h) of a law's block d: [W_1, W_2, decay, h | G0 | k1 | k2]."""
    e = 4 + size * p
    return d[0], d[1], d[4:e].reshape((size, p)), d[e : e + p], d[e + p : e + 2 * p], d[2], d[3]


@njit(cache=True, inline="always")
def _tracking(d, x, x_new, u_at, z_at, y_d, ydot_d, yddot_d, y, ydot):  # pragma: no cover
    """Law (4)/(19) with the law's block d: u into x_new[u_at:], its state block at z_at; returns the block's
    size. (d, not the block's index: a constant index would compile this once per law.)"""
    size = y.shape[0]
    p = 1 + 5 * size
    W_p, W_v, G0, k1, k2, decay, h = _law_args(d, size, p)
    zs = 2 * size * p
    u = np.empty(size)
    tracking_law(
        x[z_at : z_at + zs],
        x_new[z_at : z_at + zs],
        y_d,
        ydot_d,
        yddot_d,
        y,
        ydot,
        W_p,
        W_v,
        G0,
        k1,
        k2,
        decay,
        h,
        u,
    )
    put(x_new, u_at, u)
    return zs


@njit(cache=True, inline="always")
def _cartesian_laws(cf, ci, x, x_new, x_d, xdot_d, xddot_d, P_d, y, ydot, P):  # pragma: no cover
    """The Cartesian controller (6): laws (4) on x_p and x_o (held at 0), (5) on P; F at x_new[ctrl:]."""
    l_p, l_o, j = ci[I_LP], ci[I_LO], ci[I_J]
    l = l_p + l_o
    c = ci[I_CTRL]
    z = c + l + j
    if l_p:
        z += _tracking(_block(cf, ci, B_LAW_P), x, x_new, c, z, x_d, xdot_d, xddot_d, y[:l_p], ydot[:l_p])
    if l_o:
        zero = np.zeros(l_o)
        d = _block(cf, ci, B_LAW_O)
        z += _tracking(d, x, x_new, c + l_p, z, zero, zero, zero, y[l_p:l], ydot[l_p:l])
    if j:
        p = 1 + 3 * j
        W_pf, W_If, G0, k1, k2, decay, h = _law_args(_block(cf, ci, B_LAW_F), j, p)
        zs = j + 2 * j * p
        u = np.empty(j)
        force_law(x[z : z + zs], x_new[z : z + zs], P_d, P, ydot[l:], W_pf, W_If, G0, k1, k2, decay, h, u)
        put(x_new, c + l, u)


@njit(cache=True, inline="always")
def _map(cf, ci, J, F, v, model, dg, F_c, T):  # pragma: no cover
    """The F→T map [+ G(θ)], clipped to the effort limits; returns a map kernel's status."""
    n = ci[I_N]
    kind = ci[I_MAP]
    status = 0
    if kind == MAP_JT:
        maps.jacobian_transpose(J, F, T)
    elif kind == MAP_CONSTRAINED:
        maps.constrained(J, F, dg, F_c, _block(cf, ci, B_RHO)[0], T)
    else:  # model: [H (n·n) | V_cc | V_f | G], from the controller plant (the caller)
        H = model[: n * n].reshape((n, n))
        V_cc, V_f, G = model[n * n : n * n + n], model[n * n + n : n * n + 2 * n], model[n * n + 2 * n :]
        if kind == MAP_MIN_TORQUE:
            status = maps.min_torque(J, H, F, T)
        elif kind == MAP_MIN_KE:
            status = maps.null_space_compensation(J, H, F, V_f + G, T)
        else:
            status = maps.null_space_compensation(J, H, F, V_cc + V_f + G, T)
    if ci[I_GRAVITY]:
        for i in range(n):
            T[i] = T[i] + model[n * n + 2 * n + i]
    if ci[I_CLIP]:
        maps.saturate(T.copy(), _block(cf, ci, B_EFFORT), T)
    return status


@njit(cache=True, inline="always")
def _monitor(cf, ci, v, T, P, x, x_new):  # pragma: no cover
    """The runtime monitor's checks (rrc_drake.systems.monitor) of θ̇, T, P: 0, the passed limit (1-3), or a
    chatter (STATUS_CHATTER · kind + joint); the chatter counters are x[ci[I_MON]:][:2n], written to x_new.
    """
    limits = _block(cf, ci, B_LIMITS)
    speed, torque, force = worst_sample(v, T, P)
    if not speed <= limits[0]:  # also true for NaN
        return STATUS_JOINT_SPEED
    if not torque <= limits[1]:
        return STATUS_TORQUE_NORM
    if not force <= limits[2]:
        return STATUS_CONTACT_FORCE
    n = ci[I_N]
    chatter = _block(cf, ci, B_CHATTER)  # [window, check saturation, check flips, effort (n)]
    o = ci[I_MON]
    counts, counts_new = x[o : o + 2 * n], x_new[o : o + 2 * n]
    flags = chatter[1] > 0.5, chatter[2] > 0.5
    # T_{k−1} is the state's T, at offset 0.
    kind, joint = chatter_step(T, x[:n], chatter[3:], counts, counts_new, chatter[0], flags[0], flags[1])
    if kind:
        return STATUS_CHATTER * kind + joint
    return STATUS_OK


@njit(cache=True)
def control_step(t, s, sm, tau, tau_m, noise, model, gdg, kin_in, x, x_new, cf, ci):  # pragma: no cover
    """One sample t_k of the fused control system (module docstring); returns the status.

    Args:
        s, sm: the plant's joint state [θ; θ̇] (2n) and the controller's measured one (the same array when
            the measurement is trivial). tau, tau_m: τ_c (n) of the plant (force mode 0) or P (j, mode 1),
            and the measured one. noise: the force sensor's noise (j, added to the measured P where
            ``ci[I_NOISE]``). model: [H | V_cc | V_f | G] at sm (model-based maps, gravity compensation).
            gdg: [ψ = g (r) | ∂g/∂θ (r·n)] at sm (map (18): :func:`constraint_step`, or the Python
            constraint). kin_in: [y | J | Jv] of s, then of sm (only
            without the chain kernel). x, x_new: the discrete state now and the one to write.
    """
    n, m, j, r = ci[I_N], ci[I_M], ci[I_J], ci[I_R]
    for i in range(2 * n):  # NaN or inf: stop before anything is computed from it
        if not np.isfinite(s[i]):
            return STATUS_NOT_FINITE
    y, ydot, J, Jv, P = np.empty(m), np.empty(m), np.empty((m, n)), np.empty((3, n)), np.empty(j)
    kin_size = m + m * n + 3 * n
    _motion(s, cf, ci, kin_in[:kin_size], y, ydot, J, Jv)
    if not _force(cf, ci, Jv, tau, P):
        for i in range(j):
            P[i] = np.nan
    put(x_new, ci[I_Y], y)  # the logs keep the plant's truth
    put(x_new, ci[I_YDOT], ydot)
    put(x_new, ci[I_P], P)
    v_true = s[n:]
    P_true = P.copy()
    if ci[I_MEASURED]:  # control from the sensors' view; τ_c gives the force at the plant's own pose
        _motion(sm, cf, ci, kin_in[kin_size:], y, ydot, J, Jv)
        if ci[I_FORCE] == 1:
            _force(cf, ci, Jv, tau_m, P)
    if ci[I_NOISE]:
        for i in range(j):
            P[i] += noise[i]
    l_p = ci[I_LP]
    x_d, xdot_d, xddot_d, P_d = np.empty(l_p), np.empty(l_p), np.empty(l_p), np.empty(j)
    if (
        ci[I_TRAJ] == TRAJ_WAYPOINTS
    ):  # a waypoint spline, sampled by the caller: [x_d | ẋ_d | ẍ_d] in kin_in's tail
        w = kin_in[2 * kin_size : 2 * kin_size + 3 * l_p]
        put(x_d, 0, w[:l_p])
        put(xdot_d, 0, w[l_p : 2 * l_p])
        put(xddot_d, 0, w[2 * l_p :])
    _trajectory(t, cf, ci, x_d, xdot_d, xddot_d, P_d)
    _cartesian_laws(cf, ci, x, x_new, x_d, xdot_d, xddot_d, P_d, y, ydot, P)
    F = x_new[ci[I_CTRL] : ci[I_CTRL] + m].copy()
    v = sm[n:]
    dg = gdg[r : r + r * n].reshape((r, n))
    F_c = np.empty(r)
    if r:  # law (19) on ψ = g, ψ̇ = ∂g/∂θ θ̇, ψ_d = 0 (23)
        psi, psidot, zero = gdg[:r], np.empty(r), np.zeros(r)
        matvec(dg, v, psidot)
        c = ci[I_CON]
        _tracking(_block(cf, ci, B_LAW_C), x, x_new, c, c + r, zero, zero, zero, psi, psidot)
        put(F_c, 0, x_new[c : c + r])
        put(x_new, ci[I_PSI], psi)
    T = np.empty(n)
    status = _map(cf, ci, J, F, v, model, dg, F_c, T)
    if status:
        return STATUS_MAP_FAILED + status
    put(x_new, 0, T)
    return _monitor(cf, ci, v_true, T, P_true, x, x_new)


@njit(cache=True)
def constraint_step(q, cf, ci, gdg):  # pragma: no cover
    """Map (18)'s constraint for the next :func:`control_step`: [ψ = g | ∂g/∂θ] (23) at θ = q into ``gdg``,
    by the chain kernel and rrc_drake.kernels.constraint; returns its status (0, or a FALLBACK_* for the
    caller's Python constraint to decide).

    A call of its own, compiled only for a run of map (18): inside control_step its kernels (the
    manipulability Hessian, both null-space bases) would more than double every run's first compile
    (measured on this 2-core machine: 29 s → 55 s)."""
    n, m = ci[I_N], ci[I_M]
    r = n - m
    y, J, Jv, Jw = np.empty(m), np.empty((m, n)), np.empty((3, n)), np.empty((3, n))
    _kinematics(q, cf, ci, y, J, Jv, Jw)
    a = np.ascontiguousarray(Jw.T)  # the world joint axes (revolute joints)
    dg = np.empty((r, n))
    psi = np.empty(r)
    status = optimality_constraint_terms(
        q, J, Jv, a,
        _block(cf, ci, B_CON_SV).reshape((m, 3)), _block(cf, ci, B_CON_SW).reshape((m, 3)), ci[I_CON_ORIENT],
        _block(cf, ci, B_CON_TERMS), ci[I_CON_TERMS], ci[I_CON_NULL],
        _block(cf, ci, B_CON_B).reshape((r if ci[I_CON_NULL] else 0, n)), _block(cf, ci, B_CON_MAXCOND)[0],
        psi, dg,
    )  # fmt: skip
    if status == 0:
        put(gdg, 0, psi)
        put(gdg, r, dg.reshape(r * n))
    return status
