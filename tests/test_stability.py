"""The stability check of the sampled loop (rrc_drake.checks.stability): its pieces against independent
computations, and its verdicts against short runs (a loop it passes does not chatter, one it refuses does,
growing by its predicted pole per sample)."""

import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.primitives import FirstOrderTaylorApproximation

from rrc_drake import EXAMPLES_DIR
from rrc_drake.checks.stability import stability_of, stable_bound
from rrc_drake.checks.stability_model import (
    PlantLinearizer,
    force_law_linear,
    tracking_law_linear,
    tracking_operating_regressor,
)
from rrc_drake.cli import main
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.plant.arm_model import _example_robot_data_root
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.systems.adaptive import (
    AdaptiveGain,
    ForceLawParams,
    PositionLawParams,
    _ForceLaw,
    _TrackingLaw,
)

XARM = "robots/xarm_description/urdf/xarm7.urdf"
XARM_THETA0 = "[0.0, 0.124, 0.0, 0.852, 0.0, 0.728, 0.0]"


def _simulate_lti(lti, inputs: np.ndarray) -> np.ndarray:
    z = np.zeros(lti.A.shape[0])
    out = []
    for u in inputs:
        out.append(lti.C @ z + lti.D @ u)
        z = lti.A @ z + lti.B @ u
    return np.array(out)


def test_tracking_law_linearization_matches_the_law_about_zero_error():
    """The law's own kernel, driven by small errors about a nonzero x_d with every rate on (C, B, A, d and
    the error gains adapting), agrees with the linear model to second order (module docstring)."""
    params = PositionLawParams(
        W_p=1.0,
        W_v=0.05,
        d_p=AdaptiveGain(0.3, 2.0e4, 40.0),
        K_pp=AdaptiveGain(500.0, 1.0e6, 3.0e3),
        K_vp=AdaptiveGain(40.0, 2.0e4, 50.0),
        C=AdaptiveGain(2.0, 3.0e3, 20.0),
        B=AdaptiveGain(0.5, 1.0e3, 10.0),
        A=AdaptiveGain(0.1, 100.0, 1.0),
    )
    size, h = 2, 1e-3
    law = _TrackingLaw(size, params, ("a", "b", "c", "d", "e"), "F_p", h)
    y_d, ydot_d, yddot_d = np.array([0.45, -0.2]), np.array([0.1, 0.05]), np.array([-0.3, 0.2])
    sigma0 = tracking_operating_regressor(law, y_d, ydot_d, yddot_d)
    lti = tracking_law_linear(law, sigma0)
    rng = np.random.default_rng(3)
    eps = 1e-6
    d = eps * rng.standard_normal((40, 2 * size))
    z = law.initial_state.copy()
    F0, out = law.law.G0 @ sigma0, []
    for dk in d:
        z_new = z.copy()
        out.append(law.update([y_d, ydot_d, yddot_d, y_d + dk[:size], ydot_d + dk[size:]], z, z_new) - F0)
        z = z_new
    linear = _simulate_lti(lti, d)
    assert np.max(np.abs(np.array(out) - linear)) < 1e-3 * np.max(np.abs(linear))
    assert lti.A.shape == (size, size)  # one state per row: the error gains' adaptation is second order


def test_force_law_linearization_matches_the_law_about_zero_error():
    params = ForceLawParams(
        W_pf=1.0, W_If=11.6, d_f=AdaptiveGain(0.0, 19.2, 0.5), K_I=AdaptiveGain(120.0, 3.53, 1.0)
    )
    law = _ForceLaw(1, params, ("P_d", "P", "zdot"), "F_f", 1e-3)
    lti = force_law_linear(law, in_contact=True)
    P_d = np.array([10.0])
    eps = 1e-5
    d = eps * np.random.default_rng(4).standard_normal((60, 2))
    z, out = law.initial_state.copy(), []
    for dk in d:
        z_new = z.copy()
        out.append(law.update([P_d, P_d + dk[:1], dk[1:]], z, z_new) - P_d - law.law.G0[:, 0])
        z = z_new
    linear = _simulate_lti(lti, d)
    assert np.max(np.abs(np.array(out) - linear)) < 1e-3 * np.max(np.abs(linear))


