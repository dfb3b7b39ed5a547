"""Optimal configurations (29): constrained maxima of G(θ) at a tip target, and w_max along a path.

:func:`optimal_configuration` integrates (29) with a task-space correction,
θ̇ = N ∂G/∂θ + J⁺ K (y* − f(θ)), then polishes with Newton on [f(θ) − y*; g(θ)] = 0 (Jacobian [J; ∂g/∂θ]).
:func:`max_manipulability_along` gives w_max along a path of tip targets (Figure 3d).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives.constraint import ConstraintValue, OptimalityConstraint
from rrc_drake.objectives.measures import KinematicObjective, ObjectiveValue
from rrc_drake.objectives.null_space import NullspaceBasis
from rrc_drake.objectives.tensors import ChainState, SerialChainKinematics


class DidNotConvergeError(RuntimeError):
    """The optimal-configuration search did not converge."""


@dataclass
class OptimumResult:
    """Result of :func:`optimal_configuration`.

    Attributes:
        theta: θ* (n,) [rad].
        g_norm: ‖g(θ*)‖ with the chosen basis A.
        tip_error: ‖f(θ*) − y*‖ [m].
        objective: G(θ*).
        flow_steps: Euler steps of (29); newton_steps: Newton iterations after it.
        converged: whether ‖g‖ ≤ g_tol, the tip error ≤ tip_tol and θ* is a local maximum.
        reduced_hessian_eigenvalues: eigenvalues of Zᵀ(∂²G/∂θ² − Σ λ_i ∂²f_i/∂θ²)Z on null(J) (λ the Lagrange
            multipliers of (22)); all ≤ 0 at a local maximum.
        saddle_escapes: how often a saddle was left along an ascending direction.
        message: what happened.
    """

    theta: np.ndarray
    g_norm: float
    tip_error: float
    objective: float
    flow_steps: int
    newton_steps: int
    converged: bool
    reduced_hessian_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0))
    saddle_escapes: int = 0
    message: str = ""

    @property
    def iterations(self) -> int:
        return self.flow_steps + self.newton_steps

    @property
    def is_local_max(self) -> bool:
        return _is_local_max(self.reduced_hessian_eigenvalues)


def _reduced_hessian(state: ChainState, obj: ObjectiveValue) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and (joint-space) eigenvectors of Zᵀ(∂²G/∂θ² − Σ_i λ_i ∂²f_i/∂θ²)Z on null(J)."""
    J = state.J
    lam = np.linalg.lstsq(J.T, obj.grad, rcond=None)[0]  # ∂G/∂θ = Jᵀλ (22)
    hessL = obj.hess - np.tensordot(lam, state.dJ, axes=(0, 0))  # ∂²f_i/∂θ_j∂θ_k = dJ[i, j, k]
    Z = np.linalg.svd(J)[2][J.shape[0] :].T
    ev, vec = np.linalg.eigh(Z.T @ (0.5 * (hessL + hessL.T)) @ Z)
    return ev, Z @ vec


def _is_local_max(ev: np.ndarray) -> bool:
    return bool(ev.size and np.all(ev <= 1e-9 * max(1.0, float(np.max(np.abs(ev))))))


