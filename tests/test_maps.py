"""The F→T maps (8), (15), (16), (18), (27) and their LeafSystems (docs/paper.md).

Physics checks: M T = F (7) for every map, (8) is the minimum-norm solution, and the accelerations that
Drake's forward dynamics produce under (27) and (15) are the paper's (26) and (14).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from rrc_drake import FOUR_LINK_URDF
from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.models import planar_arm_urdf
from rrc_drake.systems.maps import (
    ConstrainedMap,
    ControllerModel,
    JacobianTransposeMap,
    MinKineticEnergyMap,
    MinTorqueMap,
    WeightedPseudoinverseMap,
    constrained_torque,
    force_map_matrix,
    jacobian_transpose_torque,
    map_system,
    min_kinetic_energy_torque,
    min_torque_torque,
    task_space_inertia,
    weighted_pseudoinverse_acceleration,
    weighted_pseudoinverse_torque,
)

SPEC_GRAVITY = [0.0, -9.81, 0.0]  # docs/frames-and-signs.md: orthogonal to the plane, G = 0
IN_PLANE_GRAVITY = [0.0, 0.0, -9.81]  # Drake's default: exercises G ≠ 0


def _plant(urdf: str | None = None, gravity: list[float] = SPEC_GRAVITY) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    if urdf is None:
        Parser(plant).AddModels(str(FOUR_LINK_URDF))
    else:
        Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.mutable_gravity_field().set_gravity_vector(gravity)
    plant.Finalize()
    return plant


class Arm:
    """An arm's kinematics and an independent dynamics context (for reference values)."""

    def __init__(self, urdf: str | None, gravity: list[float]) -> None:
        self.plant = _plant(urdf, gravity)
        self.kin = TaskKinematics(self.plant, "tip", TaskFrameConfig())
        self.n = self.kin.n
        self.m = self.kin.m
        self.context = self.plant.CreateDefaultContext()

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """(J, H, V_cc, V_f, G) with V_f = 40 θ̇ (docs/frames-and-signs.md)."""
        self.plant.SetPositions(self.context, q)
        self.plant.SetVelocities(self.context, v)
        H = self.plant.CalcMassMatrix(self.context)
        V_cc = self.plant.CalcBiasTerm(self.context)
        G = -self.plant.CalcGravityGeneralizedForces(self.context)
        return self.kin.jacobian(q), H, V_cc, 40.0 * v, G


@pytest.fixture(scope="module", params=["spec_gravity", "in_plane_gravity"])
def arm4(request: pytest.FixtureRequest) -> Arm:
    return Arm(None, SPEC_GRAVITY if request.param == "spec_gravity" else IN_PLANE_GRAVITY)


@pytest.fixture(scope="module")
def arm7() -> Arm:
    return Arm(planar_arm_urdf(7), SPEC_GRAVITY)


