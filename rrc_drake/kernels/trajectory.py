"""The desired-trajectory profiles as compiled kernels (see :mod:`rrc_drake.systems.trajectory`).

Cosine, per component: x = x0 + A0 − A0 cos(ωt), ẋ = A0 ω sin(ωt), ẍ = A0 ω² cos(ωt).

Circle in the plane of position components (a, b), centre c, radius R, angular rate ω = 2π/period ramped in
over T_r: φ̇ = ω σ(t/T_r), σ(τ) = 3τ² − 2τ³ (τ < 1), 1 after; x = c + R[cos φ, sin φ],
ẋ = R φ̇ [−sin φ, cos φ], ẍ = R φ̈ [−sin φ, cos φ] − R φ̇² [cos φ, sin φ]; the other components hold x0.
"""

import math

from numba import njit


@njit(cache=True)
def cosine_profile(t, x0, A0, omega, x, xdot, xddot):  # pragma: no cover (compiled)
    for i in range(x0.shape[0]):
        wt = omega[i] * t
        c = math.cos(wt)
        A0w = A0[i] * omega[i]
        x[i] = x0[i] + A0[i] - A0[i] * c
        xdot[i] = A0w * math.sin(wt)
        xddot[i] = A0w * omega[i] * c


@njit(cache=True)
def circle_angle(t, phi0, w, Tr):  # pragma: no cover
    """(φ, φ̇, φ̈) at t of the ramped angle."""
    if t >= Tr:  # after the ramp (always, for T_r = 0)
        return phi0 + w * (0.5 * Tr + (t - Tr)), w, 0.0
    if t <= 0.0:
        return phi0, 0.0, 0.0
    tau = t / Tr
    tau2 = tau * tau
    return (
        phi0 + w * Tr * (tau2 * tau - 0.5 * tau2 * tau2),
        w * (3.0 * tau2 - 2.0 * tau2 * tau),
        w * 6.0 * (tau - tau2) / Tr,
    )


@njit(cache=True)
def circle_profile(t, hold, a, b, cx, cy, R, phi0, w, Tr, x, xdot, xddot):  # pragma: no cover
    phi, phidot, phiddot = circle_angle(t, phi0, w, Tr)
    c, s = math.cos(phi), math.sin(phi)
    Rv, Ra, Rc = R * phidot, R * phiddot, R * phidot * phidot
    for i in range(hold.shape[0]):
        x[i] = hold[i]
        xdot[i] = 0.0
        xddot[i] = 0.0
    x[a], x[b] = cx + R * c, cy + R * s
    xdot[a], xdot[b] = -Rv * s, Rv * c
    xddot[a], xddot[b] = -Ra * s - Rc * c, Ra * c - Rc * s
