"""The closed loop of the paper's section 5: wiring, signs and sampling, on shortened runs (first 0.3 s)."""

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed

from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import Scenario
from rrc_drake.simulation.simulate import simulate_closed_loop

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SHORT = 0.3  # [s]


@pytest.fixture(scope="module")
def short_runs():
    """Every paper scenario × controller, run for the first 0.3 s (θ*(0) computed once per scenario)."""
    from rrc_drake.diagrams.initial_pose import initial_configuration

    runs = {}
    for name in ("sim1a", "sim1b", "sim2"):
        scenario = LoadScenario(filename=EXAMPLES / f"{name}.yaml")
        scenario.duration = SHORT
        theta0 = initial_configuration(scenario)
        for controller in scenario.controllers:
            loop = MakeClosedLoop(scenario, controller, theta0)
            runs[name, controller] = (scenario, loop, simulate_closed_loop(loop, scenario))
    return runs


@pytest.mark.parametrize("name", ["sim1a", "sim1b", "sim2"])
def test_yaml_round_trip(name):
    scenario = LoadScenario(filename=EXAMPLES / f"{name}.yaml")
    again = LoadScenario(data=yaml_dump_typed(scenario, schema=Scenario))
    assert again == scenario
    assert set(scenario.controllers) == {"proposed", "wp"}
    assert scenario.controllers["wp"].map == "weighted_pseudoinverse"
    omega = scenario.trajectory.omega[0]
    assert scenario.duration == pytest.approx(math.pi / omega if name != "sim2" else 4 * math.pi / 5)


CASES = [(s, c) for s in ("sim1a", "sim1b", "sim2") for c in ("proposed", "wp")]


@pytest.mark.parametrize("case", CASES, ids=[f"{s}-{c}" for s, c in CASES])
def test_short_run_signs_and_tracking(short_runs, case):
    _, _, run = short_runs[case]
    s = run.signals
    t = s["t"]
    assert not run.terminated_early
    assert t[-1] == pytest.approx(SHORT)
    assert len(t) == round(SHORT / 1e-3) + 1
    # Starts at rest on the wall surface: the full 10 N force error, which the force loop removes.
    assert s["E_f"][0, 0] == pytest.approx(10.0, abs=1e-9)
    # Converging toward P_d: within 15 % of the initial error by 0.3 s, and smaller late than early.
    assert abs(s["E_f"][-1, 0]) < 1.5, s["E_f"][-1]
    assert np.abs(s["E_f"][t >= 0.2, 0]).mean() < 0.25 * np.abs(s["E_f"][t < 0.1, 0]).mean()
    # The tip stays in contact once the first samples have pushed it in (P rises from 0 at t = 0).
    assert s["P"][t >= 0.02, 0].min() > 1.0
    # x follows x_d to within a millimetre; the force-subspace coordinate is the penetration P/k.
    assert np.abs(s["E_p"]).max() < 1e-3
    np.testing.assert_allclose(s["y"][:, 1], s["P"][:, 0] / 1e4, atol=1e-12)
    np.testing.assert_allclose(s["E_p"][:, 0], s["x_d"][:, 0] - s["y"][:, 0], atol=1e-15)


@pytest.mark.parametrize("name", ["sim1a", "sim1b"])
def test_torque_is_held_and_aligned_with_its_sample(short_runs, name):
    """Row k of T is Jᵀ(θ_k) F_k: computed from the sample at t_k, applied over [t_k, t_{k+1})."""
    scenario, _, run = short_runs[name, "proposed"]
    kin = TaskKinematics(MakeControllerPlant(scenario.plant), "tip", scenario.task_frame)
    s = run.signals
    for k in range(0, len(s["t"]) - 1, 7):
        J = kin.jacobian(s["theta"][k])
        np.testing.assert_allclose(s["T"][k], J.T @ s["F"][k], rtol=1e-10, atol=1e-10)
    # The first sample: F_f = K_pf(0)·E_f + P_d = 3.2·10 + 10 = 42 N, F_p = 0; T = J_fᵀ·42 (≈ 115 N·m).
    np.testing.assert_allclose(s["F"][0], [0.0, 42.0], atol=1e-9)
    J0 = kin.jacobian(run.theta0)
    assert np.linalg.norm(s["T"][0]) == pytest.approx(42.0 * np.linalg.norm(J0[1]), rel=1e-12)


def test_wp_differs_from_proposed_only_by_a_null_space_torque(short_runs):
    """Both controllers compute F the same way at t = 0; (27) adds a torque that M maps to zero."""
    _, _, proposed = short_runs["sim1b", "proposed"]
    _, _, wp = short_runs["sim1b", "wp"]
    np.testing.assert_allclose(proposed.signals["F"][0], wp.signals["F"][0], atol=1e-12)
    assert not np.allclose(proposed.signals["T"][5], wp.signals["T"][5])


def test_sim2_starts_at_the_optimal_configuration(short_runs):
    _, _, run = short_runs["sim2", "proposed"]
    paper = np.array([1.697202, -1.570791, -0.252815, -1.570791])
    np.testing.assert_allclose(run.theta0, paper, atol=2e-4)
    # ψ = g(θ) starts at 0 (the optimality condition (23)) and stays small under map (18).
    assert abs(run.signals["psi"][0, 0]) < 1e-9
    assert np.abs(run.signals["psi"]).max() < 0.05


