"""Physical variations: payload, mass and damping scales, wall friction, sensor noise and delay,
and the nominal controller model of the model-based maps."""

import dataclasses

import numpy as np
import pytest

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.diagrams.loop_parts import controller_model_config
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.plant.arm_and_wall import MakeControllerPlant
from rrc_drake.plant.arm_model import set_arm_parameters
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
from rrc_drake.scenario.validation import validate_scenario
from rrc_drake.simulation.simulate import simulate_closed_loop

THETA = np.array([np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3])


def _sim1b(duration: float = 0.2, **changes):
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1b.yaml")
    scenario.duration = duration
    scenario.simulator = dataclasses.replace(FAST_SIMULATOR, log_period=1e-3)
    for path, value in changes.items():
        obj = scenario
        *parents, leaf = path.split("__")
        for name in parents:
            obj = getattr(obj, name)
        setattr(obj, leaf, value)
    return scenario


def _run(scenario, controller="proposed", fused=True):
    return simulate_closed_loop(MakeClosedLoop(scenario, controller, fused=fused), scenario)


def _mass_matrix(config, scaled: bool = True) -> np.ndarray:
    plant = MakeControllerPlant(config)
    context = plant.CreateDefaultContext()
    if scaled:
        set_arm_parameters(plant, context, config)
    plant.SetPositions(context, THETA)
    return plant.CalcMassMatrix(context)


def test_mass_scale_scales_the_inertia_and_payload_adds_a_point_mass():
    nominal = _sim1b().plant
    H0 = _mass_matrix(nominal)
    np.testing.assert_allclose(
        _mass_matrix(dataclasses.replace(nominal, mass_scale=[1.3])), 1.3 * H0, rtol=1e-12
    )
    per_link = dataclasses.replace(nominal, mass_scale=[1.0, 1.0, 1.0, 2.0])
    H = _mass_matrix(per_link)
    assert H[3, 3] > H0[3, 3] and H[0, 0] > H0[0, 0]  # the last link's mass is felt by every joint
    payload = dataclasses.replace(nominal, payload=dataclasses.replace(nominal.payload, mass=5.0))
    plant = MakeControllerPlant(payload)
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(45.0)
    # A 5 kg point at the tip, 4 m out along the stretched arm: H[0, 0] grows by m·4² (+ its own inertia).
    plant.SetPositions(context, np.zeros(4))
    H_payload = plant.CalcMassMatrix(context)
    np.testing.assert_allclose(H_payload[0, 0] - _mass_matrix_at_zero(nominal), 5.0 * 16 + 0.4 * 5.0 * 1e-4)
    with pytest.raises(ValueError, match="mass_scale"):
        _mass_matrix(dataclasses.replace(nominal, mass_scale=[1.0, 2.0]))


def _mass_matrix_at_zero(config) -> float:
    plant = MakeControllerPlant(config)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.zeros(4))
    return plant.CalcMassMatrix(context)[0, 0]


def test_the_controller_model_is_nominal_unless_given():
    scenario = _sim1b(plant__mass_scale=[1.3], plant__damping_scale=[0.5])
    scenario.plant.payload.mass = 2.0
    model = controller_model_config(scenario)
    assert model.payload.mass == 0 and model.mass_scale == [1.0] and model.damping_scale == [1.0]
    joints = MakeControllerPlant(scenario.plant).GetJointIndices()
    plant = MakeControllerPlant(scenario.plant)
    assert [plant.get_joint(i).default_damping() for i in joints if plant.get_joint(i).num_velocities()] == [
        20.0
    ] * 4
    scenario.controller_model = dataclasses.replace(scenario.plant)
    assert controller_model_config(scenario).payload.mass == 2.0  # the user's model, as given
    # WP with the nominal model against a heavier plant: its map uses H of the nominal arm.
    loop = MakeClosedLoop(_sim1b(plant__mass_scale=[1.3]), "wp", fused=True)
    H, *_ = loop.fused._map.model.terms(THETA, np.zeros(4))
    np.testing.assert_allclose(H, _mass_matrix(_sim1b().plant), rtol=1e-12)


