"""Isaac Lab's hybrid operational-space controller as a scenario controller (``kind: osc``)."""

import math
from dataclasses import dataclass, field

import numpy as np

from rrc_drake.kernels.osc import DECOUPLING, osc_torque
from rrc_drake.kernels.rotation import isaac_orientation_error
from rrc_drake.kinematics import KinematicsSample
from rrc_drake.systems.baselines.base import BaselineController, jacobian_v_w, per_axis

NULLSPACE_MODES = ("position", "none")


@dataclass
class OscParams:
    """The gains of Isaac Lab's ``OperationalSpaceControllerCfg`` on the task frame's axes.

    Defaults: the cfg's (``operational_space_cfg.py``, commit 2620547034b1: stiffness 100 per axis, damping
    ratio 1, null-space stiffness 10 and damping ratio 1) with the options the tutorial ``run_osc.py`` turns
    on (inertial decoupling, closed-loop force with K_f = 0.1, null-space position control) and gravity
    compensation on (the brief: the real Panda's firmware adds g(q); Isaac's cfg default is off).

    Attributes:
        stiffness_position: K_p on the position axes [1/s²] (one for every axis, or one per axis).
        stiffness_orientation: K_p on the orientation axes [1/s²].
        damping_ratio_position, damping_ratio_orientation: ζ, K_d = 2ζ√K_p [1/s].
        decoupling: "full" (Λ = (J M⁻¹ Jᵀ)⁻¹, the dynamically consistent projector), "partial" (Λ's
            translational and rotational blocks, their coupling ignored; Moore-Penrose projector) or "none"
            (Λ = I; Moore-Penrose projector).
        force_stiffness: K_f on the force axes [1] (closed loop on the measured force); 0: open loop.
        nullspace: "position" (Nᵀ M (k_n (q_n − q) − d_n θ̇)) or "none".
        nullspace_stiffness: k_n [1/s²]; d_n = 2 ζ_n √k_n.
        nullspace_damping_ratio: ζ_n.
        nullspace_target: q_n [rad] (n numbers), or empty for θ(0) (Isaac's default is the zero
            configuration, its tutorial the joint centres).
        gravity_compensation: add g(q) of the controller model.
    """

    stiffness_position: list[float] = field(default_factory=lambda: [100.0])
    stiffness_orientation: list[float] = field(default_factory=lambda: [100.0])
    damping_ratio_position: list[float] = field(default_factory=lambda: [1.0])
    damping_ratio_orientation: list[float] = field(default_factory=lambda: [1.0])
    decoupling: str = "full"
    force_stiffness: list[float] = field(default_factory=lambda: [0.1])
    nullspace: str = "position"
    nullspace_stiffness: float = 10.0
    nullspace_damping_ratio: float = 1.0
    nullspace_target: list[float] = field(default_factory=list)
    gravity_compensation: bool = True

    def validate(self, l_p: int, l_o: int, j: int, n: int | None = None) -> None:
        """Raises ValueError naming the field (relative to this section)."""
        for name, size in (
            ("stiffness_position", l_p),
            ("stiffness_orientation", l_o),
            ("damping_ratio_position", l_p),
            ("damping_ratio_orientation", l_o),
            ("force_stiffness", j),
        ):
            _numbers(name, getattr(self, name), size)
        if self.decoupling not in DECOUPLING:
            raise ValueError(f"decoupling: unknown {self.decoupling!r}; one of {', '.join(DECOUPLING)}")
        if self.nullspace not in NULLSPACE_MODES:
            raise ValueError(f"nullspace: unknown {self.nullspace!r}; one of {', '.join(NULLSPACE_MODES)}")
        for name in ("nullspace_stiffness", "nullspace_damping_ratio"):
            _nonnegative(name, getattr(self, name))
        _target("nullspace_target", self.nullspace_target, n)
        if not isinstance(self.gravity_compensation, bool):
            raise ValueError(f"gravity_compensation must be true or false, got {self.gravity_compensation!r}")


#: The largest gain a baseline accepts in magnitude, as the paper's laws (rrc_drake.checks.plausibility).
MAX_GAIN = 1e12


def _numbers(name: str, values, size: int) -> np.ndarray:
    if not isinstance(values, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        raise ValueError(f"{name} must be a list of numbers, got {values!r}")
    for v in values:
        _bounded(name, v)
    return per_axis(name, values, size) if size else np.zeros(0)


def _bounded(name: str, value: float) -> None:
    if math.isfinite(value) and abs(value) > MAX_GAIN:
        raise ValueError(
            f"{name} = {value:g} is beyond ±{MAX_GAIN:g}: a gain this large makes the closed loop impossibly "
            "stiff to integrate"
        )


def _nonnegative(name: str, value) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and value >= 0):
        raise ValueError(f"{name} must be a finite number ≥ 0, got {value!r}")
    _bounded(name, value)
    return float(value)