def test_plant_differences_agree_with_drakes_taylor_approximation_off_contact():
    """Off the wall (the Panda's θ(0), 1 mm above the table) Drake's AutoDiff linearization works and
    must give the same A, B as the check's central differences."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    theta = np.asarray(scenario.theta0)
    lin = PlantLinearizer(scenario, 1e-3)
    n = lin.n
    u = np.linspace(-3.0, 3.0, n)
    A, B = lin.continuous(theta, u)
    lin.derivatives(theta, np.zeros(n), u)  # sets the context
    port = lin.diagram.get_input_port(0)
    taylor = FirstOrderTaylorApproximation(
        lin.diagram,
        lin.context,
        input_port_index=port.get_index(),
        output_port_index=lin.diagram.get_output_port(0).get_index(),
    )
    assert np.allclose(A, taylor.A(), rtol=1e-5, atol=1e-5 * np.abs(taylor.A()).max())
    assert np.allclose(B, taylor.B(), rtol=1e-7, atol=1e-9)
    model = lin.linearize(theta)
    assert not model.in_contact
    # u* holds the arm: v̇ = 0 at rest
    assert np.max(np.abs(lin.derivatives(theta, np.zeros(n), model.u_eq)[n:])) < 1e-8


def test_start_of_contact_presses_the_tip_to_the_set_point():
    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    theta0 = np.asarray(scenario.theta0)
    lin = PlantLinearizer(scenario, 1e-3)
    from rrc_drake.kinematics import TaskKinematics

    kin = TaskKinematics(lin.arm.plant, lin.arm.tip_frame, scenario.task_frame, theta0)
    theta = lin.contact_start(scenario, kin, theta0)
    P = lin.force(theta, np.zeros(lin.n))
    assert P == pytest.approx(scenario.trajectory.P_d, rel=1e-3)
    y0, y = kin.evaluate(theta0).y, kin.evaluate(theta).y
    assert np.max(np.abs(y[:5] - y0[:5])) < 1e-8  # x, y and the orientation unchanged
    # ∂P/∂θ: the wall's stiffness along the tip's normal motion (P = k·depth, k = 1e4 N/m)
    dz = np.linalg.pinv(kin.evaluate(theta).J)[:, -1]  # joint motion moving z_C by 1 m, nothing else
    assert lin.linearize(theta).Cy[-1, :7] @ dz == pytest.approx(scenario.plant.wall.stiffness, rel=1e-4)


def _xarm_scenario(tmp_path: Path, orientation_K_vp: float, duration: float) -> Path:
    """The Panda's task and gains on the xArm7, its collision meshes stripped into tmp_path (proposed)."""
    root = _example_robot_data_root()
    if root is None:
        pytest.skip("example-robot-data is not installed")
    text = re.sub(r"<collision\b.*?</collision>", "", (root / XARM).read_text(), flags=re.S)
    (tmp_path / "xarm7.urdf").write_text(text)
    yaml = (EXAMPLES_DIR / "panda_table.yaml").read_text()
    yaml = yaml[: yaml.index("  jt:")]
    for pattern, repl in (
        (r"model_file: .*", f"model_file: {tmp_path / 'xarm7.urdf'}"),
        (r"  locked_joints: .*\n", ""),
        (r"frame: panda_hand_tcp", "frame: link_eef"),
        (r"\ntheta0: .*", f"\ntheta0: {XARM_THETA0}"),
        (r"\ntheta0_start: .*", f"\ntheta0_start: {XARM_THETA0}"),
        (r"\nduration: .*", f"\nduration: {duration}"),
        (r"\nname: panda_table", "\nname: xarm7_table"),
        (r"K_vp: \{initial: 5.0, k1: 0.0\}", f"K_vp: {{initial: {orientation_K_vp}, k1: 0.0}}"),
    ):
        yaml, count = re.subn(pattern, repl, yaml, count=1)
        assert count == 1, pattern
    path = tmp_path / f"xarm_{orientation_K_vp}.yaml"
    path.write_text(yaml)
    return path


