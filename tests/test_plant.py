"""The four-link arm and its wall (docs/frames-and-signs.md): dynamics against the closed form, contact
force, sensing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from rrc_drake.kinematics import TaskFrameConfig
from rrc_drake.plant.arm_and_wall import (
    AddArmAndWall,
    AddSensors,
    MakeControllerPlant,
    PlantConfig,
    TipConfig,
    WallConfig,
)

N = 4
L = np.ones(N)
MASS = 10.0 * np.ones(N)
C = L / 2
I_COM = MASS * L**2 / 12
S = np.tril(np.ones((N, N)))
THETA_SIM1 = np.array([np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3])


def closed_form_M() -> np.ndarray:
    """M_ab of docs/frames-and-signs.md for the planar chain in absolute link angles."""
    M = np.zeros((N, N))
    for a in range(N):
        M[a, a] = I_COM[a] + MASS[a] * C[a] ** 2 + L[a] ** 2 * MASS[a + 1 :].sum()
        for b in range(a + 1, N):
            M[a, b] = M[b, a] = L[a] * (MASS[b] * C[b] + L[b] * MASS[b + 1 :].sum())
    return M


def closed_form_H_Vcc(theta: np.ndarray, thetadot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    phi, phidot = S @ theta, S @ thetadot
    M = closed_form_M()
    d = phi[:, None] - phi[None, :]
    H = S.T @ (M * np.cos(d)) @ S
    V = S.T @ (M * np.sin(d)) @ phidot**2
    return H, V


def build(config: PlantConfig | None = None, torque: np.ndarray | None = None):
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, config)
    sensors = AddSensors(builder, arm)
    source = builder.AddNamedSystem(
        "zero_torque", ConstantVectorSource(np.zeros(N) if torque is None else torque)
    )
    builder.Connect(source.get_output_port(), arm.plant.get_actuation_input_port())
    diagram = builder.Build()
    return diagram, arm, sensors


def test_mass_matrix_and_bias_match_closed_form():
    plant = MakeControllerPlant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(25):
        q, v = rng.uniform(-np.pi, np.pi, N), rng.uniform(-3, 3, N)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        H_ref, V_ref = closed_form_H_Vcc(q, v)
        H = plant.CalcMassMatrix(context)
        Cv = plant.CalcBiasTerm(context)
        np.testing.assert_allclose(H, H_ref, rtol=1e-10, atol=1e-10 * np.abs(H_ref).max())
        np.testing.assert_allclose(Cv, V_ref, rtol=1e-10, atol=1e-10 * max(np.abs(V_ref).max(), 1.0))
        # Gravity is orthogonal to the plane of motion: G = 0.
        np.testing.assert_allclose(plant.CalcGravityGeneralizedForces(context), 0.0, atol=1e-12)


def test_damping_and_actuators():
    plant = MakeControllerPlant()
    assert plant.num_actuators() == N
    joints = [plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities() == 1]
    assert [j.default_damping() for j in joints] == [40.0] * N
    assert [j.revolute_axis().tolist() for j in joints] == [[0.0, -1.0, 0.0]] * N


def test_joint_damping_enters_forward_dynamics():
    """θ̈ = H⁻¹(T − V_cc − 40 θ̇) with T = 0 at rest-free states (Drake's bias term omits the damping)."""
    plant = MakeControllerPlant()
    context = plant.CreateDefaultContext()
    plant.get_actuation_input_port().FixValue(context, np.zeros(N))
    q, v = np.array([0.2, -0.4, 0.9, -1.2]), np.array([0.3, -0.2, 0.5, 1.0])
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    vdot = plant.EvalTimeDerivatives(context).get_vector().CopyToVector()[N:]
    H, V = closed_form_H_Vcc(q, v)
    np.testing.assert_allclose(vdot, np.linalg.solve(H, -V - 40.0 * v), rtol=1e-10)


def test_kinematics_tip_and_jacobian():
    plant = MakeControllerPlant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(1)
    tip = plant.GetFrameByName("tip")
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, N)
        plant.SetPositions(context, q)
        p = plant.CalcPointsPositions(context, tip, np.zeros(3), plant.world_frame())[:, 0]
        phi = S @ q
        np.testing.assert_allclose(p, [np.cos(phi).sum(), 0.0, np.sin(phi).sum()], atol=1e-12)
        Jv = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, tip, np.zeros(3), plant.world_frame(), plant.world_frame()
        )
        Jx = -np.sin(phi)[::-1].cumsum()[::-1]
        Jz = np.cos(phi)[::-1].cumsum()[::-1]
        np.testing.assert_allclose(Jv[[0, 2]], np.vstack([Jx, Jz]), atol=1e-12)


