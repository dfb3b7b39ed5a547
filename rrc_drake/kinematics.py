"""Task-space kinematics in the constraint frame: y = f(θ) (1), ẏ = J θ̇ (2), and J̇θ̇.

Everything here is kinematics only (docs/paper.md): a private context of a MultibodyPlant is used for
positions and frames; no mass, inertia, friction or contact parameter is ever read. The model-free controller
is therefore allowed to use it.

Notation (monogram, as in Drake): W world, C constraint frame, E the end-effector (tip) point.
The constraint frame C of the paper's section 2.1 is given by the rows of R_CW (m×3): the world-frame unit
vectors of C's task axes, the l position-subspace axes first and the j force-subspace axes after them, and
by its origin p_WCo. Task coordinates are y_C = R_CW (p_WE − p_WCo), so J_C = R_CW J_v,WE.
For the paper (docs/frames-and-signs.md): R_CW = [[1, 0, 0], [0, 0, −1]], l = 1, i.e. y_C = [x; −z] with z_C
pointing into the wall.

Orientation rows (spatial tasks): with R_OW (l_o×3) the orientation axes and R_d the desired tip
orientation, the orientation coordinate is x_o = R_OW·rotvec(R_WE(θ) R_dᵀ) [rad], so the orientation error
E_o = 0 − x_o = R_OW·rotvec(R_d R_WE(θ)ᵀ). Its Jacobian is taken as the tip's angular-velocity Jacobian on
the same axes, R_OW J_w,WE: exact at E_o = 0 (d rotvec(R R_dᵀ) = ω dt there) and off by O(|E_o|)
relatively near it, which is the regime of a tracking controller. The rows of y are ordered
[x_p (l_p) | x_o (l_o) | z (j)], J = S_v J_v,WE + S_w J_w,WE (:meth:`TaskFrameConfig.task_rows`).
"""

import logging
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, PrismaticJoint, RevoluteJoint

from rrc_drake.kernels.chain import chain_kinematics, task_coordinates


