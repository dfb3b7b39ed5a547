"""Model geometry the run does not use never blocks a model; Drake's warnings about a model once, in words;
the motors' reflected inertia."""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Mesh, Role
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from rrc_drake import EXAMPLES_DIR
from rrc_drake.diagrams.loop_parts import controller_model_config
from rrc_drake.plant.arm_and_wall import AddArmAndWall, MakeControllerPlant, PlantConfig, TipConfig
from rrc_drake.plant.arm_model import MakeParser, arm_model_notes
from rrc_drake.plant.model_notes import summarize
from rrc_drake.scenario.loading import LoadScenario

ROBOTS = "package://example-robot-data/robots/"
XARM7 = ROBOTS + "xarm_description/urdf/xarm7.urdf"
PANDA = ROBOTS + "panda_description/urdf/panda.urdf"

# A tetrahedron, as ASCII STL and as OBJ (both read by Drake's visual roles; only OBJ by its contact).
STL = """solid t
facet normal 0 0 -1
outer loop
vertex 0 0 0
vertex 0.02 0 0
vertex 0 0.02 0
endloop
endfacet
endsolid t
"""
OBJ = "v 0 0 0\nv 0.02 0 0\nv 0 0.02 0\nv 0 0 0.02\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def _link(name: str, collision_mesh: str) -> str:
    return f"""
  <link name="{name}">
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/part.stl"/></geometry></visual>
    <collision><geometry><mesh filename="{collision_mesh}"/></geometry></collision>
  </link>"""


def two_link_urdf(folder: Path, collision_mesh: str = "meshes/part.stl") -> Path:
    """A two-link arm whose visual and collision meshes are given by paths relative to the file."""
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    (folder / "meshes" / "part.stl").write_text(STL)
    (folder / "meshes" / "part.obj").write_text(OBJ)
    joints = "".join(
        f"""
  <joint name="j{i}" type="revolute">
    <parent link="{parent}"/><child link="link{i}"/><origin xyz="0 0 {0.3 * (i > 1)}"/>
    <axis xyz="0 1 0"/><limit effort="20" lower="-3" upper="3" velocity="3"/>
    <dynamics friction="0.5"/>
  </joint>"""
        for i, parent in ((1, "base"), (2, "link1"))
    )
    links = _link("base", collision_mesh) + _link("link1", collision_mesh) + _link("link2", collision_mesh)
    path = folder / "arm.urdf"
    path.write_text(f'<?xml version="1.0"?>\n<robot name="arm">{links}{joints}\n</robot>\n')
    return path


def _config(model_file, **fields) -> PlantConfig:
    fields.setdefault("tip", TipConfig(frame="link2", offset=[0.0, 0.0, 0.3]))
    return PlantConfig(model_file=str(model_file), **fields)


def _model_geometry(arm, role: Role) -> list:
    inspector = arm.scene_graph.model_inspector()
    bodies = [arm.plant.get_body(i) for i in arm.plant.GetBodyIndices(arm.model_instance)]
    frames = [arm.plant.GetBodyFrameIdOrThrow(b.index()) for b in bodies]
    return [g for f in frames for g in inspector.GetGeometries(f, role)]


# ----------------------------------------------------------------------------------------------------------
# 1. Model geometry the run does not use never blocks a model
# ----------------------------------------------------------------------------------------------------------


def test_stl_collision_meshes_load_without_link_collisions(tmp_path):
    """plant.link_collisions: false: the .stl collision meshes are not loaded (only the tip sphere collides),
    the visual meshes are, at the file's relative paths."""
    path = two_link_urdf(tmp_path / "model")
    arm = AddArmAndWall(DiagramBuilder(), _config(path))
    inspector = arm.scene_graph.model_inspector()
    collisions = _model_geometry(arm, Role.kProximity)
    assert [inspector.GetName(g).split("::")[-1] for g in collisions] == ["rrc_tip_sphere"]
    visuals = _model_geometry(arm, Role.kIllustration)
    assert len(visuals) == 3
    for g in visuals:
        shape = inspector.GetShape(g)
        assert isinstance(shape, Mesh)
        assert Path(shape.source().path()) == (tmp_path / "model" / "meshes" / "part.stl").resolve()