def _samples(arm: Arm, count: int, seed: int) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random (θ, θ̇, F) away from singularities (w = √det(JJᵀ) > 0.2)."""
    rng = np.random.default_rng(seed)
    produced = 0
    while produced < count:
        q = rng.uniform(-np.pi, np.pi, arm.n)
        J = arm.kin.jacobian(q)
        if np.sqrt(np.linalg.det(J @ J.T)) < 0.2:
            continue
        produced += 1
        yield q, rng.normal(scale=2.0, size=arm.n), rng.normal(scale=100.0, size=arm.m)


def _all_maps(
    J: np.ndarray, H: np.ndarray, F: np.ndarray, V_cc: np.ndarray, V_f: np.ndarray, G: np.ndarray
) -> dict[str, np.ndarray]:
    return {
        "(16)": jacobian_transpose_torque(J, F),
        "(8)": min_torque_torque(J, H, F),
        "(15)": min_kinetic_energy_torque(J, H, F, V_f, G),
        "(27)": weighted_pseudoinverse_torque(J, H, F, V_cc, V_f, G),
    }


def test_every_map_satisfies_MT_equals_F(arm4: Arm) -> None:
    """(7): F = M T with M = (JH⁻¹Jᵀ)⁻¹JH⁻¹, for (8), (15), (16), (27), at 60 configurations."""
    for q, v, F in _samples(arm4, 60, seed=1):
        J, H, V_cc, V_f, G = arm4.terms(q, v)
        M = force_map_matrix(J, H)
        np.testing.assert_allclose(M, task_space_inertia(J, H) @ J @ np.linalg.inv(H), rtol=1e-10, atol=1e-12)
        for name, T in _all_maps(J, H, F, V_cc, V_f, G).items():
            err = np.linalg.norm(M @ T - F) / np.linalg.norm(F)
            assert err < 1e-8, f"{name}: ‖MT − F‖/‖F‖ = {err:.2e}"


def test_min_torque_map_is_the_minimum_norm_solution(arm4: Arm) -> None:
    rng = np.random.default_rng(2)
    for q, v, F in _samples(arm4, 50, seed=3):
        J, H, V_cc, V_f, G = arm4.terms(q, v)
        M = force_map_matrix(J, H)
        T8 = min_torque_torque(J, H, F)
        np.testing.assert_allclose(T8, np.linalg.pinv(M) @ F, rtol=1e-8, atol=1e-8 * np.linalg.norm(T8))
        norm8 = np.linalg.norm(T8)
        for name, T in _all_maps(J, H, F, V_cc, V_f, G).items():
            assert norm8 <= np.linalg.norm(T) * (1 + 1e-12), name
        Z = np.linalg.svd(M)[2][arm4.m :].T  # null(M)
        np.testing.assert_allclose(Z.T @ T8, 0.0, atol=1e-9 * norm8)  # T8 ⟂ null(M)
        for _ in range(5):
            assert np.linalg.norm(T8 + Z @ rng.normal(scale=10.0, size=Z.shape[1])) > norm8


def _drake_acceleration(arm: Arm, q: np.ndarray, v: np.ndarray, T: np.ndarray) -> np.ndarray:
    """θ̈ from Drake's forward dynamics (joint damping included), actuation fixed to T, no contact."""
    context = arm.plant.CreateDefaultContext()
    arm.plant.SetPositions(context, q)
    arm.plant.SetVelocities(context, v)
    arm.plant.get_actuation_input_port().FixValue(context, T)
    return arm.plant.EvalTimeDerivatives(context).CopyToVector()[arm.n :]


def test_weighted_pseudoinverse_map_realizes_26(arm4: Arm) -> None:
    """With T from (27), Drake's θ̈ is the inertia-weighted pseudoinverse solution (26),
    θ̈ = H⁻¹JᵀΛ[ÿ − J̇θ̇], where ÿ − J̇θ̇ follows from F by the Cartesian model (3b)."""
    for q, v, F in _samples(arm4, 50, seed=4):
        J, H, V_cc, V_f, G = arm4.terms(q, v)
        T = weighted_pseudoinverse_torque(J, H, F, V_cc, V_f, G)
        qdd = _drake_acceleration(arm4, q, v, T)
        Lam = task_space_inertia(J, H)
        # (3b) without contact: F = Λ(ÿ − J̇θ̇) + ΛJH⁻¹(V_cc + V_f + G).
        task_acc = np.linalg.solve(Lam, F) - J @ np.linalg.solve(H, V_cc + V_f + G)
        np.testing.assert_allclose(J @ qdd, task_acc, rtol=1e-8, atol=1e-8 * np.linalg.norm(task_acc))
        expected = weighted_pseudoinverse_acceleration(J, H, task_acc)
        np.testing.assert_allclose(qdd, expected, rtol=1e-8, atol=1e-8 * np.linalg.norm(qdd))
        # ÿ from Drake's own J̇θ̇: ÿ − J̇θ̇ = Jθ̈.
        ydd = J @ qdd + arm4.kin.bias_acceleration(q, v)
        np.testing.assert_allclose(
            weighted_pseudoinverse_acceleration(J, H, ydd - arm4.kin.bias_acceleration(q, v)), qdd, rtol=1e-7
        )


