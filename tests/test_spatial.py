"""Spatial tasks: orientation rows, their derivative tensors, objectives, maps and splits beyond the paper's.

The Panda checks use the controller plant of examples/panda_table.yaml (7 joints, fingers locked, real
gravity); the closed-loop checks use the paper's four-link arm from examples/sim1b.yaml's pose. Every
Jacobian is checked against central finite differences, every map against M T = F (7), and every bound on a
closed-loop run is stated with the value it was measured at.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from rrc_drake import FOUR_LINK_URDF
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.initial_pose import initial_configuration, scenario_kinematics
from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.metrics import compute_metrics
from rrc_drake.objectives import (
    Manipulability,
    OptimalityConstraint,
    PartitionedNullspace,
    PostureObjective,
    ProjectedNullspace,
    SerialChainKinematics,
    null_space_named,
    objective_named,
)
from rrc_drake.objectives.null_space import AUTO_PARTITIONED_MAX_GAIN
from rrc_drake.plant.arm_and_wall import MakeControllerPlant, PlantConfig, TipConfig
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, plant_effort_limits, resolve_model_file
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.systems.maps import (
    force_map_matrix,
    jacobian_transpose_torque,
    map_system,
    min_kinetic_energy_torque,
    min_torque_torque,
    saturate,
    weighted_pseudoinverse_torque,
)
from rrc_drake.systems.trajectory import DesiredTrajectory

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PANDA_URL = "package://example-robot-data/robots/panda_description/urdf/panda_collision.urdf"
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
PANDA_THETA0 = np.array([0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854])  # panda_table.yaml
PANDA_CONFIG = PlantConfig(
    model_file=PANDA_URL,
    locked_joints=FINGERS,
    tip=TipConfig(frame="panda_hand_tcp", radius=0.005),
    gravity=[0.0, 0.0, -9.81],
)
# Rows of y: [x_p (2) | x_o (3) | z (1)].
TRANSLATIONAL_ROWS = [0, 1, 5]
ORIENTATION_ROWS = slice(2, 5)


# ----------------------------------------------------------------------------------------------------------
# Helpers (independent of rrc_drake)
# ----------------------------------------------------------------------------------------------------------


def central_difference(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """∂f/∂θ by central differences, the derivative index last: out[..., k] = ∂f/∂θ_k."""
    return np.stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(len(q))], axis=-1)


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula."""
    angle = np.linalg.norm(w)
    K = skew(w / angle)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def rotvec_numpy(R: np.ndarray) -> np.ndarray:
    """The rotation vector of R from the trace and the skew part (angle well inside (0, π))."""
    angle = math.acos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2.0 * math.sin(angle))
    return angle * axis


