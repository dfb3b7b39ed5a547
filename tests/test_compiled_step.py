"""The fused configuration's compiled step against the modular configuration, and the force from τ_c.

- Sample by sample over 0.2 s (the modular run's plant states replayed through both configurations), the
  compiled step (kernels/step.py) gives the modular configuration's T_k to 1e-12 relative on every paper run
  and the Panda (WP's H, V_cc, G by the compiled dynamics kernel in the fused step, by Drake in the diagram);
  closed loop, their T, y, P, F (ψ, F_c) agree to 1e-11 (rounding carried through the loop).
- P from τ_c = J_cᵀ f equals the contact results' reading to 1e-9 N at poses in contact.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from rrc_drake import EXAMPLES_DIR
from rrc_drake.bench.timers import FusedUpdateTimer, UpdateTimer
from rrc_drake.checks.input import check_scenario
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.fused_loop import MakeFusedClosedLoop, choose_force_source
from rrc_drake.diagrams.initial_pose import initial_configuration
from rrc_drake.kernels.step import force_from_generalized
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.plant.arm_and_wall import AddArmAndWall
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.simulation.simulate import simulate_closed_loop
from rrc_drake.systems.fused import motion_rows
from rrc_drake.systems.sensors import ContactForceSensor

DURATION = 0.2
CASES = [
    ("sim1a", "proposed"),
    ("sim1a", "wp"),
    ("sim1b", "proposed"),
    ("sim1b", "wp"),
    ("sim2", "proposed"),
    ("sim2", "wp"),
    ("panda_table", "proposed"),
]


def _scenario(name: str):
    scenario = LoadScenario(filename=str(EXAMPLES_DIR / f"{name}.yaml"))
    scenario.duration = DURATION
    return scenario


def _fused(scenario, controller: str, theta0: np.ndarray, source: str):
    check_scenario(scenario)
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, scenario.plant)
    return MakeFusedClosedLoop(scenario, controller, builder, arm, theta0, None, force_source=source)


def _worst(a: dict, b: dict) -> float:
    """The largest |a − b| / max(1, max|b|) over the compared signals."""
    worst = 0.0
    for key in ("T", "y", "P", "F", "psi", "F_c"):
        if key in b:
            assert a[key].shape == b[key].shape, key
            scale = max(1.0, float(np.abs(b[key]).max(initial=0.0)))
            worst = max(worst, float(np.abs(a[key] - b[key]).max(initial=0.0)) / scale)
    return worst


@pytest.mark.parametrize(("name", "controller"), CASES)
def test_compiled_step_equals_the_modular_diagram(name: str, controller: str) -> None:
    scenario = _scenario(name)
    theta0 = initial_configuration(scenario)
    modular_loop = MakeClosedLoop(scenario, controller, theta0)
    modular = simulate_closed_loop(modular_loop, scenario)
    assert modular.status == "complete" and len(modular.t) == round(DURATION / 1e-3) + 1
    assert modular.signals["P"].max() > 1.0  # in contact: the force path is exercised
    # Sample by sample: both configurations compute T_k from the same plant state x(t_k), each carrying its
    # own adaptive state from sample to sample.
    states = modular.signals["state"]
    T_modular = UpdateTimer(modular_loop, modular.t, states).replay()
    fused_loop = MakeClosedLoop(scenario, controller, theta0, fused=True)
    assert fused_loop.fused.force_source == "generalized_contact_forces"
    # WP's H, V_cc, G come from the compiled dynamics kernel (rrc_drake.kernels.dynamics), not from Drake.
    assert (fused_loop.fused._dynamics is not None) == (controller == "wp")
    T_fused = FusedUpdateTimer(fused_loop, modular.t, states).replay()
    scale = max(1.0, float(np.abs(T_modular).max()))
    assert np.abs(T_fused - T_modular).max() <= 1e-12 * scale
    # Closed loop: rounding differences (the step's products are loops, not BLAS; τ_c's reading differs from
    # the contact results' by 1e-15 N) grow through 0.2 s of the closed loop (measured: ≤ 9e-13 relative).
    same_force = simulate_closed_loop(_fused(scenario, controller, theta0, "contact_results"), scenario)
    default = simulate_closed_loop(fused_loop, scenario)
    assert same_force.status == default.status == "complete"
    assert _worst(same_force.signals, modular.signals) <= 1e-11
    assert _worst(default.signals, modular.signals) <= 1e-11


def test_the_fast_configuration_reads_tau_c_unless_contact_can_be_elsewhere() -> None:
    scenario = _scenario("sim1b")
    assert choose_force_source(scenario) == ("generalized_contact_forces", "")
    scenario.plant.link_collisions = True
    source, why = choose_force_source(scenario)
    assert source == "contact_results" and "link_collisions" in why


@pytest.mark.parametrize("name", ["sim1b", "panda_table"])
def test_force_from_tau_c_equals_the_contact_results(name: str) -> None:
    scenario = _scenario(name)
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, scenario.plant)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant, frame = arm.plant, scenario.task_frame
    plant_context = plant.GetMyMutableContextFromRoot(context)
    kin = TaskKinematics(plant, arm.tip_frame, frame, np.asarray(scenario.theta0, dtype=float))
    sensor = ContactForceSensor(plant, arm.tip_body, frame)
    R_c = motion_rows(kin)
    assert R_c.shape[0] == (2 if name == "sim1b" else 3)
    rng = np.random.default_rng(3)
    theta0 = initial_configuration(scenario)
    checked = 0
    for _ in range(20):  # poses around θ(0), pushed into the wall along the force axis
        q = theta0 + rng.normal(0.0, 0.02, theta0.size)
        plant.SetPositions(plant_context, arm.model_instance, q)
        plant.SetVelocities(plant_context, arm.model_instance, rng.normal(0.0, 0.1, theta0.size))
        P_ref = sensor.measure(plant.get_contact_results_output_port().Eval(plant_context))
        tau = plant.get_generalized_contact_forces_output_port(arm.model_instance).Eval(plant_context)
        P = np.empty(frame.j)
        assert force_from_generalized(kin.evaluate(q).Jv_WE, R_c, frame.R_force, tau, P)
        np.testing.assert_allclose(P, P_ref, rtol=0.0, atol=1e-9)
        checked += bool(P_ref[0] > 1.0)
    assert checked >= 5  # most poses are in contact


@pytest.mark.parametrize("name", ["sim2", "panda_table"])
def test_the_constraint_is_compiled_and_its_fallback_gives_the_same_run(name: str) -> None:
    """Map (18)'s ψ, ∂g/∂θ are computed by the compiled constraint_step, no Python object per sample
    (sim2: manipulability, basis (24); the Panda: posture with orientation rows, the projected basis). A
    sample the kernel hands back (here every sample: its cheap bound on cond J₁ is set to 1, or a
    manipulability floor no pose passes) is decided by the Python constraint: the same run to rounding."""
    from rrc_drake.kernels import layout as K  # noqa: N812 (the packed layout, as in systems.fused)

    scenario = _scenario(name)
    scenario.duration = 0.05
    theta0 = initial_configuration(scenario)
    loop = MakeClosedLoop(scenario, "proposed", theta0, fused=True)
    assert loop.fused.constraint_compiled and not loop.fused._python_per_sample
    in_step = simulate_closed_loop(loop, scenario)
    handed_back = MakeClosedLoop(scenario, "proposed", theta0, fused=True)
    fused = handed_back.fused
    calls = []
    python_constraint = fused._given_constraint
    fused._given_constraint = lambda q: (calls.append(1), python_constraint(q))
    ci, cf = fused._ci, fused._cf
    if ci[K.I_CON_NULL] == 0:  # partitioned: the bound ‖J₁‖_F‖J₁⁻¹‖_F ≥ cond J₁ > 1 always fails
        cf[ci[K.HEADER + 2 * K.B_CON_MAXCOND]] = 1.0
    else:  # projected: a manipulability floor no pose passes makes the kernel hand every sample back
        terms = cf[ci[K.HEADER + 2 * K.B_CON_TERMS] :]
        terms[0], terms[2] = 0.0, np.inf  # TERM_MANIPULABILITY with w > inf never true
    again = simulate_closed_loop(handed_back, scenario)
    assert in_step.status == again.status == "complete"
    assert len(calls) >= len(in_step.t) - 1  # every sample was handed back
    assert _worst(again.signals, in_step.signals) <= 1e-11
