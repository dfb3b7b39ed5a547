"""Kinematic objectives, null-space bases, g = A ∂G/∂θ (23)–(24) and the optimal configuration (29).

Every analytic derivative is checked against central differences; the optimum against the paper and
docs/manipulability.md.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from rrc_drake import FOUR_LINK_URDF
from rrc_drake.kernels import constraint as constraint_kernel
from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.models import planar_arm_urdf
from rrc_drake.objectives import (
    DidNotConvergeError,
    JointRangeObjective,
    Manipulability,
    OptimalityConstraint,
    PartitionedNullspace,
    ProjectedNullspace,
    SerialChainKinematics,
    WeightedSum,
    _contract_second_derivatives,
    _skew,
    max_manipulability_along,
    null_space_named,
    objective_named,
    optimal_configuration,
    tip_derivative_tensors,
)
from rrc_drake.objectives.constraint import pack_constraint
from rrc_drake.objectives.measures import PostureObjective
from rrc_drake.systems.constraint import KinematicConstraint

SQRT3 = np.sqrt(3.0)
THETA_SIM1 = np.array([np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3])  # tip at (2, 0)
THETA_ARCH = np.array([np.pi / 2, -np.pi / 2, 0.0, -np.pi / 2])  # φ = (π/2, 0, 0, −π/2), tip at (2, 0)
THETA_PAPER = np.array([1.697202, -1.570791, -0.252815, -1.570791])  # the paper's θ*(0)
THETA_SPEC_ABSOLUTE = np.array([1.697136, -np.pi / 2, -0.252680, -np.pi / 2])
THETA_SPEC_JOINT = np.array([1.474180, -0.752904, -1.449102, -0.704530])

# A spatial 5-joint chain with non-parallel axes (so ∂a_i/∂θ_q = a_q × a_i ≠ 0 is exercised), m = 3.
_SPATIAL_JOINTS = [
    ("0 0 0", "0 0 1"),
    ("0 0 0.4", "0 1 0"),
    ("0.5 0 0.1", "1 0 0"),
    ("0.3 0.2 0", "0 0.6 0.8"),
    ("0.4 0 0", "0 0 1"),
]


def _spatial_urdf() -> str:
    links = "".join(
        f'<link name="l{i}"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
        for i in range(1, 6)
    )
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="{"base" if i == 1 else f"l{i - 1}"}"/>'
        f'<child link="l{i}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
        '<limit effort="1" lower="-10" upper="10" velocity="1"/></joint>'
        for i, (xyz, axis) in enumerate(_SPATIAL_JOINTS, start=1)
    )
    return (
        '<?xml version="1.0"?><robot name="spatial"><link name="base"/>'
        f'{links}<frame name="tip" link="l5" xyz="0.3 0.1 0.05"/>'
        '<joint name="weld" type="fixed"><parent link="world"/><child link="base"/></joint>'
        f"{joints}</robot>"
    )


def _plant(urdf: str | None = None) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    if urdf is None:
        Parser(plant).AddModels(str(FOUR_LINK_URDF))
    else:
        Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.Finalize()
    return plant


def _spatial_frame() -> TaskFrameConfig:
    c, s = np.cos(0.5), np.sin(0.5)
    return TaskFrameConfig(
        axes=[[c, s, 0.0], [0.0, 0.0, -1.0], [-s, c, 0.0]], origin=[0.1, 0.2, 0.3], num_position=2
    )


@pytest.fixture(scope="module")
def kin4() -> TaskKinematics:
    return TaskKinematics(_plant(), "tip", TaskFrameConfig())


@pytest.fixture(scope="module")
def kin7() -> TaskKinematics:
    return TaskKinematics(_plant(planar_arm_urdf(7)), "tip", TaskFrameConfig())


@pytest.fixture(scope="module")
def kin_spatial() -> TaskKinematics:
    return TaskKinematics(_plant(_spatial_urdf()), "tip", _spatial_frame())


def _kins(request: pytest.FixtureRequest, names: tuple[str, ...]) -> list[TaskKinematics]:
    return [request.getfixturevalue(n) for n in names]


ALL_ARMS = ("kin4", "kin7", "kin_spatial")


def _central(f: Callable[[np.ndarray], np.ndarray | float], q: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """∂f/∂θ by central differences, derivative index last."""
    cols = []
    for k in range(q.size):
        e = np.zeros_like(q)
        e[k] = h
        cols.append((np.asarray(f(q + e)) - np.asarray(f(q - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def _close(analytic: np.ndarray, numeric: np.ndarray, rel: float = 1e-6) -> None:
    """Agreement to ``rel`` relative to the tensor's largest entry."""
    scale = max(np.abs(analytic).max(), np.abs(numeric).max(), 1e-12)
    np.testing.assert_allclose(analytic, numeric, rtol=rel, atol=rel * scale)