def rpy_numpy(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def inverse_left_jacobian(phi: np.ndarray) -> np.ndarray:
    """J_l⁻¹(φ) of SO(3): the exact d rotvec(R)/dt = J_l⁻¹(φ) ω for Ṙ = [ω]× R, R = exp([φ]×)."""
    angle = np.linalg.norm(phi)
    K = skew(phi)
    c = 1.0 / angle**2 - (1.0 + math.cos(angle)) / (2.0 * angle * math.sin(angle))
    return np.eye(3) - 0.5 * K + c * K @ K


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


# ----------------------------------------------------------------------------------------------------------
# Fixtures
# ----------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def panda():
    """The Panda controller plant, its limits, and orientation axes that are not the world's (a random
    orthonormal R_OW, so that a mix-up of frames or of row order cannot pass)."""
    plant = MakeControllerPlant(PANDA_CONFIG)
    rng = np.random.default_rng(20240611)
    R_OW = random_rotation(rng)
    frame = TaskFrameConfig(
        axes=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
        num_position=2,
        orientation_axes=R_OW.tolist(),
    )
    return plant, frame, R_OW


def random_poses(plant, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """Poses within the middle 80 % of every joint's range."""
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return [lo + (hi - lo) * rng.uniform(0.1, 0.9, len(lo)) for _ in range(count)]


# ----------------------------------------------------------------------------------------------------------
# 1. Orientation rows of the task kinematics
# ----------------------------------------------------------------------------------------------------------


def test_orientation_rows_are_exact_at_zero_error(panda):
    """R_d = R_WE(θ) at the pose: the orientation rows R_OW J_w are ∂x_o/∂θ exactly (measured ≤ 2.0e-10
    against central differences, h = 1e-6; bound 1e-7); the translational rows are ∂y/∂θ at every pose."""
    plant, frame, _ = panda
    for q in random_poses(plant, np.random.default_rng(1), 5):
        kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, theta_reference=q)
        y = kin.position(q)
        np.testing.assert_allclose(y[ORIENTATION_ROWS], 0.0, atol=1e-12)  # x_o = 0 at R_d = R_WE(θ)
        J = kin.jacobian(q)
        J_fd = central_difference(kin.position, q)
        np.testing.assert_allclose(J[ORIENTATION_ROWS], J_fd[ORIENTATION_ROWS], rtol=0, atol=1e-7)
        np.testing.assert_allclose(J[TRANSLATIONAL_ROWS], J_fd[TRANSLATIONAL_ROWS], rtol=0, atol=1e-7)
        assert np.abs(J[ORIENTATION_ROWS]).max() > 0.5  # rows of unit joint axes, not zeros


def test_orientation_rows_near_zero_error_are_first_order(panda):
    """At |E_o| = 0.05 rad the true ∂x_o/∂θ is R_OW J_l⁻¹(φ) J_w (φ = rotvec(R_WE R_dᵀ)); the task uses
    R_OW J_w. ‖J_l⁻¹ − I‖₂ = √(φ²/4 + c²φ⁴) ≤ ½|φ| + |φ|²/12 = 0.0252, so the relative (Frobenius) error of
    the task's rows is at most that; measured 0.0200–0.0207. The exact J_l⁻¹ formula matches the central
    differences to ≤ 1.6e-10 (bound 1e-7), and the translational rows stay exact."""
    plant, frame, R_OW = panda
    rng = np.random.default_rng(2)
    magnitude = 0.05
    for q in random_poses(plant, rng, 4):
        R_WE = TaskKinematics(plant, TIP_FRAME_NAME, frame, theta_reference=q).R_d
        axis = rng.normal(size=3)
        phi = magnitude * axis / np.linalg.norm(axis)  # rotvec(R_WE R_dᵀ) = φ
        R_d = exp_so3(-phi) @ R_WE
        rpy = RollPitchYaw(RotationMatrix(R_d)).vector().tolist()
        tilted = TaskFrameConfig(
            axes=frame.axes, num_position=2, orientation_axes=frame.orientation_axes, orientation_rpy=rpy
        )
        kin = TaskKinematics(plant, TIP_FRAME_NAME, tilted)
        y = kin.position(q)
        np.testing.assert_allclose(y[ORIENTATION_ROWS], R_OW @ phi, atol=1e-12)
        J = kin.jacobian(q)
        J_fd = central_difference(kin.position, q)
        J_w = R_OW.T @ J[ORIENTATION_ROWS]  # the world angular-velocity Jacobian
        np.testing.assert_allclose(
            J_fd[ORIENTATION_ROWS], R_OW @ inverse_left_jacobian(phi) @ J_w, rtol=0, atol=1e-7
        )
        rel = np.linalg.norm(J_fd[ORIENTATION_ROWS] - J[ORIENTATION_ROWS]) / np.linalg.norm(
            J[ORIENTATION_ROWS]
        )
        assert rel <= 0.5 * magnitude + magnitude**2 / 12, rel
        assert rel > 0.1 * magnitude, rel  # the approximation is visible: the check can tell
        np.testing.assert_allclose(J[TRANSLATIONAL_ROWS], J_fd[TRANSLATIONAL_ROWS], rtol=0, atol=1e-7)


def test_orientation_coordinate_is_the_rotation_vector_on_the_axes(panda):
    """x_o = R_OW·rotvec(R_WE(θ) R_dᵀ) with R_d from orientation_rpy (R = Rz Ry Rx), against a numpy
    rotation vector (arccos of the trace, axis from the skew part); errors of 0.3–2.7 rad."""
    plant, frame, R_OW = panda
    rng = np.random.default_rng(3)
    context = plant.CreateDefaultContext()
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    checked = 0
    for q in random_poses(plant, rng, 40):
        plant.SetPositions(context, q)
        R_WE = plant.CalcRelativeTransform(context, plant.world_frame(), tip).rotation().matrix()
        rpy = rng.uniform(-np.pi, np.pi, 3) * np.array([1.0, 0.5, 1.0])
        R_d = rpy_numpy(rpy)
        angle = math.acos(np.clip((np.trace(R_WE @ R_d.T) - 1) / 2, -1, 1))
        if not 0.3 < angle < 2.7:  # keep the numpy reference well conditioned
            continue
        kin = TaskKinematics(
            plant,
            TIP_FRAME_NAME,
            TaskFrameConfig(
                axes=frame.axes,
                num_position=2,
                orientation_axes=frame.orientation_axes,
                orientation_rpy=rpy.tolist(),
            ),
        )
        np.testing.assert_allclose(kin.R_d, R_d, atol=1e-14)
        x_o = kin.position(q)[ORIENTATION_ROWS]
        np.testing.assert_allclose(x_o, R_OW @ rotvec_numpy(R_WE @ R_d.T), atol=1e-10)
        # The order of the product matters: R_dᵀ R_WE (the body-frame error) is another vector.
        assert np.linalg.norm(x_o - R_OW @ rotvec_numpy(R_d.T @ R_WE)) > 1e-3
        checked += 1
    assert checked >= 10


# ----------------------------------------------------------------------------------------------------------
# 2. Derivative tensors with orientation rows
# ----------------------------------------------------------------------------------------------------------


def test_chain_state_dJ_with_orientation_rows(panda):
    """∂J/∂θ with orientation rows (R_CW ∂J_v + S_w ∂a_k/∂θ_l) against central differences of J(θ):
    measured ≤ 1.9e-10 (bound 1e-6) at 3 random poses."""
    plant, frame, _ = panda
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, PANDA_THETA0)
    chain = SerialChainKinematics(kin)
    for q in random_poses(plant, np.random.default_rng(4), 3):
        dJ = chain.evaluate(q).dJ
        dJ_fd = central_difference(kin.jacobian, q)
        np.testing.assert_allclose(dJ, dJ_fd, rtol=0, atol=1e-6)
        assert np.abs(dJ[ORIENTATION_ROWS]).max() > 0.1  # the axes' derivatives are there
        # The manipulability gradient needs only ∂J: it is the central difference of w.
        state = chain.evaluate(q)
        grad = Manipulability("joint").evaluate(state, order=1).grad
        w = lambda x: Manipulability("joint").evaluate(chain.evaluate(x), order=0).G  # noqa: E731
        # h = 1e-5: w's round-off (≈ 1e-15 relative, w ≈ 0.5) over 2h stays near 1e-10, and the O(h²)
        # truncation too; at h = 1e-6 the reference itself carries ≈ 1.5e-9 of round-off.
        np.testing.assert_allclose(grad, central_difference(w, q, h=1e-5), rtol=1e-6, atol=1e-9)