def test_min_kinetic_energy_map_realizes_14(arm4: Arm) -> None:
    """With T from (15), θ̈ = H⁻¹JᵀΛ[ÿ − J̇θ̇] − [I − H⁻¹JᵀΛJ]H⁻¹V_cc, the paper's (14)."""
    for q, v, F in _samples(arm4, 20, seed=5):
        J, H, V_cc, V_f, G = arm4.terms(q, v)
        qdd = _drake_acceleration(arm4, q, v, min_kinetic_energy_torque(J, H, F, V_f, G))
        Lam = task_space_inertia(J, H)
        task_acc = np.linalg.solve(Lam, F) - J @ np.linalg.solve(H, V_cc + V_f + G)  # ÿ − J̇θ̇ from (3b)
        Hinv = np.linalg.inv(H)
        P = Hinv @ J.T @ Lam
        expected = P @ task_acc - (np.eye(arm4.n) - P @ J) @ Hinv @ V_cc
        np.testing.assert_allclose(qdd, expected, rtol=1e-8, atol=1e-8 * np.linalg.norm(qdd))


def test_constrained_map() -> None:
    rng = np.random.default_rng(6)
    J, F = rng.normal(size=(2, 7)), rng.normal(size=2)
    dg, F_c = rng.normal(size=(5, 7)), rng.normal(size=5)
    np.testing.assert_array_equal(constrained_torque(J, F, dg, F_c, 0.0), jacobian_transpose_torque(J, F))
    np.testing.assert_allclose(constrained_torque(J, F, dg, F_c, 0.1), J.T @ F + 0.1 * dg.T @ F_c, atol=1e-14)


def test_bad_inputs_raise_clear_errors() -> None:
    rng = np.random.default_rng(7)
    J, H, F = rng.normal(size=(2, 4)), np.eye(4) * 3.0, np.ones(2)
    with pytest.raises(ValueError, match="F must be a vector of size 2"):
        jacobian_transpose_torque(J, np.ones(3))
    with pytest.raises(ValueError, match="F must be finite"):
        min_torque_torque(J, H, np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="Jacobian J"):
        jacobian_transpose_torque(np.ones((5, 4)), np.ones(5))
    with pytest.raises(ValueError, match="inertia matrix H must be 4×4"):
        min_torque_torque(J, np.eye(3), F)
    with pytest.raises(ValueError, match="inertia matrix H is singular"):
        min_torque_torque(J, np.zeros((4, 4)), F)
    with pytest.raises(ValueError, match="V_f"):
        min_kinetic_energy_torque(J, H, F, np.ones(3), np.zeros(4))
    with pytest.raises(ValueError, match="V_cc"):
        weighted_pseudoinverse_torque(J, H, F, np.full(4, np.inf), np.zeros(4))
    with pytest.raises(ValueError, match="rho"):
        constrained_torque(J, F, np.ones((2, 4)), np.ones(2), -0.1)
    with pytest.raises(ValueError, match="dg_dtheta"):
        constrained_torque(J, F, np.ones((2, 3)), np.ones(2), 0.1)
    with pytest.raises(ValueError, match="F_c"):
        constrained_torque(J, F, np.ones((2, 4)), np.ones(3), 0.1)
    with pytest.raises(ValueError, match="singular"):
        min_torque_torque(np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0]]), H, F)


# ---------------------------------------------------------------------------------------------------------
# The LeafSystems.
# ---------------------------------------------------------------------------------------------------------


def _systems(arm: Arm, controller_plant: MultibodyPlant) -> dict:
    return {
        "(16)": JacobianTransposeMap(arm.kin),
        "(18)": ConstrainedMap(arm.kin, rho=0.1),
        "(8)": MinTorqueMap(arm.kin, controller_plant),
        "(15)": MinKineticEnergyMap(arm.kin, controller_plant),
        "(27)": WeightedPseudoinverseMap(arm.kin, controller_plant),
    }


