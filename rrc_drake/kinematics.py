"""Task-space kinematics in the constraint frame: y = f(θ) (1), ẏ = J θ̇ (2), and J̇θ̇.

Everything here is kinematics only (SPEC §3): a private context of a MultibodyPlant is used for positions
and frames; no mass, inertia, friction or contact parameter is ever read. The model-free controller is
therefore allowed to use it.

Notation (monogram, as in Drake): W world, C constraint frame, E the end-effector (tip) point.
The constraint frame C of the paper's section 2.1 is given by the rows of R_CW (m×3): the world-frame unit
vectors of C's task axes, the l position-subspace axes first and the j force-subspace axes after them, and
by its origin p_WCo. Task coordinates are y_C = R_CW (p_WE − p_WCo), so J_C = R_CW J_v,WE.
For the paper (SPEC §1): R_CW = [[1, 0, 0], [0, 0, −1]], l = 1, i.e. y_C = [x; −z] with z_C pointing into
the wall.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, RevoluteJoint


@dataclass
class TaskFrameConfig:
    """The constraint frame C (paper §2.1), in world coordinates.

    Attributes:
        axes: m rows of 3, the world-frame unit vectors of C's task axes (position axes first). Rows must be
            orthonormal.
        origin: p_WCo [m], C's origin in world.
        num_position: l, the dimension of the position subspace; j = m − l is the force subspace.
    """

    axes: list[list[float]] = field(default_factory=lambda: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    origin: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    num_position: int = 1

    def __post_init__(self) -> None:
        R = np.asarray(self.axes, dtype=float)
        if R.ndim != 2 or R.shape[1] != 3 or not 1 <= R.shape[0] <= 3:
            raise ValueError(f"TaskFrameConfig.axes must be 1 to 3 rows of 3 numbers, got {self.axes!r}")
        if not np.all(np.isfinite(R)) or not np.allclose(R @ R.T, np.eye(R.shape[0]), atol=1e-9):
            raise ValueError(f"TaskFrameConfig.axes must be orthonormal rows, got {self.axes!r}")
        if np.asarray(self.origin, dtype=float).shape != (3,):
            raise ValueError(f"TaskFrameConfig.origin must be 3 numbers, got {self.origin!r}")
        if not 0 <= self.num_position <= R.shape[0]:
            raise ValueError(
                f"TaskFrameConfig.num_position must be in [0, {R.shape[0]}], got {self.num_position!r}"
            )

    @property
    def R_CW(self) -> np.ndarray:
        return np.asarray(self.axes, dtype=float)

    @property
    def p_WCo(self) -> np.ndarray:
        return np.asarray(self.origin, dtype=float)

    @property
    def m(self) -> int:
        return len(self.axes)

    @property
    def l(self) -> int:  # the paper's symbol for the position-subspace dimension
        return self.num_position

    @property
    def j(self) -> int:
        return self.m - self.num_position


class KinematicsSample(NamedTuple):
    """The tip kinematics at one θ, from one plant evaluation (:meth:`TaskKinematics.evaluate`).

    The arrays are the memoized values shared by every caller at this θ: read them, never modify them in
    place (:meth:`TaskKinematics.position` and :meth:`TaskKinematics.jacobian` return copies).

    Attributes:
        q: θ (n,) [rad].
        y: y_C = f(θ) (m,) [m], eq (1).
        J: J_C = R_CW Jv_WE (m×n) [m/rad], eq (2).
        p_WE: the tip point in world (3,) [m].
        Jv_WE: the tip's translational Jacobian in world (3×n) [m/rad].
        Jw_WE: the tip's angular-velocity Jacobian in world (3×n) [1]; for revolute joints its columns are
            the world joint axes a_i.
    """

    q: np.ndarray
    y: np.ndarray
    J: np.ndarray
    p_WE: np.ndarray  # noqa: N815 (monogram notation)
    Jv_WE: np.ndarray
    Jw_WE: np.ndarray


class TaskKinematics:
    """y_C, J_C and J̇_C θ̇ of a serial arm's tip frame, from a private context of a MultibodyPlant.

    The plant must hold only the arm (a welded base and n one-dof joints); it may be the simulated plant
    (only a private context is created, the simulation's context is never touched) or a separate one.
    One evaluation is one ``SetPositions`` + ``CalcJacobianSpatialVelocity`` + ``CalcPointsPositions``
    (:meth:`evaluate`), memoized for the last θ (compared bitwise), so every system that reads θ_k's
    kinematics in one controller sample (the sensor's ports, the F→T map, the kinematic constraint through
    :class:`~rrc_drake.objectives.SerialChainKinematics`) shares one evaluation.
    """

    def __init__(self, plant: MultibodyPlant, tip_frame: str | Frame, task_frame: TaskFrameConfig) -> None:
        if not plant.is_finalized():
            raise ValueError("TaskKinematics needs a finalized MultibodyPlant")
        if plant.num_positions() != plant.num_velocities():
            raise ValueError(
                f"TaskKinematics needs an arm of one-dof joints (num_positions == num_velocities), "
                f"got {plant.num_positions()} positions and {plant.num_velocities()} velocities"
            )
        self.plant = plant
        self.tip = plant.GetFrameByName(tip_frame) if isinstance(tip_frame, str) else tip_frame
        self.task_frame = task_frame
        self.n = plant.num_velocities()
        self.m = task_frame.m
        self.l = task_frame.l
        self.j = task_frame.j
        self._R_CW = task_frame.R_CW
        self._p_WCo = task_frame.p_WCo
        self._origin_is_zero = not np.any(self._p_WCo)  # then p_WE − p_WCo = p_WE exactly
        self._context = plant.CreateDefaultContext()
        self._W = plant.world_frame()
        self._zero3 = np.zeros(3)
        self._shape = (self.n,)
        self._key: bytes | None = None  # θ of the memoized sample, as bytes
        self._sample: KinematicsSample | None = None
        self._revolute = [
            plant.get_joint(i)
            for i in plant.GetJointIndices()
            if isinstance(plant.get_joint(i), RevoluteJoint)
        ]

    def evaluate(self, q: np.ndarray) -> KinematicsSample:
        """The tip kinematics at θ = q [rad], memoized on the last q (shared arrays: do not modify them)."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key == self._key and q.shape == self._shape:
            return self._sample  # type: ignore[return-value]
        if q.shape != self._shape:
            raise ValueError(f"joint positions must have size {self.n}, got shape {q.shape}")
        plant, ctx, tip, W, zero = self.plant, self._context, self.tip, self._W, self._zero3
        plant.SetPositions(ctx, q)
        Js = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, tip, zero, W, W)
        p_WE = plant.CalcPointsPositions(ctx, tip, zero, W)[:, 0]
        Jv_WE = Js[3:]
        y = self._R_CW @ (p_WE if self._origin_is_zero else p_WE - self._p_WCo)
        self._sample = KinematicsSample(q.copy(), y, self._R_CW @ Jv_WE, p_WE, Jv_WE, Js[:3])
        self._key = key
        return self._sample

    def _set(self, q: np.ndarray) -> None:
        """Positions the private context at θ = q (through :meth:`evaluate`, so it is memoized)."""
        self.evaluate(q)

    def position(self, q: np.ndarray) -> np.ndarray:
        """y_C = f(θ), eq (1) [m]."""
        return self.evaluate(q).y.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_C(θ) = ∂f/∂θ (m×n), eq (2)."""
        return self.evaluate(q).J.copy()

    def bias_acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J̇_C θ̇ [m/s²], the velocity-product term of ÿ = J θ̈ + J̇ θ̇ (paper eq (3b))."""
        self._set(q)
        self.plant.SetVelocities(self._context, np.asarray(v, dtype=float))
        a = self.plant.CalcBiasTranslationalAcceleration(
            self._context, JacobianWrtVariable.kV, self.tip, self._zero3, self._W, self._W
        )[:, 0]
        return self._R_CW @ a

    def joint_axes_and_origins(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World-frame joint axes a_i (n×3), points o_i on them (n×3), and the tip point p_WE (3,).

        For a serial chain of revolute joints these determine J and all its derivatives by cross products
        (∂p_WE/∂θ_i = a_i × (p_WE − o_i)); see :mod:`rrc_drake.objectives`.

        Raises:
            ValueError: if the arm has a joint that is not revolute.
        """
        if len(self._revolute) != self.n:
            raise ValueError("joint_axes_and_origins needs an arm whose n joints are all revolute")
        self._set(q)
        a = np.empty((self.n, 3))
        o = np.empty((self.n, 3))
        for joint in self._revolute:
            X_WM = self.plant.CalcRelativeTransform(self._context, self._W, joint.frame_on_child())
            i = joint.velocity_start()
            a[i] = X_WM.rotation().multiply(joint.revolute_axis())
            o[i] = X_WM.translation()
        p_WE = self.plant.CalcPointsPositions(self._context, self.tip, self._zero3, self._W)[:, 0]
        return a, o, p_WE
