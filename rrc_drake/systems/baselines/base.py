"""What the two baseline controllers share: the task frame in 6-D, and one LeafSystem skeleton.

The baselines (:mod:`rrc_drake.systems.baselines.osc`, Isaac Lab's hybrid operational-space controller,
and :mod:`rrc_drake.systems.baselines.impedance`, franka_ros's Cartesian impedance controller) are written,
as their anchors are, in 6-D world coordinates with the Jacobian rows [v; ω] (Drake's spatial-velocity
Jacobian is [ω; v]; :class:`~rrc_drake.kinematics.KinematicsSample` keeps the two halves apart, Jv_WE and
Jw_WE). The project's task frame C becomes the anchors' selection: with R_p (l_p×3) the position axes, R_o
(l_o×3) the orientation axes and R_f (j×3) the force axes,

    S_m = blockdiag(R_pᵀ R_p, R_oᵀ R_o)        S_f = blockdiag(R_fᵀ R_f, 0)
    K   = blockdiag(R_pᵀ diag(k_p) R_p, R_oᵀ diag(k_o) R_o)   (a gain per task axis, zero off the motion axes)

which is Isaac Lab's R_task diag(s) R_taskᵀ for a task frame whose axes are C's. The position target is
x_d on the position axes (p_d = p + R_pᵀ(x_d − x_p): the error has no component off them, where K is zero
anyway), the orientation target R_d is the task's (:class:`~rrc_drake.kinematics.TaskKinematics`), the
desired wrench W_d = [R_fᵀ P_d; 0] and the measured force f = R_fᵀ P (the sensor measures P on C's force
axes). The controllers' F (logged like the paper's F) is the commanded wrench W on C's rows,
F = S_v W_f + S_w W_τ.

:class:`BaselineController` is the LeafSystem: one 1 ms periodic update reads the joint state, the measured
force P and the trajectory, gets the model terms from the controller plant (Drake, in Python), calls the
law's kernel, clips T to the effort limits and holds it. Modular configuration: inputs ``joint_state``,
``P``, ``x_d``, ``xdot_d``, ``xddot_d``, ``P_d`` (from the project's sensors and trajectory systems).
Fused configuration (``fused=True``, the fused one): it also does the sensing (the contact results through
:class:`~rrc_drake.systems.sensors.ContactForceSensor`, with the measurement inputs of
:class:`~rrc_drake.systems.fused.FusedControlSystem`), the trajectory and the runtime monitor's check, and has
that system's ``unpack_signals``/``measure_now`` interface. State layout: [T (n) | y (m) | ẏ (m) | P (j) | F
(m) | the law's own state].
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, EventStatus, LeafSystem

from rrc_drake.kinematics import KinematicsSample, TaskFrameConfig, TaskKinematics
from rrc_drake.systems.maps import ControllerModel, all_finite, saturate
from rrc_drake.systems.monitor import ChatterCheck, RuntimeLimits, limit_violation
from rrc_drake.systems.sensors import ContactForceSensor
from rrc_drake.systems.trajectory import DesiredTrajectory


def per_axis(name: str, values, size: int) -> np.ndarray:
    """``values`` (one number for every axis, or one per axis) as ``size`` finite non-negative numbers."""
    v = np.asarray(values, dtype=float).ravel()
    if size == 0:
        return np.zeros(0)
    if v.size == 1:
        v = np.full(size, v[0])
    if v.size != size or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"{name} must be 1 or {size} finite numbers ≥ 0, got {values!r}")
    return v


def block(R_t: np.ndarray, k_t: np.ndarray, R_r: np.ndarray, k_r: np.ndarray) -> np.ndarray:
    """blockdiag(R_tᵀ diag(k_t) R_t, R_rᵀ diag(k_r) R_r) (6×6)."""
    out = np.zeros((6, 6))
    out[:3, :3] = R_t.T @ (k_t[:, None] * R_t)
    out[3:, 3:] = R_r.T @ (k_r[:, None] * R_r)
    return out


class TaskAxes:
    """The task frame's axes as 6-D selections (module docstring)."""

    def __init__(self, frame: TaskFrameConfig) -> None:
        self.R_p = frame.R_CW[: frame.l_p]
        self.R_o = frame.R_OW
        self.R_f = frame.R_force
        self.l_p, self.l_o, self.j = frame.l_p, frame.l_o, frame.j
        none = np.zeros((0, 3))
        self.S_m = block(self.R_p, np.ones(self.l_p), self.R_o, np.ones(self.l_o))
        self.S_f = block(self.R_f, np.ones(self.j), none, np.zeros(0))

    def motion_gains(self, k_p, k_o) -> np.ndarray:
        """K (6×6) from the position axes' and the orientation axes' gains."""
        return block(self.R_p, k_p, self.R_o, k_o)

    def force_gains(self, k_f) -> np.ndarray:
        """K_f (6×6) on the force axes."""
        return block(self.R_f, k_f, np.zeros((0, 3)), np.zeros(0))

    def targets(self, sample: KinematicsSample, x_d: np.ndarray, P_d: np.ndarray, P: np.ndarray):
        """(p_d (3), W_d (6), f (3)): the position target, the desired wrench, the measured force (world)."""
        p_d = sample.p_WE + self.R_p.T @ (x_d - sample.y[: self.l_p])
        W_d = np.zeros(6)
        W_d[:3] = self.R_f.T @ P_d
        return p_d, W_d, self.R_f.T @ P


