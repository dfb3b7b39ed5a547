"""The plant: a serial arm (default: the paper's four-link arm) and a compliant, frictionless wall (SPEC §2).

Drake model (SPEC §2, "recommended"): a continuous MultibodyPlant (time_step = 0) with compliant point
contact between the tip's collision sphere and a half-space. Point-contact stiffnesses combine in series,
k = k₁k₂/(k₁+k₂), so each of the two geometries gets 2k; Hunt–Crossley dissipation 0; Coulomb friction 0.
The half-space surface is placed one sphere radius beyond the wall surface, so that the penetration equals
the tip point's depth below the wall surface and P = k·max(0, depth) exactly. The discrete option uses SAP
with relaxation_time = 0 (any other value adds contact damping). Gravity is along −y, orthogonal to the
plane of motion.

The builder validates the whole configuration (parsing the model into a scratch plant) before it touches the
caller's DiagramBuilder, so a bad configuration raises and leaves no partial diagram behind.
"""

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    HalfSpace,
    ProximityProperties,
    RoleAssign,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import Body, Frame, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from rrc_drake import FOUR_LINK_URDF
from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.systems.sensors import ContactForceSensor, TaskSpaceSensor


class _DropDeformableHalfSpaceWarning(logging.Filter):
    """Drake warns, at every context creation, that half-spaces take no part in *deformable* contact.

    There is no deformable body here, so that one message is noise; every other message passes.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        return "half spaces are not currently supported for deformable contact" not in record.getMessage()


logging.getLogger("drake").addFilter(_DropDeformableHalfSpaceWarning())


@dataclass
class WallConfig:
    """A flat, frictionless, compliant wall: the half-space behind the plane through ``point``.

    Attributes:
        stiffness: k [N/m], the effective normal stiffness, P = k·penetration (paper: 1e4).
        point: a point on the wall surface, world frame [m].
        normal: the wall's outward unit normal (pointing out of the wall, toward the robot), world frame.
    """

    stiffness: float = 1.0e4
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])

    def __post_init__(self) -> None:
        if not (np.isfinite(self.stiffness) and self.stiffness > 0):
            raise ValueError(f"WallConfig.stiffness must be a positive number [N/m], got {self.stiffness!r}")
        p = np.asarray(self.point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"WallConfig.point must be 3 finite numbers [m], got {self.point!r}")
        nrm = np.asarray(self.normal, dtype=float)
        if nrm.shape != (3,) or not np.all(np.isfinite(nrm)) or np.linalg.norm(nrm) < 1e-12:
            raise ValueError(f"WallConfig.normal must be 3 finite numbers, not all 0, got {self.normal!r}")

    @property
    def unit_normal(self) -> np.ndarray:
        nrm = np.asarray(self.normal, dtype=float)
        return nrm / np.linalg.norm(nrm)


@dataclass
class PlantConfig:
    """What :func:`AddArmAndWall` builds.

    Attributes:
        model_file: URDF/SDFormat file of a serial arm with a welded base, one-dof joints with
            transmissions, a frame named ``tip_frame`` and a collision sphere centred on it.
        tip_frame: the end-effector frame's name; its origin is the point E whose position is y.
        wall: the compliant wall.
        time_step: 0 for a continuous plant (default, the accurate one); > 0 for a discrete SAP plant.
        gravity: gravity vector in world [m/s²]; along −y, orthogonal to the x–z plane of motion.
    """

    model_file: str = str(FOUR_LINK_URDF)
    tip_frame: str = "tip"
    wall: WallConfig = field(default_factory=WallConfig)
    time_step: float = 0.0
    gravity: list[float] = field(default_factory=lambda: [0.0, -9.81, 0.0])

    def __post_init__(self) -> None:
        if not (np.isfinite(self.time_step) and self.time_step >= 0):
            raise ValueError(f"PlantConfig.time_step must be >= 0 [s], got {self.time_step!r}")
        g = np.asarray(self.gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"PlantConfig.gravity must be 3 finite numbers [m/s^2], got {self.gravity!r}")


class ArmAndWall(NamedTuple):
    """Handles to what :func:`AddArmAndWall` added."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model_instance: ModelInstanceIndex
    tip_frame: Frame
    tip_body: Body
    tip_radius: float