@dataclass
class TaskFrameConfig:
    """The constraint frame C (paper §2.1), in world coordinates, and the task's orientation rows.

    Task coordinates y (m = l + j) are ordered [x_p (l_p) | x_o (l_o) | z (j)]: the translational position
    axes, the orientation axes (together the position subspace, l = l_p + l_o), then the force axes.

    Attributes:
        axes: l_p + j rows of 3, the world-frame unit vectors of C's translational task axes (position axes
            first, then force axes). Rows must be orthonormal. May be empty (an orientation-only task).
        origin: p_WCo [m], C's origin in world.
        num_position: l_p, the number of translational position axes; j = len(axes) − l_p.
        orientation_axes: l_o rows of 3 (0 to 3), world unit vectors about which the tip's orientation is
            controlled; orthonormal. The orientation coordinate is x_o = R_o·rotvec(R_WE(θ) R_dᵀ), so the
            orientation error E_o = 0 − x_o is the rotation vector of R_d R_WE(θ)ᵀ resolved on these axes.
        orientation_rpy: R_d as roll-pitch-yaw [rad] (3 numbers), or empty: R_d = R_WE(θ(0)), the
            orientation held at its initial value.
    """

    axes: list[list[float]] = field(default_factory=lambda: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    origin: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    num_position: int = 1
    orientation_axes: list[list[float]] = field(default_factory=list)
    orientation_rpy: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        _unit_rows("task_frame.axes", self.axes)
        _unit_rows("task_frame.orientation_axes", self.orientation_axes)
        p = np.asarray(self.origin, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"task_frame.origin must be 3 finite numbers [m], got {self.origin!r}")
        count = len(self.axes)
        if isinstance(self.num_position, bool) or not isinstance(self.num_position, int):
            raise ValueError(f"task_frame.num_position must be an integer, got {self.num_position!r}")
        if not 0 <= self.num_position <= count:
            raise ValueError(f"task_frame.num_position must be in [0, {count}], got {self.num_position!r}")
        if self.m < 1:
            raise ValueError("task_frame: the task needs at least one axis (axes or orientation_axes)")
        rpy = np.asarray(self.orientation_rpy, dtype=float)
        if rpy.size and (rpy.shape != (3,) or not np.all(np.isfinite(rpy))):
            raise ValueError(
                f"task_frame.orientation_rpy must be empty (hold θ(0)'s orientation) or 3 finite numbers "
                f"[rad], got {self.orientation_rpy!r}"
            )

    @property
    def R_CW(self) -> np.ndarray:
        """The translational axes' rows (l_p + j)×3."""
        return np.asarray(self.axes, dtype=float).reshape(-1, 3)

    @property
    def R_OW(self) -> np.ndarray:
        """The orientation axes' rows l_o×3."""
        return np.asarray(self.orientation_axes, dtype=float).reshape(-1, 3)

    @property
    def R_force(self) -> np.ndarray:
        """The force axes' rows j×3."""
        return self.R_CW[self.num_position :]

    @property
    def p_WCo(self) -> np.ndarray:
        return np.asarray(self.origin, dtype=float)

    @property
    def l_p(self) -> int:
        """Translational position axes."""
        return self.num_position

    @property
    def l_o(self) -> int:
        """Orientation axes."""
        return len(self.orientation_axes)

    @property
    def m(self) -> int:
        return len(self.axes) + len(self.orientation_axes)

    @property
    def l(self) -> int:  # the paper's symbol for the position-subspace dimension
        return self.num_position + len(self.orientation_axes)

    @property
    def j(self) -> int:
        return len(self.axes) - self.num_position

    def task_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """(S_v, S_w), m×3 each: J = S_v J_v,WE + S_w J_w,WE in the row order [x_p | x_o | z]."""
        l_p, l_o = self.l_p, self.l_o
        S_v, S_w = np.zeros((self.m, 3)), np.zeros((self.m, 3))
        S_v[:l_p] = self.R_CW[:l_p]
        S_w[l_p : l_p + l_o] = self.R_OW
        S_v[l_p + l_o :] = self.R_force
        return S_v, S_w


def _unit_rows(name: str, value: object) -> np.ndarray:
    """``value`` as k×3 orthonormal rows (0 ≤ k ≤ 3); raises ValueError naming ``name``."""
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 0 to 3 rows of 3 numbers, got {value!r}") from None
    if R.size == 0:
        return np.zeros((0, 3))
    if R.ndim != 2 or R.shape[1] != 3 or R.shape[0] > 3:
        raise ValueError(f"{name} must be 0 to 3 rows of 3 numbers, got {value!r}")
    if not np.all(np.isfinite(R)) or not np.allclose(R @ R.T, np.eye(R.shape[0]), atol=1e-9):
        raise ValueError(f"{name} must be orthonormal rows of finite numbers, got {value!r}")
    return R


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis·angle, angle in [0, π]) of the rotation matrix R [rad]."""
    aa = RotationMatrix(R).ToAngleAxis()
    return aa.angle() * aa.axis()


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
        R_WE: the tip's orientation in world (3×3), where the task has orientation rows; else None.
    """

    q: np.ndarray
    y: np.ndarray
    J: np.ndarray
    p_WE: np.ndarray  # noqa: N815 (monogram notation)
    Jv_WE: np.ndarray
    Jw_WE: np.ndarray
    R_WE: np.ndarray | None = None


@dataclass
class ChainConstants:
    """The constants of the serial-chain kernel (:mod:`rrc_drake.kernels.chain`), read off a plant."""

    X_pre: np.ndarray  # (n, 4, 4) X_{C_{i−1} F_i}
    axes: np.ndarray  # (n, 3) â_i in F_i
    kinds: np.ndarray  # (n,) 0 revolute, 1 prismatic
    X_post: np.ndarray  # (n, 4, 4) X_{M_i C_i}
    X_tip: np.ndarray  # (4, 4) X_{C_{n−1} E}

    @classmethod
    def From(cls, plant: MultibodyPlant, tip: Frame) -> "ChainConstants | None":
        """The constants, or None if the joints are not a serial chain of revolute/prismatic joints from
        the world to ``tip`` (then Drake's queries serve)."""
        joints = sorted(
            (plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities()),
            key=lambda j: j.velocity_start(),
        )
        if not joints or not all(isinstance(j, (RevoluteJoint, PrismaticJoint)) for j in joints):
            return None
        context = plant.CreateDefaultContext()
        previous = plant.world_frame()
        X_pre, axes, kinds, X_post = [], [], [], []
        for joint in joints:
            welded = {b.index() for b in plant.GetBodiesWeldedTo(previous.body())} | {previous.body().index()}
            if joint.parent_body().index() not in welded:
                return None
            X_pre.append(
                plant.CalcRelativeTransform(context, previous, joint.frame_on_parent()).GetAsMatrix4()
            )
            revolute = isinstance(joint, RevoluteJoint)
            axes.append(joint.revolute_axis() if revolute else joint.translation_axis())
            kinds.append(0 if revolute else 1)
            X_CM = joint.frame_on_child().CalcPoseInBodyFrame(context)
            X_post.append(X_CM.inverse().GetAsMatrix4())
            previous = joint.child_body().body_frame()
        welded = {b.index() for b in plant.GetBodiesWeldedTo(previous.body())} | {previous.body().index()}
        if tip.body().index() not in welded:
            return None
        X_tip = plant.CalcRelativeTransform(context, previous, tip).GetAsMatrix4()
        # C order, as the compiled step's slices of its packed constants: one compiled chain kernel for both.
        X_tip = np.ascontiguousarray(X_tip)
        return cls(np.array(X_pre), np.array(axes, dtype=float), np.array(kinds), np.array(X_post), X_tip)


