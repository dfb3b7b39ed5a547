"""The arm model: where the model file comes from, and what the project adds to it before finalizing.

The model contract (what a model file needs, and what this module supplies):

- ``model_file`` is a file path or a ``package://`` / ``file://`` URL, resolved by Drake's
  :class:`~pydrake.multibody.parsing.PackageMap`. The PyPI package ``example-robot-data`` is registered as
  the package ``example-robot-data`` (its share folder), so
  ``package://example-robot-data/robots/panda_description/urdf/panda.urdf`` is the Franka Panda.
- One model of a fixed-base arm; a model whose root body is free (ROS URDFs such as the Panda's have no
  world link) is welded to the world at ``base`` (the origin by default). After locking, every moving joint
  has one degree of freedom.
- ``locked_joints`` are welded at their default position (the Panda's fingers): the joint is removed and its
  two frames welded. Locking removes the model's coupler (mimic) constraints, which only couple joints that
  a serial arm controller cannot drive independently anyway.
- A joint without a ``<transmission>`` gets an actuator with the model's effort limit (URDF ``<limit
  effort>``; SDFormat ``<limit><effort>``; +∞ where the model gives none). Drake's MultibodyPlant clamps the
  actuation input to the actuators' effort limits.
- The model's own collision geometry is loaded only with ``plant.link_collisions`` (then its meshes must be
  ones Drake's contact reads); otherwise it is left out of the parsed text, so any mesh format loads
  (:mod:`rrc_drake.plant.model_geometry`). Visual geometry is loaded, except meshes Drake cannot open
  (dropped, with a model note); materials redefined with another colour are renamed.
- The actuators follow the joints: entry i of the actuation input drives joint i (B = I), whatever order
  Drake created them in (:func:`_order_actuators`; :func:`check_arm` checks it). A joint of zero effort
  limit, whose transmission Drake skips, gets an unlimited actuator at its place.
- Drake's parser warnings are captured on every parse and summarized once per model file, one line per
  kind (:mod:`rrc_drake.plant.model_notes`, :func:`arm_model_notes`): joint friction and URDF gear
  reductions are among what Drake does not simulate. ``reflected_inertia`` supplies the motors' inertia.
- The tip is declared by the scenario (:class:`TipConfig`): a frame of the model and an offset in it. The
  project adds a frame :data:`TIP_FRAME_NAME` at that point (the end-effector point E of the task) and, in
  the simulated plant, the tip's contact sphere (:mod:`rrc_drake.plant.arm_and_wall`); the model needs none.

Every function here takes a plant that is not finalized yet, so the same steps build the simulated plant,
its scratch copy used for validation, and the controller plant of the model-based maps.
"""

import importlib.metadata
import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    Joint,
    ModelInstanceIndex,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.framework import Context

from rrc_drake import FOUR_LINK_URDF
from rrc_drake.console import first_line
from rrc_drake.plant.model_geometry import check_collision_meshes, parse_model
from rrc_drake.plant.model_notes import notes_for, parse_once
from rrc_drake.plant.motors import set_reflected_inertia

#: The frame the project adds at the task's end-effector point E (the tip frame's origin plus the offset).
TIP_FRAME_NAME = "rrc_tip"

#: The ``package://`` name under which the PyPI package example-robot-data is registered.
EXAMPLE_ROBOT_DATA = "example-robot-data"


class _DropKnownParserNoise(logging.Filter):
    """Drops two Drake warnings that say nothing about this project's models.

    Drake warns at every context creation that half-spaces take no part in *deformable* contact (there is no
    deformable body here), and, for every joint of ROS models such as the Panda's, that the URDF tag
    ``safety_controller`` is ignored (it configures ROS's position controller, not the dynamics).
    """

    _NOISE = (
        "half spaces are not currently supported for deformable contact",
        "The tag 'safety_controller' found as a child of 'joint' is currently unsupported",
    )

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(noise in message for noise in self._NOISE)


logging.getLogger("drake").addFilter(_DropKnownParserNoise())


