"""The baseline controllers: each law against a plain numpy transcription of its anchor's code as
written, at random states of the Panda, and a short closed-loop run of each on the Panda table task.

The transcriptions are independent of the project's kinematics, kernels and selection matrices: Drake's
queries on their own plant (the Jacobian reordered from Drake's [ω; v] to the anchors' [v; ω]), Eigen's
quaternions (pydrake's ``Quaternion``), numpy's SVD and inverses, and the anchors' task frame as a rotation
matrix R_task with 0/1 selection vectors and per-axis gains rotated as Isaac Lab rotates them.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.multibody.tree import JacobianWrtVariable

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.metrics import compute_metrics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.systems.baselines.impedance import CartesianImpedanceController, ImpedanceParams
from rrc_drake.systems.baselines.osc import OperationalSpaceController, OscParams
from rrc_drake.systems.maps import ControllerModel

PANDA_YAML = Path(__file__).resolve().parent.parent / "examples" / "panda_table.yaml"
TOL = 1e-9


def _frames() -> dict[str, tuple[TaskFrameConfig, np.ndarray]]:
    """Task frames with R_task (columns: the anchors' task x, y, z in world; z the force axis)."""
    table = TaskFrameConfig(
        axes=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
        num_position=2,
        orientation_axes=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    )
    R_table = np.diag([1.0, -1.0, -1.0])  # task y = −world y so that (x, y, z) is right-handed
    a = math.radians(30.0)  # a wall tilted 30° about y: its inward normal is the force axis
    R_tilt = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])
    rows = R_tilt.T.tolist()
    tilted = TaskFrameConfig(
        axes=rows, num_position=2, orientation_axes=rows, orientation_rpy=[0.3, -0.2, 0.5]
    )
    return {"table": (table, R_table), "tilted": (tilted, R_tilt)}


@pytest.fixture(scope="module")
def panda():
    scenario = LoadScenario(filename=PANDA_YAML)
    plant = MakeControllerPlant(scenario.plant)
    return scenario, plant, np.asarray(scenario.theta0, dtype=float)


def _states(plant, theta0: np.ndarray, rng: np.random.Generator, count: int = 5):
    for _ in range(count):
        q = theta0 + rng.uniform(-0.4, 0.4, theta0.size)
        yield q, rng.normal(0.0, 0.5, theta0.size)


def _drake_terms(plant, q: np.ndarray, v: np.ndarray):
    """(J [v; ω] 6×n, p, R, M, g, C·v) from Drake's queries on the test's own context."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    W = plant.world_frame()
    Js = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, tip, np.zeros(3), W, W)
    J = np.vstack((Js[3:], Js[:3]))  # Drake's rows [ω; v] → the anchors' [v; ω]
    X = plant.CalcRelativeTransform(context, W, tip)
    M = plant.CalcMassMatrix(context)
    g = -plant.CalcGravityGeneralizedForces(context)  # Drake: the force *of* gravity; anchors: its hold
    return J, X.translation(), X.rotation().matrix(), M, g, plant.CalcBiasTerm(context)


def _quat(R: np.ndarray) -> Quaternion:
    from pydrake.math import RotationMatrix

    return RotationMatrix(R).ToQuaternion()


def _rot_blocks(R_task: np.ndarray, diag6: np.ndarray) -> np.ndarray:
    """Isaac Lab's task→root rotation of a 6×6 diagonal: blockdiag(R D_t Rᵀ, R D_r Rᵀ)."""
    out = np.zeros((6, 6))
    out[:3, :3] = R_task @ np.diag(diag6[:3]) @ R_task.T
    out[3:, 3:] = R_task @ np.diag(diag6[3:]) @ R_task.T
    return out


def _isaac_axis_angle(q_d: Quaternion, q: Quaternion) -> np.ndarray:
    """``axis_angle_from_quat(quat_mul(q_d, quat_inv(q)))`` of isaaclab.utils.math, as written."""
    e = q_d.multiply(q.inverse()).wxyz()
    e = e * (1.0 - 2.0 * (e[0] < 0.0))
    mag = np.linalg.norm(e[1:])
    half = math.atan2(mag, e[0])
    angle = 2.0 * half
    ratio = math.sin(half) / angle if abs(angle) > 1e-6 else 0.5 - angle * angle / 48.0
    return e[1:] / ratio