def _target(name: str, values, n: int | None) -> None:
    if not isinstance(values, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
    ):
        raise ValueError(f"{name} must be a list of finite numbers [rad], got {values!r}")
    if n is not None and len(values) not in (0, n):
        raise ValueError(f"{name} has {len(values)} entries; expected 0 (θ(0)) or n = {n}")


class OperationalSpaceController(BaselineController):
    """Isaac Lab's hybrid operational-space controller (``OperationalSpaceController.compute``).

    Source: isaac-sim/IsaacLab, ``source/isaaclab/isaaclab/controllers/operational_space.py``, commit
    2860b3833a25fe4f144d167860d947cb85bec158 (cfg: ``operational_space_cfg.py``; the tutorial:
    ``scripts/tutorials/05_controllers/run_osc.py``). The law (:mod:`rrc_drake.kernels.osc`)::

        τ = Jᵀ S_m Λ (K_p e − K_d J θ̇) + Jᵀ S_f (W_d + K_f (W_d − [f; W_d,τ])) + g(q)
            + Nᵀ M (k_n (q_n − q) − d_n θ̇),      Nᵀ = I − Jᵀ (Λ J M⁻¹)   (full decoupling)

    Conventions: J is the tip's 6×n Jacobian in world with Isaac's rows [v; ω] (Drake's spatial-velocity
    Jacobian is [ω; v]); e = [p_d − p; axis-angle(q_d q⁻¹)] (Isaac's ``compute_pose_error``, axis_angle:
    the rotation vector of R_d Rᵀ, w ≥ 0 hemisphere); the target velocity is zero (Isaac's
    ``velocity_error = −current_ee_vel``: the target is taken as stationary, so a moving x_d(t) lags);
    g(q) = −``CalcGravityGeneralizedForces`` of the controller model (Drake's sign is the generalized force
    *of* gravity; Isaac's ``gravity`` is the torque that holds the arm). M and g come from the controller
    model (the nominal plant), so a payload or a mass error of the simulated plant perturbs the law.
    The task frame's axes give S_m, S_f and the gains (:mod:`rrc_drake.systems.baselines.base`).
    """

    def __init__(self, kinematics, model, theta0, period, params: OscParams, **kwargs) -> None:
        frame = kinematics.task_frame
        params.validate(frame.l_p, frame.l_o, frame.j, kinematics.n)
        self.params = params
        super().__init__(kinematics, model, theta0, period, **kwargs)
        ax = self.axes
        k_p = per_axis("stiffness_position", params.stiffness_position, ax.l_p)
        k_o = per_axis("stiffness_orientation", params.stiffness_orientation, ax.l_o)
        z_p = per_axis("damping_ratio_position", params.damping_ratio_position, ax.l_p)
        z_o = per_axis("damping_ratio_orientation", params.damping_ratio_orientation, ax.l_o)
        self.Kp = ax.motion_gains(k_p, k_o)
        self.Kd = ax.motion_gains(2.0 * np.sqrt(k_p) * z_p, 2.0 * np.sqrt(k_o) * z_o)
        self.K_f = ax.force_gains(per_axis("force_stiffness", params.force_stiffness, ax.j))
        target = params.nullspace_target
        self.q_n = np.asarray(target, dtype=float) if len(target) else self.theta0.copy()
        self.k_n = float(params.nullspace_stiffness)
        self.d_n = 2.0 * math.sqrt(self.k_n) * float(params.nullspace_damping_ratio)
        self._decoupling = DECOUPLING[params.decoupling]
        self._R_d = np.eye(3) if kinematics.R_d is None else np.ascontiguousarray(kinematics.R_d)

    def pose_error(self, sample: KinematicsSample, p_d: np.ndarray) -> np.ndarray:
        """e = [p_d − p; axis-angle(q_d q⁻¹)] (6) in world."""
        e = np.empty(6)
        e[:3] = p_d - sample.p_WE
        R = self._R_d if sample.R_WE is None else np.ascontiguousarray(sample.R_WE)
        isaac_orientation_error(self._R_d, R, e[3:])  # R = R_d without orientation rows: e_o = 0
        return e

    def law(self, sample, q, v, P, x_d, P_d, law_state, law_state_new):
        p_d, W_d, f = self.axes.targets(sample, x_d, P_d, P)
        M, _, _, g = self.model.terms(q, v)
        T, W = np.empty(self.n), np.empty(6)
        status = osc_torque(
            jacobian_v_w(sample), M, g, q, v, self.pose_error(sample, p_d), self.Kp, self.Kd,
            self.axes.S_m, self.axes.S_f, self.K_f, W_d, f, self.q_n, self.k_n, self.d_n,
            self._decoupling, self.params.nullspace == "position", self.params.gravity_compensation, T, W,
        )  # fmt: skip
        if status:
            raise ValueError(
                "osc: the controller model's M is not positive definite"
                if status == 1
                else "osc: J M⁻¹ Jᵀ (or J Jᵀ) is singular: the arm is at a singularity"
            )
        return T, W