def test_stl_collision_meshes_with_link_collisions_name_the_link_and_the_remedy(tmp_path):
    path = two_link_urdf(tmp_path)
    builder = DiagramBuilder()
    with pytest.raises(ValueError, match=r"^plant\.link_collisions") as info:
        AddArmAndWall(builder, _config(path, link_collisions=True))
    message = str(info.value)
    for link in ("base", "link1", "link2"):
        assert f"'{link}' (part.stl)" in message
    assert "convex .obj" in message and "primitive shapes" in message and "link_collisions: false" in message
    assert "panda" not in message.lower()
    assert builder.GetSystems() == []


def test_obj_collision_meshes_enter_contact_with_link_collisions(tmp_path):
    """The check refuses only what Drake's contact cannot read: .obj collision meshes are loaded."""
    path = two_link_urdf(tmp_path, collision_mesh="meshes/part.obj")
    arm = AddArmAndWall(DiagramBuilder(), _config(path, link_collisions=True))
    assert len(_model_geometry(arm, Role.kProximity)) == 3 + 1  # three links and the tip sphere


SDF = """<?xml version="1.0"?>
<sdf version="1.7"><model name="arm">
  <link name="base">
    <visual name="v"><geometry><mesh><uri>meshes/part.stl</uri></mesh></geometry></visual>
    <collision name="c"><geometry><mesh><uri>meshes/part.stl</uri></mesh></geometry></collision>
  </link>
  <link name="link1"><pose>0 0 0.3 0 0 0</pose>
    <inertial><mass>1</mass><inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.01</izz></inertia></inertial>
    <visual name="v"><geometry><mesh><uri>meshes/part.stl</uri></mesh></geometry></visual>
    <collision name="c"><geometry><mesh><uri>meshes/part.stl</uri></mesh></geometry></collision>
  </link>
  <joint name="weld" type="fixed"><parent>world</parent><child>base</child></joint>
  <joint name="j1" type="revolute"><parent>base</parent><child>link1</child>
    <axis><xyz>0 1 0</xyz><limit><lower>-3</lower><upper>3</upper><effort>7</effort></limit></axis></joint>
</model></sdf>
"""


def test_sdformat_stl_collisions_load_and_are_named(tmp_path):
    two_link_urdf(tmp_path)  # the meshes
    (tmp_path / "arm.sdf").write_text(SDF)
    config = _config(tmp_path / "arm.sdf", tip=TipConfig(frame="link1"))
    arm = AddArmAndWall(DiagramBuilder(), config)
    assert arm.effort_limits.tolist() == [7.0] and len(_model_geometry(arm, Role.kIllustration)) == 2
    with pytest.raises(ValueError, match=r"^plant\.link_collisions.*'base' \(part\.stl\), 'link1'"):
        AddArmAndWall(DiagramBuilder(), dataclasses.replace(config, link_collisions=True))


def test_drake_tags_survive_the_filtered_text(tmp_path):
    """The text without <collision> keeps the drake: namespace: the model's own rotor inertia and gear ratio
    (ρ²·I_r = 2²·0.5) reach the actuator when plant.reflected_inertia is empty."""
    path = two_link_urdf(tmp_path)
    text = path.read_text().replace(
        '<robot name="arm">', '<robot name="arm" xmlns:drake="http://drake.mit.edu">'
    )
    path.write_text(
        text.replace(
            "</robot>",
            '<transmission name="t1"><type>transmission_interface/SimpleTransmission</type>'
            '<joint name="j1"/><actuator name="a1"><drake:rotor_inertia value="0.5"/>'
            '<drake:gear_ratio value="2"/></actuator></transmission></robot>',
        )
    )
    plant = MakeControllerPlant(_config(path))
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    assert [(a.name(), a.default_reflected_inertia()) for a in actuators] == [
        ("a1", 2.0),
        ("j2_actuator", 0.0),
    ]


