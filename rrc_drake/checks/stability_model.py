r"""The sampled closed loop, linearized: plant (ZOH at the controller period), sensors, laws and map.

The pieces of :mod:`rrc_drake.checks.stability`. Everything is a perturbation δ about one operating point
θ* (θ(0), or the start of contact), at rest (θ̇ = 0), with the desired trajectory frozen at t = 0.

**Plant** (the simulated one: its true masses, damping and wall, ``set_arm_parameters`` applied). The
first-order Taylor approximation of the continuous MultibodyPlant + SceneGraph (point contact with the
wall) about x* = [θ*; 0] and the *equilibrium input* u* (the torque with v̇ = 0: gravity, joint damping and
the contact force held), by central differences of the plant's time derivatives. Drake's
``FirstOrderTaylorApproximation`` (AutoDiffXd) fails in contact with the project's wall material (its
``hunt_crossley_dissipation`` property is a double); off contact it agrees with the differences
(tests/test_stability.py). Why u* and not the initial torque: at θ(0) under gravity x* is an equilibrium
for no other input, and the laws' integral terms (d, ∫E_f, the constraint law's d) converge within the
settle time to the torque that holds the arm, so the sampled loop runs about the held pose; the two
linearizations differ by (∂M⁻¹/∂θ)(T − τ_g), the slow "falling arm", not what a per-sample check is for.
The map is linearized at the F* (and F_c*) that give T = u* (one least-squares step: T is affine in F), so
that the geometric stiffness (∂Jᵀ/∂θ)F* is that of the held pose. Then ``DiscreteTimeApproximation``
(exact zero-order hold at the period h): x_{k+1} = Φ x_k + Γ T_k. The contact force P is measured by the
project's ``ContactForceSensor`` on the plant's contact results; ∂P/∂x (the wall's stiffness along the
tip's normal motion) by central differences of that measurement. ``sensors.delay_samples`` = d adds a
shift register: the controller at t_k reads y_{k−d}. The start of contact puts the tip on the wall pressed
to P = P_d(0), the force law's zero-error point (P = k·depth: the same stiffness as at the surface).

**Sensors and map** (the controller's own kinematics, J at θ*): δy = J δθ, δẏ = J δθ̇ (ẏ = J θ̇ at θ̇ = 0),
ż the force rows of ẏ, δψ = (∂g/∂θ) δθ, δψ̇ = (∂g/∂θ) δθ̇. The F→T map T = map(θ, θ̇, F, F_c) of the run
(the same map system, so (16), (18) and the model-based (8), (15), (27), with gravity compensation and the
effort-limit clip, through their controller model) is linearized by central differences about
(θ*, 0, F*, F_c*). A future map (a baseline) needs only its
``command(J, F, q, v, **extra)``.

**Laws (4), (5), (19)**, exactly discrete (their forward-Euler sums are the implementation). Each gain is
G_k = G(0) + k1 ⊙ I_k + k2 ⊙ r_k σ_kᵀ, u_k = G_k σ_k, I_{k+1} = λ I_k + h r_k σ_kᵀ (λ = 1 − hσ_L). About zero
error (r* = 0, I* = 0, so the operating regressor σ* = [1; 0; 0; y_d; ẏ_d; ÿ_d] for (4)/(19) and
[1; 0; 0; 0] for (5) at rest), the first-order terms are::

    δu = G(0) δσ + (k1 ⊙ δI) σ* + (k2 ⊙ δr σ*ᵀ) σ*,     δI_{k+1} = λ δI_k + h δr σ*ᵀ

The gains on the error regressors (K_pp, K_vp, K_I, K_pf, K_vf) have σ*_b = 0 in their columns: their
adaptation r·sᵀ is second order in the errors and drops out, leaving their initial values. The columns
with σ*_b ≠ 0 (d, with regressor 1; C, B, A multiplying x_d, ẋ_d, ẍ_d) stay, and they combine into one
state per row, w_a = Σ_b k1_b σ*_b δI_ab, with

    w_{k+1} = λ w_k + h κ1 δr_k,   δu = G(0) δσ + w_k + κ2 δr_k,   κ_i = Σ_b k_i,b σ*_b²
            = δ_i + k_i(C)‖y_d‖² + k_i(B)‖ẏ_d‖² + k_i(A)‖ÿ_d‖²

i.e. an integral action of gain κ1 and a proportional one of gain κ2 on r = W_p E + W_v Ė (for the force law
r = W_pf E_f + W_If ∫E_f, whose ∫E_f is a state). Linearizing about zero error leaves out the gain changes
that a large initial error drives (e.g. the 10 N force error of a tip above the table); they are the
nonlinear part of the law, not checked here. A law with κ1 = 0 has no w; off the wall (∂P/∂x = 0) the
force law's states are driven by no plant signal (an open loop, eigenvalue 1) and are left out, its −K_vf ż
damping stays.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.plant.arm_and_wall import AddArmAndWall, ArmAndWall
from rrc_drake.plant.arm_model import set_arm_parameters
from rrc_drake.scenario.schema import Scenario, wall_surface_coordinates
from rrc_drake.systems.sensors import ContactForceSensor
from rrc_drake.systems.trajectory import DesiredTrajectory

#: Central-difference steps: joint angle [rad], joint rate [rad/s], Cartesian input [N, N·m].
FD_Q, FD_V, FD_F = 1e-6, 1e-6, 1e-3
#: The first depth [m] tried for the start of contact (then scaled to P = P_d).
CONTACT_DEPTH = 1e-6


@dataclasses.dataclass
class Lti:
    """A discrete linear block: z_{k+1} = A z_k + B u_k, y_k = C z_k + D u_k."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