def _sign_flips(T: np.ndarray) -> float:
    """The fraction of samples at which the torque of the joint that flips most reverses its sign."""
    s = np.sign(T)
    return float(np.max(np.mean(s[1:] * s[:-1] < 0, axis=0)))


def test_refused_loop_chatters_at_the_predicted_pole_and_a_passed_one_does_not(tmp_path):
    """The Panda's orientation K_vp = 5 on the xArm7's light wrist: refused (exit 2, naming the
    orientation gains); run anyway, the torques flip sign every sample and grow by ≈ |pole| per sample
    until they clip. K_vp = 0.5 passes and the same run is smooth."""
    bad = _xarm_scenario(tmp_path, 5.0, 0.012)
    assert main(["simulate", str(bad), "--out", str(tmp_path / "refused")]) == 2
    assert not (tmp_path / "refused").exists()
    scenario = LoadScenario(filename=bad)
    check = stability_of(scenario, np.asarray(scenario.theta0))["proposed"]
    assert not check.stable and check.subspace == "orientation"
    assert check.pole.real < -2.0 and abs(check.pole.imag) < 1e-9
    assert 0.1 < check.damping_scale < 0.5  # K_vp ≲ 1.5 (0.5 passes below)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
    T = run.signals["T"]
    assert _sign_flips(T[1:]) > 0.9
    wrist = T[1:6, 6]  # joint 7, before it reaches its 20 N·m limit
    ratios = wrist[1:] / wrist[:-1]
    assert np.all(ratios < 0) and np.median(np.abs(ratios)) == pytest.approx(abs(check.pole), rel=0.2)

    good = LoadScenario(filename=_xarm_scenario(tmp_path, 0.5, 0.012))
    check = stability_of(good, np.asarray(good.theta0))["proposed"]
    assert check.stable and check.spectral_radius <= stable_bound(1e-3)
    loop = MakeClosedLoop(good, "proposed", fused=True)
    T = simulate_closed_loop(loop, good).signals["T"]
    assert _sign_flips(T[1:]) < 0.3
    assert np.max(np.abs(T[1:]) / loop.arm.effort_limits) < 0.5  # far from every effort limit


def test_paper_scenario_passes_and_reports_its_radius(tmp_path):
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim2.yaml")
    from rrc_drake.diagrams.initial_pose import initial_configuration

    checks = stability_of(scenario, initial_configuration(scenario))
    for check in checks.values():
        assert check.stable
        assert set(check.radius) == {"theta0", "contact"}
        assert check.metrics()["stability_spectral_radius"] == check.spectral_radius


def test_panda_passes_and_its_documented_failure_is_reported_not_refused():
    """`make reproduce` is not blocked: proposed and WP pass; JᵀF alone (expected_status: diverged) has an
    unstable self-motion (the elbow rolling over under gravity), reported in the metrics, not refused."""
    from rrc_drake.checks.stability import check_stability

    scenario = LoadScenario(filename=EXAMPLES_DIR / "panda_table.yaml")
    metrics = check_stability(scenario, np.asarray(scenario.theta0))  # raises if it refuses
    assert metrics["proposed"]["stability_stable"] and metrics["wp"]["stability_stable"]
    jt = metrics["jt"]
    assert not jt["stability_stable"] and jt["stability_subspace"] is None
    pole = jt["stability_dominant_pole"]
    assert pole[0] > 1.001 and pole[1] == 0.0  # a real, slow instability: not chatter