def test_second_derivatives_of_orientation_rows_are_refused(panda):
    """The documented limitation: ∂²J of orientation rows is not implemented; the error says to use
    'posture' (or 'joint_limits'), and manipulability's Hessian (which needs it) raises the same."""
    plant, frame, _ = panda
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, PANDA_THETA0)
    state = SerialChainKinematics(kin).evaluate(PANDA_THETA0)
    with pytest.raises(ValueError, match="'posture'"):
        _ = state.d2J
    with pytest.raises(ValueError, match="'posture'"):
        state.contract_d2J(np.zeros((6, 7)))
    with pytest.raises(ValueError, match="'posture'"):
        Manipulability("joint").evaluate(state, order=2)
    with pytest.raises(ValueError, match="'posture'"):
        OptimalityConstraint(kin, Manipulability("joint"), "projected", PANDA_THETA0).evaluate(PANDA_THETA0)


# ----------------------------------------------------------------------------------------------------------
# 3. Objectives and the constraint on the Panda
# ----------------------------------------------------------------------------------------------------------


def _urdf_joint_limits(names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    root = ET.parse(resolve_model_file(PANDA_URL)).getroot()
    limits = {j.get("name"): j.find("limit") for j in root.iter("joint")}
    lo = np.array([float(limits[n].get("lower")) for n in names])
    hi = np.array([float(limits[n].get("upper")) for n in names])
    return lo, hi


def test_posture_and_joint_limit_objectives(panda):
    """Gradient and Hessian of 'posture' and 'joint_limits' against central differences (measured ≤ 1.1e-9,
    bound 1e-7); 'joint_limits' is G = −½Σ((θ−θ_mid)/range)² with the URDF's limits, maximal (0) at
    mid-range."""
    plant, frame, _ = panda
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, PANDA_THETA0)
    chain = SerialChainKinematics(kin)
    rng = np.random.default_rng(5)
    nominal, weights = rng.uniform(-1.0, 1.0, 7), rng.uniform(0.5, 2.0, 7)
    posture = PostureObjective(nominal, weights)
    limits = objective_named("joint_limits", kin)
    lo, hi = _urdf_joint_limits([f"panda_joint{i}" for i in range(1, 8)])
    mid, span = 0.5 * (lo + hi), hi - lo
    for q in random_poses(plant, rng, 3):
        for objective in (posture, limits):
            value = objective.evaluate(chain.evaluate(q))
            G = lambda x, o=objective: o.evaluate(chain.evaluate(x), order=0).G  # noqa: E731
            grad = lambda x, o=objective: o.evaluate(chain.evaluate(x), order=1).grad  # noqa: E731
            np.testing.assert_allclose(value.grad, central_difference(G, q), rtol=0, atol=1e-7)
            np.testing.assert_allclose(value.hess, central_difference(grad, q), rtol=0, atol=1e-7)
        assert posture.evaluate(chain.evaluate(q)).G == pytest.approx(
            -0.5 * np.sum(weights * (q - nominal) ** 2), rel=1e-14
        )
        G_limits = limits.evaluate(chain.evaluate(q), order=0).G
        assert G_limits == pytest.approx(-0.5 * np.sum(((q - mid) / span) ** 2), rel=1e-12)
        assert G_limits < 0.0
    at_mid = limits.evaluate(chain.evaluate(mid))
    assert at_mid.G == 0.0
    np.testing.assert_array_equal(at_mid.grad, 0.0)
    assert np.all(np.linalg.eigvalsh(at_mid.hess) < 0)  # a strict maximum