def test_diagram_graph_names_every_part(short_runs):
    for controller, extra in (("proposed", ["kinematic_constraint", "constraint_controller"]), ("wp", [])):
        _, loop, _ = short_runs["sim2", controller]
        dot = loop.diagram.GetGraphvizString(max_depth=1)
        for part in [
            "plant",
            "task_space_sensor",
            "force_sensor",
            "trajectory",
            "cartesian_controller",
            "sample_and_hold",
            "ftot_map",
            *extra,
        ]:
            assert part in dot, part
        assert loop.diagram.get_name() == f"sim2_{controller}"


def test_bad_scenarios_name_the_field():
    text = (EXAMPLES / "sim1b.yaml").read_text()
    with pytest.raises(ScenarioError, match="map"):
        LoadScenario(data=text.replace("map: weighted_pseudoinverse", "map: teleport"))
    with pytest.raises(ScenarioError, match="bogus"):
        LoadScenario(data=text + "bogus: 1\n")
    with pytest.raises(ScenarioError, match="duration"):
        LoadScenario(data=text.replace("duration: 2.51", "duration: -2.51"))
    with pytest.raises(ScenarioError, match="theta0"):
        s = LoadScenario(data=text.replace("theta0: [", "theta0: [0.1, "))
        MakeClosedLoop(s, "proposed")
    with pytest.raises(ScenarioError, match="stiffness"):
        LoadScenario(data=text + "plant: {wall: {stiffness: 0.0}}\n")
    with pytest.raises(ScenarioError, match="controllers"):
        MakeClosedLoop(LoadScenario(data=text), "nope")


@pytest.mark.parametrize("case", [("sim1b", "proposed"), ("sim1b", "wp"), ("sim2", "proposed")])
def test_fused_configuration_equals_the_modular_diagram(short_runs, case):
    """The fused configuration's compiled step computes what the diagram of systems does (not bitwise: its
    products are loops, not BLAS, and it reads P from τ_c; rounding grows through the closed loop, so 1e-10
    relative here; sample by sample 1e-12: tests/test_compiled_step.py)."""
    scenario, _, modular = short_runs[case]
    loop = MakeClosedLoop(scenario, case[1], modular.theta0, fused=True)
    dot = loop.diagram.GetGraphvizString(max_depth=1)
    assert "fused_control" in dot and "ftot_map" not in dot
    fused = simulate_closed_loop(loop, scenario)
    np.testing.assert_array_equal(fused.signals["t"], modular.signals["t"])
    keys = ["state", "T", "F", "y", "P", "E_p", "E_f", "adaptive_state"]
    if case[0] == "sim2":
        keys += ["psi", "F_c", "constraint_state"]
    for key in keys:
        scale = max(1.0, float(np.abs(modular.signals[key]).max()))
        np.testing.assert_allclose(
            fused.signals[key], modular.signals[key], rtol=0, atol=1e-10 * scale, err_msg=key
        )


@pytest.mark.parametrize("map_name", ["min_torque", "min_kinetic_energy"])
def test_other_model_based_maps_close_the_loop(map_name):
    """Maps (8) and (15) in the closed loop of sim1b (first 0.2 s): MT = F holds, so the task is tracked."""
    scenario = LoadScenario(filename=EXAMPLES / "sim1b.yaml")
    scenario.duration = 0.2
    scenario.controllers["wp"].map = map_name
    run = simulate_closed_loop(MakeClosedLoop(scenario, "wp"), scenario)
    assert not run.terminated_early
    assert np.abs(run.signals["E_p"]).max() < 1e-3
    assert abs(run.signals["E_f"][-1, 0]) < 1.5


@pytest.mark.parametrize("controller", ["proposed", "wp"])
def test_fast_configuration_metrics_match_the_reference(controller):
    """Full sim1b: fused system + loose RK3 (the fast default) vs the diagram at the reference accuracy."""
    import dataclasses

    from rrc_drake.metrics import compute_metrics
    from rrc_drake.scenario.schema import FAST_SIMULATOR

    scenario = LoadScenario(filename=EXAMPLES / "sim1b.yaml")
    reference = compute_metrics(simulate_closed_loop(MakeClosedLoop(scenario, controller), scenario))
    fast_scenario = dataclasses.replace(scenario, simulator=FAST_SIMULATOR)
    loop = MakeClosedLoop(fast_scenario, controller, fused=True)
    fast = compute_metrics(simulate_closed_loop(loop, fast_scenario))
    for key, value in reference.items():
        if isinstance(value, float) and "time" not in key:
            assert fast[key] == pytest.approx(value, rel=1e-4, abs=1e-9), key


@pytest.mark.parametrize("fused", [False, True])
@pytest.mark.parametrize("name", ["sim1b", "sim2"])
def test_model_free_controllers_never_read_the_dynamics(forbid_dynamics, name, fused):
    """docs/paper.md: the proposed controllers (maps (16), (18)) run without H, C(q,v)v, gravity or
    damping."""
    scenario = LoadScenario(filename=EXAMPLES / f"{name}.yaml")
    scenario.duration = 0.05
    from rrc_drake.diagrams.initial_pose import initial_configuration

    theta0 = initial_configuration(scenario)  # off-line kinematics (29), before the patch
    forbid_dynamics()
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", theta0, fused=fused), scenario)
    assert not run.terminated_early and abs(run.signals["E_f"][-1, 0]) < 10.0
    # The check itself bites: the WP map (model-based) fails under the same patch.
    with pytest.raises(AssertionError, match="dynamic model"):
        loop = MakeClosedLoop(scenario, "wp", theta0, fused=fused)
        simulate_closed_loop(loop, scenario)