def test_margins_of_the_xarm7_agree_with_its_largest_stable_K_vp_and_the_message_names_the_fields(tmp_path):
    """The Panda's gains on the xArm7: refused, the orientation law's K_vp must shrink ×0.307 (K_vp ≤ 1.53,
    docs/stability.md); at K_vp = 0.5 and 1.0 the loop passes with the same ρ = 0.998321 (the force law's
    slowest mode sets it), and the margins say how close each is: ×3.07 and ×1.53 to the same K_vp = 1.53."""
    from rrc_drake.checks.stability import check_stability
    from rrc_drake.scenario.errors import ScenarioError

    bad = LoadScenario(filename=_xarm_scenario(tmp_path, 5.0, 0.012))
    with pytest.raises(ScenarioError) as refused:
        check_stability(bad, np.asarray(bad.theta0))
    text = str(refused.value)
    assert "the controllers.proposed.orientation gains cause it" in text
    assert "controllers.proposed.orientation.K_vp.initial ≤ 1.53" in text
    assert "controllers.proposed.orientation.K_pp.initial unchanged" in text
    check = stability_of(bad, np.asarray(bad.theta0))["proposed"]
    assert check.damping_margins["orientation"] * 5.0 == pytest.approx(1.534, abs=0.005)
    assert check.damping_scale == check.damping_margins["orientation"]
    assert check.margins["position"] is None  # the position gains alone cannot cure it

    radii, bounds = [], []
    for K_vp, margin in ((0.5, 3.07), (1.0, 1.53)):
        good = LoadScenario(filename=_xarm_scenario(tmp_path, K_vp, 0.012))
        m = check_stability(good, np.asarray(good.theta0))["proposed"]
        assert m["stability_stable"]
        assert m["stability_damping_margin_orientation"] == pytest.approx(margin, rel=0.01)
        radii.append(m["stability_spectral_radius"])
        bounds.append(K_vp * m["stability_damping_margin_orientation"])
        for s in ("position", "orientation", "force", "constraint"):
            assert 1.0 < m[f"stability_margin_{s}"] < m["stability_margin_limit"]
            assert 1.0 < m[f"stability_damping_margin_{s}"]
        assert m["stability_self_motion_inertia"] == pytest.approx([0.00694], rel=0.01)
        assert m["stability_self_motion_joint"].startswith("joint 3 (joint3")
        assert 0.0 < m["stability_check_time_s"] < 10.0
    assert radii[0] == pytest.approx(radii[1], abs=1e-9) == pytest.approx(0.998321, abs=1e-6)
    assert bounds[0] == pytest.approx(bounds[1], rel=1e-3) == pytest.approx(1.534, abs=0.005)


def test_metrics_md_shows_the_margins_the_model_notes_and_the_null_space_basis():
    from rrc_drake.report import stability_markdown

    checked = {
        "stability_spectral_radius": 0.998321,
        "stability_margin_limit": 1000.0,
        "stability_check_time_s": 0.2,
        "stability_self_motion_inertia": [0.00694],
        "stability_self_motion_joint": "joint 3 (joint3, 70 % of it)",
        "model_notes": ["joint friction of 7 joints is not simulated"],
        "null_space": "auto",
        "null_space_basis": "projected",
        "null_space_partitioned_norm": 10.41,
    }
    for s, c in (("position", 8.13), ("orientation", 2.67), ("force", 6.46), ("constraint", 1000.0)):
        checked[f"stability_margin_{s}"] = c
        checked[f"stability_damping_margin_{s}"] = c
    osc = {"stability_spectral_radius": None, "stability_not_checked": "kind osc", "model_notes": []}
    text = stability_markdown({"xarm": {"proposed": checked, "osc": osc}})
    assert (
        "| proposed | 0.998321 | ×8.13 (K_v ×8.13) | ×2.67 (K_v ×2.67) | ×6.46 (K_v ×6.46) | ≥ ×1000" in text
    )
    assert "| osc | not checked (kind osc) |" in text
    assert "self-motion's inertia NᵀHN at θ(0) = 0.00694 kg·m² (mostly joint 3" in text
    assert "null space `auto`: runs the projected basis (‖A‖₂ of (24) at θ(0): 10.4" in text
    assert "- model: joint friction of 7 joints is not simulated" in text