@pytest.mark.parametrize("which", ["four_link", "seven_link"])
def test_map_systems_ports_and_values(which: str, arm7: Arm) -> None:
    arm = Arm(None, IN_PLANE_GRAVITY) if which == "four_link" else arm7
    n, m, r = arm.n, arm.m, arm.n - arm.m
    assert (n, m, r) in ((4, 2, 2), (7, 2, 5))
    controller_plant = _plant(
        None if n == 4 else planar_arm_urdf(7), arm.plant.gravity_field().gravity_vector()
    )
    rng = np.random.default_rng(8)
    for name, system in _systems(arm, controller_plant).items():
        inputs = {"F": m, "joint_state": 2 * n}
        if name == "(18)":
            inputs |= {"F_c": r, "dg_dtheta": r * n}
        assert {
            system.get_input_port(i).get_name(): system.get_input_port(i).size() for i in range(len(inputs))
        } == inputs
        assert system.num_input_ports() == len(inputs)
        assert system.num_output_ports() == 1 and system.GetOutputPort("T").size() == n
        context = system.CreateDefaultContext()
        for q, v, F in _samples(arm, 3, seed=9):
            J, H, V_cc, V_f, G = arm.terms(q, v)
            system.GetInputPort("F").FixValue(context, F)
            system.GetInputPort("joint_state").FixValue(context, np.concatenate([q, v]))
            expected = _all_maps(J, H, F, V_cc, V_f, G).get(name)
            if name == "(18)":
                dg, F_c = rng.normal(size=(r, n)), rng.normal(size=r)
                system.GetInputPort("F_c").FixValue(context, F_c)
                system.GetInputPort("dg_dtheta").FixValue(context, dg.ravel())
                expected = constrained_torque(J, F, dg, F_c, 0.1)
            T = system.GetOutputPort("T").Eval(context)
            np.testing.assert_allclose(T, expected, rtol=1e-10, atol=1e-10 * np.linalg.norm(expected))


def test_map_system_recomputes_only_on_input_change() -> None:
    arm = Arm(None, SPEC_GRAVITY)
    system = WeightedPseudoinverseMap(arm.kin, _plant())
    calls = []
    inner = system.torque
    system.torque = lambda *a, **k: calls.append(1) or inner(*a, **k)
    context = system.CreateDefaultContext()
    system.GetInputPort("F").FixValue(context, [1.0, 2.0])
    system.GetInputPort("joint_state").FixValue(context, np.r_[0.3, 0.4, -0.5, 0.6, np.ones(4)])
    for t in (0.0, 0.0005, 0.001):  # T held: time alone does not trigger a recomputation
        context.SetTime(t)
        system.GetOutputPort("T").Eval(context)
    assert len(calls) == 1
    system.GetInputPort("F").FixValue(context, [1.0, 2.5])
    system.GetOutputPort("T").Eval(context)
    assert len(calls) == 2


def test_controller_model_adds_joint_damping() -> None:
    model = ControllerModel(_plant())
    np.testing.assert_array_equal(model.damping, 40.0 * np.ones(4))
    v = np.array([0.1, -0.2, 0.3, 0.4])
    H, _, V_f, G = model.terms(np.array([0.3, 0.4, -0.5, 0.6]), v)
    np.testing.assert_allclose(V_f, 40.0 * v)
    np.testing.assert_allclose(G, 0.0, atol=1e-12)  # SPEC gravity
    np.testing.assert_allclose(H, H.T)


def test_map_systems_reject_bad_configuration_and_input(arm7: Arm) -> None:
    kin4 = TaskKinematics(_plant(), "tip", TaskFrameConfig())
    with pytest.raises(ValueError, match="rho"):
        ConstrainedMap(kin4, rho=-1.0)
    with pytest.raises(ValueError, match="controller plant has 7 velocities"):
        MinTorqueMap(kin4, arm7.plant)
    with pytest.raises(ValueError, match="needs a controller_plant"):
        map_system("weighted_pseudoinverse", kin4)
    with pytest.raises(ValueError, match="unknown F→T map"):
        map_system("pseudoinverse", kin4)
    assert isinstance(map_system("constrained", kin4, rho=0.1), ConstrainedMap)
    assert isinstance(map_system("min_torque", kin4, controller_plant=_plant()), MinTorqueMap)
    system = JacobianTransposeMap(kin4)
    context = system.CreateDefaultContext()
    system.GetInputPort("F").FixValue(context, [np.nan, 0.0])
    system.GetInputPort("joint_state").FixValue(context, np.zeros(8))
    with pytest.raises(ValueError, match="'F' must be finite"):
        system.GetOutputPort("T").Eval(context)