def _random_poses(n: int, count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, n))


# ---------------------------------------------------------------------------------------------------------
# Derivative tensors.
# ---------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("arm", ALL_ARMS)
def test_derivative_tensors_match_central_differences(request: pytest.FixtureRequest, arm: str) -> None:
    (kin,) = _kins(request, (arm,))
    chain = SerialChainKinematics(kin)
    for q in _random_poses(kin.n, 4, seed=1):
        s = chain.evaluate(q)
        np.testing.assert_allclose(s.J, kin.jacobian(q), atol=1e-12)
        np.testing.assert_allclose(s.y, kin.position(q), atol=1e-12)
        _close(s.dJ, _central(kin.jacobian, q))
        _close(s.d2J, _central(lambda x: chain.evaluate(x).dJ, q))
        # Symmetries: ∂J_k/∂θ_l = ∂J_l/∂θ_k; ∂²J fully symmetric in (k, l, q).
        np.testing.assert_allclose(s.dJ, s.dJ.transpose(0, 2, 1), atol=1e-14)
        np.testing.assert_allclose(s.d2J, s.d2J.transpose(0, 2, 1, 3), atol=1e-14)
        np.testing.assert_allclose(s.d2J, s.d2J.transpose(0, 3, 2, 1), atol=1e-14)
        # The contraction used by the manipulability Hessian, both paths (dense n³ and O(n²) sums).
        M = np.random.default_rng(2).normal(size=(kin.m, kin.n))
        expected = np.einsum("ij,ijkq->kq", M, s.d2J)
        _close(s.contract_d2J(M), expected, rel=1e-12)
        _close(
            _contract_second_derivatives(s.a, s.J_W, _skew(s.a), _skew(s.a) @ s.J_W, M.T @ s.R_CW),
            expected,
            rel=1e-12,
        )


@pytest.mark.parametrize("arm", ALL_ARMS)
def test_tensors_from_axes_origins_and_tip(request: pytest.FixtureRequest, arm: str) -> None:
    """The (a_i, o_i, p_WE) form equals the spatial-Jacobian form (J_k = a_k × (p_WE − o_k))."""
    (kin,) = _kins(request, (arm,))
    chain = SerialChainKinematics(kin)
    q = _random_poses(kin.n, 1, seed=3)[0]
    a, o, p_WE = kin.joint_axes_and_origins(q)
    J_W, dJ_W, d2J_W = tip_derivative_tensors(a, o, p_WE)
    s = chain.evaluate(q)
    np.testing.assert_allclose(s.a, a, atol=1e-12)
    np.testing.assert_allclose(J_W, s.J_W, atol=1e-12)
    np.testing.assert_allclose(dJ_W, s.dJ_W, atol=1e-12)
    np.testing.assert_allclose(d2J_W, s.d2J_W, atol=1e-12)
    R = kin.task_frame.R_CW
    np.testing.assert_allclose(np.einsum("ci,ijk->cjk", R, dJ_W), s.dJ, atol=1e-12)


