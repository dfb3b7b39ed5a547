"""F→T maps: step 2 of the paper's partition, the Cartesian control input F [N] to joint torques T [N·m].

Symbols (paper eqs (3a), (3b), (7)): J the task Jacobian in the constraint frame C (m×n) [m/rad], H the joint
inertia matrix (n×n) [kg·m²], V_cc the Coriolis/centripetal torques (n,) [N·m], V_f the viscous friction
torques (n,) [N·m], G the gravity torques (n,) [N·m] (all with the signs of (3a):
T = H θ̈ + V_cc + V_f + G + J_fᵀP), and ::

    Λ = (J H⁻¹ Jᵀ)⁻¹                     task-space inertia (m×m) [kg]
    M = Λ J H⁻¹                          the T→F map (7), F = M T (m×n) [1/m]
    N_H = I − Jᵀ Λ J H⁻¹                 projects torques into the null space of J H⁻¹ (M N_H = 0)

The maps (docs/paper.md), each satisfying M T = F:

- (16) T = JᵀF                                         model-free, the paper's proposed map
- (18) T = JᵀF + ρ (∂g/∂θ)ᵀ F_c                         model-free, ρ ≥ 0; ρ = 0 is (16)
- (8)  T = H⁻¹Jᵀ (J H⁻² Jᵀ)⁻¹ J H⁻¹ Jᵀ F = M⁺F           model-based, minimum ‖T‖
- (15) T = JᵀF + N_H (V_f + G)                          model-based, minimum kinetic energy
- (27) T = JᵀF + N_H (V_cc + V_f + G)                   model-based, weighted pseudoinverse (WP); the
  paper's (27) has G = 0 (its planar arm has no gravity torques); including G keeps (26) exact otherwise.

With H⁻¹Jᵀ = X (n×m, one linear solve) every map needs only m×m solves: Λ⁻¹ = J X, J H⁻² Jᵀ = XᵀX.

The LeafSystems (one per map, sharing :class:`FTMapSystem`) have inputs ``F`` (m) and ``joint_state``
(2n, [θ; θ̇]); :class:`ConstrainedMap` also ``F_c`` (r) and ``dg_dtheta`` (r·n, row-major r×n); the output
``T`` (n) depends on the input ports only, so Drake recomputes it only when an input changes (the diagram
feeds the maps from sampled signals, so T is held between controller samples). The Jacobian comes from a
:class:`~rrc_drake.kinematics.TaskKinematics`. The model-based maps (8), (15), (27) also take a *controller
plant* (their own MultibodyPlant of the arm, no wall), from which H = CalcMassMatrix, V_cc = CalcBiasTerm,
G = −CalcGravityGeneralizedForces, and V_f = c ⊙ θ̇ with c the joints' damping [N·m·s/rad] (added here
because Drake's bias term omits joint damping). docs/frames-and-signs.md: the paper's gravity is along −y,
orthogonal to the plane; a controller plant left at Drake's default gravity (−z, in the plane) gives G ≠ 0.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, InputPort, LeafSystem

from rrc_drake.kernels import maps as kernels
from rrc_drake.kinematics import TaskKinematics

# ---------------------------------------------------------------------------------------------------------
# Input checks.
# ---------------------------------------------------------------------------------------------------------


def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of the vector x is finite.

    x·x is one cheap call and is finite when every entry is (a non-finite entry makes it NaN or inf); the
    exact entry-wise test runs only when it is not (also when x·x merely overflows, so the answer is exact).
    """
    return math.isfinite(x.dot(x)) or bool(np.isfinite(x).all())