@pytest.mark.parametrize("objective_name", ["posture", "joint_limits"])
def test_projected_constraint_on_the_panda(panda, objective_name):
    """g = A ∂G/∂θ with A = B(I − J⁺J): A Jᵀ = 0 (measured ≤ 7.2e-15, bound 1e-10), rank r = 1, and ∂g/∂θ
    against central differences of g (h = 1e-5: measured ≤ 7.6e-10; bound 1e-6)."""
    plant, frame, _ = panda
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, PANDA_THETA0)
    objective = (
        PostureObjective(PANDA_THETA0)
        if objective_name == "posture"
        else objective_named("joint_limits", kin)
    )
    constraint = OptimalityConstraint(kin, objective, "projected", PANDA_THETA0)
    assert isinstance(constraint.null_space, ProjectedNullspace) and constraint.r == 1
    for q in random_poses(plant, np.random.default_rng(6), 4):
        c = constraint.evaluate(q)
        J = kin.jacobian(q)
        np.testing.assert_allclose(c.A @ J.T, 0.0, atol=1e-10)
        assert np.linalg.matrix_rank(c.A) == 1 and np.linalg.norm(c.A) > 0.05
        np.testing.assert_allclose(c.g, c.A @ c.objective.grad, rtol=1e-14, atol=1e-15)
        g = lambda x: constraint.evaluate(x, jacobian=False).g  # noqa: E731
        np.testing.assert_allclose(c.dg_dtheta, central_difference(g, q, h=1e-5), rtol=0, atol=1e-6)
        assert np.abs(c.dg_dtheta).max() > 1e-3