def test_tensors_vectorize_to_32_joints() -> None:
    kin = TaskKinematics(_plant(planar_arm_urdf(32)), "tip", TaskFrameConfig())
    chain = SerialChainKinematics(kin)
    q = _random_poses(32, 1, seed=4)[0] * 0.2
    s = chain.evaluate(q)
    assert s.d2J.shape == (2, 32, 32, 32)
    _close(s.dJ, _central(kin.jacobian, q))
    k = 7  # one slice of ∂²J by central differences
    _close(s.d2J[..., k], _central(lambda x: chain.evaluate(x).dJ[:, :, k], q))
    # The O(n²) contraction (used for n > 12) against the full tensor, and the manipulability Hessian.
    M = np.random.default_rng(5).normal(size=(2, 32))
    _close(s.contract_d2J(M), np.einsum("ij,ijkq->kq", M, s.d2J), rel=1e-12)
    obj = Manipulability("absolute")
    _close(obj.evaluate(s).hess, _central(lambda x: obj.evaluate(chain.evaluate(x), 1).grad, q))


# ---------------------------------------------------------------------------------------------------------
# Objectives.
# ---------------------------------------------------------------------------------------------------------


def _objectives(n: int) -> list:
    lo = -np.linspace(1.0, 2.0, n)
    hi = np.linspace(1.5, 2.5, n)
    return [
        Manipulability("joint"),
        Manipulability("absolute"),
        JointRangeObjective(lo, hi),
        WeightedSum([(1.0, Manipulability("joint")), (0.3, JointRangeObjective(lo, hi))]),
    ]


@pytest.mark.parametrize("arm", ALL_ARMS)
def test_objective_gradient_and_hessian(request: pytest.FixtureRequest, arm: str) -> None:
    (kin,) = _kins(request, (arm,))
    chain = SerialChainKinematics(kin)
    for obj in _objectives(kin.n):
        for q in _random_poses(kin.n, 3, seed=5):
            v = obj.evaluate(chain.evaluate(q), order=2)
            assert v.G == pytest.approx(obj.evaluate(chain.evaluate(q), order=0).G, rel=1e-14)
            _close(v.grad, _central(lambda x, o=obj: o.evaluate(chain.evaluate(x), 0).G, q))
            _close(v.hess, _central(lambda x, o=obj: o.evaluate(chain.evaluate(x), 1).grad, q))


def test_manipulability_conventions(kin4: TaskKinematics) -> None:
    """w = √det(JJᵀ) and w = √det(J S⁻¹ S⁻ᵀ Jᵀ) (docs/manipulability.md); at the paper's θ* the absolute one
    is isotropic."""
    chain = SerialChainKinematics(kin4)
    S_inv = np.linalg.inv(np.tril(np.ones((4, 4))))
    for q in [*_random_poses(4, 3, seed=6), THETA_PAPER]:
        J = kin4.jacobian(q)
        assert Manipulability("joint").evaluate(chain.evaluate(q), 0).G == pytest.approx(
            np.sqrt(np.linalg.det(J @ J.T)), rel=1e-12
        )
        Jphi = J @ S_inv
        assert Manipulability("absolute").evaluate(chain.evaluate(q), 0).G == pytest.approx(
            np.sqrt(np.linalg.det(Jphi @ Jphi.T)), rel=1e-12
        )
    Jphi = kin4.jacobian(THETA_SPEC_ABSOLUTE) @ S_inv
    np.testing.assert_allclose(Jphi @ Jphi.T, 2 * np.eye(2), atol=1e-5)


