"""franka_ros's Cartesian impedance controller with a force set-point (``kind: impedance``)."""

from dataclasses import dataclass, field

import numpy as np

from rrc_drake.kernels.impedance import impedance_torque
from rrc_drake.kernels.rotation import franka_orientation_error
from rrc_drake.kinematics import KinematicsSample
from rrc_drake.systems.baselines.base import BaselineController, jacobian_v_w, per_axis
from rrc_drake.systems.baselines.osc import _nonnegative, _numbers, _target


@dataclass
class ImpedanceParams:
    """The gains of franka_ros's ``CartesianImpedanceExampleController`` and of the force loop on top.

    Defaults: ``cfg/compliance_param.cfg`` (translational stiffness 200 N/m, rotational 10 N·m/rad,
    null-space stiffness 0.5), ``pseudo_inversion.h`` (λ = 0.2), the header's ``delta_tau_max_`` = 1 N·m
    per cycle, the force PI of libfranka's force example (k_p = 1, k_i = 2 /s), gravity added as the Panda's
    firmware adds it.

    Attributes:
        translational_stiffness: K on the position axes [N/m] (one for every axis, or one per axis);
            D = 2√K (franka's damping ratio 1, in N·s/m with the unit mass franka's code implies).
        rotational_stiffness: K on the orientation axes [N·m/rad]; D = 2√K.
        nullspace_stiffness: k_n [N·m/rad]; the null-space damping is 2√k_n.
        nullspace_target: q_n [rad] (n numbers), or empty for θ(0) (franka's q at ``starting``).
        pinv_damping: λ of the damped pseudoinverse of Jᵀ.
        force_kp: k_p of the force PI [1].
        force_ki: k_i of the force PI [1/s].
        coriolis: add C(q, θ̇)θ̇ of the controller model (franka's ``getCoriolis``).
        rate_limit: limit the torque's change per sample to ±delta_tau_max (``saturateTorqueRate``).
        delta_tau_max: [N·m] per sample.
        gravity_compensation: add g(q) of the controller model after the rate limit (the firmware's).
    """

    translational_stiffness: list[float] = field(default_factory=lambda: [200.0])
    rotational_stiffness: list[float] = field(default_factory=lambda: [10.0])
    nullspace_stiffness: float = 0.5
    nullspace_target: list[float] = field(default_factory=list)
    pinv_damping: float = 0.2
    force_kp: float = 1.0
    force_ki: float = 2.0
    coriolis: bool = True
    rate_limit: bool = True
    delta_tau_max: float = 1.0
    gravity_compensation: bool = True

    def validate(self, l_p: int, l_o: int, j: int, n: int | None = None) -> None:
        """Raises ValueError naming the field (relative to this section)."""
        _numbers("translational_stiffness", self.translational_stiffness, l_p)
        _numbers("rotational_stiffness", self.rotational_stiffness, l_o)
        for name in ("nullspace_stiffness", "pinv_damping", "force_kp", "force_ki"):
            _nonnegative(name, getattr(self, name))
        _target("nullspace_target", self.nullspace_target, n)
        for name in ("coriolis", "rate_limit", "gravity_compensation"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if _nonnegative("delta_tau_max", self.delta_tau_max) <= 0:
            raise ValueError(f"delta_tau_max must be > 0 [N·m per sample], got {self.delta_tau_max!r}")


class CartesianImpedanceController(BaselineController):
    """franka_ros's Cartesian impedance controller with a force set-point on the force axes.

    Source: frankaemika/franka_ros,
    ``franka_example_controllers/src/cartesian_impedance_example_controller.cpp`` (``update``,
    ``saturateTorqueRate``), ``include/franka_example_controllers/pseudo_inversion.h``,
    ``cfg/compliance_param.cfg``, commit c11f000c2737acc22ed8dfeff40555b2644a4294 (0.10.2); the force loop
    after ``force_example_controller.cpp`` (feed-forward Jᵀ F_d plus a PI, here on the measured contact
    force). The law (:mod:`rrc_drake.kernels.impedance`)::

        τ_d = Jᵀ(−K e − D J θ̇) + Jᵀ S_f (W_d + k_p e_f + k_i ∫e_f)
              + (I − Jᵀ pinv_λ(Jᵀ))(k_n (q_n − q) − 2√k_n θ̇) + C(q, θ̇)θ̇,
        τ_d ← τ_prev + clip(τ_d − τ_prev, ±1 N·m),   T = τ_d + g(q)

    Conventions: J is the tip's 6×n Jacobian in world with franka's rows [v; ω] (Drake's is [ω; v]);
    e = [p − p_d; −R vec(q⁻¹ q_d)] (current minus desired; the quaternion error's vector part after the
    hemisphere flip, rotated to the base frame and negated: size sin(θ/2)); C(q, θ̇)θ̇ = Drake's
    ``CalcBiasTerm`` and g(q) = −``CalcGravityGeneralizedForces`` of the controller model (Drake's sign is the
    generalized force *of* gravity). The rate limit acts on τ_d without gravity, as franka's compares with
    ``tau_J_d`` (the commanded torque, which excludes the gravity the firmware adds). Motion stiffness is zero
    on the force axes (there the force loop acts). Left out: franka's first-order filter of the gains and
    the target (``filter_params_``), the interactive marker.
    """

    def __init__(self, kinematics, model, theta0, period, params: ImpedanceParams, **kwargs) -> None:
        frame = kinematics.task_frame
        params.validate(frame.l_p, frame.l_o, frame.j, kinematics.n)
        self.params = params
        super().__init__(kinematics, model, theta0, period, **kwargs)
        ax = self.axes
        k_p = per_axis("translational_stiffness", params.translational_stiffness, ax.l_p)
        k_o = per_axis("rotational_stiffness", params.rotational_stiffness, ax.l_o)
        self.K = ax.motion_gains(k_p, k_o)
        self.D = ax.motion_gains(2.0 * np.sqrt(k_p), 2.0 * np.sqrt(k_o))
        target = params.nullspace_target
        self.q_n = np.asarray(target, dtype=float) if len(target) else self.theta0.copy()
        self._R_d = np.eye(3) if kinematics.R_d is None else np.ascontiguousarray(kinematics.R_d)

    def law_state_size(self) -> int:
        """[∫e_f dt (6) | τ_prev (n)]."""
        return 6 + self.kin.n

    def pose_error(self, sample: KinematicsSample, p_d: np.ndarray) -> np.ndarray:
        """e = [p − p_d; −R vec(q⁻¹ q_d)] (6) in world."""
        e = np.empty(6)
        e[:3] = sample.p_WE - p_d
        R = self._R_d if sample.R_WE is None else np.ascontiguousarray(sample.R_WE)
        franka_orientation_error(self._R_d, R, e[3:])
        return e

    def law(self, sample, q, v, P, x_d, P_d, law_state, law_state_new):
        p_d, W_d, f = self.axes.targets(sample, x_d, P_d, P)
        _, Cv, _, g = self.model.terms(q, v)
        p, n = self.params, self.n
        integral = law_state_new[:6]  # updated in place by the kernel
        tau_prev = law_state[6:]
        tau_d, T, W = np.empty(n), np.empty(n), np.empty(6)
        status = impedance_torque(
            jacobian_v_w(sample), Cv, g, q, v, self.pose_error(sample, p_d), self.K, self.D, self.axes.S_f,
            W_d, f, integral, p.force_kp, p.force_ki, self.period, self.q_n, p.nullspace_stiffness,
            p.pinv_damping, p.coriolis, p.rate_limit, p.delta_tau_max, np.ascontiguousarray(tau_prev),
            p.gravity_compensation, tau_d, T, W,
        )  # fmt: skip
        if status:
            raise ValueError("impedance: J Jᵀ + λ² I is singular (λ = 0 at a singularity)")
        law_state_new[6:] = tau_d
        return T, W