def test_auto_null_space_choice():
    """'auto' keeps (24) where its A is near orthonormal (sim2's θ*(0): ‖A‖₂ = 2.24 ≤ 3) and takes the
    projected basis where it is not (the Panda's start pose: ‖A‖₂ = 7.74)."""
    sim2 = LoadScenario(filename=EXAMPLES / "sim2.yaml")
    theta_sim2 = initial_configuration(sim2)
    kin = scenario_kinematics(sim2, theta_sim2)
    assert isinstance(null_space_named("auto", kin, theta_sim2), PartitionedNullspace)
    gain = np.linalg.norm(PartitionedNullspace().matrix(kin.jacobian(theta_sim2)), 2)
    assert gain == pytest.approx(2.236, abs=0.01) and gain <= AUTO_PARTITIONED_MAX_GAIN

    table = LoadScenario(filename=EXAMPLES / "panda_table.yaml")
    theta_panda = np.asarray(table.theta0, dtype=float)
    kin = scenario_kinematics(table, theta_panda)
    basis = null_space_named("auto", kin, theta_panda)
    assert isinstance(basis, ProjectedNullspace)
    gain = np.linalg.norm(PartitionedNullspace().matrix(kin.jacobian(theta_panda)), 2)
    assert gain == pytest.approx(7.74, abs=0.01) and gain > AUTO_PARTITIONED_MAX_GAIN
    # At its reference pose the projected basis is orthonormal: A Aᵀ = I, A Jᵀ = 0.
    A = basis.matrix(kin.jacobian(theta_panda))
    np.testing.assert_allclose(A @ A.T, np.eye(1), atol=1e-12)
    np.testing.assert_allclose(A @ kin.jacobian(theta_panda).T, 0.0, atol=1e-12)


# ----------------------------------------------------------------------------------------------------------
# 4. Maps on the Panda
# ----------------------------------------------------------------------------------------------------------


def test_every_map_satisfies_MT_equals_F_on_the_panda(panda):
    """M T = F with M = Λ J H⁻¹ for (16), (8), (15), (27) (plain functions and map systems' torque()) at 10
    random poses, random F (6) and θ̇: measured ≤ 5.1e-12 relative (bound 1e-8). The model-based maps add
    null-space torques (‖T₂₇ − T₁₆‖ = 0.03–19.9 N·m here) that M maps to zero; (8) has the least ‖T‖."""
    plant, frame, _ = panda
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, PANDA_THETA0)
    context = plant.CreateDefaultContext()
    systems = {
        name: map_system(name, kin, controller_plant=plant)
        for name in ("jacobian_transpose", "min_torque", "min_kinetic_energy", "weighted_pseudoinverse")
    }
    damping = np.array([plant.GetJointByName(f"panda_joint{i}").default_damping() for i in range(1, 8)])
    rng = np.random.default_rng(7)
    null_torques = []
    for q in random_poses(plant, rng, 10):
        v, F = rng.normal(size=7), rng.normal(0.0, 10.0, 6)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        H = plant.CalcMassMatrix(context)
        V_cc = plant.CalcBiasTerm(context)
        G = -plant.CalcGravityGeneralizedForces(context)
        V_f = damping * v
        J = kin.jacobian(q)
        M = np.linalg.solve(J @ np.linalg.solve(H, J.T), np.linalg.solve(H, J.T).T)  # Λ J H⁻¹
        np.testing.assert_allclose(force_map_matrix(J, H), M, rtol=1e-9, atol=1e-9 * np.abs(M).max())
        torques = {
            "(16)": jacobian_transpose_torque(J, F),
            "(8)": min_torque_torque(J, H, F),
            "(15)": min_kinetic_energy_torque(J, H, F, V_f, G),
            "(27)": weighted_pseudoinverse_torque(J, H, F, V_cc, V_f, G),
        }
        torques.update({name: system.torque(J, F, q, v) for name, system in systems.items()})
        for name, T in torques.items():
            assert np.linalg.norm(M @ T - F) <= 1e-8 * np.linalg.norm(F), name
        np.testing.assert_allclose(
            torques["(27)"], systems["weighted_pseudoinverse"].torque(J, F, q, v), rtol=1e-12, atol=1e-12
        )
        null_torques.append(np.linalg.norm(torques["(27)"] - torques["(16)"]))
        assert np.linalg.norm(torques["(8)"]) <= np.linalg.norm(torques["(16)"]) * (1 + 1e-12)
    assert max(null_torques) > 1.0