def test_unknown_names_and_singular_arm(kin4: TaskKinematics) -> None:
    with pytest.raises(ValueError, match="objective"):
        objective_named("dexterity")
    with pytest.raises(ValueError, match="null space"):
        null_space_named("qr")
    with pytest.raises(ValueError, match="reference"):
        null_space_named("projected", kin4)
    with pytest.raises(ValueError, match="measure"):
        Manipulability("relative")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="joint limits"):
        JointRangeObjective([0.0, 1.0], [0.0, 2.0])
    chain = SerialChainKinematics(kin4)
    with pytest.raises(ValueError, match="singular"):
        Manipulability().evaluate(chain.evaluate(np.zeros(4)), order=1)  # straight arm
    with pytest.raises(ValueError, match="θ"):
        chain.evaluate(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="size 4"):
        chain.evaluate(np.zeros(3))


# ---------------------------------------------------------------------------------------------------------
# Null-space bases and g = A ∂G/∂θ.
# ---------------------------------------------------------------------------------------------------------


def _bases(kin: TaskKinematics, q_ref: np.ndarray) -> list:
    return [PartitionedNullspace(), ProjectedNullspace.at_pose(kin, q_ref)]


@pytest.mark.parametrize("arm", ALL_ARMS)
def test_null_space_bases(request: pytest.FixtureRequest, arm: str) -> None:
    (kin,) = _kins(request, (arm,))
    chain = SerialChainKinematics(kin)
    r = kin.n - kin.m
    poses = _random_poses(kin.n, 4, seed=7)
    for basis in _bases(kin, poses[0]):
        for i, q in enumerate(poses):
            # The projected basis is for a neighbourhood of its reference: test it near there.
            q = q if isinstance(basis, PartitionedNullspace) else poses[0] + 0.1 * (poses[i] - poses[0])
            s = chain.evaluate(q)
            A, dA = basis.derivative(s.J, s.dJ)
            np.testing.assert_allclose(A, basis.matrix(s.J), atol=1e-14)
            np.testing.assert_allclose(A @ s.J.T, 0.0, atol=1e-12)
            assert A.shape == (r, kin.n)
            assert np.linalg.matrix_rank(A) == r
            _close(dA, _central(lambda x, b=basis: b.matrix(chain.evaluate(x).J), q))
            v = np.random.default_rng(i).normal(size=kin.n)
            _close(basis.derivative_times(s.J, s.dJ, v)[1], np.einsum("ajk,j->ak", dA, v), rel=1e-12)
    # At its reference the projected basis is the orthonormal null-space basis.
    P = ProjectedNullspace.at_pose(kin, poses[0])
    A = P.matrix(kin.jacobian(poses[0]))
    np.testing.assert_allclose(A @ A.T, np.eye(r), atol=1e-12)


def test_partitioned_basis_reports_singular_J1(kin4: TaskKinematics) -> None:
    """Links 3–4 fold back onto the line of link 1: J₁'s columns are parallel, J itself has full rank."""
    q = np.array([0.0, 0.0, 0.5, -1.0])
    J = kin4.jacobian(q)
    assert np.linalg.matrix_rank(J) == 2
    with pytest.raises(ValueError, match=r"J₁.*singular.*condition number.*ProjectedNullspace"):
        PartitionedNullspace().matrix(J)
    A = ProjectedNullspace.at_pose(kin4, q).matrix(J)  # the alternative works there
    np.testing.assert_allclose(A @ J.T, 0.0, atol=1e-12)


@pytest.mark.parametrize("arm", ALL_ARMS)
@pytest.mark.parametrize("measure", ["joint", "absolute"])
def test_constraint_jacobian(request: pytest.FixtureRequest, arm: str, measure: str) -> None:
    (kin,) = _kins(request, (arm,))
    poses = _random_poses(kin.n, 3, seed=8)
    for null_space in ("partitioned", "projected"):
        c = OptimalityConstraint(kin, Manipulability(measure), null_space, reference=poses[0])
        for q in poses if null_space == "partitioned" else poses[:1] + 0.05:
            g, dg = c(q)
            assert g.shape == (kin.n - kin.m,) and dg.shape == (kin.n - kin.m, kin.n)
            _close(dg, _central(lambda x, cc=c: cc.evaluate(x, jacobian=False).g, q))
            ev = c.evaluate(q)
            np.testing.assert_allclose(g, ev.A @ ev.objective.grad, atol=1e-14)