@pytest.mark.parametrize(
    "url, tip, locked",
    [(XARM7, "link_eef", []), (PANDA, "panda_hand_tcp", ["panda_finger_joint1", "panda_finger_joint2"])],
)
def test_ecosystem_urdfs_with_stl_collisions_build_as_they_are(tmp_path, monkeypatch, url, tip, locked):
    """xarm7.urdf and panda.urdf straight from example-robot-data (no derived file is written: the
    working folder stays empty); the dynamics equal those of Drake's own parse of the file."""
    monkeypatch.chdir(tmp_path)
    config = _config(url, tip=TipConfig(frame=tip), locked_joints=locked, gravity=[0.0, 0.0, -9.81])
    arm = AddArmAndWall(DiagramBuilder(), config)
    assert arm.plant.num_velocities() == 7 and len(_model_geometry(arm, Role.kIllustration)) >= 8
    assert list(tmp_path.iterdir()) == []
    ours = MakeControllerPlant(config)
    drakes = MultibodyPlant(0.0)  # no SceneGraph: Drake parses the file and registers no geometry
    MakeParser(drakes).AddModels(url=url)
    drakes.Finalize()
    names = [ours.get_joint(i).name() for i in ours.GetJointIndices() if ours.get_joint(i).num_velocities()]
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = rng.uniform(ours.GetPositionLowerLimits(), ours.GetPositionUpperLimits())
        H = []
        for plant in (ours, drakes):
            context = plant.CreateDefaultContext()
            for name, value in zip(names, q, strict=True):
                plant.GetJointByName(name).set_angle(context, value)
            index = [plant.GetJointByName(n).velocity_start() for n in names]
            H.append(plant.CalcMassMatrix(context)[np.ix_(index, index)])
        np.testing.assert_array_equal(H[0], H[1])


# ----------------------------------------------------------------------------------------------------------
# 2. Model warnings, once and in words
# ----------------------------------------------------------------------------------------------------------


def test_summary_is_one_line_per_kind_with_its_meaning():
    where = "/x/arm.urdf:{}: warning: "
    friction = (
        "A joint has specified a non-zero value for the 'friction' attribute of a joint/dynamics tag. "
        "MultibodyPlant does not currently support non-zero joint friction."
    )
    reduction = (
        "A 'actuator' element contains a mechanicalReduction element with a value '{}' other than the "
        "default of 1. MultibodyPlant does not currently support non-default mechanical reductions."
    )
    tag = "The tag 'calibration' found as a child of 'joint' is currently unsupported and will be ignored."
    messages = [where.format(i) + friction for i in range(7)]
    messages += [where.format(50 + i) + reduction.format(100 if i < 5 else 50) for i in range(7)]
    messages += [where.format(90) + tag, where.format(91) + tag, "something new", "something new"]
    assert summarize(messages) == [
        "joint friction of 7 joints is not simulated (Drake's continuous plant has none)",
        "mechanicalReduction (100, 50) of 7 transmissions ignored: rotor inertia not reflected "
        "(plant.reflected_inertia gives it)",
        "<calibration> of 2 joints ignored (Drake does not read it)",
        "something new (2×)",
    ]
    assert summarize([]) == []


def test_xarm7_warnings_are_summarized_and_never_printed(capfd, caplog):
    """Three plant builds of the xArm7 (validation probe, simulated plant, controller plant) print
    nothing; the summary names the 7 frictions and the 7 reductions once each."""
    caplog.set_level(logging.INFO, logger="drake")
    config = _config(XARM7, tip=TipConfig(frame="link_eef"))
    arm = AddArmAndWall(DiagramBuilder(), config)
    MakeControllerPlant(config)
    MakeControllerPlant(config)
    captured = capfd.readouterr()
    assert "friction" not in captured.err + captured.out
    assert not [r for r in caplog.records if r.name == "drake" and "friction" in r.getMessage()]
    assert arm.model_notes == (
        "joint friction of 7 joints is not simulated (Drake's continuous plant has none)",
        "mechanicalReduction (100) of 7 transmissions ignored: rotor inertia not reflected "
        "(plant.reflected_inertia gives it)",
    )
    assert arm_model_notes(config) == arm.model_notes


def test_a_model_without_warnings_has_no_notes(tmp_path):
    path = two_link_urdf(tmp_path)
    path.write_text(path.read_text().replace('<dynamics friction="0.5"/>', ""))
    assert AddArmAndWall(DiagramBuilder(), _config(path)).model_notes == ()