def test_panda_effort_limits_and_gravity_compensation(panda):
    """The Panda URDF has no <transmission>: the actuators get the URDF's <limit effort>, 87 N·m (joints
    1-4) and 12 N·m (5-7); command() clips to them, and gravity_compensation adds exactly G(θ)."""
    plant, frame, _ = panda
    root = ET.parse(resolve_model_file(PANDA_URL)).getroot()
    assert root.findall("transmission") == []
    joints = {j.get("name"): j for j in root.iter("joint")}
    urdf_limits = [float(joints[f"panda_joint{i}"].find("limit").get("effort")) for i in range(1, 8)]
    assert urdf_limits == [87.0] * 4 + [12.0] * 3
    limits = plant_effort_limits(plant)
    np.testing.assert_array_equal(limits, urdf_limits)
    assert plant.num_actuators() == 7

    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, PANDA_THETA0)
    clipped = map_system("jacobian_transpose", kin, effort_limits=limits)
    q, v = PANDA_THETA0, np.zeros(7)
    J = kin.jacobian(q)
    F = np.array([300.0, -300.0, 200.0, 50.0, -50.0, 40.0])
    raw = clipped.torque(J, F, q, v)  # the map's own (16), compiled
    np.testing.assert_allclose(raw, J.T @ F, rtol=1e-14, atol=1e-12)
    T = clipped.command(J, F, q, v)
    np.testing.assert_array_equal(T, np.clip(raw, -limits, limits))
    assert np.any(T == limits) and np.any(T == -limits)  # both signs clipped
    assert np.any(np.abs(raw) < limits) and np.all(np.abs(T) <= limits)
    np.testing.assert_array_equal(T[np.abs(raw) < limits], raw[np.abs(raw) < limits])

    context = plant.CreateDefaultContext()
    compensated = map_system("jacobian_transpose", kin, controller_plant=plant, gravity_compensation=True)
    both = map_system(
        "jacobian_transpose", kin, controller_plant=plant, gravity_compensation=True, effort_limits=limits
    )
    rng = np.random.default_rng(8)
    for q in random_poses(plant, rng, 5):
        plant.SetPositions(context, q)
        G = -plant.CalcGravityGeneralizedForces(context)
        assert np.linalg.norm(G) > 1.0
        J = kin.jacobian(q)
        F = rng.normal(0.0, 5.0, 6)
        JtF = compensated.torque(J, F, q, v)  # the compiled (16); numpy's J.T @ F to rounding
        np.testing.assert_allclose(JtF, J.T @ F, rtol=1e-14, atol=1e-12)
        np.testing.assert_array_equal(compensated.command(J, F, q, v), JtF + G)
        F_big = 40.0 * F
        big = both.torque(J, F_big, q, v)
        np.testing.assert_array_equal(both.command(J, F_big, q, v), saturate(big + G, limits))


# ----------------------------------------------------------------------------------------------------------
# 5. Any split of the task on the paper's arm
# ----------------------------------------------------------------------------------------------------------

SIM1B_THETA = "[1.0471975511965976, -2.0943951023931953, 2.0943951023931953, -2.0943951023931953]"