def test_constraint_at_the_papers_pose(kin4: TaskKinematics) -> None:
    """docs/manipulability.md: at the paper's θ*, g ≈ 0 with the absolute-angle measure and g ≈ [−0.53, 0.20]
    with the
    joint-angle one."""
    g_abs, _ = OptimalityConstraint(kin4, Manipulability("absolute"))(THETA_PAPER)
    g_joint, _ = OptimalityConstraint(kin4, Manipulability("joint"))(THETA_PAPER)
    assert np.linalg.norm(g_abs) < 1e-5
    np.testing.assert_allclose(g_joint, [-0.53, 0.20], atol=5e-3)


# ---------------------------------------------------------------------------------------------------------
# Optimal configuration (29) and w_max.
# ---------------------------------------------------------------------------------------------------------


def test_optimal_configuration_absolute_measure_gives_the_papers_pose(kin4: TaskKinematics) -> None:
    start = THETA_ARCH  # the symmetric arch φ = (π/2, 0, 0, −π/2), tip at (2, 0)
    res = optimal_configuration(kin4, Manipulability("absolute"), [SQRT3, 0.0], start)
    assert res.converged and res.g_norm < 1e-10 and res.tip_error < 1e-10
    np.testing.assert_allclose(res.theta, THETA_PAPER, atol=2e-4)
    np.testing.assert_allclose(res.theta, THETA_SPEC_ABSOLUTE, atol=1e-5)
    assert res.objective == pytest.approx(2.0, abs=1e-9)  # the isotropic maximum n/2
    assert res.is_local_max


def test_optimal_configuration_joint_measure(kin4: TaskKinematics) -> None:
    for start in (THETA_SIM1, THETA_ARCH):
        res = optimal_configuration(kin4, Manipulability("joint"), [SQRT3, 0.0], start)
        assert res.converged and res.g_norm < 1e-10 and res.tip_error < 1e-10
        np.testing.assert_allclose(res.theta, THETA_SPEC_JOINT, atol=1e-5)
        assert res.objective == pytest.approx(4.4829, abs=1e-4)
        assert res.is_local_max


def test_absolute_measure_maxima_are_not_unique(kin4: TaskKinematics) -> None:
    """From the Simulation-1 pose the flow reaches another isotropic maximum (w = 2): a permutation of the
    paper's absolute link angles φ = (1.697, 0.126, −0.126, −1.697)."""
    res = optimal_configuration(kin4, Manipulability("absolute"), [SQRT3, 0.0], THETA_SIM1)
    assert res.converged and res.objective == pytest.approx(2.0, abs=1e-9)
    phi = np.cumsum(res.theta)
    phi_paper = np.cumsum(THETA_SPEC_ABSOLUTE)
    np.testing.assert_allclose(np.sort(phi), np.sort(phi_paper), atol=1e-5)
    assert not np.allclose(res.theta, THETA_SPEC_ABSOLUTE, atol=1e-3)


def test_optimal_configuration_leaves_saddles(kin4: TaskKinematics) -> None:
    """The symmetric arch φ = (α, 0, 0, −α) at x = 2.5 is a stationary point of the absolute-angle w (by
    symmetry) but a saddle (w = 1.99609 < 2): without the escape Newton stops there and says so."""
    alpha = np.arccos(0.25)
    start = [alpha, -alpha, 0.0, -alpha]
    stuck = optimal_configuration(
        kin4, Manipulability("absolute"), [2.5, 0.0], start, max_saddle_escapes=0, raise_on_failure=False
    )
    assert stuck.g_norm < 1e-10 and not stuck.is_local_max and not stuck.converged
    assert "not" in stuck.message and "maximum" in stuck.message
    assert stuck.objective == pytest.approx(1.99609, abs=1e-5)
    res = optimal_configuration(kin4, Manipulability("absolute"), [2.5, 0.0], start)
    assert res.converged and res.is_local_max and res.saddle_escapes >= 1
    assert res.objective == pytest.approx(2.0, abs=1e-9)