class TaskKinematics:
    """y_C, J_C and J̇_C θ̇ of a serial arm's tip frame, from a private context of a MultibodyPlant.

    The plant must hold only the arm (a welded base and n one-dof joints); it may be the simulated plant
    (only a private context is created, the simulation's context is never touched) or a separate one.
    One evaluation is one ``SetPositions`` + ``CalcJacobianSpatialVelocity`` + ``CalcPointsPositions``
    (:meth:`evaluate`), memoized for the last θ (compared bitwise), so every system that reads θ_k's
    kinematics in one controller sample (the sensor's ports, the F→T map, the kinematic constraint through
    :class:`~rrc_drake.objectives.SerialChainKinematics`) shares one evaluation.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        tip_frame: str | Frame,
        task_frame: TaskFrameConfig,
        theta_reference: np.ndarray | None = None,
    ) -> None:
        """Args:
        plant: a finalized plant of the arm.
        tip_frame: the end-effector frame (its origin is E) or its name.
        task_frame: the constraint frame and the orientation rows.
        theta_reference: θ(0) [rad], whose tip orientation is R_d where the task has orientation rows and
            ``task_frame.orientation_rpy`` is empty.
        """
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
        self.l_p, self.l_o = task_frame.l_p, task_frame.l_o
        self._R_CW = task_frame.R_CW
        self._R_OW = task_frame.R_OW
        self.S_v, self.S_w = task_frame.task_rows()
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
        self.R_d: np.ndarray | None = None
        """The desired tip orientation R_d (3×3) of the orientation rows (None without them)."""
        if self.l_o:
            if task_frame.orientation_rpy:
                self.R_d = RotationMatrix(RollPitchYaw(task_frame.orientation_rpy)).matrix()
            elif theta_reference is None:
                raise ValueError(
                    "TaskKinematics: orientation rows need R_d: give task_frame.orientation_rpy or θ(0)"
                )
            else:
                plant.SetPositions(self._context, np.asarray(theta_reference, dtype=float))
                self.R_d = plant.CalcRelativeTransform(self._context, self._W, self.tip).rotation().matrix()
        self._R_d_kernel = np.eye(3) if self.R_d is None else np.ascontiguousarray(self.R_d)
        self._chain = ChainConstants.From(plant, self.tip)
        if self._chain is not None and not self._chain_matches_drake():
            logging.getLogger(__name__).warning(
                "TaskKinematics: the serial-chain kernel disagrees with Drake for this model; using Drake"
            )
            self._chain = None

    @property
    def chain(self) -> ChainConstants | None:
        """The serial-chain kernel's constants (:mod:`rrc_drake.kernels.chain`), or None where Drake's
        kinematics serve (the kernel does not cover the model)."""
        return self._chain

    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(R_CW, p_WCo, R_OW, R_d): the task frame's constants that
        :func:`rrc_drake.kernels.chain.task_coordinates` takes (R_d = I without orientation rows)."""
        return self._R_CW, self._p_WCo, self._R_OW, self._R_d_kernel

    def forget(self) -> None:
        """Drops the memoized sample (after evaluating at poses that are not the run's)."""
        self._key = None

    def evaluate(self, q: np.ndarray) -> KinematicsSample:
        """The tip kinematics at θ = q [rad], memoized on the last q (shared arrays: do not modify them)."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key == self._key and q.shape == self._shape:
            return self._sample  # type: ignore[return-value]
        if q.shape != self._shape:
            raise ValueError(f"joint positions must have size {self.n}, got shape {q.shape}")
        self._sample = self._evaluate_chain(q) if self._chain is not None else self._evaluate_drake(q)
        self._key = key
        return self._sample

    def _evaluate_chain(self, q: np.ndarray) -> KinematicsSample:
        """The compiled serial-chain kernel (:mod:`rrc_drake.kernels.chain`), checked against Drake."""
        c = self._chain
        X_WE, Jv, Jw = np.empty((4, 4)), np.empty((3, self.n)), np.empty((3, self.n))
        a, o = np.empty((self.n, 3)), np.empty((self.n, 3))
        chain_kinematics(q, c.X_pre, c.axes, c.kinds, c.X_post, c.X_tip, X_WE, Jv, Jw, a, o)
        y, J = np.empty(self.m), np.empty((self.m, self.n))
        task_coordinates(X_WE, Jv, Jw, self._R_CW, self._p_WCo, self._R_OW, self._R_d_kernel, self.l_p, y, J)
        R_WE = X_WE[:3, :3].copy() if self.l_o else None
        return KinematicsSample(q.copy(), y, J, X_WE[:3, 3].copy(), Jv, Jw, R_WE)

    def _evaluate_drake(self, q: np.ndarray) -> KinematicsSample:
        """Drake's kinematics queries on the private context (joints the chain kernel does not handle)."""
        plant, ctx, tip, W, zero = self.plant, self._context, self.tip, self._W, self._zero3
        plant.SetPositions(ctx, q)
        Js = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, tip, zero, W, W)
        Jv_WE = Js[3:]
        if not self.l_o:  # translational rows only (the paper's task)
            p_WE = plant.CalcPointsPositions(ctx, tip, zero, W)[:, 0]
            y = self._R_CW @ (p_WE if self._origin_is_zero else p_WE - self._p_WCo)
        else:
            X_WE = plant.CalcRelativeTransform(ctx, W, tip)
            p_WE, R_WE = X_WE.translation(), X_WE.rotation().matrix()
            y_t = self._R_CW @ (p_WE - self._p_WCo)
            x_o = self._R_OW @ rotation_vector(R_WE @ self.R_d.T)
            y = np.concatenate((y_t[: self.l_p], x_o, y_t[self.l_p :]))
            J = self.S_v @ Jv_WE + self.S_w @ Js[:3]
            return KinematicsSample(q.copy(), y, J, p_WE, Jv_WE, Js[:3], R_WE)
        return KinematicsSample(q.copy(), y, self._R_CW @ Jv_WE, p_WE, Jv_WE, Js[:3])

    @property
    def compiled(self) -> bool:
        """Whether :meth:`evaluate` uses the compiled serial-chain kernel (else Drake's queries)."""
        return self._chain is not None

    def _chain_matches_drake(self, tolerance: float = 1e-10) -> bool:
        """The kernel against Drake at three pseudo-random poses (a fixed seed: the check is repeatable)."""
        rng = np.random.default_rng(1)
        for _ in range(3):
            q = rng.uniform(-np.pi, np.pi, self.n)
            k, d = self._evaluate_chain(q), self._evaluate_drake(q)
            for a, b in ((k.y, d.y), (k.J, d.J), (k.p_WE, d.p_WE), (k.Jv_WE, d.Jv_WE), (k.Jw_WE, d.Jw_WE)):
                if not np.allclose(a, b, rtol=0.0, atol=tolerance * max(1.0, np.abs(b).max())):
                    return False
        return True

    def _set(self, q: np.ndarray) -> None:
        """Positions the private context at θ = q (for Drake's own queries)."""
        self.plant.SetPositions(self._context, np.asarray(q, dtype=float))

    def position(self, q: np.ndarray) -> np.ndarray:
        """y_C = f(θ), eq (1) [m]."""
        return self.evaluate(q).y.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J_C(θ) = ∂f/∂θ (m×n), eq (2)."""
        return self.evaluate(q).J.copy()

    def bias_acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J̇ θ̇ [m/s², rad/s²], the velocity-product term of ÿ = J θ̈ + J̇ θ̇ (paper eq (3b)), in task rows."""
        self._set(q)
        self.plant.SetVelocities(self._context, np.asarray(v, dtype=float))
        A = self.plant.CalcBiasSpatialAcceleration(
            self._context, JacobianWrtVariable.kV, self.tip, self._zero3, self._W, self._W
        )
        if not self.l_o:
            return self._R_CW @ A.translational()
        return self.S_v @ A.translational() + self.S_w @ A.rotational()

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