def isaac_osc(
    J, p, R, M, g, q, v, p_d, R_d, W_d_task, force, R_task, kp, zeta, kf, decoupling, q_n, k_n, z_n
):
    """Isaac Lab ``OperationalSpaceController.set_command`` + ``compute`` (commit 2860b38), in numpy."""
    sel_m, sel_f = np.array([1, 1, 0, 1, 1, 1.0]), np.array([0, 0, 1, 0, 0, 0.0])
    Kp_task = np.diag(sel_m) @ np.diag(kp)
    Kd_task = np.diag(2 * np.sqrt(np.diag(Kp_task)) * zeta)
    Kf_task = np.diag(sel_f) @ np.diag(kf)
    Kp_b, Kd_b, Kf_b = (_rot_blocks(R_task, np.diag(K)) for K in (Kp_task, Kd_task, Kf_task))
    Sm_b, Sf_b = _rot_blocks(R_task, sel_m), _rot_blocks(R_task, sel_f)
    W_d = np.concatenate((R_task @ W_d_task[:3], R_task @ W_d_task[3:]))  # task frame origin at the root
    pose_error = np.concatenate((p_d - p, _isaac_axis_angle(_quat(R_d), _quat(R))))
    des_ee_acc = Kp_b @ pose_error + Kd_b @ (-(J @ v))
    Minv = np.linalg.inv(M)
    if decoupling == "full":
        Lam = np.linalg.inv(J @ Minv @ J.T)
    elif decoupling == "partial":
        Lam = np.zeros((6, 6))
        Lam[:3, :3] = np.linalg.inv(J[:3] @ Minv @ J[:3].T)
        Lam[3:, 3:] = np.linalg.inv(J[3:] @ Minv @ J[3:].T)
    else:
        Lam = np.eye(6)
    tau = J.T @ Sm_b @ (Lam @ des_ee_acc)
    contact = np.concatenate((force, W_d[3:]))
    tau += J.T @ Sf_b @ (W_d + Kf_b @ (W_d - contact))
    tau += g
    Jpinv_T = Lam @ J @ Minv if decoupling == "full" else np.linalg.pinv(J).T
    N_T = np.eye(len(q)) - J.T @ Jpinv_T
    d_n = 2 * k_n**0.5 * z_n
    tau += N_T @ M @ (k_n * (q_n - q) + d_n * (-v))
    return tau


def franka_impedance(J, p, R, Cv, g, q, v, p_d, R_d, R_task, kt, kr, k_n, q_n, W_d, force, integral, kpf, kif,
                     h, tau_J_d, dtau_max):  # fmt: skip
    """franka_ros ``CartesianImpedanceExampleController::update`` (commit c11f000), the force PI on top, the
    firmware's g(q), in numpy. Returns (T, the rate-limited τ_d, the integral)."""
    K = np.zeros((6, 6))
    K[:3, :3] = R_task @ np.diag([kt[0], kt[1], 0.0]) @ R_task.T  # no motion stiffness on the force axis
    K[3:, 3:] = R_task @ np.diag(kr) @ R_task.T
    D = np.zeros((6, 6))
    D[:3, :3] = R_task @ np.diag(2 * np.sqrt([kt[0], kt[1], 0.0])) @ R_task.T
    D[3:, 3:] = R_task @ np.diag(2 * np.sqrt(kr)) @ R_task.T
    error = np.zeros(6)
    error[:3] = p - p_d
    orientation, orientation_d = _quat(R), _quat(R_d)
    if orientation_d.wxyz() @ orientation.wxyz() < 0.0:
        orientation = Quaternion(-orientation.wxyz())
    error_quaternion = orientation.inverse().multiply(orientation_d)
    error[3:] = -R @ error_quaternion.xyz()
    U, s, Vt = np.linalg.svd(J.T, full_matrices=True)  # pseudoInverse(jacobian.transpose(), ...), damped
    S = np.zeros(J.T.shape)
    for i in range(len(s)):
        S[i, i] = s[i] / (s[i] * s[i] + 0.2 * 0.2)
    jacobian_transpose_pinv = Vt.T @ S.T @ U.T
    tau_task = J.T @ (-K @ error - D @ (J @ v))
    n_axis = R_task[:, 2]
    S_f = np.zeros((6, 6))
    S_f[:3, :3] = np.outer(n_axis, n_axis)
    e_f = S_f @ (W_d - np.concatenate((force, W_d[3:])))
    integral = integral + h * e_f
    tau_task += J.T @ (S_f @ W_d + kpf * e_f + kif * integral)
    tau_nullspace = (np.eye(len(q)) - J.T @ jacobian_transpose_pinv) @ (
        k_n * (q_n - q) - 2.0 * math.sqrt(k_n) * v
    )
    tau_d = tau_task + tau_nullspace + Cv
    tau_d = tau_J_d + np.clip(tau_d - tau_J_d, -dtau_max, dtau_max)  # saturateTorqueRate
    return tau_d + g, tau_d, integral