def test_optimal_configuration_reports_failure(kin4: TaskKinematics) -> None:
    obj = Manipulability("joint")
    with pytest.raises(DidNotConvergeError, match="did not converge"):
        optimal_configuration(kin4, obj, [SQRT3, 0.0], THETA_SIM1, max_flow_steps=3, newton=False)
    res = optimal_configuration(
        kin4, obj, [SQRT3, 0.0], THETA_SIM1, max_flow_steps=3, max_newton_steps=1, raise_on_failure=False
    )
    assert not res.converged and "did not converge" in res.message
    with pytest.raises(ValueError, match="tip target"):
        optimal_configuration(kin4, obj, [SQRT3], THETA_SIM1)
    with pytest.raises(ValueError, match="starting pose"):
        optimal_configuration(kin4, obj, [SQRT3, 0.0], THETA_SIM1[:3])


def test_max_manipulability_along_x(kin4: TaskKinematics) -> None:
    xs = [SQRT3, 2.1, 2.5]
    targets = [[x, 0.0] for x in xs]
    prof = max_manipulability_along(kin4, Manipulability("joint"), targets, THETA_SIM1, num_starts=3, seed=1)
    assert prof.values[0] == pytest.approx(4.4829, abs=1e-4)
    assert not prof.any_larger, (prof.values, prof.multistart_values)
    assert np.all(np.isfinite(prof.multistart_values))
    np.testing.assert_array_less(prof.multistart_values, prof.values + 1e-7)
    for y, q in zip(targets, prof.thetas, strict=True):
        np.testing.assert_allclose(kin4.position(q), y, atol=1e-10)
    # The absolute measure is bounded by n/2 = 2, reached along this stretch of the wall.
    prof_abs = max_manipulability_along(
        kin4, Manipulability("absolute"), targets, THETA_ARCH, num_starts=1, check_every=3
    )
    np.testing.assert_allclose(prof_abs.values, 2.0, atol=1e-9)


# ---------------------------------------------------------------------------------------------------------
# The KinematicConstraint system.
# ---------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("arm", ["kin4", "kin7"])
def test_kinematic_constraint_system(request: pytest.FixtureRequest, arm: str) -> None:
    (kin,) = _kins(request, (arm,))
    n, r = kin.n, kin.n - kin.m
    assert (arm, r) in (("kin4", 2), ("kin7", 5))
    obj = Manipulability("absolute")
    system = KinematicConstraint(kin, obj)
    assert system.num_input_ports() == 1 and system.GetInputPort("joint_state").size() == 2 * n
    sizes = {system.get_output_port(i).get_name(): system.get_output_port(i).size() for i in range(3)}
    assert sizes == {"psi": r, "psidot": r, "dg_dtheta": r * n}
    context = system.CreateDefaultContext()
    reference = OptimalityConstraint(kin, obj)
    rng = np.random.default_rng(9)
    for _ in range(3):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, n), rng.normal(size=n)])
        system.GetInputPort("joint_state").FixValue(context, x)
        g, dg = reference(x[:n])
        np.testing.assert_allclose(system.GetOutputPort("psi").Eval(context), g, atol=1e-12)
        np.testing.assert_allclose(system.GetOutputPort("dg_dtheta").Eval(context), dg.ravel(), atol=1e-12)
        np.testing.assert_allclose(system.GetOutputPort("psidot").Eval(context), dg @ x[n:], atol=1e-12)
    # One evaluation per input change, shared by the three outputs; time alone does not invalidate it.
    calls = []
    inner = system.constraint.evaluate
    system.constraint.evaluate = lambda *a, **k: calls.append(1) or inner(*a, **k)
    system.GetInputPort("joint_state").FixValue(context, np.full(2 * n, 0.3))
    for t in (0.0, 1.0):
        context.SetTime(t)
        for name in ("psi", "psidot", "dg_dtheta"):
            system.GetOutputPort(name).Eval(context)
    assert len(calls) == 1
    system.GetInputPort("joint_state").FixValue(context, np.full(2 * n, np.nan))
    with pytest.raises(ValueError, match="joint_state"):
        system.GetOutputPort("psi").Eval(context)


