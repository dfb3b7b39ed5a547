"""The plant: a serial arm (default: the paper's four-link arm) and a compliant, frictionless wall
(docs/frames-and-signs.md).

Drake model (docs/frames-and-signs.md, "recommended"): a continuous MultibodyPlant (time_step = 0) with
compliant point contact between the tip's collision sphere and a half-space. Point-contact stiffnesses
combine in series, k = k₁k₂/(k₁+k₂), so each of the two geometries gets 2k; Hunt–Crossley dissipation 0;
Coulomb friction 0. The half-space surface is placed one sphere radius beyond the wall surface, so that the
penetration equals the tip point's depth below the wall surface and P = k·max(0, depth) exactly. The discrete
option uses SAP with relaxation_time = 0 (any other value adds contact damping). Gravity is along −y,
orthogonal to the plane of motion.

The builder validates the whole configuration (parsing the model into a scratch plant) before it touches the
caller's DiagramBuilder, so a bad configuration raises and leaves no partial diagram behind.
"""

import dataclasses
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    GeometryId,
    GeometrySet,
    HalfSpace,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import Body, Frame, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder, OutputPort

from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics
from rrc_drake.plant.arm_model import (
    AddArmModel,
    ArmModelConfig,
    TipConfig,
    arm_model_notes,
    check_arm,
    plant_effort_limits,
    set_arm_parameters,
)
from rrc_drake.plant.motors import check_reflected_inertia
from rrc_drake.systems.sensors import ContactForceSensor, TaskSpaceSensor