def jacobian_v_w(sample: KinematicsSample) -> np.ndarray:
    """The tip's 6×n Jacobian in the anchors' row order [v; ω] (Drake's spatial Jacobian is [ω; v])."""
    return np.ascontiguousarray(np.vstack((sample.Jv_WE, sample.Jw_WE)))


class BaselineController(LeafSystem):
    """The skeleton of a baseline controller (module docstring); subclasses give :meth:`law`.

    Args:
        kinematics: the task kinematics (its memoized sample at θ_k gives J, p, R).
        model: the controller model (the nominal plant: :class:`~rrc_drake.systems.maps.ControllerModel`).
        theta0: θ(0) [rad], the null-space target where the parameters leave it empty.
        period: the sample period [s].
        effort_limits: the actuators' limits (n,) [N·m] that clip T, or None.
        limits: the runtime monitor's limits (fused only).
        fused: the fused configuration (sensing, trajectory and monitor inside; module docstring).
        plant, force_sensor, trajectory, measured, force_noise: for ``fused``, as
            :class:`~rrc_drake.systems.fused.FusedControlSystem`.
    """

    #: Size of the law's own state (e.g. an integral, the previous torque); set by subclasses.
    def law_state_size(self) -> int:
        return 0

    def __init__(
        self,
        kinematics: TaskKinematics,
        model: ControllerModel,
        theta0: np.ndarray,
        period: float,
        effort_limits: np.ndarray | None = None,
        limits: RuntimeLimits | None = None,
        *,
        fused: bool = False,
        plant: MultibodyPlant | None = None,
        force_sensor: ContactForceSensor | None = None,
        trajectory: DesiredTrajectory | None = None,
        measured: bool = False,
        force_noise: bool = False,
    ) -> None:
        super().__init__()
        if model.n != kinematics.n:
            raise ValueError(f"the controller model has {model.n} joints, the kinematics {kinematics.n}")
        self.kin, self.model = kinematics, model
        self.axes = TaskAxes(kinematics.task_frame)
        self.theta0 = np.asarray(theta0, dtype=float)
        self.period = float(period)
        self.limits = RuntimeLimits() if limits is None else limits
        self.effort_limits = None if effort_limits is None else np.asarray(effort_limits, dtype=float)
        n, m, j, l_p = kinematics.n, kinematics.m, kinematics.j, kinematics.l_p
        self.n, self.m, self.j, self.l_p = n, m, j, l_p
        self.slices: dict[str, slice] = {}
        c = 0
        self._chatter = ChatterCheck(self.limits, self.period, n, self.effort_limits)
        monitor = self._chatter.size if fused else 0  # the runtime monitor's chatter counters (fused only)
        sizes = (
            ("T", n), ("y", m), ("ydot", m), ("P", j), ("F", m), ("law", self.law_state_size()),
            ("monitor", monitor),
        )  # fmt: skip
        for name, size in sizes:
            self.slices[name] = slice(c, c + size)
            c += size
        self._x0 = np.zeros(c)
        self._x0[self.slices["law"]] = self.initial_law_state()
        self._state = self.DeclareDiscreteState(BasicVector(self._x0))
        self._fused = fused
        self._joint_state = self.DeclareVectorInputPort("joint_state", 2 * n)
        self._measured_state = self._measured_contacts = self._force_noise = None
        self._sensor, self._traj = force_sensor, trajectory
        if fused:
            if trajectory is None or plant is None or (force_sensor is None) != (j == 0):
                raise ValueError("the fused baseline needs the plant, the trajectory, a force sensor (j ≥ 1)")
            model_value = plant.get_contact_results_output_port().Allocate()
            self._contact_results = self.DeclareAbstractInputPort("contact_results", model_value)
            if measured:
                self._measured_state = self.DeclareVectorInputPort("measured_joint_state", 2 * n)
                self._measured_contacts = self.DeclareAbstractInputPort(
                    "measured_contact_results", plant.get_contact_results_output_port().Allocate()
                )
            if force_noise:
                self._force_noise = self.DeclareVectorInputPort("force_noise", j)
        else:
            self._P = self.DeclareVectorInputPort("P", j)
            self._x_d = self.DeclareVectorInputPort("x_d", l_p)
            self.DeclareVectorInputPort("xdot_d", l_p)
            self.DeclareVectorInputPort("xddot_d", l_p)
            self._P_d = self.DeclareVectorInputPort("P_d", j)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self.period, offset_sec=0.0, update=self._Update)
        self.DeclareForcedDiscreteUpdateEvent(self._Update)
        held = {self.xd_ticket()}
        for name in ("T", "F"):
            sl = self.slices[name]
            self.DeclareVectorOutputPort(
                name,
                sl.stop - sl.start,
                lambda context, out, sl=sl: out.SetFromVector(context.get_discrete_state(0).get_value()[sl]),
                prerequisites_of_calc=held,
            )
        self.DeclareStateOutputPort("control_state", self._state)
        self._zeros_j = np.zeros(j)

    # The law (subclasses) ------------------------------------------------------------------------------

    def initial_law_state(self) -> np.ndarray:
        return np.zeros(self.law_state_size())

    def law(
        self, sample: KinematicsSample, q: np.ndarray, v: np.ndarray, P: np.ndarray, x_d: np.ndarray,
        P_d: np.ndarray, law_state: np.ndarray, law_state_new: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """(T before the effort clip (n), the commanded wrench W (6, [f; τ], world))."""
        raise NotImplementedError

    def command(
        self, q: np.ndarray, v: np.ndarray, P: np.ndarray, x_d: np.ndarray, P_d: np.ndarray,
        law_state: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """(T clipped to the effort limits, F on C's rows, the law's new state) at one sample."""
        sample = self.kin.evaluate(q)
        old = self.initial_law_state() if law_state is None else law_state
        new = old.copy()
        T, W = self.law(sample, q, v, P, x_d, P_d, old, new)
        F = self.kin.S_v @ W[:3] + self.kin.S_w @ W[3:]
        return saturate(T, self.effort_limits), F, new

    # The update ----------------------------------------------------------------------------------------

    def _measure_P(self, context: Context, port) -> np.ndarray:
        if self._sensor is None:
            return self._zeros_j
        return self._sensor.measure(port.Eval(context))

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        s = self._joint_state.Eval(context)
        if not all_finite(s):
            return EventStatus.ReachedTermination(self, "the joint state is not finite (NaN or inf)")
        n, sl = self.n, self.slices
        if self._fused:
            s_true, P_true = s, self._measure_P(context, self._contact_results)
            if self._measured_state is not None:  # control from the sensors' view, log the plant's truth
                s = self._measured_state.Eval(context)
            contacts = self._measured_contacts
            P = P_true if contacts is None else self._measure_P(context, contacts)
            if self._force_noise is not None:
                P = P + self._force_noise.Eval(context)
            x_d, _, _, P_d = self._traj.sample(context.get_time())
        else:
            s_true = s
            P = P_true = self._P.Eval(context) if self.j else self._zeros_j
            x_d = self._x_d.Eval(context) if self.l_p else np.zeros(0)
            P_d = self._P_d.Eval(context) if self.j else self._zeros_j
        q, v = s[:n], s[n:]
        x = context.get_discrete_state(0).get_value()
        x_new = discrete_state.get_mutable_vector(0).get_mutable_value()
        T, F, law_new = self.command(q, v, P, x_d, P_d, x[sl["law"]])
        true = self.kin.evaluate(s_true[:n])
        x_new[sl["T"]] = T
        x_new[sl["y"]] = true.y
        x_new[sl["ydot"]] = true.J @ s_true[n:]
        x_new[sl["P"]] = P_true
        x_new[sl["F"]] = F
        x_new[sl["law"]] = law_new
        if self._fused:
            reason = limit_violation(self.limits, s_true[n:], T, P_true)
            if not reason:  # T_{k−1} is the state's T (0 before the first sample)
                reason = self._chatter(T, x[sl["T"]], x[sl["monitor"]], x_new[sl["monitor"]])
            if reason:
                return EventStatus.ReachedTermination(self, reason)
        return EventStatus.Succeeded()

    # The fused system's interface (closed_loop's logs) -------------------------------------------------

    @property
    def trajectory(self) -> DesiredTrajectory | None:
        return self._traj

    def measure_now(self, context: Context) -> dict[str, np.ndarray]:
        """y, P from the inputs in ``context`` now (the plant's truth): the sample the next update takes."""
        q = self._joint_state.Eval(context)[: self.n]
        return {"y": self.kin.evaluate(q).y.copy(), "P": self._measure_P(context, self._contact_results)}

    def full_rate_columns(self) -> np.ndarray:
        """The columns of ``control_state`` the metrics read (T, y, ẏ, P, F)."""
        return np.arange(0, self.slices["F"].stop)

    def unpack_signals(self, data: np.ndarray, state: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named signals (the modular configuration's logger names) from a log of ``control_state`` (rows:
        samples)."""
        sl = self.slices
        state = data if state is None else state
        out = {name: data[:, sl[name]] for name in ("T", "y", "P", "F")}
        out["adaptive_state"] = state[:, sl["law"]]
        return out