@pytest.mark.parametrize("stiffness", [1e4, 3.7e3])
def test_force_sensor_reads_contact_force(stiffness):
    diagram, arm, sensors = build(PlantConfig(wall=WallConfig(stiffness=stiffness)))
    context = diagram.CreateDefaultContext()
    pc = arm.plant.GetMyContextFromRoot(context)
    fc = sensors.force.GetMyContextFromRoot(context)
    tc = sensors.task.GetMyContextFromRoot(context)
    for dq in [-0.02, -0.003, -1e-4, 0.0, 1e-4, 0.005, 0.03]:
        q = THETA_SIM1 + np.array([0, 0, 0, dq])
        arm.plant.SetPositions(pc, q)
        z_tip = arm.plant.CalcPointsPositions(pc, arm.tip_frame, np.zeros(3), arm.plant.world_frame())[2, 0]
        P = sensors.force.GetOutputPort("P").Eval(fc)
        expected = stiffness * max(0.0, -z_tip)
        assert P.shape == (1,)
        assert P[0] == pytest.approx(expected, rel=1e-9, abs=1e-12), (dq, z_tip)
        # The task-space sensor's force-subspace coordinate is the penetration z_C = −z_W.
        assert sensors.task.GetOutputPort("z").Eval(tc)[0] == pytest.approx(-z_tip, abs=1e-15)


def test_force_sensor_tilted_wall():
    """A wall through (0, 0, -0.1) with normal (sin a, 0, cos a): P = k·depth of the tip below the plane."""
    a = 0.3
    nrm = np.array([np.sin(a), 0.0, np.cos(a)])
    wall = WallConfig(stiffness=1e4, point=[0.0, 0.0, -0.1], normal=nrm.tolist())
    diagram, arm, _ = build(PlantConfig(wall=wall))
    context = diagram.CreateDefaultContext()
    pc = arm.plant.GetMyContextFromRoot(context)
    frame = TaskFrameConfig(axes=[[np.cos(a), 0.0, -np.sin(a)], (-nrm).tolist()])
    from rrc_drake.systems.sensors import ContactForceSensor, force_on_body

    for q4 in np.linspace(-1.8, -2.4, 7):
        q = np.array([np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, q4])
        arm.plant.SetPositions(pc, q)
        p = arm.plant.CalcPointsPositions(pc, arm.tip_frame, np.zeros(3), arm.plant.world_frame())[:, 0]
        depth = -(p - np.array(wall.point)) @ nrm
        cr = arm.plant.get_contact_results_output_port().Eval(pc)
        f = force_on_body(cr, arm.tip_body)
        np.testing.assert_allclose(f, 1e4 * max(depth, 0.0) * nrm, atol=1e-9 * 1e4)
        # Sensor resolved on the tilted constraint frame reads the normal force.
        sensor = ContactForceSensor(arm.plant, arm.tip_body, frame)
        sc = sensor.CreateDefaultContext()
        sensor.GetInputPort("contact_results").FixValue(sc, cr)
        assert sensor.GetOutputPort("P").Eval(sc)[0] == pytest.approx(1e4 * max(depth, 0.0), abs=1e-9)


def test_task_space_sensor_velocity():
    diagram, arm, sensors = build()
    context = diagram.CreateDefaultContext()
    pc = arm.plant.GetMyContextFromRoot(context)
    tc = sensors.task.GetMyContextFromRoot(context)
    q, v = np.array([0.3, -0.7, 1.1, -0.4]), np.array([0.5, -1.0, 0.2, 0.7])
    arm.plant.SetPositions(pc, q)
    arm.plant.SetVelocities(pc, v)
    phi, phidot = S @ q, S @ v
    xdot = -(np.sin(phi) * phidot).sum()
    zdot = (np.cos(phi) * phidot).sum()
    ydot = sensors.task.GetOutputPort("ydot").Eval(tc)
    np.testing.assert_allclose(ydot, [xdot, -zdot], atol=1e-12)
    np.testing.assert_allclose(sensors.task.GetOutputPort("xdot").Eval(tc), [xdot], atol=1e-12)
    np.testing.assert_allclose(sensors.task.GetOutputPort("zdot").Eval(tc), [-zdot], atol=1e-12)
    np.testing.assert_allclose(
        sensors.task.GetOutputPort("y").Eval(tc), [np.cos(phi).sum(), -np.sin(phi).sum()]
    )


def wall_energy(arm, pc, k=1e4) -> float:
    z = arm.plant.CalcPointsPositions(pc, arm.tip_frame, np.zeros(3), arm.plant.world_frame())[2, 0]
    return 0.5 * k * max(0.0, -z) ** 2