@dataclass
class WallConfig:
    """A flat, frictionless, compliant wall: the half-space behind the plane through ``point``.

    Attributes:
        stiffness: k [N/m], the effective normal stiffness, P = k·penetration (paper: 1e4).
        point: a point on the wall surface, world frame [m].
        normal: the wall's outward unit normal (pointing out of the wall, toward the robot), world frame.
        visual_size: the drawn slab's extent along the surface [m] (illustration only; contact uses the
            unbounded half-space).
        visual_center: the slab's centre relative to ``point``, along the surface axes [m].
        friction: Coulomb friction coefficient μ ≥ 0 of the tip on the wall (static = dynamic; 0: the
            paper's frictionless wall). A physical variation: the controllers do not know it.
    """

    stiffness: float = 1.0e4
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    visual_size: list[float] = field(default_factory=lambda: [8.0, 1.0])
    visual_center: list[float] = field(default_factory=lambda: [1.5, 0.0])
    friction: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.stiffness) and self.stiffness > 0):
            raise ValueError(f"WallConfig.stiffness must be a positive number [N/m], got {self.stiffness!r}")
        p = np.asarray(self.point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"WallConfig.point must be 3 finite numbers [m], got {self.point!r}")
        nrm = np.asarray(self.normal, dtype=float)
        if nrm.shape != (3,) or not np.all(np.isfinite(nrm)) or np.linalg.norm(nrm) < 1e-12:
            raise ValueError(f"WallConfig.normal must be 3 finite numbers, not all 0, got {self.normal!r}")
        if not (
            isinstance(self.friction, (int, float)) and np.isfinite(self.friction) and self.friction >= 0
        ):
            raise ValueError(f"plant.wall.friction must be a number ≥ 0, got {self.friction!r}")
        for name in ("visual_size", "visual_center"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (2,) or not np.all(np.isfinite(v)) or (name == "visual_size" and np.any(v <= 0)):
                raise ValueError(
                    f"plant.wall.{name} must be 2 finite numbers [m], got {getattr(self, name)!r}"
                )

    @property
    def unit_normal(self) -> np.ndarray:
        nrm = np.asarray(self.normal, dtype=float)
        return nrm / np.linalg.norm(nrm)


@dataclass
class PlantConfig(ArmModelConfig):
    """What :func:`AddArmAndWall` builds: the arm (the fields of :class:`ArmModelConfig`) and the wall.

    Attributes:
        model_file, tip, locked_joints: the arm (:class:`~rrc_drake.plant.arm_model.ArmModelConfig`).
        wall: the compliant wall (or table).
        link_collisions: whether the model's own collision geometry touches the wall too; off by default,
            as in the paper, where only the tip touches it (the inner links may pass through z < 0). Off,
            the model's collision geometry is not loaded at all (any mesh format then loads; visual
            geometry stays); on, its meshes must be .obj, .vtk or .gltf, or primitive shapes.
        time_step: 0 for a continuous plant (default, the accurate one); > 0 for a discrete SAP plant.
        gravity: gravity vector in world [m/s²]; the paper's is along −y, orthogonal to the x–z plane.
    """

    wall: WallConfig = field(default_factory=WallConfig)
    link_collisions: bool = False
    time_step: float = 0.0
    gravity: list[float] = field(default_factory=lambda: [0.0, -9.81, 0.0])

    def __post_init__(self) -> None:
        self.tip.__post_init__()
        check_reflected_inertia(self.reflected_inertia)
        if not (np.isfinite(self.time_step) and self.time_step >= 0):
            raise ValueError(f"plant.time_step must be >= 0 [s], got {self.time_step!r}")
        g = np.asarray(self.gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"plant.gravity must be 3 finite numbers [m/s^2], got {self.gravity!r}")


class ArmAndWall(NamedTuple):
    """Handles to what :func:`AddArmAndWall` added."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    model_instance: ModelInstanceIndex
    tip_frame: Frame
    tip_body: Body
    tip_radius: float
    effort_limits: np.ndarray
    #: What the simulation makes of the model (Drake's parser warnings, once per kind, in words).
    model_notes: tuple[str, ...] = ()


def _contact_material(stiffness: float, time_step: float, friction: float = 0.0) -> ProximityProperties:
    """Point-contact material: stiffness [N/m], no dissipation, Coulomb μ (the same on both geometries, so
    Drake's combination 2μ₁μ₂/(μ₁ + μ₂) keeps μ)."""
    props = ProximityProperties()
    mu = float(friction)
    AddContactMaterial(
        dissipation=0.0, point_stiffness=stiffness, friction=CoulombFriction(mu, mu), properties=props
    )
    if time_step > 0:
        props.AddProperty("material", "relaxation_time", 0.0)  # SAP: no contact damping
    return props


def config_key(config) -> str:
    """A text that equal configurations share (every field, nested dataclasses included): the key under
    which what was built for a configuration is kept."""
    return repr(dataclasses.asdict(config))


#: The configurations whose model passed :func:`validate_arm_and_wall` in this process.
_VALIDATED: set[str] = set()


def validate_arm_and_wall(config: PlantConfig) -> None:
    """The checks :func:`AddArmAndWall` makes before it touches a builder, once per configuration: the
    wall's and the tip's numbers, and the arm built into a detached probe (:func:`_validate_model`).

    Raises:
        ValueError: naming the field.
    """
    config.__post_init__()
    config.wall.__post_init__()
    key = config_key(config)
    if key not in _VALIDATED:
        _validate_model(config)
        _VALIDATED.add(key)


def _validate_model(config: PlantConfig) -> None:
    """Builds the arm into a detached plant and checks what the closed loop relies on.

    The probe is registered with a SceneGraph of its own, as the simulated plant is, so that geometry the
    contact model cannot take (e.g. .stl collision meshes) fails here, before the caller's builder is used.
    """
    probe, probe_scene_graph = MultibodyPlant(0.0), SceneGraph()  # both alive until the end (a reference)
    probe.RegisterAsSourceForSceneGraph(probe_scene_graph)
    AddArmModel(probe, config, config.link_collisions)
    probe.Finalize()
    check_arm(probe, config)
    set_arm_parameters(probe, probe.CreateDefaultContext(), config)  # mass_scale's size and values


#: A callback that adds bodies, frames, geometry or welds to the plant before it is finalized.
BeforeFinalize = Callable[[MultibodyPlant, SceneGraph, ModelInstanceIndex], None]


def _add_wall(plant: MultibodyPlant, config: PlantConfig, radius: float, k_each: float) -> GeometryId:
    """The wall's contact half-space and its illustration slab; returns the half-space's geometry."""
    n_W = config.wall.unit_normal
    # Surface one sphere radius beyond the wall, so penetration = depth of the tip *point*.
    p_WS = np.asarray(config.wall.point, dtype=float) - radius * n_W
    wall = plant.RegisterCollisionGeometry(
        plant.world_body(),
        RigidTransform(HalfSpace.MakePose(n_W, p_WS)),
        HalfSpace(),
        "wall",
        _contact_material(k_each, config.time_step, config.wall.friction),
    )
    # A slab for visualizers (illustration role only; contact uses the half-space above). Its first side runs
    # along world x projected onto the surface (HalfSpace.MakePose's frame would turn it toward y).
    u = np.array([1.0, 0.0, 0.0]) - n_W[0] * n_W
    if np.linalg.norm(u) < 1e-6:  # a wall facing ±x: its first side along world y
        u = np.array([0.0, 1.0, 0.0]) - n_W[1] * n_W
    u /= np.linalg.norm(u)
    R_WS = RotationMatrix(np.column_stack([u, np.cross(n_W, u), n_W]))
    X_WS = RigidTransform(R_WS, np.asarray(config.wall.point, dtype=float))
    plant.RegisterVisualGeometry(
        plant.world_body(),
        X_WS.multiply(RigidTransform([*config.wall.visual_center, -0.025])),
        Box(*config.wall.visual_size, 0.05),
        "wall_visual",
        np.array([0.55, 0.55, 0.55, 1.0]),
    )
    return wall


def _filter_collisions(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    instance: ModelInstanceIndex,
    wall: GeometryId,
    tip_sphere: GeometryId,
    link_collisions: bool,
) -> None:
    """The arm never collides with itself; its own geometry touches the wall only with link_collisions."""
    ids = [
        g
        for i in plant.GetBodyIndices(instance)
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(i))
    ]
    declaration = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids))
    if not link_collisions:
        links = [g for g in ids if g != tip_sphere]
        declaration.ExcludeBetween(GeometrySet(links), GeometrySet(wall))
    scene_graph.collision_filter_manager().Apply(declaration)