@dataclass
class TipConfig:
    """The end-effector point E: a frame of the model, an offset in it, and its contact sphere.

    Attributes:
        frame: a frame (or link) of the model; E = its origin + ``offset``.
        offset: E in that frame [m].
        radius: the radius of the contact sphere the project adds, centred on E [m], > 0.
    """

    frame: str = "tip"
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    radius: float = 0.01

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise ValueError(f"plant.tip.frame must be a frame name, got {self.frame!r}")
        p = np.asarray(self.offset, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"plant.tip.offset must be 3 finite numbers [m], got {self.offset!r}")
        if not (isinstance(self.radius, (int, float)) and math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"plant.tip.radius must be a positive number [m], got {self.radius!r}")


@dataclass
class BaseConfig:
    """Where a model with a free base (no joint to the world, e.g. ROS URDFs such as the Panda's) is welded.

    Attributes:
        xyz: the base's position in world [m].
        rpy: the base's orientation in world, roll-pitch-yaw [rad].
    """

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def pose(self) -> RigidTransform:
        for name in ("xyz", "rpy"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"plant.base.{name} must be 3 finite numbers, got {getattr(self, name)!r}")
        return RigidTransform(RollPitchYaw(self.rpy), np.asarray(self.xyz, dtype=float))


@dataclass
class PayloadConfig:
    """A point mass fixed to the tip frame (a tool or a grasped part the controller is not told about):
    a solid sphere of 1 cm radius, whose own inertia is negligible against the arm's.

    Attributes:
        mass: [kg] ≥ 0 (0: no payload).
        offset: its position in the tip frame (``tip.frame``) [m].
    """

    mass: float = 0.0
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self) -> None:
        if not (isinstance(self.mass, (int, float)) and math.isfinite(self.mass) and self.mass >= 0):
            raise ValueError(f"plant.payload.mass must be a number ≥ 0 [kg], got {self.mass!r}")
        p = np.asarray(self.offset, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"plant.payload.offset must be 3 finite numbers [m], got {self.offset!r}")


@dataclass
class ArmModelConfig:
    """Where the arm comes from and how it is completed (the fields shared by every plant of the arm).

    Attributes:
        model_file: a URDF/SDFormat path or a ``package://`` URL (module docstring).
        tip: the end-effector point and its contact sphere.
        locked_joints: names of joints welded at their default position.
        base: where the model's root body is welded to the world, if the model leaves it free.
        payload: a point mass fixed to the tip frame (physical variation; none by default).
        mass_scale: the links' masses and inertias scaled by this factor: one number for every link, or
            one per moving link (n, from the base). Applied to a plant's context (:func:`set_arm_parameters`).
        damping_scale: the joints' viscous damping scaled by this factor: one number, or one per joint.
        reflected_inertia: the motors' inertia reflected through their gears, ρ²·I_r [kg·m²], added to
            each joint's diagonal of the mass matrix (Drake's actuator rotor inertia and gear ratio): one
            number for every actuated joint, or one per actuated joint (from the base); empty: none (or the
            model's own). A data sheet's rotor inertia I_r times the gear ratio ρ squared.
    """

    model_file: str = str(FOUR_LINK_URDF)
    tip: TipConfig = field(default_factory=TipConfig)
    locked_joints: list[str] = field(default_factory=list)
    base: BaseConfig = field(default_factory=BaseConfig)
    payload: PayloadConfig = field(default_factory=PayloadConfig)
    mass_scale: list[float] = field(default_factory=lambda: [1.0])
    damping_scale: list[float] = field(default_factory=lambda: [1.0])
    reflected_inertia: list[float] = field(default_factory=list)

    def is_nominal(self) -> bool:
        """No payload and unit scales: the model as the file states it."""
        return self.payload.mass == 0 and set(self.mass_scale) <= {1.0} and set(self.damping_scale) <= {1.0}