def _targets(kin, q, rng, R_task, frame):
    """A random x_d and P_d, and the anchors' targets for them: p_d (the task frame's motion axes moved by
    x_d − x, its force axis at the tip) and the desired wrench in the task frame."""
    sample = kin.evaluate(q)
    x_d = sample.y[: frame.l_p] + rng.normal(0.0, 0.02, frame.l_p)
    P_d = rng.uniform(5.0, 15.0, frame.j)
    p_d = sample.p_WE + frame.R_CW[: frame.l_p].T @ (x_d - sample.y[: frame.l_p])
    return x_d, P_d, p_d, np.array([0.0, 0.0, P_d[0], 0.0, 0.0, 0.0])


@pytest.mark.parametrize("frame_name", ["table", "tilted"])
@pytest.mark.parametrize("decoupling", ["full", "partial", "none"])
def test_osc_equals_isaac_lab_as_written(panda, frame_name, decoupling):
    _scenario, plant, theta0 = panda
    frame, R_task = _frames()[frame_name]
    rng = np.random.default_rng(18)
    kp = np.array([300.0, 500.0, 700.0, 40.0, 60.0, 90.0])  # the force axis's 700 is zeroed by the selection
    zeta = np.array([0.7, 1.0, 1.0, 1.3, 0.9, 1.1])
    kf = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    params = OscParams(
        stiffness_position=kp[:2].tolist(), stiffness_orientation=kp[3:].tolist(),
        damping_ratio_position=zeta[:2].tolist(), damping_ratio_orientation=zeta[3:].tolist(),
        decoupling=decoupling, force_stiffness=[0.4], nullspace_stiffness=7.0, nullspace_damping_ratio=0.8,
        nullspace_target=(theta0 + 0.1).tolist(),
    )  # fmt: skip
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, theta0)
    osc = OperationalSpaceController(kin, ControllerModel(plant), theta0, 1e-3, params)
    for q, v in _states(plant, theta0, rng):
        J, p, R, M, g, _ = _drake_terms(plant, q, v)
        x_d, P_d, p_d, W_task = _targets(kin, q, rng, R_task, frame)
        P = rng.uniform(0.0, 20.0, 1)
        expected = isaac_osc(
            J, p, R, M, g, q, v, p_d, kin.R_d, W_task, R_task[:, 2] * P[0], R_task, kp, zeta, kf, decoupling,
            theta0 + 0.1, 7.0, 0.8,
        )  # fmt: skip
        T, _F, _ = osc.command(q, v, P, x_d, P_d)
        assert np.allclose(T, expected, rtol=0.0, atol=TOL * max(1.0, np.abs(expected).max())), (T, expected)


@pytest.mark.parametrize("frame_name", ["table", "tilted"])
def test_impedance_equals_franka_ros_as_written(panda, frame_name):
    _scenario, plant, theta0 = panda
    frame, R_task = _frames()[frame_name]
    rng = np.random.default_rng(1800)
    params = ImpedanceParams(
        translational_stiffness=[600.0, 900.0], rotational_stiffness=[15.0, 25.0, 40.0],
        nullspace_stiffness=3.0, force_kp=1.5, force_ki=4.0, delta_tau_max=0.5,
    )  # fmt: skip
    kin = TaskKinematics(plant, TIP_FRAME_NAME, frame, theta0)
    imp = CartesianImpedanceController(kin, ControllerModel(plant), theta0, 1e-3, params)
    for q, v in _states(plant, theta0, rng):
        J, p, R, _, g, Cv = _drake_terms(plant, q, v)
        x_d, P_d, p_d, W_task = _targets(kin, q, rng, R_task, frame)
        W_d = np.concatenate((R_task @ W_task[:3], np.zeros(3)))
        P = rng.uniform(0.0, 20.0, 1)
        integral = np.concatenate((R_task[:, 2] * rng.normal(), np.zeros(3)))  # of force-axis errors
        tau_J_d = rng.normal(0.0, 5.0, 7)
        expected, tau_d, integral_new = franka_impedance(
            J, p, R, Cv, g, q, v, p_d, kin.R_d, R_task, [600.0, 900.0], [15.0, 25.0, 40.0], 3.0, theta0, W_d,
            R_task[:, 2] * P[0], integral, 1.5, 4.0, 1e-3, tau_J_d, 0.5,
        )  # fmt: skip
        T, _F, state = imp.command(q, v, P, x_d, P_d, np.concatenate((integral, tau_J_d)))
        scale = max(1.0, np.abs(expected).max())
        assert np.allclose(T, expected, rtol=0.0, atol=TOL * scale), (T, expected)
        assert np.allclose(state[6:], tau_d, rtol=0.0, atol=TOL * scale)
        assert np.allclose(state[:6], integral_new, rtol=0.0, atol=TOL)
        assert np.isclose(np.abs(tau_d - tau_J_d), 0.5).any()  # the rate limit was active