def AddArmAndWall(
    builder: DiagramBuilder,
    config: PlantConfig | None = None,
    before_finalize: BeforeFinalize | None = None,
) -> ArmAndWall:
    """Adds the arm (MultibodyPlant + SceneGraph, point contact), its tip sphere and the wall to ``builder``.

    Args:
        before_finalize: called as ``before_finalize(plant, scene_graph, model_instance)`` after the arm,
            the tip and the wall are added and before the plant is finalized: add bodies, welds or geometry
            there (Drake's two-phase build, without exposing an unfinished plant afterwards).

    Raises:
        ValueError: naming the field, for a model that cannot be found, parsed or completed, a missing tip
            frame, or bad numbers. Nothing is added to ``builder`` then.
    """
    config = config or PlantConfig()
    validate_arm_and_wall(config)  # a failure must leave the caller's builder untouched
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step,
        # Outputs (contact results) from the current state, not from the last step's sample.
        use_sampled_output_ports=False,
        contact_model="point",
        discrete_contact_approximation="sap" if config.time_step > 0 else "",
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    instance, tip = AddArmModel(plant, config, config.link_collisions)
    k_each = 2.0 * config.wall.stiffness  # series combination k₁k₂/(k₁+k₂) = k
    radius = float(config.tip.radius)
    sphere = plant.RegisterCollisionGeometry(
        tip.body(),
        tip.GetFixedPoseInBodyFrame(),
        Sphere(radius),
        "rrc_tip_sphere",
        _contact_material(k_each, config.time_step, config.wall.friction),
    )
    wall = _add_wall(plant, config, radius, k_each)
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(config.gravity, dtype=float))
    if before_finalize is not None:
        before_finalize(plant, scene_graph, instance)
    plant.Finalize()
    _filter_collisions(plant, scene_graph, instance, wall, sphere, config.link_collisions)
    notes = arm_model_notes(config)
    return ArmAndWall(
        plant, scene_graph, instance, tip, tip.body(), radius, plant_effort_limits(plant), notes
    )