def _example_robot_data_root() -> Path | None:
    """The share folder of the PyPI package example-robot-data (None where it is not installed)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    root = Path(str(dist.locate_file(f"cmeel.prefix/share/{EXAMPLE_ROBOT_DATA}")))
    return root if (root / "package.xml").is_file() else None


def MakeParser(plant: MultibodyPlant) -> Parser:
    """A Parser for ``plant`` whose package map knows example-robot-data (when it is installed)."""
    parser = Parser(plant)
    root = _example_robot_data_root()
    if root is not None and not parser.package_map().Contains(EXAMPLE_ROBOT_DATA):
        parser.package_map().Add(EXAMPLE_ROBOT_DATA, str(root))
    return parser


def resolve_model_file(model_file: str, parser: Parser | None = None) -> Path:
    """The file that ``model_file`` (a path or a ``package://`` / ``file://`` URL) names.

    Raises:
        ValueError: naming plant.model_file, for an unknown package, a missing file or a folder.
    """
    if not isinstance(model_file, str) or not model_file:
        raise ValueError(f"plant.model_file must be a file path or a package:// URL, got {model_file!r}")
    if "://" in model_file:
        parser = parser or MakeParser(MultibodyPlant(0.0))
        try:
            path = Path(parser.package_map().ResolveUrl(model_file))
        except Exception as e:  # Drake raises RuntimeError with its own message
            known = ", ".join(sorted(parser.package_map().GetPackageNames())) or "none"
            raise ValueError(
                f"plant.model_file: cannot resolve {model_file!r}: {first_line(e)} (known packages: {known})"
            ) from e
    else:
        path = Path(model_file)
    if path.is_dir():
        raise ValueError(f"plant.model_file: {model_file!r} is a folder, not a model file")
    if not path.is_file():
        raise ValueError(f"plant.model_file: no such file {model_file!r}")
    return path


def model_effort_limits(path: Path) -> dict[str, float]:
    """Joint name → effort limit [N·m or N] as the model file states it (URDF or SDFormat); may be empty."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return {}
    limits: dict[str, float] = {}
    for joint in root.iter("joint"):
        name = joint.get("name")
        urdf = joint.find("limit")
        value = urdf.get("effort") if urdf is not None else None
        if value is None:  # SDFormat: <axis><limit><effort>
            sdf = joint.find("axis/limit/effort")
            value = sdf.text if sdf is not None else None
        try:
            effort = float(value) if value is not None else math.inf
        except ValueError:
            effort = math.inf
        if name and effort > 0:  # a zero or negative limit means "none" in URDF practice
            limits[name] = effort
    return limits


def _lock_joint(plant: MultibodyPlant, joint: Joint) -> None:
    """Welds ``joint``'s two frames at its default position (revolute and prismatic joints)."""
    q0 = float(joint.default_positions()[0]) if joint.num_positions() == 1 else 0.0
    if isinstance(joint, RevoluteJoint):
        X_FM = RigidTransform(AngleAxis(q0, joint.revolute_axis()), np.zeros(3))
    elif isinstance(joint, PrismaticJoint):
        X_FM = RigidTransform(q0 * joint.translation_axis())
    else:
        raise ValueError(
            f"plant.locked_joints: {joint.name()!r} is a {joint.type_name()} joint; only revolute and "
            "prismatic joints can be locked"
        )
    parent, child = joint.frame_on_parent(), joint.frame_on_child()
    plant.RemoveJoint(joint)
    plant.WeldFrames(parent, child, X_FM)


def _lock_joints(plant: MultibodyPlant, instance: ModelInstanceIndex, config: ArmModelConfig) -> None:
    names = list(config.locked_joints)
    if len(set(names)) != len(names):
        raise ValueError(f"plant.locked_joints names a joint twice: {names!r}")
    joints = []
    for name in names:
        if not isinstance(name, str) or not plant.HasJointNamed(name, instance):
            moving = [plant.get_joint(i).name() for i in plant.GetJointIndices(instance)]
            raise ValueError(
                f"plant.locked_joints: {name!r} is not a joint of the model (joints: {', '.join(moving)})"
            )
        joints.append(plant.GetJointByName(name, instance))
    if joints:
        for constraint in plant.GetConstraintIds():  # coupler (mimic) constraints block RemoveJoint
            plant.RemoveConstraint(constraint)
    for joint in joints:
        for i in plant.GetJointActuatorIndices():  # a welded joint keeps no actuator
            actuator = plant.get_joint_actuator(i)
            if actuator.joint().index() == joint.index():
                plant.RemoveJointActuator(actuator)
        _lock_joint(plant, joint)


def _add_missing_actuators(plant: MultibodyPlant, instance: ModelInstanceIndex, path: Path) -> None:
    """An actuator for each one-dof joint that has none, with the model's effort limit."""
    # All actuators (the per-instance query is only defined after Finalize).
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    actuated = {int(a.joint().index()) for a in actuators if a.model_instance() == instance}
    limits = model_effort_limits(path)
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 1 and int(index) not in actuated:
            plant.AddJointActuator(f"{joint.name()}_actuator", joint, limits.get(joint.name(), math.inf))


def _tree_order(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list[Joint]:
    """The one-dof joints of ``instance`` in the order of their velocities once the plant is finalized:
    Drake numbers the mobilizers of a tree depth first from the world, so in a serial chain from the base
    to the tip, whatever order the file lists them in (checked by :func:`check_arm`)."""
    children: dict[int, list[Joint]] = {}
    for i in plant.GetJointIndices():
        joint = plant.get_joint(i)
        children.setdefault(int(joint.parent_body().index()), []).append(joint)
    order: list[Joint] = []
    stack: list[Joint] = list(reversed(children.get(int(plant.world_body().index()), [])))
    while stack:  # depth first: a joint's subtree before its next sibling
        joint = stack.pop()
        if joint.model_instance() == instance and joint.num_velocities() == 1:
            order.append(joint)
        stack.extend(reversed(children.get(int(joint.child_body().index()), [])))
    return order


def _order_actuators(plant: MultibodyPlant, instance: ModelInstanceIndex) -> None:
    """Re-adds the actuators in the order of their joints' velocities (:func:`_tree_order`), so that the
    actuation input's entry i drives joint i (B = I): Drake creates actuators in the file's order of its
    transmissions, skips some (a joint of zero effort), and :func:`_add_missing_actuators` adds the rest
    last. Each keeps its name, effort limit, rotor inertia, gear ratio and PD gains."""
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    actuators = [a for a in actuators if a.model_instance() == instance]
    by_joint = {int(a.joint().index()): a for a in actuators}
    wanted = [by_joint[int(j.index())] for j in _tree_order(plant, instance) if int(j.index()) in by_joint]
    if len(wanted) != len(actuators) or [a.index() for a in wanted] == [a.index() for a in actuators]:
        return  # already in joint order (or not one actuator per joint: check_arm says so)
    kept = [
        (
            a.name(),
            a.joint(),
            a.effort_limit(),
            a.default_rotor_inertia(),
            a.default_gear_ratio(),
            a.get_controller_gains() if a.has_controller() else None,
        )
        for a in wanted
    ]
    for actuator in actuators:
        plant.RemoveJointActuator(actuator)
    for name, joint, effort, rotor_inertia, gear_ratio, gains in kept:
        actuator = plant.AddJointActuator(name, joint, effort)
        actuator.set_default_rotor_inertia(rotor_inertia)
        actuator.set_default_gear_ratio(gear_ratio)
        if gains is not None:
            actuator.set_controller_gains(gains)


def _weld_free_base(plant: MultibodyPlant, instance: ModelInstanceIndex, base: BaseConfig) -> None:
    """Welds the model's root body to the world at ``base`` if no joint holds it (a fixed-base arm)."""
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    children = {int(plant.get_joint(i).child_body().index()) for i in plant.GetJointIndices(instance)}
    roots = [b for b in bodies if int(b.index()) not in children]
    if len(roots) > 1:
        names = ", ".join(b.name() for b in roots)
        raise ValueError(f"plant.model_file: the model has several free bodies ({names}); expected one arm")
    if roots:
        plant.WeldFrames(plant.world_frame(), roots[0].body_frame(), base.pose())


def _add_tip_frame(plant: MultibodyPlant, instance: ModelInstanceIndex, tip: TipConfig) -> Frame:
    if not plant.HasFrameNamed(tip.frame, instance):
        names = sorted(plant.get_frame(i).name() for i in plant.GetFrameIndices(instance))
        raise ValueError(
            f"plant.tip.frame: {tip.frame!r} is not a frame of the model (frames: {', '.join(names)})"
        )
    frame = plant.GetFrameByName(tip.frame, instance)
    X_BE = frame.GetFixedPoseInBodyFrame().multiply(RigidTransform(np.asarray(tip.offset, dtype=float)))
    return plant.AddFrame(FixedOffsetFrame(TIP_FRAME_NAME, frame.body().body_frame(), X_BE))


def AddArmModel(
    plant: MultibodyPlant, config: ArmModelConfig, link_collisions: bool = False
) -> tuple[ModelInstanceIndex, Frame]:
    """Parses the arm into ``plant`` (not finalized) and completes it (module docstring).

    Args:
        link_collisions: keep the model's own collision geometry (``plant.link_collisions``); without it
            the model is parsed without its ``<collision>`` elements (:mod:`.model_geometry`).

    Returns:
        (the model instance, the added tip frame :data:`TIP_FRAME_NAME`).

    Raises:
        ValueError: naming the field (plant.model_file, plant.link_collisions, plant.locked_joints,
            plant.reflected_inertia, plant.tip.frame).
    """
    parser = MakeParser(plant)
    path = resolve_model_file(config.model_file, parser)
    if link_collisions:
        check_collision_meshes(path, config.model_file)
    try:
        models = parse_once(path, lambda: parse_model(parser, path, link_collisions))
    except Exception as e:  # Drake raises RuntimeError with the parser's message
        if "MakeConvexHull" in str(e):  # a collision mesh Drake's contact cannot read
            hint = (
                "; Drake's contact reads collision meshes only as .obj, .vtk or .gltf: give the links convex "
                ".obj collision meshes or primitive shapes, or set plant.link_collisions: false"
            )
        else:  # Drake's message names the model file's line (model_geometry.parse_model)
            hint = (
                f"; correct that line of {path} (or a copy of the file named by plant.model_file): Drake "
                "parses the arm's links, joints, inertias and transmissions, and refuses what it cannot read"
            )
        raise ValueError(
            f"plant.model_file: cannot parse {config.model_file!r}: {first_line(e)}{hint}"
        ) from e
    if len(models) != 1:
        raise ValueError(f"plant.model_file: expected one model in {config.model_file!r}, got {len(models)}")
    instance = models[0]
    _weld_free_base(plant, instance, config.base)
    _lock_joints(plant, instance, config)
    _add_missing_actuators(plant, instance, path)
    _order_actuators(plant, instance)
    _scale_damping(plant, instance, config.damping_scale)
    set_reflected_inertia(plant, _moving_joints(plant, instance), config.reflected_inertia)
    tip = _add_tip_frame(plant, instance, config.tip)
    _add_payload(plant, instance, tip, config.payload)
    return instance, tip


def arm_model_notes(config: ArmModelConfig) -> tuple[str, ...]:
    """What the simulation makes of the model, for the run's report: the summary of Drake's parser
    warnings about the model file (:mod:`.model_notes`, once per file) and the reflected inertia given."""
    path = resolve_model_file(config.model_file)
    notes = notes_for(path)
    if notes is None:  # not parsed yet in this process: parse it once (no SceneGraph, no geometry)
        AddArmModel(MultibodyPlant(0.0), config)
        notes = notes_for(path) or ()
    if config.reflected_inertia:
        values = ", ".join(f"{v:.4g}" for v in config.reflected_inertia)
        notes += (f"reflected rotor inertia [{values}] kg·m² added to the joints (plant.reflected_inertia)",)
    return notes


def _per_joint(name: str, value: list[float], n: int) -> np.ndarray:
    """A scale given as one number or n numbers, as an n-vector of positive finite numbers."""
    v = np.atleast_1d(np.asarray(value, dtype=float)) if not isinstance(value, str) else np.zeros(0)
    if v.ndim != 1 or v.size not in (1, n) or not np.all(np.isfinite(v)) or not np.all(v > 0):
        raise ValueError(f"plant.{name} must be one positive number or {n} (one per joint), got {value!r}")
    return np.broadcast_to(v, (n,)).copy()


def _moving_joints(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list[Joint]:
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(instance)]
    return [j for j in joints if j.num_velocities() == 1]


def _scale_damping(plant: MultibodyPlant, instance: ModelInstanceIndex, scale: list[float]) -> None:
    joints = _moving_joints(plant, instance)
    factors = _per_joint("damping_scale", scale, len(joints))
    for joint, factor in zip(joints, factors, strict=True):
        joint.set_default_damping_vector(joint.default_damping_vector() * factor)


#: The name of the payload body (:class:`PayloadConfig`).
PAYLOAD_BODY_NAME = "rrc_payload"


def _add_payload(
    plant: MultibodyPlant, instance: ModelInstanceIndex, tip: Frame, payload: PayloadConfig
) -> None:
    payload.validate()
    if payload.mass == 0:
        return
    body = plant.AddRigidBody(
        PAYLOAD_BODY_NAME, instance, SpatialInertia.SolidSphereWithMass(float(payload.mass), 0.01)
    )
    X_TP = RigidTransform(np.asarray(payload.offset, dtype=float))
    plant.WeldFrames(tip, body.body_frame(), X_TP)


def set_arm_parameters(plant: MultibodyPlant, context: Context, config: ArmModelConfig) -> None:
    """Scales the moving links' masses and inertias in ``context`` by ``config.mass_scale``.

    The links are the child bodies of the n moving joints, from the base; a scale multiplies the whole
    spatial inertia (mass, centre of mass unchanged, rotational inertia), as a denser link of the same shape.
    Drake keeps inertias as context parameters, so every plant of the arm whose dynamics matter (the
    simulated one, the controller model of the model-based maps) gets this call on its own context.
    """
    joints = sorted(
        (plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities() == 1),
        key=lambda j: j.velocity_start(),
    )
    factors = _per_joint("mass_scale", config.mass_scale, len(joints))
    if np.all(factors == 1.0):
        return
    for joint, factor in zip(joints, factors, strict=True):
        body = joint.child_body()
        M = body.default_spatial_inertia()
        scaled = SpatialInertia(
            M.get_mass() * factor, M.get_com(), M.get_unit_inertia(), skip_validity_check=False
        )
        body.SetSpatialInertiaInBodyFrame(context, scaled)


def check_arm(plant: MultibodyPlant, config: ArmModelConfig) -> None:
    """What the controllers rely on, on a finalized plant of the arm: n one-dof joints, each actuated once,
    and the actuation input in joint order: B = I (``MakeActuationMatrix``), so that T_i of the laws drives
    joint i (:func:`_order_actuators`).

    Raises:
        ValueError: naming plant.model_file.
    """
    n = plant.num_velocities()
    if n == 0:
        raise ValueError(
            f"plant.model_file: {config.model_file!r} has no moving joint left (plant.locked_joints locks "
            f"{len(config.locked_joints)}): the controllers need at least one"
        )
    if plant.num_positions() != n:
        raise ValueError(
            f"plant.model_file: {config.model_file!r} must be a fixed-base arm of one-dof joints "
            f"({plant.num_positions()} positions, {n} velocities; lock the others with plant.locked_joints)"
        )
    B = plant.MakeActuationMatrix()
    if plant.num_actuators() != n or B.shape != (n, n):
        raise ValueError(
            f"plant.model_file: {config.model_file!r} has {plant.num_actuators()} actuators for {n} joints"
        )
    if not np.array_equal(B, np.eye(n)):  # T_i must drive joint i: the actuation input in joint order
        joints = sorted(
            (plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities() == 1),
            key=lambda j: j.velocity_start(),
        )
        wrong = []
        for k, i in enumerate(plant.GetJointActuatorIndices()):
            driven = plant.get_joint_actuator(i).joint()
            if driven.velocity_start() != k:
                wrong.append(f"input {k} drives {driven.name()!r}, not {joints[k].name()!r}")
        raise ValueError(
            f"plant.model_file: the actuation input of {config.model_file!r} is not in joint order "
            f"({'; '.join(wrong) or 'B is not the identity'}): the moving joints must form one chain from "
            "the base; lock the joints of the other branches (plant.locked_joints)"
        )


def plant_effort_limits(plant: MultibodyPlant) -> np.ndarray:
    """The actuators' effort limits per joint velocity (n,) [N·m or N]; +∞ for none."""
    limits = np.full(plant.num_velocities(), math.inf)
    for i in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(i)
        limits[actuator.joint().velocity_start()] = actuator.effort_limit()
    return limits
