"""Seraji's integral-plus-proportional adaptation law as compiled kernels (paper eqs (4), (5), (19)).

Notation of :mod:`rrc_drake.systems.adaptive`: the gains [d | K_1 | … | K_q] stacked into G (size×p), the
regressors into σ = [1; s_1; …; s_q] (p). One sample k, period h, leakage factor λ = 1 − hσ_L::

    G_k[a, b] = G0[a, b] + k1[b] I_k[a, b] + k2[b] r_a σ_b
    u_a       = Σ_b G_k[a, b] σ_b
    I_{k+1}   = λ I_k + h r σᵀ

The state block of a law is [I (size·p) | G (size·p)], each row-major; the force law's block starts with
X = ∫E_f (size).
"""

import numpy as np
from numba import njit


@njit(cache=True)
def ip_law_step(block, block_new, G0, k1, k2, decay, h, r, sigma, u):  # pragma: no cover (compiled)
    """One sample of the law: reads I_k from ``block``, writes [I_{k+1} | G_k] to ``block_new``, u = G_k σ.

    ``block_new`` may be ``block`` (G_k is computed from I_k before I_{k+1} overwrites it, element-wise).
    """
    size, p = G0.shape
    n = size * p
    for a in range(size):
        acc = 0.0
        for b in range(p):
            i = a * p + b
            R = r[a] * sigma[b]
            g = G0[a, b] + k1[b] * block[i] + k2[b] * R
            block_new[n + i] = g
            acc += g * sigma[b]
            block_new[i] = (block[i] * decay if decay != 1.0 else block[i]) + R * h
        u[a] = acc


@njit(cache=True)
def tracking_law(
    z, z_new, y_d, ydot_d, yddot_d, y, ydot, W_p, W_v, G0, k1, k2, decay, h, u
):  # pragma: no cover
    """Law (4)/(19): E = y_d − y, Ė = ẏ_d − ẏ, r = W_p E + W_v Ė, σ = [1; E; Ė; y_d; ẏ_d; ÿ_d]; u = G_k σ."""
    size = y.shape[0]
    sigma = np.empty(1 + 5 * size)
    r = np.empty(size)
    sigma[0] = 1.0
    for a in range(size):
        E = y_d[a] - y[a]
        Edot = ydot_d[a] - ydot[a]
        r[a] = W_p * E + W_v * Edot
        sigma[1 + a] = E
        sigma[1 + size + a] = Edot
        sigma[1 + 2 * size + a] = y_d[a]
        sigma[1 + 3 * size + a] = ydot_d[a]
        sigma[1 + 4 * size + a] = yddot_d[a]
    ip_law_step(z, z_new, G0, k1, k2, decay, h, r, sigma, u)


@njit(cache=True)
def force_law(z, z_new, P_d, P, zdot, W_pf, W_If, G0, k1, k2, decay, h, u):  # pragma: no cover
    """Law (5): E_f = P_d − P, X = ∫E_f, r = W_pf E_f + W_If X, σ = [1; X; E_f; −ż]; u = G_k σ + P_d.

    The block is [X (size) | I | G]; X_{k+1} = X_k + h E_f,k.
    """
    size = P.shape[0]
    sigma = np.empty(1 + 3 * size)
    r = np.empty(size)
    sigma[0] = 1.0
    for a in range(size):
        X = z[a]
        E = P_d[a] - P[a]
        r[a] = W_pf * E + W_If * X
        sigma[1 + a] = X
        sigma[1 + size + a] = E
        sigma[1 + 2 * size + a] = -zdot[a]
        z_new[a] = X + h * E
    ip_law_step(z[size:], z_new[size:], G0, k1, k2, decay, h, r, sigma, u)
    for a in range(size):
        u[a] += P_d[a]