POSITION_ONLY = f"""
name: position_only
duration: 0.4
theta0: {SIM1B_THETA}
task_frame:
  axes: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
  num_position: 2
trajectory:          # x moves +0.2 m, z lifts 0.1 m off the wall (y = -z goes to -0.1)
  x0: [2.0, 0.0]
  A0: [0.1, -0.05]
  omega: [5.0, 5.0]
  P_d: []
controllers:
  proposed: {{map: jacobian_transpose}}
"""

FORCE_ONLY = f"""
name: force_only
duration: 0.4
theta0: {SIM1B_THETA}
task_frame:
  axes: [[0.0, 0.0, -1.0]]
  num_position: 0
trajectory:
  P_d: [10.0]
controllers:
  proposed: {{map: jacobian_transpose}}
"""


@pytest.fixture(scope="module")
def split_runs():
    runs = {}
    for text in (POSITION_ONLY, FORCE_ONLY):
        scenario = LoadScenario(data=text)
        for fused in (False, True):
            loop = MakeClosedLoop(scenario, "proposed", fused=fused)
            runs[scenario.name, fused] = (scenario, simulate_closed_loop(loop, scenario))
    return runs


@pytest.mark.parametrize("fused", [False, True], ids=["modular", "fused"])
def test_pure_position_task_tracks(split_runs, fused):
    """j = 0 (l = 2): x and −z follow x_d over 0.14 m / 0.07 m in 0.4 s; max |E_p| measured 2.5e-4 m (x),
    2.7e-5 m (−z); bound 5e-4 m."""
    scenario, run = split_runs["position_only", fused]
    s = run.signals
    assert not run.terminated_early and s["t"][-1] == pytest.approx(0.4)
    assert s["E_p"].shape == (401, 2) and s["E_f"].shape == (401, 0) and s["F"].shape == (401, 2)
    assert np.ptp(s["x_d"][:, 0]) > 0.14 and np.ptp(s["x_d"][:, 1]) > 0.07  # it did move
    assert np.abs(s["E_p"]).max() < 5e-4, np.abs(s["E_p"]).max(axis=0)
    np.testing.assert_allclose(s["E_p"], s["x_d"] - s["y"], atol=1e-15)
    metrics = compute_metrics(run, settle_time=scenario.settle_time)
    assert metrics["max_abs_Ef_after_0.1s"] is None and metrics["max_abs_Ep"] < 5e-4


@pytest.mark.parametrize("fused", [False, True], ids=["modular", "fused"])
def test_pure_force_task_regulates(split_runs, fused):
    """l = 0 (j = 1): E_f goes from 10 N to |E_f| ≤ 0.10 N after 0.3 s (bound 0.2 N), 0.24 N after 0.2 s
    (bound 0.5 N); the tip stays pressed (P ≥ 6.9 N after 0.02 s, bound 3 N)."""
    _, run = split_runs["force_only", fused]
    s = run.signals
    t, E_f = s["t"], s["E_f"][:, 0]
    assert not run.terminated_early
    assert s["E_p"].shape == (401, 0) and s["F"].shape == (401, 1)
    assert E_f[0] == pytest.approx(10.0, abs=1e-9)
    assert np.abs(E_f[t >= 0.2]).max() < 0.5
    assert np.abs(E_f[t >= 0.3]).max() < 0.2
    assert s["P"][t >= 0.02, 0].min() > 3.0
    np.testing.assert_allclose(s["y"][:, 0], s["P"][:, 0] / 1e4, atol=1e-12)  # penetration = P/k


@pytest.mark.parametrize("name", ["position_only", "force_only"])
def test_splits_fused_equals_modular(split_runs, name):
    _, modular = split_runs[name, False]
    _, fused = split_runs[name, True]
    # The compiled step composes the same kernels with loops instead of BLAS: equal to round-off.
    for key in ("t", "theta", "T", "F", "y", "E_p", "E_f", "adaptive_state"):
        scale = max(1.0, float(np.abs(modular.signals[key]).max(initial=0.0)))
        np.testing.assert_allclose(
            fused.signals[key], modular.signals[key], rtol=0, atol=1e-12 * scale, err_msg=key
        )


