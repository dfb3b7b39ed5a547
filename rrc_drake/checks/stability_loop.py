r"""The linearized sampled loop of one controller at one operating point (for :mod:`.stability`).

:class:`LinearLoop` assembles the pieces of :mod:`rrc_drake.checks.stability_model` (the plant sampled
with ZOH, the sensors' delay, the laws about zero error, the map) into the closed-loop matrix of
[x; z; delay buffer], with any subspace's stiffness and damping gains scaled, and its poles.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rrc_drake.checks.stability_model import (
    Lti,
    PlantModel,
    force_law_linear,
    map_jacobians,
    tracking_law_linear,
    tracking_operating_regressor,
)
from rrc_drake.diagrams.loop_parts import MakeCartesianController, MakeMap, MakeNullSpace, MakeObjective
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import OptimalityConstraint
from rrc_drake.scenario.schema import ControllerConfig, Scenario
from rrc_drake.systems.adaptive import AdaptiveConstraintController
from rrc_drake.systems.trajectory import DesiredTrajectory

__all__ = ["GROWTH_TOLERANCE", "LinearLoop", "stable_bound"]

#: Growth rate [1/s] below which a pole counts as stable: ρ ≤ exp(h·GROWTH_TOLERANCE) (1.0001 at 1 ms).
#: Marginal modes sit at 1 by construction (an undamped self-motion where a model-based map cancels the
#: joint damping: a double pole at 1, split to ±1e-5 by round-off), and modes slower than ×e in 10 s are
#: beyond a linearization about rest with the adaptation frozen; the chatter the check is for has
#: |pole| ≫ 1 (e.g. −2.99).
GROWTH_TOLERANCE = 0.1


def stable_bound(period: float) -> float:
    """The largest spectral radius that counts as stable at the sampling ``period`` [s]."""
    return math.exp(period * GROWTH_TOLERANCE)


@dataclasses.dataclass
class _Law:
    subspace: str
    law: object  # a _TrackingLaw or _ForceLaw of rrc_drake.systems.adaptive
    S: np.ndarray  # the law's inputs = S y, y = [θ; θ̇; P]
    sigma0: np.ndarray | None  # σ* of a tracking law (None: force law)


class LinearLoop:
    """The linearized sampled loop of one controller at one operating point (plant model given)."""

    def __init__(self, scenario: Scenario, name: str, theta0: np.ndarray, plant: PlantModel, arm) -> None:
        config: ControllerConfig = scenario.controllers[name]
        frame = scenario.task_frame
        self.plant = plant
        self.period = config.period
        self.delay = int(scenario.sensors.delay_samples)
        n, l_p, l_o, j = theta0.size, frame.l_p, frame.l_o, frame.j
        self.n, self.m, self.j = n, frame.m, j
        kin = TaskKinematics(arm.plant, arm.tip_frame, frame, theta0)
        theta = plant.theta
        J = kin.evaluate(theta).J.copy()
        self.J = J
        self._J_norm = float(np.linalg.norm(J, 2))
        traj = DesiredTrajectory(l_p, j, scenario.trajectory)
        x_d, xdot_d, xddot_d, P_d = traj.sample(0.0)
        ny = 2 * n + j
        Z = np.zeros

        def rows(M: np.ndarray) -> np.ndarray:  # [δs; δṡ] = [M δθ; M δθ̇]
            k = M.shape[0]
            return np.block([[M, Z((k, n)), Z((k, j))], [Z((k, n)), M, Z((k, j))]])

        cart = MakeCartesianController(frame, config)
        laws, F0 = [], []
        for law in cart.laws:
            if law.output_name == "F_p":
                sigma0 = tracking_operating_regressor(law, x_d, xdot_d, xddot_d)
                laws.append(_Law("position", law, rows(J[:l_p]), sigma0))
            elif law.output_name == "F_o":
                zero = np.zeros(l_o)
                sigma0 = tracking_operating_regressor(law, zero, zero, zero)
                laws.append(_Law("orientation", law, rows(J[l_p : l_p + l_o]), sigma0))
            else:
                sigma0 = np.zeros(law.law.p)
                sigma0[0] = 1.0
                S = np.block([[Z((j, 2 * n)), np.eye(j)], [Z((j, n)), J[l_p + l_o :], Z((j, j))]])
                laws.append(_Law("force", law, S, None))
                F0.append(law.law.G0 @ sigma0 + P_d)
                continue
            F0.append(law.law.G0 @ sigma0)
        constraint, F_c0 = None, np.zeros(0)
        if config.map == "constrained":
            objective = MakeObjective(config, kin, theta0)
            constraint = OptimalityConstraint(kin, objective, null_space=MakeNullSpace(config, kin, theta0))
            (law,) = AdaptiveConstraintController(constraint.r, config.constraint, config.period)._laws
            sigma0 = tracking_operating_regressor(law, *(np.zeros(constraint.r),) * 3)
            laws.append(_Law("constraint", law, rows(constraint(theta)[1]), sigma0))
            F_c0 = law.law.G0 @ sigma0
        self.laws = laws
        ftot = MakeMap(config, scenario, kin, arm.effort_limits)

        def torque(q, v, F, F_c):
            Jq = kin.evaluate(q).J
            if constraint is None:
                return ftot.command(Jq, F, q, v)
            return ftot.command(Jq, F, q, v, F_c=F_c, dg_dtheta=constraint(q)[1])

        F0 = np.concatenate(F0) if F0 else np.zeros(0)
        # The laws' integral terms converge to the input that holds the arm (u*, the plant's equilibrium
        # input): T is affine in [F; F_c], so one least-squares step finds it (for JᵀF alone only up to
        # the null space, whose part of u* no F can give: that self-motion is not held).
        _, _, TF, TFc = map_jacobians(torque, theta, F0, F_c0)
        T0 = torque(theta, np.zeros(n), F0, F_c0)
        step = np.linalg.lstsq(np.hstack([TF, TFc]), plant.u_eq - T0, rcond=None)[0]
        F0, F_c0 = F0 + step[: F0.size], F_c0 + step[F0.size :]
        Tq, Tv, TF, TFc = map_jacobians(torque, theta, F0, F_c0)
        self.T_y = np.hstack([Tq, Tv, Z((n, j))])
        self.T_F = np.hstack([TF, TFc])  # the laws' outputs in order: F_p, F_o, F_f, F_c
        self.ny = ny
        self.subspaces = [law.subspace for law in laws]

    def _law_lti(self, law: _Law, scale: tuple[float, float]) -> Lti:
        if law.sigma0 is None:
            return force_law_linear(law.law, self.plant.in_contact, *scale)
        return tracking_law_linear(law.law, law.sigma0, *scale)

    def matrix(self, scales: dict[str, tuple[float, float]] | None = None) -> np.ndarray:
        """The closed-loop matrix of [x; z; delay buffer]; ``scales``: subspace → (K_pp, K_vp) factors."""
        scales = scales or {}
        ltis = [self._law_lti(law, scales.get(law.subspace, (1.0, 1.0))) for law in self.laws]
        nz = sum(b.A.shape[0] for b in ltis)
        A, Bz = np.zeros((nz, nz)), np.zeros((nz, self.ny))
        C = np.zeros((self.T_F.shape[1], nz))
        D = np.zeros((self.T_F.shape[1], self.ny))
        iz = iF = 0
        for b, law in zip(ltis, self.laws, strict=True):
            k, s = b.A.shape[0], b.D.shape[0]
            A[iz : iz + k, iz : iz + k] = b.A
            Bz[iz : iz + k] = b.B @ law.S
            C[iF : iF + s, iz : iz + k] = b.C
            D[iF : iF + s] = b.D @ law.S
            iz, iF = iz + k, iF + s
        Cc, Dc = self.T_F @ C, self.T_y + self.T_F @ D  # T = Cc z + Dc y
        p = self.plant
        nx, d, ny = p.Phi.shape[0], self.delay, self.ny
        N = nx + nz + d * ny
        M = np.zeros((N, N))
        if d == 0:
            M[:nx, :nx] = p.Phi + p.Gamma @ Dc @ p.Cy
            M[:nx, nx : nx + nz] = p.Gamma @ Cc
            M[nx : nx + nz, :nx] = Bz @ p.Cy
            M[nx : nx + nz, nx : nx + nz] = A
            return M
        last = slice(N - ny, N)  # y_{k−d}, what the controller reads at t_k
        M[:nx, :nx] = p.Phi
        M[:nx, nx : nx + nz] = p.Gamma @ Cc
        M[:nx, last] = p.Gamma @ Dc
        M[nx : nx + nz, nx : nx + nz] = A
        M[nx : nx + nz, last] = Bz
        b0 = nx + nz
        M[b0 : b0 + ny, :nx] = p.Cy
        for i in range(1, d):
            M[b0 + i * ny : b0 + (i + 1) * ny, b0 + (i - 1) * ny : b0 + i * ny] = np.eye(ny)
        return M

    def modes(self, scales: dict[str, tuple[float, float]] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The poles and their modes, less the free force axis off the wall (see :meth:`free_force_share`)."""
        w, V = np.linalg.eig(self.matrix(scales))
        if self.plant.in_contact or not self.j:
            return w, V
        keep = np.array([self.free_force_share(V[:, i]) <= 0.5 for i in range(w.size)])
        return w[keep], V[:, keep]

    def free_force_share(self, mode: np.ndarray) -> float:
        """The share of the force rows in the task motion J δθ of a mode (0 for a self-motion).

        Off the wall the force axis has no position feedback (P = 0 until contact): its modes drift toward
        the wall by design (with gravity, slowly) and are not checked there; the start of contact is."""
        dq = mode[: self.n]
        dy = self.J @ dq
        size = np.linalg.norm(dy)
        if size <= 1e-3 * self._J_norm * np.linalg.norm(dq):  # a self-motion (J δθ = 0): no task motion
            return 0.0
        return float(np.linalg.norm(dy[self.m - self.j :]) / size)

    def radius(self, scales: dict[str, tuple[float, float]] | None = None) -> float:
        """ρ = max |pole| (:meth:`modes`)."""
        return float(np.max(np.abs(self.modes(scales)[0])))

    def dominant(self) -> tuple[complex, float]:
        """The dominant pole and its mode's share of δθ in the null space of J (1: pure self-motion)."""
        w, V = self.modes()
        i = int(np.argmax(np.abs(w)))
        dq = V[: self.n, i]
        N = np.eye(self.n) - np.linalg.pinv(self.J) @ self.J
        share = float(np.linalg.norm(N @ dq) / max(np.linalg.norm(dq), 1e-300))
        return complex(w[i]), share

    def largest_stable_scale(
        self, subspace: str, damping_only: bool, limit: float = 1.0, rel_tol: float = 1e-4
    ) -> float | None:
        """The largest factor c ≤ ``limit`` of K_vp (or of K_pp and K_vp; K_vf, K_pf for the force law) of
        ``subspace`` with ρ ≤ stable_bound, the other subspaces' gains unchanged.

        Stable at c = 1: the first c above 1 where the loop turns unstable (doubling up to ``limit``, then a
        bisection on log c to ``rel_tol``), or ``limit`` if it stays stable up to there: the factor by which
        that law's gains can grow (a margin; a window of instability between two doublings is not seen).
        Unstable at c = 1: the largest stable c < 1 (halving, then the bisection), or None if no halving of
        30 finds one (that law's gains alone do not cause it)."""

        def stable(c: float) -> bool:
            return self.radius({subspace: (1.0 if damping_only else c, c)}) <= stable_bound(self.period)

        if stable(1.0):
            lo = 1.0
            while lo < limit:
                hi = min(2.0 * lo, limit)
                if not stable(hi):
                    break
                lo = hi
            else:
                return limit
        else:
            hi = 1.0
            for _ in range(30):
                lo = hi / 2
                if stable(lo):
                    break
                hi = lo
            else:
                return None
        while hi > lo * (1.0 + rel_tol):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        return lo
