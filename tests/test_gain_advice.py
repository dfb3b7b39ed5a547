"""The gain advice (rrc_drake.checks.gain_advice, printed by ``rrc-drake pose``): its velocity-gain bound
against the exact sampled loop it is derived from and against the stability check on the xArm7; the
simulate command's first-run message."""

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.checks.gain_advice import gain_advice, joint_damping, largest_velocity_gain, self_motion
from rrc_drake.cli import main
from rrc_drake.plant.arm_model import _example_robot_data_root

XARM_POSE = ["--tool-position", "0.45", "0", "0.2501", "--tool-rpy", str(np.pi), "0", "0"]


def _sampled(m: float, b: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Φ, Γ of m ẍ = −b ẋ + u, state [x; ẋ], exactly sampled with zero-order hold (Drake's)."""
    from pydrake.systems.analysis import DiscreteTimeApproximation
    from pydrake.systems.primitives import LinearSystem

    A = np.array([[0.0, 1.0], [0.0, -b / m]])
    B = np.array([[0.0], [1.0 / m]])
    sampled = DiscreteTimeApproximation(LinearSystem(A, B, np.eye(2), np.zeros((2, 1))), h)
    return sampled.A(), sampled.B()


def _sampled_pd(m: float, b: float, h: float, K_p: float, K_v: float) -> float:
    """ρ of u_k = −K_p x_k − K_v ẋ_k (K_p = 0: of the velocity's mode alone; x's stays at 1)."""
    Phi, Gamma = _sampled(m, b, h)
    if K_p == 0.0:
        return abs(Phi[1, 1] - Gamma[1, 0] * K_v)
    return float(np.max(np.abs(np.linalg.eigvals(Phi - Gamma @ np.array([[K_p, K_v]])))))


@pytest.mark.parametrize("m, b", [(1.4e-4, 2.0), (6.6e-3, 0.003), (1.0, 0.0), (1.8, 420.0)])
def test_the_bound_is_where_the_sampled_velocity_loop_turns_unstable(m, b):
    h = 1e-3
    K = largest_velocity_gain(m, b, h)
    assert _sampled_pd(m, b, h, 0.0, 0.999 * K) < 1.0 < _sampled_pd(m, b, h, 0.0, 1.001 * K)
    assert K == pytest.approx(2 * m / h if b == 0 else b / np.tanh(b * h / (2 * m)))
    assert b <= K <= 2 * m / h + b  # the two limits: b for b h ≫ m, 2m/h for b h ≪ m


def test_a_sampled_pd_on_a_mass_is_stable_up_to_2m_over_h_whatever_its_stiffness():
    """Jury's test of the discrete PD on a mass (b = 0): K_p h / 2 < K_v < 2m/h (module docstring)."""
    m, h = 0.5, 1e-3
    for K_p in (10.0, 1e3, 1e5):
        assert (
            _sampled_pd(m, 0.0, h, K_p, 0.99 * 2 * m / h)
            < 1.0
            < _sampled_pd(m, 0.0, h, K_p, 1.01 * 2 * m / h)
        )


def test_row_group_inertia_and_self_motion_on_a_random_arm():
    rng = np.random.default_rng(3)
    n = 7
    R = rng.standard_normal((n, n))
    H = R @ R.T + n * np.eye(n)
    J = rng.standard_normal((6, n))
    (p, _, c) = gain_advice(
        J, H, np.zeros((n, n)), {"position": slice(0, 3), "orientation": slice(3, 6)}, 1e-3, J[:1] * 0 + 1.0
    )
    Lam = np.linalg.inv(J[:3] @ np.linalg.solve(H, J[:3].T))
    assert p.inertia == pytest.approx(np.linalg.eigvalsh(Lam))
    assert p.max_velocity_gain == pytest.approx(2 * p.inertia[0] / 1e-3)
    N, NHN = self_motion(J, H)
    assert N.shape == (n, 1) and np.linalg.norm(J @ N) < 1e-12
    Q = float(np.ones(n) @ N[:, 0])
    assert c.subspace == "constraint" and c.inertia[0] == pytest.approx(NHN[0, 0] / Q**2)


def _xarm_or_skip():
    if _example_robot_data_root() is None:
        pytest.skip("example-robot-data is not installed")
    return EXAMPLES_DIR / "xarm7_table.yaml"


def test_pose_prints_the_inertia_and_the_bounds_that_agree_with_the_stability_check(capsys):
    """xarm7_table at its θ(0): the wrist's 1.4e-4 kg·m² about the tool axis, damped by joint 7's 2 N·m·s/rad,
    bounds the orientation K_vp by b·coth(bh/2m) ≈ 1.99; the stability check (every law, the wall, K_pp and
    the coupling) finds 1.53. The simple bound is within 30 % above the check's on every subspace."""
    from rrc_drake.checks.stability import stability_of
    from rrc_drake.diagrams.initial_pose import initial_configuration
    from rrc_drake.scenario.loading import LoadScenario

    path = _xarm_or_skip()
    assert main(["pose", str(path), *XARM_POSE]) == 0
    out = capsys.readouterr().out
    assert "orientation rows: Λ eigenvalues [0.000138742, 0.00582283, 0.00996513] kg·m²" in out
    assert "self-motion (r = 1): NᵀHN eigenvalues [0.00693727] kg·m² per rad" in out and "joint3" in out
    bounds = {
        line.split("#   ")[1].split(" rows")[0]: float(line.rsplit("< ", 1)[1].split()[0])
        for line in out.splitlines()
        if " rows: Λ" in line
    }
    bounds["constraint"] = float(
        next(line for line in out.splitlines() if "constraint.K_vp.initial <" in line).rsplit("< ", 1)[1]
    )
    assert bounds["orientation"] == pytest.approx(1.99, abs=0.01)
    scenario = LoadScenario(filename=path)
    check = stability_of(scenario, initial_configuration(scenario))["proposed"]
    for subspace, bound in bounds.items():
        found = check.damping_margins[subspace] * check.damping_gains[subspace]
        assert found <= bound <= 1.3 * found, subspace


def test_joint_damping_reads_the_urdf():
    from rrc_drake.plant.arm_and_wall import MakeControllerPlant
    from rrc_drake.scenario.loading import LoadScenario

    plant = MakeControllerPlant(LoadScenario(filename=_xarm_or_skip()).plant)
    assert np.diag(joint_damping(plant)) == pytest.approx([10, 10, 5, 5, 5, 2, 2])


def test_simulate_announces_the_first_run_compile(monkeypatch, capsys, tmp_path):
    """Where the kernel cache is cold, ``simulate`` (like ``reproduce``) says numba compiles once."""
    from rrc_drake import reproduce
    from rrc_drake.kernels import FIRST_RUN_MESSAGE

    class StopError(Exception):
        pass

    def stop(*args, **kwargs):
        raise StopError

    monkeypatch.setattr(reproduce, "cache_is_cold", lambda: True)
    monkeypatch.setattr(reproduce, "run_scenario", stop)
    with pytest.raises(StopError):
        reproduce.simulate(EXAMPLES_DIR / "sim1a.yaml", tmp_path / "out")
    assert FIRST_RUN_MESSAGE.split("{")[0] in capsys.readouterr().out
    assert not (tmp_path / "out").exists()
    monkeypatch.setattr(reproduce, "cache_is_cold", lambda: False)
    with pytest.raises(StopError):
        reproduce.simulate(EXAMPLES_DIR / "sim1a.yaml", tmp_path / "out")
    assert FIRST_RUN_MESSAGE.split("{")[0] not in capsys.readouterr().out