def optimal_configuration(
    kinematics: TaskKinematics | SerialChainKinematics,
    objective: KinematicObjective,
    y_target: Sequence[float] | np.ndarray,
    theta0: Sequence[float] | np.ndarray,
    *,
    null_space: NullspaceBasis | None = None,
    step: float = 0.2,
    task_gain: float = 2.5,
    max_step_norm: float = 0.1,
    flow_tol: float = 1e-4,
    max_flow_steps: int = 20000,
    newton: bool = True,
    g_tol: float = 1e-10,
    tip_tol: float = 1e-10,
    max_newton_steps: int = 30,
    max_saddle_escapes: int = 3,
    saddle_step: float = 0.05,
    raise_on_failure: bool = True,
) -> OptimumResult:
    """Maximize G(θ) subject to f(θ) = y* (20): integrate (29) with a tip correction, then polish with Newton.

    Flow (explicit Euler, pseudo-time step ``step``): θ̇ = [I − J⁺J] ∂G/∂θ + J⁺ K (y* − f(θ)), K =
    ``task_gain`` [1/s], each step's ‖Δθ‖ clipped to ``max_step_norm`` [rad]; it stops when
    ‖[I − J⁺J]∂G/∂θ‖ ≤ ``flow_tol`` and ‖y* − f‖ ≤ ``flow_tol``. Newton then solves [f(θ) − y*; g(θ)] = 0
    (n equations in n unknowns, Jacobian [J; ∂g/∂θ]) until ‖g‖ ≤ ``g_tol`` and ‖f − y*‖ ≤ ``tip_tol``.
    Newton converges to any stationary point; if the reduced Hessian of the Lagrangian has a positive
    eigenvalue there (a saddle, met near bifurcations where the flow is slow), the pose is moved by
    ``saddle_step`` [rad] along that eigenvector and the flow resumed, at most ``max_saddle_escapes`` times.

    Args:
        kinematics: the arm's task kinematics; y* is in its constraint-frame coordinates [m].
        objective: G(θ).
        y_target: y* (m,) [m].
        theta0: starting pose (n,) [rad]; the tip need not be at y* (the correction moves it there).
        null_space: A used for g (default (24)).
        newton: polish with Newton (else stop after the flow; convergence is then judged on the flow alone).
        raise_on_failure: raise :class:`DidNotConvergeError` instead of returning ``converged=False``.

    Returns:
        :class:`OptimumResult`; ``converged`` requires ‖g‖ ≤ ``g_tol``, the tip error ≤ ``tip_tol``
        and (with Newton) a local maximum.
    """
    constraint = OptimalityConstraint(kinematics, objective, null_space)
    chain = constraint.chain
    y_star = np.asarray(y_target, dtype=float)
    q = np.array(theta0, dtype=float)
    if y_star.shape != (chain.m,) or not np.all(np.isfinite(y_star)):
        raise ValueError(f"tip target y* must be {chain.m} finite numbers, got {y_target!r}")
    if q.shape != (chain.n,) or not np.all(np.isfinite(q)):
        raise ValueError(f"starting pose θ0 must be {chain.n} finite numbers, got {theta0!r}")
    if not (step > 0 and task_gain > 0 and max_step_norm > 0):
        raise ValueError("step, task_gain and max_step_norm must be positive")

    def flow(q: np.ndarray) -> tuple[np.ndarray, bool, int]:
        for k in range(1, max_flow_steps + 1):
            state = chain.evaluate(q)
            grad = objective.evaluate(state, order=1).grad
            J = state.J
            Jp = np.linalg.solve(J @ J.T, J).T
            proj_grad = grad - Jp @ (J @ grad)
            e = y_star - state.y
            if np.linalg.norm(proj_grad) <= flow_tol and np.linalg.norm(e) <= flow_tol:
                return q, True, k
            dq = step * (proj_grad + task_gain * (Jp @ e))
            nrm = np.linalg.norm(dq)
            if nrm > max_step_norm:
                dq *= max_step_norm / nrm
            q = q + dq
        return q, False, max_flow_steps

    def polish(q: np.ndarray) -> tuple[np.ndarray, ConstraintValue, int]:
        c = constraint.evaluate(q)
        res = np.concatenate([c.state.y - y_star, c.g])
        k = 0
        while k < max_newton_steps and not (
            np.linalg.norm(c.g) <= g_tol and np.linalg.norm(res[: chain.m]) <= tip_tol
        ):
            dq = -np.linalg.solve(np.vstack([c.state.J, c.dg_dtheta]), res)
            # Backtracking on the residual norm keeps Newton in the basin the flow has found.
            t, r0 = 1.0, np.linalg.norm(res)
            while True:
                c_new = constraint.evaluate(q + t * dq)
                res_new = np.concatenate([c_new.state.y - y_star, c_new.g])
                if np.linalg.norm(res_new) < r0 or t < 1e-4:
                    break
                t *= 0.5
            q, c, res = q + t * dq, c_new, res_new
            k += 1
        return q, c, k

    flow_steps = newton_steps = escapes = 0
    eig = np.zeros(0)
    while True:
        q, flow_ok, k = flow(q)
        flow_steps += k
        if not newton:
            c = constraint.evaluate(q, jacobian=False)
            break
        q, c, k = polish(q)
        newton_steps += k
        g_norm = float(np.linalg.norm(c.g))
        tip_err = float(np.linalg.norm(c.state.y - y_star))
        if not (g_norm <= g_tol and tip_err <= tip_tol):
            break
        eig, vec = _reduced_hessian(c.state, c.objective)
        if _is_local_max(eig) or escapes >= max_saddle_escapes:
            break
        q = q + saddle_step * vec[:, -1]  # ascend along the eigenvector of the largest eigenvalue
        escapes += 1

    g_norm = float(np.linalg.norm(c.g))
    tip_err = float(np.linalg.norm(c.state.y - y_star))
    message = "" if flow_ok else f"flow (29) did not reach ‖(I − J⁺J)∂G/∂θ‖ ≤ {flow_tol:g}; "
    if newton:
        solved = g_norm <= g_tol and tip_err <= tip_tol
        converged = solved and _is_local_max(eig)
    else:
        solved = converged = flow_ok
    if not solved:
        message += (
            f"did not converge: ‖g‖ = {g_norm:.3g} (tol {g_tol:g}), "
            f"tip error {tip_err:.3g} m (tol {tip_tol:g})"
        )
    elif not converged:
        message += (
            f"did not converge to a maximum: a stationary point with reduced-Hessian eigenvalues {eig} "
            f"after {escapes} saddle escapes"
        )
    else:
        message += "converged" + (f" after {escapes} saddle escapes" if escapes else "")
    result = OptimumResult(
        theta=q.copy(),
        g_norm=g_norm,
        tip_error=tip_err,
        objective=float(c.objective.G),
        flow_steps=flow_steps,
        newton_steps=newton_steps,
        converged=converged,
        reduced_hessian_eigenvalues=eig,
        saddle_escapes=escapes,
        message=message,
    )
    if not converged and raise_on_failure:
        raise DidNotConvergeError(f"optimal_configuration from θ0 = {np.asarray(theta0)}: {message}")
    return result