def test_damped_pseudoinverse_is_the_svd_form():
    """(J Jᵀ + λ²I)⁻¹ J equals franka's V diag(σ/(σ² + λ²)) Uᵀ of Jᵀ, also for a rank-deficient J."""
    from rrc_drake.kernels.impedance import damped_pinv_transpose

    rng = np.random.default_rng(3)
    for J in (rng.normal(size=(6, 7)), np.vstack((rng.normal(size=(5, 7)), np.zeros((1, 7))))):
        U, s, Vt = np.linalg.svd(J.T)
        S = np.zeros(J.T.shape)
        S[: len(s), : len(s)] = np.diag(s / (s * s + 0.04))
        out = np.empty((6, 7))
        assert damped_pinv_transpose(np.ascontiguousarray(J), 0.2, out)
        assert np.allclose(out, Vt.T @ S.T @ U.T, atol=1e-12)


def _short(scenario, duration: float):
    scenario.duration = duration
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
    return scenario


#: The tuned gains' bounds on the Panda table task (panda_table.yaml's comments: their 4 s tuning runs,
#: of which these 1.5 s runs are the prefix): max|E_p|, max|E_o|, max|E_f| after 0.5 s [m, rad, N].
TUNED = {"osc": (2.9e-3, 0.01, 0.2), "impedance": (0.8e-3, 0.0125, 5.7)}


@pytest.mark.parametrize("name", ["osc", "impedance"])
def test_closed_loop_on_the_panda_table(name):
    """The tuned gains, 1.5 s: within their stated bounds, on the table, no saturation, a small excursion."""
    scenario = _short(LoadScenario(filename=PANDA_YAML), 1.5)
    loop = MakeClosedLoop(scenario, name, fused=True)
    run = simulate_closed_loop(loop, scenario)
    m = compute_metrics(run, settle_time=0.5, effort_limits=loop.arm.effort_limits)
    E_p, E_o, E_f = TUNED[name]
    assert run.status == "complete"
    assert m["max_abs_Ep_after_0.5s"] <= E_p and m["max_abs_Eo_after_0.5s"] <= E_o
    assert m["max_abs_Ef_after_0.5s"] <= E_f and m["min_P_after_0.5s"] > 0.0
    assert m["max_joint_excursion_rad"] <= 0.5 and m["saturated_fraction"] == 0.0


def test_modular_and_fused_agree():
    """The two configurations run the same system and the same law: identical logs at equal settings."""
    scenario = _short(LoadScenario(filename=PANDA_YAML), 0.1)
    scenario.sensors.force_noise_std = 0.5  # the noise enters both the same way
    runs = [
        simulate_closed_loop(MakeClosedLoop(scenario, "impedance", fused=f), scenario) for f in (False, True)
    ]
    for key in ("T", "F", "y", "P", "theta"):
        assert np.array_equal(runs[0].signals[key], runs[1].signals[key]), key


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("kind", "lqr", "controllers.osc.kind: unknown kind"),
        ("osc.decoupling", "some", "controllers.osc.osc.decoupling: unknown"),
        ("osc.stiffness_position", [1.0, 2.0, 3.0], "controllers.osc.osc.stiffness_position must be 1 or 2"),
        ("osc.nullspace_target", [0.0, 1.0], "controllers.osc.osc.nullspace_target has 2 entries"),
    ],
)
def test_bad_baseline_fields_name_the_field(field, value, message):
    text = PANDA_YAML.read_text()
    scenario = LoadScenario(data=text)
    target = scenario.controllers["osc"]
    *path, last = field.split(".")
    for part in path:
        target = getattr(target, part)
    setattr(target, last, value)
    from rrc_drake.checks.input import check_scenario

    with pytest.raises(ScenarioError, match=message.replace(".", r"\.")):
        check_scenario(scenario)


def test_unknown_wall_tilt_must_be_declared():
    scenario = LoadScenario(filename=PANDA_YAML)
    a = math.radians(5.0)
    scenario.plant.wall.normal = [0.0, -math.sin(a), math.cos(a)]
    from rrc_drake.scenario.validation import validate_scenario

    with pytest.raises(ScenarioError, match="force axis"):
        validate_scenario(scenario)
    scenario.unknown_wall_tilt_deg = 4.9
    with pytest.raises(ScenarioError, match="tilted 5°"):
        validate_scenario(scenario)
    scenario.unknown_wall_tilt_deg = 5.0
    validate_scenario(scenario)