def _parse_arm(plant: MultibodyPlant, config: PlantConfig) -> ModelInstanceIndex:
    path = Path(config.model_file)
    if not path.is_file():
        raise ValueError(f"PlantConfig.model_file: no such file {config.model_file!r}")
    try:
        models = Parser(plant).AddModels(str(path))
    except Exception as e:  # Drake raises RuntimeError with the parser's message
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"PlantConfig.model_file: cannot parse {config.model_file!r}: {first}") from e
    if len(models) != 1:
        raise ValueError(
            f"PlantConfig.model_file: expected one model in {config.model_file!r}, got {len(models)}"
        )
    return models[0]


def _tip_frame(plant: MultibodyPlant, instance: ModelInstanceIndex, config: PlantConfig) -> Frame:
    if not plant.HasFrameNamed(config.tip_frame, instance):
        names = sorted(plant.get_frame(i).name() for i in plant.GetFrameIndices(instance))
        raise ValueError(
            f"PlantConfig.tip_frame: {config.tip_frame!r} is not a frame of {config.model_file!r} "
            f"(frames: {', '.join(names)})"
        )
    return plant.GetFrameByName(config.tip_frame, instance)


def _tip_sphere(plant: MultibodyPlant, scene_graph: SceneGraph, tip: Frame, config: PlantConfig):
    """The collision sphere centred on the tip frame's origin: (geometry id, radius)."""
    inspector = scene_graph.model_inspector()
    X_BT = tip.GetFixedPoseInBodyFrame()
    for gid in plant.GetCollisionGeometriesForBody(tip.body()):
        shape = inspector.GetShape(gid)
        p_BG = inspector.GetPoseInFrame(gid).translation()
        if isinstance(shape, Sphere) and np.allclose(p_BG, X_BT.translation(), atol=1e-12):
            return gid, shape.radius()
    raise ValueError(
        f"PlantConfig.model_file: body {tip.body().name()!r} of {config.model_file!r} has no collision "
        f"sphere centred on the tip frame {config.tip_frame!r}; the wall contact needs one"
    )


def _contact_material(stiffness: float, time_step: float) -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=0.0, point_stiffness=stiffness, friction=CoulombFriction(0.0, 0.0), properties=props
    )
    if time_step > 0:
        props.AddProperty("material", "relaxation_time", 0.0)  # SAP: no contact damping
    return props


def _validate_model(config: PlantConfig) -> None:
    """Parses the model into a detached plant and checks what the closed loop relies on."""
    probe = MultibodyPlant(0.0)
    probe_sg = SceneGraph()
    probe.RegisterAsSourceForSceneGraph(probe_sg)
    instance = _parse_arm(probe, config)
    _tip_sphere(probe, probe_sg, _tip_frame(probe, instance, config), config)
    probe.Finalize()
    if probe.num_actuators() != probe.num_velocities() or probe.num_velocities() == 0:
        raise ValueError(
            f"PlantConfig.model_file: {config.model_file!r} has {probe.num_actuators()} actuators for "
            f"{probe.num_velocities()} joints; every joint needs a <transmission>"
        )
    if probe.num_positions() != probe.num_velocities():
        raise ValueError(
            f"PlantConfig.model_file: {config.model_file!r} must be a fixed-base arm of one-dof joints "
            f"({probe.num_positions()} positions, {probe.num_velocities()} velocities)"
        )