def test_passive_simulation_dissipates_energy():
    diagram, arm, _ = build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    pc = arm.plant.GetMyContextFromRoot(context)
    arm.plant.SetPositions(pc, THETA_SIM1 + np.array([0, 0, 0, -0.02]))  # tip 1 cm into the wall
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    energies = []
    for t in np.arange(0.0, 1.0 + 1e-9, 0.005):
        simulator.AdvanceTo(t)
        energies.append(arm.plant.EvalKineticEnergy(pc) + wall_energy(arm, pc))
    energies = np.array(energies)
    assert energies[0] > 0.4  # ½·1e4·(0.01..)² of stored wall energy to start with
    assert np.all(np.diff(energies) <= 1e-9 * energies[0]), np.diff(energies).max()
    assert energies[-1] < 0.5 * energies[0]


def test_discrete_sap_plant_matches_force_law():
    diagram, arm, sensors = build(PlantConfig(time_step=1e-3))
    context = diagram.CreateDefaultContext()
    pc = arm.plant.GetMyContextFromRoot(context)
    fc = sensors.force.GetMyContextFromRoot(context)
    arm.plant.SetPositions(pc, THETA_SIM1 + np.array([0, 0, 0, -0.01]))
    assert arm.plant.time_step() == 1e-3
    z = arm.plant.CalcPointsPositions(pc, arm.tip_frame, np.zeros(3), arm.plant.world_frame())[2, 0]
    P = sensors.force.GetOutputPort("P").Eval(fc)[0]
    # SAP solves for the impulse over the next step, so P is close to, not exactly, k·depth at rest.
    assert P == pytest.approx(1e4 * -z, rel=0.05)


def test_graphviz_names_plant_and_sensors():
    diagram, _, _ = build()
    dot = diagram.GetGraphvizString()
    for name in ["plant", "scene_graph", "task_space_sensor", "force_sensor"]:
        assert name in dot


def _count_systems(builder: DiagramBuilder) -> int:
    return len(builder.GetSystems())


@pytest.mark.parametrize(
    "make_config, field",
    [
        (lambda tmp: PlantConfig(model_file=str(tmp / "missing.urdf")), "model_file"),
        (
            lambda tmp: PlantConfig(model_file=str(_write(tmp / "bad.urdf", "<robot name='x'><link"))),
            "model_file",
        ),
        (lambda tmp: PlantConfig(tip=TipConfig(frame="nope")), "tip.frame"),
        (lambda tmp: PlantConfig(wall=WallConfig(stiffness=-1.0)), "stiffness"),
        (lambda tmp: PlantConfig(wall=WallConfig(stiffness=0.0)), "stiffness"),
        (lambda tmp: PlantConfig(time_step=-1e-3), "time_step"),
    ],
)
def test_bad_input_raises_and_leaves_builder_empty(tmp_path, make_config, field):
    builder = DiagramBuilder()
    with pytest.raises(ValueError, match=field) as info:
        AddArmAndWall(builder, make_config(tmp_path))
    assert _count_systems(builder) == 0
    if field == "stiffness":
        assert "-1.0" in str(info.value) or "0.0" in str(info.value)
    if field == "tip.frame":
        assert "'nope'" in str(info.value)


def test_model_without_tip_sphere_or_transmission(tmp_path):
    """The model needs no tip sphere (the project adds it) and no transmissions (an actuator per joint with
    the model's effort limit); the contact force law holds on the added sphere."""
    text = Path(PlantConfig().model_file).read_text()
    no_sphere = text.replace(
        '<geometry><sphere radius="0.01"/></geometry>', '<geometry><box size="0.01 0.01 0.01"/></geometry>'
    )
    start = text.index('<transmission name="t4">')
    no_tx = no_sphere[: no_sphere.index('<transmission name="t4">')]
    no_tx += no_sphere[no_sphere.index("</transmission>", start) + len("</transmission>") :]
    no_tx = no_tx.replace('<limit effort="1e6"', '<limit effort="55.5"', 4)
    path = _write(tmp_path / "a.urdf", no_tx)
    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, PlantConfig(model_file=str(path)))
    assert arm.plant.num_actuators() == N
    assert arm.effort_limits.tolist() == [55.5, 55.5, 55.5, 55.5]  # joints 1-3 via transmission, 4 added
    plant = MakeControllerPlant(PlantConfig(model_file=str(path)))
    assert [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()][-1] == 55.5
    diagram, arm, sensors = build(PlantConfig(model_file=str(path)))
    context = diagram.CreateDefaultContext()
    theta = np.array([np.pi / 3, -2 * np.pi / 3, 2 * np.pi / 3, -2 * np.pi / 3 - 0.001])
    pc = arm.plant.GetMyMutableContextFromRoot(context)
    arm.plant.SetPositions(pc, theta)
    z = arm.plant.CalcPointsPositions(pc, arm.tip_frame, np.zeros(3), arm.plant.world_frame())[2, 0]
    P = sensors.force.GetOutputPort("P").Eval(sensors.force.GetMyContextFromRoot(context))
    assert z < 0
    np.testing.assert_allclose(P, [1e4 * -z], rtol=1e-9)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path