@dataclasses.dataclass
class PlantModel:
    """The simulated plant about x* = [θ*; 0], sampled (ZOH): x⁺ = Φ x + Γ T; measured [θ; θ̇; P] = Cy x."""

    theta: np.ndarray
    Phi: np.ndarray
    Gamma: np.ndarray
    Cy: np.ndarray
    u_eq: np.ndarray
    in_contact: bool
    H_inv: np.ndarray
    """∂v̇/∂T = H⁻¹ of the simulated plant at θ* (the inertia of the gain advice: docs/stability.md)."""


class PlantLinearizer:
    """The simulated plant + wall of ``scenario`` (a private diagram), linearized at any θ."""

    def __init__(self, scenario: Scenario, period: float) -> None:
        builder = DiagramBuilder()
        self.arm: ArmAndWall = AddArmAndWall(builder, scenario.plant)
        plant = self.arm.plant
        self.n = plant.num_velocities()
        builder.ExportInput(plant.get_actuation_input_port(self.arm.model_instance), "T")
        builder.ExportOutput(plant.get_state_output_port(self.arm.model_instance), "x")
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        set_arm_parameters(plant, self.plant_context, scenario.plant)
        frame = scenario.task_frame
        self.j = frame.j
        self.sensor = ContactForceSensor(plant, self.arm.tip_body, frame) if frame.j else None
        self.period = period

    def force(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """P (j) [N] at the state [q; v], from the plant's contact results."""
        if self.sensor is None:
            return np.zeros(0)
        plant, ctx = self.arm.plant, self.plant_context
        plant.SetPositions(ctx, self.arm.model_instance, q)
        plant.SetVelocities(ctx, self.arm.model_instance, v)
        return self.sensor.measure(plant.get_contact_results_output_port().Eval(ctx))

    def derivatives(self, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """ẋ = f(x, u) of the continuous plant at x = [q; v] and actuation u."""
        plant, ctx = self.arm.plant, self.plant_context
        plant.SetPositions(ctx, self.arm.model_instance, q)
        plant.SetVelocities(ctx, self.arm.model_instance, v)
        self.diagram.get_input_port(0).FixValue(self.context, u)
        return self.diagram.EvalTimeDerivatives(self.context).CopyToVector()

    def continuous(self, theta: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A = ∂f/∂x, B = ∂f/∂u at ([θ; 0], u), central differences (module docstring: why not AutoDiff)."""
        n = self.n
        x0 = np.concatenate([theta, np.zeros(n)])

        def f(x: np.ndarray, uu: np.ndarray) -> np.ndarray:
            return self.derivatives(x[:n], x[n:], uu)

        A = np.empty((2 * n, 2 * n))
        for i in range(2 * n):
            e = np.zeros(2 * n)
            e[i] = FD_Q if i < n else FD_V
            A[:, i] = (f(x0 + e, u) - f(x0 - e, u)) / (2 * e[i])
        B = np.empty((2 * n, n))
        for i in range(n):  # f is affine in u: a unit step is exact
            e = np.zeros(n)
            e[i] = 1.0
            B[:, i] = (f(x0, u + e) - f(x0, u - e)) / 2.0
        return A, B

    def linearize(self, theta: np.ndarray) -> PlantModel:
        """Φ, Γ (ZOH at the period) about [θ; 0] and the equilibrium input, and ∂P/∂x there."""
        n = self.n
        zero = np.zeros(n)
        _, B = self.continuous(theta, zero)
        # v̇ is affine in u: u* = −B_v⁺ v̇(u = 0) holds the arm (gravity, damping, contact) at rest.
        u_eq = -np.linalg.lstsq(B[n:], self.derivatives(theta, zero, zero)[n:], rcond=None)[0]
        A, B = self.continuous(theta, u_eq)
        sampled = DiscreteTimeApproximation(
            LinearSystem(A, B, np.eye(2 * n), np.zeros((2 * n, n))), self.period
        )
        dP = np.zeros((self.j, 2 * n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = FD_Q
            dP[:, i] = (self.force(theta + e, zero) - self.force(theta - e, zero)) / (2 * FD_Q)
            e[i] = FD_V
            dP[:, n + i] = (self.force(theta, e) - self.force(theta, -e)) / (2 * FD_V)
        Cy = np.vstack([np.eye(2 * n), dP])
        in_contact = bool(self.j) and bool(np.any(self.force(theta, zero) > 0.0))
        return PlantModel(theta.copy(), sampled.A(), sampled.B(), Cy, u_eq, in_contact, B[n:].copy())

    def contact_start(self, scenario: Scenario, kin: TaskKinematics, theta0: np.ndarray) -> np.ndarray:
        """θ with the tip on the wall pressed to P = P_d(0), the other task coordinates those of θ(0).

        The force law's zero-error point (about which the laws are linearized); the wall's stiffness k is
        the same from the surface on (P = k·depth), so this is the contact the tip meets. Newton steps on
        y_C with the controller's kinematics, the depth from the measured P.

        Raises:
            ValueError: if no contact is found there (a wall the tip cannot reach from θ(0)).
        """
        zero = np.zeros(self.n)
        frame = scenario.task_frame
        P_d = DesiredTrajectory(frame.l_p, frame.j, scenario.trajectory).P_d(0.0)
        target = kin.evaluate(theta0).y.copy()
        l = frame.l_p + frame.l_o
        surface = wall_surface_coordinates(scenario)
        depth = np.full(frame.j, CONTACT_DEPTH)
        theta = theta0.copy()
        for _ in range(6):
            target[l:] = surface + depth
            for _ in range(6):
                k = kin.evaluate(theta)
                theta = theta + np.linalg.lstsq(k.J, target - k.y, rcond=None)[0]
            P = self.force(theta, zero)
            if not np.all(P > 0.0):
                depth = depth * 10.0
                continue
            depth = depth * np.maximum(P_d, 1e-9) / P  # P = k·depth
        if not np.all(self.force(theta, zero) > 0.0):
            raise ValueError("no contact with the wall near θ(0) (the tip does not reach it)")
        return theta


# ----------------------------------------------------------------------------------------------------------
# Laws
# ----------------------------------------------------------------------------------------------------------


def _kappas(law, sigma0: np.ndarray) -> tuple[float, float]:
    """κ1, κ2 = Σ_b k1_b σ*_b², Σ_b k2_b σ*_b² (module docstring)."""
    s2 = sigma0 * sigma0
    return float(law.k1 @ s2), float(law.k2 @ s2)


def tracking_law_linear(
    tracking, sigma0: np.ndarray, stiffness_scale: float = 1.0, damping_scale: float = 1.0
) -> Lti:
    """Law (4)/(19) about zero error: inputs [δy; δẏ] (2·size), output δu (size); state w if κ1 > 0.

    δu = −K_pp δy − K_vp δẏ + w + κ2 r,  r = −(W_p δy + W_v δẏ),  w⁺ = λ w + h κ1 r (module docstring).
    ``stiffness_scale``, ``damping_scale`` multiply K_pp(0), K_vp(0) (the stability check's gain search).
    """
    law, s = tracking.law, tracking.size
    cols = law.column_slices()
    K_p = stiffness_scale * law.G0[:, cols["K_pp"]]
    K_v = damping_scale * law.G0[:, cols["K_vp"]]
    k1, k2 = _kappas(law, sigma0)
    R = -np.hstack([tracking.W_p * np.eye(s), tracking.W_v * np.eye(s)])  # r = R [δy; δẏ]
    D = -np.hstack([K_p, K_v]) + k2 * R
    if k1 == 0.0:
        return Lti(np.zeros((0, 0)), np.zeros((0, 2 * s)), np.zeros((s, 0)), D)
    return Lti(law.decay * np.eye(s), law.h * k1 * R, np.eye(s), D)


def force_law_linear(
    force, in_contact: bool, stiffness_scale: float = 1.0, damping_scale: float = 1.0
) -> Lti:
    """Law (5) about zero error: inputs [δP; δż] (2j), output δF_f (j); states [∫E_f; w] in contact.

    X⁺ = X − h δP, r = W_If X − W_pf δP, w⁺ = λ w + h κ1 r,
    δF_f = K_I X + w + κ2 r − K_pf δP − K_vf δż (σ* = [1; 0; 0; 0]: κ = δ of d_f).
    ``stiffness_scale``, ``damping_scale`` multiply K_pf(0), K_vf(0).
    """
    law, j = force.law, force.size
    cols = law.column_slices()
    K_I = law.G0[:, cols["K_I"]]
    K_pf = stiffness_scale * law.G0[:, cols["K_pf"]]
    K_vf = damping_scale * law.G0[:, cols["K_vf"]]
    sigma0 = np.zeros(law.p)
    sigma0[0] = 1.0
    k1, k2 = _kappas(law, sigma0)
    I, Z = np.eye(j), np.zeros((j, j))
    D = np.hstack([-(K_pf + k2 * force.W_pf * I), -K_vf])
    if not in_contact:
        return Lti(np.zeros((0, 0)), np.zeros((0, 2 * j)), np.zeros((j, 0)), D)
    h = law.h
    A = np.block([[I, Z], [h * k1 * force.W_If * I, law.decay * I]])
    B = np.block([[-h * I, Z], [-h * k1 * force.W_pf * I, Z]])
    C = np.hstack([K_I + k2 * force.W_If * I, I])
    if k1 == 0.0:  # w is not driven: keep ∫E_f only
        A, B, C = A[:j, :j], B[:j], C[:, :j]
    return Lti(A, B, C, D)


def tracking_operating_regressor(
    tracking, y_d: np.ndarray, ydot_d: np.ndarray, yddot_d: np.ndarray
) -> np.ndarray:
    """σ* = [1; E = 0; Ė = 0; y_d; ẏ_d; ÿ_d] of law (4)/(19) at zero error."""
    s = tracking.size
    return np.concatenate([[1.0], np.zeros(2 * s), y_d, ydot_d, yddot_d])


# ----------------------------------------------------------------------------------------------------------
# Map
# ----------------------------------------------------------------------------------------------------------


def map_jacobians(torque, q: np.ndarray, F: np.ndarray, F_c: np.ndarray) -> tuple[np.ndarray, ...]:
    """∂T/∂θ, ∂T/∂θ̇, ∂T/∂F, ∂T/∂F_c of ``torque(q, v, F, F_c)`` at (q, 0, F, F_c), central differences."""
    n = q.size
    v = np.zeros(n)
    args = [q, v, F, F_c]
    steps = (FD_Q, FD_V, FD_F, FD_F)
    out = []
    for a, step in enumerate(steps):
        cols = []
        for i in range(args[a].size):
            plus, minus = [x.copy() for x in args], [x.copy() for x in args]
            plus[a][i] += step
            minus[a][i] -= step
            cols.append((torque(*plus) - torque(*minus)) / (2 * step))
        out.append(np.column_stack(cols) if cols else np.zeros((n, 0)))
    return tuple(out)