def AddArmAndWall(builder: DiagramBuilder, config: PlantConfig | None = None) -> ArmAndWall:
    """Adds the arm (MultibodyPlant + SceneGraph, point contact) and the wall to ``builder``.

    Raises:
        ValueError: naming the field, for a missing or unparsable model, a missing tip frame, a tip without
            a collision sphere, or bad numbers. Nothing is added to ``builder`` then.
    """
    config = config or PlantConfig()
    config.__post_init__()
    config.wall.__post_init__()
    _validate_model(config)  # a failure must leave the caller's builder untouched
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step,
        # Outputs (contact results) from the current state, not from the last step's sample.
        use_sampled_output_ports=False,
        contact_model="point",
        discrete_contact_approximation="sap" if config.time_step > 0 else "",
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    instance = _parse_arm(plant, config)
    tip = _tip_frame(plant, instance, config)
    gid, radius = _tip_sphere(plant, scene_graph, tip, config)
    k_each = 2.0 * config.wall.stiffness  # series combination k₁k₂/(k₁+k₂) = k
    scene_graph.AssignRole(
        plant.get_source_id(), gid, _contact_material(k_each, config.time_step), RoleAssign.kReplace
    )
    n_W = config.wall.unit_normal
    # Surface one sphere radius beyond the wall, so penetration = depth of the tip *point*.
    p_WS = np.asarray(config.wall.point, dtype=float) - radius * n_W
    plant.RegisterCollisionGeometry(
        plant.world_body(),
        RigidTransform(HalfSpace.MakePose(n_W, p_WS)),
        HalfSpace(),
        "wall",
        _contact_material(k_each, config.time_step),
    )
    # A slab for visualizers (illustration role only; contact uses the half-space above).
    X_WS = RigidTransform(HalfSpace.MakePose(n_W, np.asarray(config.wall.point, dtype=float)))
    plant.RegisterVisualGeometry(
        plant.world_body(),
        X_WS.multiply(RigidTransform([1.5, 0.0, -0.025])),
        Box(8.0, 1.0, 0.05),
        "wall_visual",
        np.array([0.55, 0.55, 0.55, 1.0]),
    )
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(config.gravity, dtype=float))
    plant.Finalize()
    return ArmAndWall(plant, scene_graph, instance, tip, tip.body(), radius)


class Sensors(NamedTuple):
    """The sensing systems :func:`AddSensors` added and connected to the plant."""

    kinematics: TaskKinematics
    task: TaskSpaceSensor
    force: ContactForceSensor


def AddSensors(
    builder: DiagramBuilder, arm: ArmAndWall, task_frame: TaskFrameConfig | None = None
) -> Sensors:
    """Adds the task-space sensor (joint state → y_C, ẏ_C) and the force sensor (contact results → P).

    The task-space sensor's kinematics use a private context of the (finalized) simulated plant: positions
    only, never its dynamics or the simulation's context.
    """
    task_frame = task_frame or TaskFrameConfig()
    kinematics = TaskKinematics(arm.plant, arm.tip_frame, task_frame)
    task = builder.AddNamedSystem("task_space_sensor", TaskSpaceSensor(kinematics))
    force = builder.AddNamedSystem("force_sensor", ContactForceSensor(arm.plant, arm.tip_body, task_frame))
    builder.Connect(arm.plant.get_state_output_port(arm.model_instance), task.GetInputPort("joint_state"))
    builder.Connect(arm.plant.get_contact_results_output_port(), force.GetInputPort("contact_results"))
    return Sensors(kinematics, task, force)


def MakeControllerPlant(config: PlantConfig | None = None) -> MultibodyPlant:
    """A separate, finalized plant of the arm alone (no wall, no SceneGraph).

    Used for kinematics by the model-free systems (positions only) and for the dynamic model by the
    comparison maps (8), (15), (27) only.
    """
    config = config or PlantConfig()
    plant = MultibodyPlant(0.0)
    _parse_arm(plant, config)
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(config.gravity, dtype=float))
    plant.Finalize()
    return plant


__all__ = [
    "AddArmAndWall",
    "AddSensors",
    "ArmAndWall",
    "MakeControllerPlant",
    "PlantConfig",
    "Sensors",
    "WallConfig",
]