def _vector(name: str, x: np.ndarray, size: int | None = None) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or (size is not None and x.shape[0] != size):
        want = f"a vector of size {size}" if size is not None else "a vector"
        raise ValueError(f"{name} must be {want}, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def _jacobian(J: np.ndarray) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] > J.shape[1] or J.shape[0] < 1:
        raise ValueError(f"the Jacobian J must be m×n with 1 ≤ m ≤ n, got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("the Jacobian J must be finite")
    return J


def _inertia(H: np.ndarray, n: int) -> np.ndarray:
    H = np.asarray(H, dtype=float)
    if H.shape != (n, n):
        raise ValueError(f"the inertia matrix H must be {n}×{n} (n×n), got shape {H.shape}")
    if not np.all(np.isfinite(H)):
        raise ValueError("the inertia matrix H must be finite")
    return H


def _inputs(J: np.ndarray, H: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    J = _jacobian(J)
    return J, _inertia(H, J.shape[1]), _vector("F", F, J.shape[0])


def _X_and_Linv(J: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """X = H⁻¹Jᵀ (n×m) and Λ⁻¹ = J H⁻¹ Jᵀ (m×m)."""
    try:
        X = np.linalg.solve(H, J.T)
    except np.linalg.LinAlgError as err:
        raise ValueError("the inertia matrix H is singular") from err
    return X, J @ X


def _solve_m(A: np.ndarray, b: np.ndarray, what: str) -> np.ndarray:
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError as err:
        raise ValueError(f"{what} is singular: J has lost rank (the arm is at a singularity)") from err


# ---------------------------------------------------------------------------------------------------------
# The plain maps.
# ---------------------------------------------------------------------------------------------------------


def task_space_inertia(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Λ = (J H⁻¹ Jᵀ)⁻¹ (m×m) [kg], the task-space inertia of (3b) and (7)."""
    J = _jacobian(J)
    _, Linv = _X_and_Linv(J, _inertia(H, J.shape[1]))
    return _solve_m(Linv, np.eye(J.shape[0]), "J H⁻¹ Jᵀ")


def force_map_matrix(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    """M = Λ J H⁻¹ = (J H⁻¹ Jᵀ)⁻¹ J H⁻¹ (m×n), the T→F map (7): F = M T."""
    J = _jacobian(J)
    X, Linv = _X_and_Linv(J, _inertia(H, J.shape[1]))
    return _solve_m(Linv, X.T, "J H⁻¹ Jᵀ")  # J H⁻¹ = Xᵀ since H = Hᵀ


def jacobian_transpose_torque(J: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(16) T = JᵀF [N·m]. Model-free: the paper's proposed map (approximate minimum kinetic energy)."""
    J = _jacobian(J)
    T = np.empty(J.shape[1])
    kernels.jacobian_transpose(J, _vector("F", F, J.shape[0]), T)
    return T


def constrained_torque(
    J: np.ndarray, F: np.ndarray, dg_dtheta: np.ndarray, F_c: np.ndarray, rho: float
) -> np.ndarray:
    """(18) T = JᵀF + ρ (∂g/∂θ)ᵀ F_c [N·m]. Model-free.

    Args:
        J: task Jacobian (m×n).
        F: Cartesian control input (m,).
        dg_dtheta: the constraint Jacobian ∂g/∂θ (r×n).
        F_c: the constraint control input (19) (r,).
        rho: ρ ≥ 0, the weight of constraint tracking against dynamic response (ρ = 0 gives (16)).
    """
    J = _jacobian(J)
    F = _vector("F", F, J.shape[0])
    rho = float(rho)
    if not (np.isfinite(rho) and rho >= 0.0):
        raise ValueError(f"rho (ρ) must be finite and ≥ 0, got {rho!r}")
    dg = np.asarray(dg_dtheta, dtype=float)
    if dg.ndim != 2 or dg.shape[1] != J.shape[1]:
        raise ValueError(f"dg_dtheta (∂g/∂θ) must be r×{J.shape[1]} (r×n), got shape {dg.shape}")
    if not np.all(np.isfinite(dg)):
        raise ValueError("dg_dtheta (∂g/∂θ) must be finite")
    F_c = _vector("F_c", F_c, dg.shape[0])
    T = np.empty(J.shape[1])
    kernels.constrained(J, F, np.ascontiguousarray(dg), F_c, rho, T)
    return T


# The model-based maps (8), (15), (27) run as compiled kernels (rrc_drake.kernels.maps), shared by the plain
# functions below and by the map systems. Arguments: J (m×n), H (n×n), F (m), the model's V_cc, V_f, G (n).

KERNEL_FAILURES = {
    1: "the inertia matrix H is singular or not positive definite",
    2: "J H⁻¹ Jᵀ is singular: J has lost rank (the arm is at a singularity)",
    3: "J H⁻² Jᵀ is singular: J has lost rank (the arm is at a singularity)",
}


def _checked(status: int, T: np.ndarray) -> np.ndarray:
    if status:
        raise ValueError(KERNEL_FAILURES[status])
    return T


def _min_torque(J, H, F, V_cc=None, V_f=None, G=None) -> np.ndarray:  # (8)
    T = np.empty(J.shape[1])
    return _checked(kernels.min_torque(J, H, F, T), T)


def _min_kinetic_energy(J, H, F, V_cc, V_f, G) -> np.ndarray:  # (15)
    T = np.empty(J.shape[1])
    return _checked(kernels.null_space_compensation(J, H, F, V_f + G, T), T)


def _weighted_pseudoinverse(J, H, F, V_cc, V_f, G) -> np.ndarray:  # (27)
    T = np.empty(J.shape[1])
    return _checked(kernels.null_space_compensation(J, H, F, V_cc + V_f + G, T), T)


def min_torque_torque(J: np.ndarray, H: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(8) T = H⁻¹Jᵀ (J H⁻² Jᵀ)⁻¹ J H⁻¹ Jᵀ F [N·m], the minimum-norm T with M T = F (= M⁺F). Model-based (H).

    With X = H⁻¹Jᵀ: T = X (XᵀX)⁻¹ (J X) F.
    """
    J, H, F = _inputs(J, H, F)
    return _min_torque(J, H, F)


def min_kinetic_energy_torque(
    J: np.ndarray, H: np.ndarray, F: np.ndarray, V_f: np.ndarray, G: np.ndarray
) -> np.ndarray:
    """(15) T = JᵀF + [I − JᵀΛJH⁻¹](V_f + G) [N·m], exact minimum kinetic energy. Model-based (H, V_f, G)."""
    J, H, F = _inputs(J, H, F)
    n = J.shape[1]
    return _min_kinetic_energy(J, H, F, None, _vector("V_f", V_f, n), _vector("G", G, n))


def weighted_pseudoinverse_torque(
    J: np.ndarray,
    H: np.ndarray,
    F: np.ndarray,
    V_cc: np.ndarray,
    V_f: np.ndarray,
    G: np.ndarray | None = None,
) -> np.ndarray:
    """(27) T = JᵀF + [I − JᵀΛJH⁻¹](V_cc + V_f + G) [N·m], the WP comparison map.

    Model-based (H, V_cc, V_f, G).

    It makes the joint acceleration the inertia-weighted pseudoinverse solution (26),
    θ̈ = H⁻¹JᵀΛ[ÿ − J̇θ̇]. The paper's (27) has G = 0 (``G=None``).
    """
    J, H, F = _inputs(J, H, F)
    n = J.shape[1]
    G = np.zeros(n) if G is None else _vector("G", G, n)
    return _weighted_pseudoinverse(J, H, F, _vector("V_cc", V_cc, n), _vector("V_f", V_f, n), G)


def weighted_pseudoinverse_acceleration(
    J: np.ndarray, H: np.ndarray, task_acceleration: np.ndarray
) -> np.ndarray:
    """(26) θ̈ = H⁻¹JᵀΛ[ÿ − J̇θ̇] [rad/s²], given ÿ − J̇θ̇ (m,) [m/s²]."""
    J = _jacobian(J)
    H = _inertia(H, J.shape[1])
    a = _vector("ÿ − J̇θ̇", task_acceleration, J.shape[0])
    X, Linv = _X_and_Linv(J, H)
    return X @ _solve_m(Linv, a, "J H⁻¹ Jᵀ")


# ---------------------------------------------------------------------------------------------------------
# LeafSystems.
# ---------------------------------------------------------------------------------------------------------


class ControllerModel:
    """The dynamic model terms of (3a) from a controller plant (the arm alone, its own private context).

    H = CalcMassMatrix [kg·m²], V_cc = CalcBiasTerm [N·m] (Coriolis/centripetal, the sign of (3a)),
    G = −CalcGravityGeneralizedForces [N·m], V_f = c ⊙ θ̇ [N·m] with c the joints' default damping
    [N·m·s/rad] (Drake's bias term omits joint damping).
    """

    def __init__(self, plant: MultibodyPlant, configure=None) -> None:
        """Args:
        plant: the controller plant (finalized).
        configure: ``configure(plant, context)`` sets the model's parameters in its private context (e.g.
            :func:`~rrc_drake.plant.arm_model.set_arm_parameters`: the masses the controller believes in).
        """
        if not plant.is_finalized():
            raise ValueError("the controller plant must be finalized")
        self.plant = plant
        self.n = plant.num_velocities()
        if plant.num_positions() != self.n:
            raise ValueError(
                f"the controller plant must have one-dof joints only, got {plant.num_positions()} positions "
                f"and {self.n} velocities"
            )
        c = np.zeros(self.n)
        for i in plant.GetJointIndices():
            joint = plant.get_joint(i)
            if joint.num_velocities() > 0:
                c[joint.velocity_start() : joint.velocity_start() + joint.num_velocities()] = (
                    joint.default_damping_vector()
                )
        self.damping = c
        self._context = plant.CreateDefaultContext()
        if configure is not None:
            configure(plant, self._context)

    @property
    def context(self) -> Context:
        """The controller plant's own Context, with the model's parameters (``configure``) applied: what the
        compiled dynamics kernel's constants are read from (:mod:`rrc_drake.systems.dynamics_model`)."""
        return self._context

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(H (n×n), V_cc (n,), V_f (n,), G (n,)) at θ = q, θ̇ = v."""
        plant, ctx = self.plant, self._context
        plant.SetPositionsAndVelocities(ctx, np.concatenate((q, v)))
        H = plant.CalcMassMatrix(ctx)
        V_cc = plant.CalcBiasTerm(ctx)
        G = -plant.CalcGravityGeneralizedForces(ctx)
        return H, V_cc, self.damping * v, G

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(θ) (n,) [N·m], the torque that holds the arm still against gravity (the sign of (3a))."""
        self.plant.SetPositions(self._context, q)
        return -self.plant.CalcGravityGeneralizedForces(self._context)


def saturate(T: np.ndarray, limits: np.ndarray | None) -> np.ndarray:
    """T clipped to ±limits [N·m] per joint (the actuators' effort limits; None: no limits)."""
    if limits is None:
        return T
    out = np.empty_like(T)
    kernels.saturate(T, limits, out)
    return out


class FTMapSystem(LeafSystem):
    """Base of the F→T map systems: inputs ``F`` (m), ``joint_state`` (2n, [θ; θ̇]); output ``T`` (n) [N·m].

    T depends on the input ports only (``prerequisites_of_calc={all_input_ports_ticket()}``), so it is
    recomputed only when an input changes. Subclasses implement :meth:`torque`, the map's equation;
    :meth:`command` is what the output port gives and other systems (the fused control system) call: the
    map's torque, plus the model's gravity torque where ``gravity_model`` is given (``gravity_compensation``:
    model-based, for comparison), clipped to the actuators' effort limits (as the plant's actuators clip).

    Args:
        kinematics: the task kinematics (J).
        effort_limits: the actuators' effort limits (n,) [N·m], or None; infinite entries do not clip.
        gravity_model: the controller plant's model, whose gravity torque G(θ) is added; None: no term.
    """

    def __init__(
        self,
        kinematics: TaskKinematics,
        effort_limits: np.ndarray | None = None,
        gravity_model: ControllerModel | None = None,
    ) -> None:
        super().__init__()
        self.kinematics = kinematics
        self.n = kinematics.n
        self.m = kinematics.m
        limits = None if effort_limits is None else np.asarray(effort_limits, dtype=float)
        if limits is not None and (limits.shape != (self.n,) or not np.all(limits > 0)):
            raise ValueError(
                f"effort_limits must be {self.n} positive numbers (or +inf), got {effort_limits!r}"
            )
        self.effort_limits = None if limits is None or np.all(np.isinf(limits)) else limits
        if gravity_model is not None and gravity_model.n != self.n:
            raise ValueError(f"the gravity model has {gravity_model.n} joints, the kinematics {self.n}")
        self.gravity_model = gravity_model
        self._F = self.DeclareVectorInputPort(name="F", size=self.m)
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * self.n)
        self._declare_extra_inputs()
        self._T = self.DeclareVectorOutputPort(
            name="T",
            size=self.n,
            calc=self._calc_T,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _declare_extra_inputs(self) -> None:
        """Hook for maps with more inputs (declared before the output)."""

    def _read(self, port: InputPort, name: str, context: Context) -> np.ndarray:
        x = port.Eval(context)
        if not all_finite(x):
            raise ValueError(f"{self.get_name()}: input {name!r} must be finite, got {x}")
        return x

    def _calc_T(self, context: Context, output: BasicVector) -> None:
        F = self._read(self._F, "F", context)
        x = self._read(self._joint_state, "joint_state", context)
        n = self.n
        q, v = x[:n], x[n:]
        J = self.kinematics.evaluate(q).J  # shared with the sensor at θ_k (memoized): read only
        output.SetFromVector(self.command(J, F, q, v, **self._extra_inputs(context)))

    def _extra_inputs(self, context: Context) -> dict[str, np.ndarray]:
        """Hook: the values of the extra input ports, as keyword arguments of :meth:`torque`."""
        return {}

    def command(self, J: np.ndarray, F: np.ndarray, q: np.ndarray, v: np.ndarray, **extra) -> np.ndarray:
        """The applied torque: :meth:`torque` [+ G(θ) of the gravity model], clipped to the effort limits."""
        T = self.torque(J, F, q, v, **extra)
        if self.gravity_model is not None:
            T = T + self.gravity_model.gravity(q)
        return saturate(T, self.effort_limits)

    def torque(self, J: np.ndarray, F: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class JacobianTransposeMap(FTMapSystem):
    """(16) T = JᵀF. Model-free (kinematics only): the paper's proposed map."""

    def torque(self, J: np.ndarray, F: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        T = np.empty(self.n)
        kernels.jacobian_transpose(J, F, T)
        return T


class ConstrainedMap(FTMapSystem):
    """(18) T = JᵀF + ρ (∂g/∂θ)ᵀ F_c. Model-free (kinematics only).

    Extra inputs ``F_c`` (r) and ``dg_dtheta`` (r·n, ∂g/∂θ row-major r×n), r = n − m by default.

    Args:
        kinematics: the task kinematics (J).
        rho: ρ ≥ 0 (the paper's Simulation 2 uses 0.1; ρ = 0 gives (16)).
        num_constraints: r, the size of g (default n − m, as for g = A ∂G/∂θ).
    """

    def __init__(
        self, kinematics: TaskKinematics, rho: float, num_constraints: int | None = None, **limits
    ) -> None:
        rho = float(rho)
        if not (np.isfinite(rho) and rho >= 0.0):
            raise ValueError(f"rho (ρ) must be finite and ≥ 0, got {rho!r}")
        r = kinematics.n - kinematics.m if num_constraints is None else int(num_constraints)
        if r < 1:
            raise ValueError(f"the number of constraints r must be ≥ 1, got {r}")
        self.rho = rho
        self.r = r
        super().__init__(kinematics, **limits)

    def _declare_extra_inputs(self) -> None:
        self._F_c = self.DeclareVectorInputPort(name="F_c", size=self.r)
        self._dg = self.DeclareVectorInputPort(name="dg_dtheta", size=self.r * self.n)

    def _extra_inputs(self, context: Context) -> dict[str, np.ndarray]:
        return {
            "F_c": self._read(self._F_c, "F_c", context),
            "dg_dtheta": self._read(self._dg, "dg_dtheta", context).reshape(self.r, self.n),
        }

    def torque(  # type: ignore[override]
        self,
        J: np.ndarray,
        F: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        F_c: np.ndarray | None = None,
        dg_dtheta: np.ndarray | None = None,
    ) -> np.ndarray:
        """(18) with ∂g/∂θ (r×n) and F_c (r) at the same sample."""
        T = np.empty(self.n)
        kernels.constrained(J, F, dg_dtheta, F_c, self.rho, T)
        return T


class _ModelBasedMap(FTMapSystem):
    """A map that uses the dynamic model through its own controller plant (see :class:`ControllerModel`)."""

    def __init__(
        self, kinematics: TaskKinematics, controller_plant: MultibodyPlant, configure=None, **limits
    ) -> None:
        self.model = ControllerModel(controller_plant, configure)
        if self.model.n != kinematics.n:
            raise ValueError(
                f"the controller plant has {self.model.n} velocities, the kinematics {kinematics.n} joints"
            )
        super().__init__(kinematics, **limits)

    def torque(self, J: np.ndarray, F: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        H, V_cc, V_f, G = self.model.terms(q, v)
        return self._kernel(J, H, F, V_cc, V_f, G)

    #: The equation's kernel (module level, shared with the plain function).
    _kernel = None


class MinTorqueMap(_ModelBasedMap):
    """(8) T = H⁻¹Jᵀ(JH⁻²Jᵀ)⁻¹JH⁻¹JᵀF, minimum ‖T‖. Model-based: uses H from the controller plant."""

    _kernel = staticmethod(_min_torque)


class MinKineticEnergyMap(_ModelBasedMap):
    """(15) T = JᵀF + [I − JᵀΛJH⁻¹](V_f + G). Model-based: uses H, V_f, G from the controller plant."""

    _kernel = staticmethod(_min_kinetic_energy)


class WeightedPseudoinverseMap(_ModelBasedMap):
    """(27) T = JᵀF + [I − JᵀΛJH⁻¹](V_cc + V_f + G), the WP comparison map. Model-based: H, V_cc, V_f, G.

    The paper's (27) is written for G = 0 (gravity orthogonal to the plane); with this project's gravity
    (docs/frames-and-signs.md) the controller plant gives G = 0 and the two agree.
    """

    _kernel = staticmethod(_weighted_pseudoinverse)


#: The map systems by name (:func:`map_system`).
MAP_SYSTEMS: dict[str, type[FTMapSystem]] = {
    "jacobian_transpose": JacobianTransposeMap,
    "constrained": ConstrainedMap,
    "min_torque": MinTorqueMap,
    "min_kinetic_energy": MinKineticEnergyMap,
    "weighted_pseudoinverse": WeightedPseudoinverseMap,
}


def map_system(
    name: str,
    kinematics: TaskKinematics,
    *,
    controller_plant: MultibodyPlant | None = None,
    rho: float = 0.0,
    effort_limits: np.ndarray | None = None,
    gravity_compensation: bool = False,
    configure=None,
) -> FTMapSystem:
    """The F→T map system called ``name`` (a key of :data:`MAP_SYSTEMS`).

    Args:
        kinematics: the task kinematics (J).
        controller_plant: the arm's own plant, required by the model-based maps (8), (15), (27) and by
            ``gravity_compensation``.
        rho: ρ of (18) (``"constrained"`` only; its ``dg_dtheta`` and ``F_c`` inputs must be connected).
        effort_limits: the actuators' effort limits (n,) [N·m] that clip T (None: none).
        gravity_compensation: add the controller plant's gravity torque G(θ) (model-based, for comparison).
        configure: sets the controller plant's parameters in its context (:class:`ControllerModel`).
    """
    if name not in MAP_SYSTEMS:
        raise ValueError(f"unknown F→T map {name!r}; one of {', '.join(MAP_SYSTEMS)}")
    cls = MAP_SYSTEMS[name]
    if gravity_compensation and controller_plant is None:
        raise ValueError("gravity_compensation needs a controller_plant (it is model-based)")
    limits = {
        "effort_limits": effort_limits,
        "gravity_model": ControllerModel(controller_plant, configure) if gravity_compensation else None,
    }
    if name == "constrained":
        return ConstrainedMap(kinematics, rho, **limits)
    if issubclass(cls, _ModelBasedMap):
        if controller_plant is None:
            raise ValueError(f"the model-based map {name!r} needs a controller_plant")
        return cls(kinematics, controller_plant, configure, **limits)
    return cls(kinematics, **limits)