class Sensors(NamedTuple):
    """The sensing systems :func:`AddSensors` added and connected to the plant."""

    kinematics: TaskKinematics
    task: TaskSpaceSensor
    force: ContactForceSensor | None  # None for a task without a force subspace (j = 0)


def AddSensors(
    builder: DiagramBuilder,
    arm: ArmAndWall,
    task_frame: TaskFrameConfig | None = None,
    theta_reference: np.ndarray | None = None,
    joint_state: OutputPort | None = None,
    contact_results: OutputPort | None = None,
    prefix: str = "",
) -> Sensors:
    """Adds the task-space sensor (joint state → y_C, ẏ_C) and, for a task with a force subspace, the force
    sensor (contact results → P).

    The task-space sensor's kinematics use a private context of the (finalized) simulated plant: positions
    only, never its dynamics or the simulation's context.

    Args:
        theta_reference: θ(0), whose tip orientation the orientation rows hold (see
            :class:`~rrc_drake.kinematics.TaskKinematics`).
        joint_state, contact_results: what the sensors read (default: the plant's own ports; the
            measurement chain of :mod:`rrc_drake.plant.measurement` gives noisy, delayed ones).
        prefix: prepended to the two systems' names (a second, "true_" set of sensors for the logs).
    """
    task_frame = task_frame or TaskFrameConfig()
    kinematics = TaskKinematics(arm.plant, arm.tip_frame, task_frame, theta_reference)
    task = builder.AddNamedSystem(f"{prefix}task_space_sensor", TaskSpaceSensor(kinematics))
    joint_state = joint_state or arm.plant.get_state_output_port(arm.model_instance)
    contact_results = contact_results or arm.plant.get_contact_results_output_port()
    builder.Connect(joint_state, task.GetInputPort("joint_state"))
    force = None
    if task_frame.j:
        force = builder.AddNamedSystem(
            f"{prefix}force_sensor", ContactForceSensor(arm.plant, arm.tip_body, task_frame)
        )
        builder.Connect(contact_results, force.GetInputPort("contact_results"))
    return Sensors(kinematics, task, force)


#: How many controller plants :func:`MakeControllerPlant` keeps (the least recently used one goes first).
CONTROLLER_PLANTS_KEPT = 16
_CONTROLLER_PLANTS: OrderedDict[str, MultibodyPlant] = OrderedDict()


def MakeControllerPlant(config: PlantConfig | None = None) -> MultibodyPlant:
    """A separate, finalized plant of the arm alone (no wall, no SceneGraph), with the tip frame
    :data:`~rrc_drake.plant.arm_model.TIP_FRAME_NAME`.

    Used for kinematics by the model-free systems (positions only) and for the dynamic model by the
    comparison maps (8), (15), (27) only. Built once per configuration (:func:`config_key`) and shared: a
    finalized plant is not changed by its users, each of which keeps a Context of its own (parameters such
    as ``mass_scale`` live there).
    """
    config = config or PlantConfig()
    key = config_key(config)
    plant = _CONTROLLER_PLANTS.pop(key, None)
    if plant is None:
        plant = MultibodyPlant(0.0)
        AddArmModel(plant, config)
        plant.mutable_gravity_field().set_gravity_vector(np.asarray(config.gravity, dtype=float))
        plant.Finalize()
    _CONTROLLER_PLANTS[key] = plant
    while len(_CONTROLLER_PLANTS) > CONTROLLER_PLANTS_KEPT:
        _CONTROLLER_PLANTS.popitem(last=False)
    return plant


__all__ = [
    "AddArmAndWall",
    "AddSensors",
    "ArmAndWall",
    "BeforeFinalize",
    "MakeControllerPlant",
    "PlantConfig",
    "Sensors",
    "TipConfig",
    "WallConfig",
    "config_key",
    "validate_arm_and_wall",
]