def test_friction_opposes_sliding_within_the_coulomb_cone():
    run = _run(_sim1b(0.3, plant__wall__friction=0.3), "proposed", fused=False)
    frictionless = _run(_sim1b(0.3), "proposed", fused=False)
    assert np.abs(run.signals["T"] - frictionless.signals["T"]).max() > 1e-3  # friction changes the torques
    loop = MakeClosedLoop(_sim1b(0.05, plant__wall__friction=0.3), "proposed")
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    plant = loop.arm.plant
    pc = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(pc, THETA + np.array([0.0, 0.0, 0.0, -0.002]))  # the tip 2 mm into the wall
    plant.SetVelocities(pc, np.array([0.0, 0.0, 0.0, 0.5]))  # and sliding along it
    results = plant.get_contact_results_output_port().Eval(pc)
    f = results.point_pair_contact_info(0).contact_force()
    normal, tangential = abs(f[2]), np.hypot(f[0], f[1])
    assert normal > 1.0 and 0.0 < tangential <= 0.3 * normal + 1e-9


def test_sensor_noise_is_seeded_and_enters_the_controller_not_the_logs():
    a = _run(_sim1b(0.1, sensors__force_noise_std=2.0, sensors__seed=7))
    b = _run(_sim1b(0.1, sensors__force_noise_std=2.0, sensors__seed=7))
    c = _run(_sim1b(0.1, sensors__force_noise_std=2.0, sensors__seed=8))
    clean = _run(_sim1b(0.1))
    np.testing.assert_array_equal(a.signals["T"], b.signals["T"])  # deterministic per seed
    assert np.abs(a.signals["T"] - c.signals["T"]).max() > 1e-3  # another seed, other noise
    assert np.abs(a.signals["T"] - clean.signals["T"]).max() > 1e-3  # the controller felt it
    # The logged P is the plant's contact force (k · penetration at the logged state), not the noisy reading.
    kin = TaskKinematics(MakeControllerPlant(a_plant := _sim1b().plant), "rrc_tip", _sim1b().task_frame)
    depth = np.array([kin.evaluate(q).y[1] for q in a.signals["theta"]])
    np.testing.assert_allclose(
        a.signals["P"][:, 0], a_plant.wall.stiffness * np.maximum(depth, 0.0), atol=1e-6
    )
    for noisy in ({"sensors__joint_position_noise_std": 1e-4}, {"sensors__joint_velocity_noise_std": 1e-3}):
        run = _run(_sim1b(0.1, **noisy))
        assert np.abs(run.signals["T"] - clean.signals["T"]).max() > 1e-6


@pytest.mark.parametrize("fused", [False, True])
def test_a_delay_feeds_the_map_the_joint_state_of_d_samples_ago(fused):
    d = 3
    run = _run(_sim1b(0.05, sensors__delay_samples=d), "proposed", fused=fused)
    kin = TaskKinematics(MakeControllerPlant(_sim1b().plant), "rrc_tip", _sim1b().task_frame)
    theta, F, T = run.signals["theta"], run.signals["F"], run.signals["T"]
    for k in range(d + 1, len(run.t) - 1):
        np.testing.assert_allclose(T[k], kin.evaluate(theta[k - d]).J.T @ F[k], rtol=1e-12, atol=1e-9)
    for k in range(d):  # before the first measurement arrives the delay holds θ(0)
        np.testing.assert_allclose(T[k], kin.evaluate(theta[0]).J.T @ F[k], rtol=1e-12, atol=1e-9)


def test_fused_equals_modular_under_variations():
    changes = {"plant__mass_scale": [1.2], "plant__damping_scale": [0.7], "sensors__delay_samples": 2}
    scenario = _sim1b(0.1, **changes)
    scenario.plant.payload.mass = 1.5
    scenario.simulator = dataclasses.replace(scenario.simulator, integrator="runge_kutta3")
    modular, fused = _run(scenario, "wp", fused=False), _run(scenario, "wp", fused=True)
    for key in ("theta", "T", "F", "y", "P"):  # to rounding: the compiled step's products are loops, not BLAS
        scale = max(1.0, float(np.abs(modular.signals[key]).max()))
        np.testing.assert_allclose(
            fused.signals[key], modular.signals[key], rtol=0, atol=1e-12 * scale, err_msg=key
        )


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("sensors__force_noise_std", -1.0, "sensors.force_noise_std"),
        ("sensors__delay_samples", 1.5, "sensors.delay_samples"),
        ("plant__wall__friction", -0.1, "plant.wall.friction"),
    ],
)
def test_bad_variations_name_the_field(field, value, match):
    scenario = _sim1b(**{field: value})
    with pytest.raises(ScenarioError, match=match):
        validate_scenario(scenario)