def test_kinematic_constraint_projected_basis(kin4: TaskKinematics) -> None:
    system = KinematicConstraint(
        kin4, Manipulability("absolute"), null_space="projected", reference=THETA_PAPER
    )
    context = system.CreateDefaultContext()
    system.GetInputPort("joint_state").FixValue(context, np.concatenate([THETA_SPEC_ABSOLUTE, np.zeros(4)]))
    assert np.linalg.norm(system.GetOutputPort("psi").Eval(context)) < 1e-5


def _compiled_constraint(con: OptimalityConstraint, q: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """(status, g, ∂g/∂θ) of the fast step's kernel (rrc_drake.kernels.constraint) at θ = q."""
    packed = pack_constraint(con)
    assert packed is not None
    s = con.chain.evaluate(q)
    g, dg = np.empty(con.r), np.empty((con.r, con.n))
    c = np.ascontiguousarray
    status = constraint_kernel.optimality_constraint_terms(
        c(q), c(s.J), c(s.J_W), c(s.a), packed.S_v, packed.S_w, packed.orientation, packed.terms,
        packed.count, packed.null_kind, packed.B, packed.max_condition, g, dg,
    )  # fmt: skip
    return status, g, dg


@pytest.mark.parametrize("arm", ALL_ARMS)
def test_the_compiled_constraint_equals_the_python_one(request: pytest.FixtureRequest, arm: str) -> None:
    """The fast step's (23) g = A ∂G/∂θ and ∂g/∂θ against OptimalityConstraint.evaluate (the modular
    diagram's): every objective kind, a weighted sum, both bases, three poses, to 1e-12 of their size."""
    (kin,) = _kins(request, (arm,))
    poses = _random_poses(kin.n, 3, seed=11)
    objectives = [*_objectives(kin.n), PostureObjective(poses[0], np.linspace(0.5, 2.0, kin.n))]
    for basis in _bases(kin, poses[0]):
        for objective in objectives:
            con = OptimalityConstraint(kin, objective, basis)
            for q in poses:
                q = poses[0] + 0.1 * (q - poses[0])  # near the projected basis' reference
                status, g, dg = _compiled_constraint(con, q)
                ref = con.evaluate(q)
                assert status == 0, (objective, basis)
                for value, expected in ((g, ref.g), (dg, ref.dg_dtheta)):
                    scale = max(1.0, float(np.abs(expected).max()))
                    np.testing.assert_allclose(value, expected, rtol=0.0, atol=1e-12 * scale)


def test_the_compiled_constraint_hands_singular_cases_back(kin4: TaskKinematics) -> None:
    """Where (24) needs the exact condition number of J₁ (singular here) or w is at its floor, the kernel
    returns its fallback status and computes nothing: the Python path then decides, with its message."""
    q = np.array([0.0, 0.0, 0.5, -1.0])  # J₁ singular (test_partitioned_basis_reports_singular_J1)
    con = OptimalityConstraint(kin4, Manipulability("joint"), PartitionedNullspace())
    assert _compiled_constraint(con, q)[0] == constraint_kernel.FALLBACK_CONDITION
    with pytest.raises(ValueError, match="J₁"):
        con.evaluate(q)
    stretched = np.zeros(4)  # a straight arm: w = 0
    con = OptimalityConstraint(kin4, Manipulability("joint"), ProjectedNullspace.at_pose(kin4, THETA_SIM1))
    assert _compiled_constraint(con, stretched)[0] == constraint_kernel.FALLBACK_SINGULAR