@dataclass
class ObjectiveProfile:
    """Result of :func:`max_manipulability_along`.

    Attributes:
        targets: tip targets y* (N×m) [m].
        values: G_max along the path from continuation (N,).
        thetas: the optima (N×n) [rad].
        multistart_values: the best G found by multi-start at each checked point (N,), NaN where unchecked
            or where no start converged.
        multistart_larger: where multi-start found a G larger than the continuation's (N,) bool.
        multistart_thetas: the poses of ``multistart_values`` (N×n), NaN where none.
    """

    targets: np.ndarray
    values: np.ndarray
    thetas: np.ndarray
    multistart_values: np.ndarray
    multistart_larger: np.ndarray
    multistart_thetas: np.ndarray

    @property
    def any_larger(self) -> bool:
        return bool(np.any(self.multistart_larger))

    @property
    def best_values(self) -> np.ndarray:
        """The larger of the continuation's and multi-start's G at each target (N,): the w_max estimate."""
        return np.where(self.multistart_larger, self.multistart_values, self.values)

    @property
    def best_thetas(self) -> np.ndarray:
        """The poses of :attr:`best_values` (N×n) [rad]."""
        return np.where(self.multistart_larger[:, None], self.multistart_thetas, self.thetas)


def max_manipulability_along(
    kinematics: TaskKinematics | SerialChainKinematics,
    objective: KinematicObjective,
    targets: Sequence[Sequence[float]] | np.ndarray,
    theta0: Sequence[float] | np.ndarray,
    *,
    num_starts: int = 3,
    check_every: int = 1,
    seed: int = 0,
    rtol: float = 1e-7,
    **options: float | int | bool,
) -> ObjectiveProfile:
    """G_max(y*) along a path of tip targets (Figure 3d, w_max(x) at targets (x, 0)), by continuation.

    The first optimum starts from ``theta0``; each next one from the previous optimum. Every
    ``check_every``-th point is re-solved from ``num_starts`` random poses (uniform in (−π, π]ⁿ, seeded) and
    the best value found is compared with the continuation's (relative tolerance ``rtol``). Continuation
    can stay on a branch of local maxima (docs/manipulability.md: it does for the absolute-angle measure
    of the four-link arm at some x); :attr:`ObjectiveProfile.best_values` takes the larger of the two.

    Args:
        kinematics: the arm's task kinematics (constraint frame coordinates for the targets).
        objective: G(θ), e.g. :class:`Manipulability`.
        targets: tip targets y* (N×m) [m], e.g. ``[[x, 0.0] for x in xs]``.
        theta0: starting pose for the first target [rad].
        options: passed to :func:`optimal_configuration`.

    Raises:
        DidNotConvergeError: if the continuation fails at some target.
    """
    chain = kinematics if isinstance(kinematics, SerialChainKinematics) else SerialChainKinematics(kinematics)
    Y = np.atleast_2d(np.asarray(targets, dtype=float))
    if Y.ndim != 2 or Y.shape[1] != chain.m:
        raise ValueError(f"targets must be N×{chain.m}, got shape {Y.shape}")
    rng = np.random.default_rng(seed)
    N = Y.shape[0]
    values = np.empty(N)
    thetas = np.empty((N, chain.n))
    ms_values = np.full(N, np.nan)
    ms_thetas = np.full((N, chain.n), np.nan)
    larger = np.zeros(N, dtype=bool)
    q = np.asarray(theta0, dtype=float)
    for i, y in enumerate(Y):
        res = optimal_configuration(chain, objective, y, q, **options)
        values[i], thetas[i], q = res.objective, res.theta, res.theta
        if num_starts > 0 and check_every > 0 and i % check_every == 0:
            best, best_theta = -np.inf, None
            for _ in range(num_starts):
                start = rng.uniform(-np.pi, np.pi, chain.n)
                try:
                    r = optimal_configuration(chain, objective, y, start, raise_on_failure=False, **options)
                except ValueError:  # a start that passes a singularity
                    continue
                if r.converged and r.objective > best:
                    best, best_theta = r.objective, r.theta
            if best_theta is not None:
                ms_values[i], ms_thetas[i] = best, best_theta
                larger[i] = best > values[i] + rtol * max(1.0, abs(values[i]))
    return ObjectiveProfile(Y, values, thetas, ms_values, larger, ms_thetas)