# ----------------------------------------------------------------------------------------------------------
# 6. Saturation, and the adaptive integrals under it
# ----------------------------------------------------------------------------------------------------------


def test_saturated_run_and_unaffected_integrals(tmp_path):
    """Effort limits of 30 N·m: sim1b's first sample asks for ‖T₀‖ = 42‖J_f‖ ≈ 115 N·m. The logged T is
    the clipped JᵀF (all |T| ≤ 30, 39 entries at the limit, 45 % of the samples saturated in 0.05 s), and
    the laws integrate as if nothing was clipped (no anti-windup): ∫E_f and I = Σ h r σᵀ of the position law
    recomputed from the logged signals match the logged state (measured: bitwise for ∫E_f, ≤ 3e-16
    relative for I)."""
    text = FOUR_LINK_URDF.read_text()
    assert text.count('<limit effort="1e6"') == 4
    urdf = tmp_path / "four_link_30.urdf"
    urdf.write_text(text.replace('<limit effort="1e6"', '<limit effort="30"'))
    scenario = LoadScenario(data=(EXAMPLES / "sim1b.yaml").read_text() + f"plant: {{model_file: '{urdf}'}}\n")
    scenario.duration = 0.05
    limits = plant_effort_limits(MakeControllerPlant(scenario.plant))
    np.testing.assert_array_equal(limits, [30.0] * 4)
    loop = MakeClosedLoop(scenario, "proposed")
    run = simulate_closed_loop(loop, scenario)
    assert not run.terminated_early
    s = run.signals
    T, h = s["T"], 1e-3
    kin = scenario_kinematics(scenario)
    J0 = kin.jacobian(run.theta0)
    assert 42.0 * np.linalg.norm(J0[1]) == pytest.approx(115.0, abs=1.0)
    assert np.abs(T).max() <= 30.0
    assert np.sum(np.abs(T) == 30.0) >= 1
    for k in range(len(T) - 1):
        J = kin.jacobian(s["theta"][k])
        np.testing.assert_allclose(T[k], saturate(J.T @ s["F"][k], limits), rtol=1e-12, atol=1e-12)
    assert compute_metrics(run, effort_limits=limits)["saturated_fraction"] > 0.0

    state = loop.diagram.GetSubsystemByName("cartesian_controller").unpack_adaptive_state(
        s["adaptive_state"].T
    )
    # Row k of the held state is the update at t_k: X_{k+1} = X_k + h E_f,k. The last row (the run ends on
    # a sample instant, whose update has not happened) repeats the one before, so it is left out.
    last = len(s["t"]) - 1
    X, expected = 0.0, []
    for e in s["E_f"][:, 0]:
        X = X + h * e
        expected.append(X)
    np.testing.assert_array_equal(state["int_E_f"][0, :last], np.array(expected)[:last])
    assert abs(expected[last - 1]) > 0.05  # ∫E_f grew under saturation
    # The position law: I_{k+1} = I_k + h r_k σ_kᵀ, r = E_p + 0.0882 Ė_p, σ = [1, E_p, Ė_p, x_d, ẋ_d, ẍ_d].
    traj = DesiredTrajectory(1, 1, scenario.trajectory)
    desired = np.array([[traj.sample(t)[i][0] for i in range(3)] for t in s["t"]])
    xdot = np.array([kin.jacobian(q)[0] @ v for q, v in zip(s["theta"], s["thetadot"], strict=True)])
    E_p = desired[:, 0] - s["y"][:, 0]
    Edot_p = desired[:, 1] - xdot
    r = 1.0 * E_p + 0.0882 * Edot_p
    sigma = np.column_stack([np.ones_like(E_p), E_p, Edot_p, desired])
    I = np.cumsum(h * r[:, None] * sigma, axis=0)
    for i, gain in enumerate(("d_p", "K_pp", "K_vp", "C", "B", "A")):
        got = state[f"I_{gain}"][0, 0, :last]
        np.testing.assert_allclose(got, I[:last, i], rtol=1e-12, atol=1e-12 * np.abs(I[:, i]).max())
