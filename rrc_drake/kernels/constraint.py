"""The optimality constraint (23), g = A ∂G/∂θ, and its exact Jacobian ∂g/∂θ = (∂A/∂θ)∂G/∂θ + A ∂²G/∂θ²,
as one compiled kernel: what :class:`rrc_drake.objectives.OptimalityConstraint` composes in Python from the
kernels of :mod:`rrc_drake.kernels.objectives`, for the fused configuration's step (map (18)).

The objective G = Σ_t c_t G_t is packed as ``count`` terms of :func:`term_size` floats each,
[kind, c_t, min_value | L (n×n) | centre (n) | weights (n)]:

- ``TERM_MANIPULABILITY``: w = √det(J L Lᵀ Jᵀ) (28), L = I or S⁻¹ (the column transform of the measure);
  translational task rows only;
- ``TERM_QUADRATIC``: G = −½ Σ_i w_i (θ_i − c_i)², the posture and joint-range objectives.

The null-space basis A is (24) (``NULL_PARTITIONED``, J₁⁻¹ closed form for m ≤ 2 as the Python path) or
B(I − J⁺J) (``NULL_PROJECTED``, B r×n given). J = S_v J_W + S_w aᵀ; ∂J/∂θ from the axes a (n×3) and J_W.

A status other than 0 hands the sample to the Python path, which decides with its exact tests and its
messages: ``FALLBACK_CONDITION`` (J₁ singular, or the cheap bound ‖J₁‖_F‖J₁⁻¹‖_F above ``max_condition``:
the exact condition number needs an SVD), ``FALLBACK_SINGULAR`` (w at or below a term's min_value, or JJᵀ
singular).
"""

import math

import numpy as np
from numba import njit

from rrc_drake.kernels.linalg import lu_solve
from rrc_drake.kernels.objectives import (
    first_derivatives,
    manipulability_terms,
    partitioned_times,
    projected_times,
)

TERM_MANIPULABILITY, TERM_QUADRATIC = 0, 1
NULL_PARTITIONED, NULL_PROJECTED = 0, 1
FALLBACK_CONDITION, FALLBACK_SINGULAR = 1, 2


def term_size(n: int) -> int:
    """Floats per packed objective term (module docstring)."""
    return 3 + n * n + 2 * n


@njit(cache=True)
def add_axis_derivatives(S_w, a, dJ):  # pragma: no cover (compiled)
    """dJ[i, j, k] += S_w[i] · (a_k × a_j) for k < j: the orientation rows' part of ∂J/∂θ, J = … + S_w aᵀ,
    with ∂a_j/∂θ_k = a_k × a_j for k < j (rrc_drake.objectives.tensors.axis_derivatives)."""
    n = a.shape[0]
    for j in range(n):
        for k in range(j):
            c0 = a[k, 1] * a[j, 2] - a[k, 2] * a[j, 1]
            c1 = a[k, 2] * a[j, 0] - a[k, 0] * a[j, 2]
            c2 = a[k, 0] * a[j, 1] - a[k, 1] * a[j, 0]
            for i in range(S_w.shape[0]):
                dJ[i, j, k] += S_w[i, 0] * c0 + S_w[i, 1] * c1 + S_w[i, 2] * c2


@njit(cache=True)
def objective_derivatives(q, J, dJ, a, J_W, R, terms, count, grad, hess):  # pragma: no cover
    """∂G/∂θ into ``grad``, ∂²G/∂θ² into ``hess`` for G = Σ_t c_t G_t (module docstring); False where a
    manipulability term is at or below its min_value (singular: its gradient is undefined)."""
    n = q.shape[0]
    size = 3 + n * n + 2 * n
    g_t, h_t = np.empty(n), np.empty((n, n))
    for i in range(n):
        grad[i] = 0.0
        for k in range(n):
            hess[i, k] = 0.0
    for t in range(count):
        d = terms[t * size : (t + 1) * size]
        coef = d[1]
        if d[0] == TERM_MANIPULABILITY:
            L = d[3 : 3 + n * n].reshape((n, n))
            w = manipulability_terms(J, dJ, a, J_W, R, L, 2, g_t, h_t)
            if not w > d[2]:  # w ≤ min_value, or J̃J̃ᵀ singular (−1)
                return False
        else:
            c, wt = d[3 + n * n : 3 + n * n + n], d[3 + n * n + n :]
            for i in range(n):
                g_t[i] = -wt[i] * (q[i] - c[i])
                for k in range(n):
                    h_t[i, k] = 0.0
                h_t[i, i] = -wt[i]
        for i in range(n):
            grad[i] += coef * g_t[i]
            for k in range(n):
                hess[i, k] += coef * h_t[i, k]
    return True


@njit(cache=True)
def _partitioned_inverse(J, max_condition, J1inv):  # pragma: no cover
    """J₁⁻¹ (closed form for m ≤ 2, as rrc_drake.objectives._linalg); False if J₁ is singular or the bound
    ‖J₁‖_F‖J₁⁻¹‖_F (≥ cond₂ J₁) exceeds max_condition."""
    m = J.shape[0]
    if m == 2:
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        if det == 0.0:
            return False
        J1inv[0, 0], J1inv[0, 1] = J[1, 1] / det, -J[0, 1] / det
        J1inv[1, 0], J1inv[1, 1] = -J[1, 0] / det, J[0, 0] / det
    elif m == 1:
        if J[0, 0] == 0.0:
            return False
        J1inv[0, 0] = 1.0 / J[0, 0]
    elif not lu_solve(np.ascontiguousarray(J[:, :m]), np.eye(m), J1inv):
        return False
    f1 = 0.0
    f2 = 0.0
    for i in range(m):
        for k in range(m):
            f1 += J[i, k] * J[i, k]
            f2 += J1inv[i, k] * J1inv[i, k]
    return math.sqrt(f1 * f2) <= max_condition


@njit(cache=True)
def optimality_constraint_terms(
    q, J, J_W, a, S_v, S_w, orientation, terms, count, null_kind, B, max_condition, g, dg
):  # pragma: no cover
    """g = A ∂G/∂θ (23) into ``g`` (r) and ∂g/∂θ into ``dg`` (r×n) at θ = q; returns 0 or a FALLBACK_*
    status (module docstring)."""
    m, n = J.shape
    r = n - m
    dJ = np.empty((m, n, n))
    first_derivatives(a, J_W, S_v, dJ)
    if orientation:
        add_axis_derivatives(S_w, a, dJ)
    grad, hess = np.empty(n), np.empty((n, n))
    if not objective_derivatives(q, J, dJ, a, J_W, S_v, terms, count, grad, hess):
        return FALLBACK_SINGULAR
    A, dAv = np.empty((r, n)), np.empty((r, n))
    if null_kind == NULL_PARTITIONED:
        J1inv = np.empty((m, m))
        if not _partitioned_inverse(J, max_condition, J1inv):
            return FALLBACK_CONDITION
        partitioned_times(J, dJ, grad, J1inv, A, dAv)
    elif not projected_times(J, dJ, B, grad, A, dAv):
        return FALLBACK_SINGULAR
    for b in range(r):
        acc = 0.0
        for i in range(n):
            acc += A[b, i] * grad[i]
        g[b] = acc
        for k in range(n):
            acc = dAv[b, k]
            for i in range(n):
                acc += A[b, i] * hess[i, k]
            dg[b, k] = acc
    return 0