# ----------------------------------------------------------------------------------------------------------
# 2. plant.reflected_inertia
# ----------------------------------------------------------------------------------------------------------


def _mass_matrix(plant: MultibodyPlant, q: np.ndarray) -> np.ndarray:
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return plant.CalcMassMatrix(context)


@pytest.mark.parametrize("reflected", [[0.05], [0.1, 0.2, 0.3, 0.4]])
def test_reflected_inertia_adds_exactly_to_the_mass_matrix_diagonal(reflected):
    """H gains diag(ρ²·I_r) in the simulated plant and in the controller model, at any pose; and the
    simulated accelerations are (H + diag)⁻¹(u + τ_g) at rest (the dynamics use it, not only H)."""
    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1a.yaml")
    with_motors = dataclasses.replace(
        scenario, plant=dataclasses.replace(scenario.plant, reflected_inertia=reflected)
    )
    D = np.diag(np.broadcast_to(reflected, (4,)))
    bare = MakeControllerPlant(scenario.plant)
    controller = MakeControllerPlant(controller_model_config(with_motors))
    simulated = AddArmAndWall(DiagramBuilder(), with_motors.plant).plant
    for q in np.random.default_rng(2).uniform(-np.pi, np.pi, (3, 4)):
        H = _mass_matrix(bare, q)
        for plant in (controller, simulated):
            np.testing.assert_allclose(_mass_matrix(plant, q) - H, D, rtol=0, atol=1e-12 * np.abs(H).max())
    q, u = np.array([0.3, -0.5, 0.8, 0.2]), np.array([5.0, -3.0, 2.0, 1.0])
    context = controller.CreateDefaultContext()
    controller.SetPositions(context, q)
    controller.get_actuation_input_port().FixValue(context, u)
    vdot = controller.EvalTimeDerivatives(context).get_vector().CopyToVector()[4:]
    tau_g = controller.CalcGravityGeneralizedForces(context)
    np.testing.assert_allclose(vdot, np.linalg.solve(_mass_matrix(bare, q) + D, u + tau_g), rtol=1e-12)


@pytest.mark.parametrize("bad", [[-0.01], [float("nan")], [0.1, 0.2], [[0.1]], "0.1"])
def test_bad_reflected_inertia_names_the_field(bad):
    with pytest.raises(ValueError, match=r"^plant\.reflected_inertia") as info:
        MakeControllerPlant(PlantConfig(reflected_inertia=bad))
    assert repr(bad) in str(info.value)
    with pytest.raises(ValueError, match=r"^plant\.reflected_inertia"):
        AddArmAndWall(DiagramBuilder(), PlantConfig(reflected_inertia=bad))


def test_reflected_inertia_from_yaml_and_in_the_notes():
    text = (EXAMPLES_DIR / "sim1a.yaml").read_text()
    assert "\nplant:" not in text
    scenario = LoadScenario(data=text + "plant:\n  reflected_inertia: [0.02]\n")
    assert scenario.plant.reflected_inertia == [0.02]
    assert arm_model_notes(scenario.plant)[-1] == (
        "reflected rotor inertia [0.02] kg·m² added to the joints (plant.reflected_inertia)"
    )


def test_the_notes_go_into_the_metrics_of_every_run(tmp_path, capsys):
    """rrc_drake.reproduce.run_scenario: the notes once on stdout, and under every run in metrics.json."""
    from rrc_drake.checks.input import LoadChecked
    from rrc_drake.reproduce import run_scenario

    scenario = LoadScenario(filename=EXAMPLES_DIR / "sim1a.yaml")
    plant = dataclasses.replace(scenario.plant, reflected_inertia=[0.02])
    scenario = dataclasses.replace(scenario, plant=plant, duration=0.02)
    results: dict = {}
    run_scenario(LoadChecked(scenario, stability=False), tmp_path, results)
    note = "reflected rotor inertia [0.02] kg·m² added to the joints (plant.reflected_inertia)"
    assert [m["model_notes"] for m in results["sim1a"].values()] == [[note]] * len(scenario.controllers)
    assert capsys.readouterr().out.count(note) == 1
    json.dumps(results)
