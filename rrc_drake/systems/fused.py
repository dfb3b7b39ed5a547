"""The whole digital control subsystem in ONE LeafSystem: the fast configuration of the closed loop.

The modular diagram (rrc_drake.diagrams.closed_loop) wires one Drake system per signal: sensors, trajectory,
the adaptive controllers, the holds and the F→T map. In Python every one of them costs a callback and port
crossings per sample (about 75 µs a sample for the proposed controller, see ``rrc-drake bench``).
:class:`FusedControlSystem` runs the *same objects* — the :class:`~rrc_drake.kinematics.TaskKinematics`,
the :class:`~rrc_drake.systems.sensors.ContactForceSensor`'s measurement, the
:class:`~rrc_drake.systems.trajectory.DesiredTrajectory`'s profile, the adaptive laws of an
:class:`~rrc_drake.systems.adaptive.AdaptiveCartesianController` (and of an
:class:`~rrc_drake.systems.adaptive.AdaptiveConstraintController`), the
:class:`~rrc_drake.objectives.OptimalityConstraint` and the map system's :meth:`torque` — in one periodic
discrete update, in the order the diagram's data flow implies. Nothing is recomputed or re-derived here: the
math lives in those modules, so both configurations give the same numbers (a test compares them).

At each sample t_k (period h) the update reads the plant state x(t_k) and contact results, computes

    y_k = f(θ_k), ẏ_k = J θ̇_k, P_k, x_d(t_k) …, F_k (laws (4)-(6)), [ψ_k, ∂g/∂θ, F_c,k (19)], T_k (map)

and stores T_k with the samples in its discrete state; the output ``T`` is held until t_{k+1}.

State layout (``control_state`` port): [T (n) | y (m) | ẏ (m) | P (j) | ψ (r) | Cartesian controller state
(its held F first) | constraint controller state (held F_c first)], r = 0 without a constraint.
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, EventStatus, LeafSystem

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import OptimalityConstraint
from rrc_drake.systems.adaptive import AdaptiveCartesianController, AdaptiveConstraintController
from rrc_drake.systems.maps import ConstrainedMap, FTMapSystem, all_finite
from rrc_drake.systems.monitor import RuntimeLimits, limit_violation
from rrc_drake.systems.sensors import ContactForceSensor
from rrc_drake.systems.trajectory import DesiredTrajectory

#: Where the fused system's P comes from (``force_source``).
FORCE_SOURCES = ("contact_results", "generalized_contact_forces", "force")


class FusedControlSystem(LeafSystem):
    """Sensing, trajectory, adaptive laws (4)-(6) [and (19)] and one F→T map in one 1 ms discrete update.

    Ports:
        inputs ``joint_state`` (2n): the plant's state [θ; θ̇]; ``contact_results``: the plant's contact
            results (abstract).
        outputs ``T`` (n) [N·m], held between samples; ``control_state`` (the discrete state, for loggers).

    Args:
        kinematics: the task kinematics (constraint frame).
        force_sensor: its :meth:`~ContactForceSensor.measure` gives P (the system is not added to a diagram);
            None for a task without a force subspace (j = 0).
        trajectory: x_d(t), ẋ_d(t), ẍ_d(t), P_d(t) (not added to a diagram).
        controller: the Cartesian controller whose laws and state layout are used (not added to a diagram).
        ftot_map: the F→T map whose :meth:`~FTMapSystem.command` is used (not added to a diagram).
        constraint: for map (18): (ψ, ∂g/∂θ) = constraint(θ), with ``constraint_controller`` for (19).
        limits: the runtime monitor's limits (:mod:`rrc_drake.systems.monitor`), checked at every sample
            on θ̇_k, T_k and P_k; the first violation ends the simulation (``EventStatus``).
        measured: the controller reads the inputs ``measured_joint_state`` and ``measured_contact_results``
            (the sensors' noisy, delayed view, :mod:`rrc_drake.diagrams.measurement`) instead of the plant's;
            the logged y, ẏ, P and the monitor still use the plant's ``joint_state`` and ``contact_results``.
        force_noise: an input ``force_noise`` (j) [N] is added to the measured P.
    """

    def __init__(
        self,
        kinematics: TaskKinematics,
        plant: MultibodyPlant,
        force_sensor: ContactForceSensor | None,
        trajectory: DesiredTrajectory,
        controller: AdaptiveCartesianController,
        ftot_map: FTMapSystem,
        constraint: OptimalityConstraint | None = None,
        constraint_controller: AdaptiveConstraintController | None = None,
        limits: RuntimeLimits | None = None,
        measured: bool = False,
        force_noise: bool = False,
        force_source: str = "contact_results",
    ) -> None:
        super().__init__()
        self.limits = RuntimeLimits() if limits is None else limits
        self.limits.validate()
        if (constraint is None) != (constraint_controller is None):
            raise ValueError("constraint and constraint_controller go together (map (18) needs both)")
        if isinstance(ftot_map, ConstrainedMap) != (constraint is not None):
            raise ValueError("the constrained map (18) needs a constraint, and only it uses one")
        if constraint_controller is not None and constraint_controller.period != controller.period:
            raise ValueError("the constraint controller must sample with the Cartesian controller's period")
        self._kin, self._sensor, self._traj = kinematics, force_sensor, trajectory
        self._controller, self._map = controller, ftot_map
        self._constraint, self._constraint_controller = constraint, constraint_controller
        n, m, l, j = kinematics.n, kinematics.m, kinematics.l, kinematics.j
        r = constraint.r if constraint is not None else 0
        self.n, self.m, self.l, self.j, self.r = n, m, l, j, r
        self.period = controller.period
        sizes = {"T": n, "y": m, "ydot": m, "P": j, "psi": r}
        self.slices: dict[str, slice] = {}
        c = 0
        for name, size in sizes.items():
            self.slices[name] = slice(c, c + size)
            c += size
        x_cart = controller.initial_state
        self.slices["controller"] = slice(c, c + x_cart.size)
        c += x_cart.size
        parts = [np.zeros(sum(sizes.values())), x_cart]
        if constraint_controller is not None:
            x_con = constraint_controller.initial_state
            self.slices["constraint_controller"] = slice(c, c + x_con.size)
            c += x_con.size
            parts.append(x_con)
        self._x0 = np.concatenate(parts)
        self._state = self.DeclareDiscreteState(BasicVector(self._x0))
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * n)
        if force_source not in FORCE_SOURCES:
            raise ValueError(f"force_source must be one of {FORCE_SOURCES}, got {force_source!r}")
        self.force_source = force_source
        self._contact_results = self._tau_c = self._P_in = None
        if force_source == "contact_results":
            self._contact_results = self.DeclareAbstractInputPort(
                name="contact_results", model_value=plant.get_contact_results_output_port().Allocate()
            )
        elif force_source == "generalized_contact_forces" and j:
            self._tau_c = self.DeclareVectorInputPort(name="generalized_contact_forces", size=n)
        elif j:
            self._P_in = self.DeclareVectorInputPort(name="measured_force", size=j)
        self._measured_state = self._measured_contacts = self._force_noise = None
        if measured:
            self._measured_state = self.DeclareVectorInputPort(name="measured_joint_state", size=2 * n)
            self._measured_contacts = self.DeclareAbstractInputPort(
                name="measured_contact_results",
                model_value=plant.get_contact_results_output_port().Allocate(),
            )
        if force_noise:
            self._force_noise = self.DeclareVectorInputPort(name="force_noise", size=j)
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec=self.period, offset_sec=0.0, update=self._Update)
        self.DeclareForcedDiscreteUpdateEvent(self._Update)
        T_slice = self.slices["T"]
        self.DeclareVectorOutputPort(
            "T",
            n,
            lambda context, out: out.SetFromVector(context.get_discrete_state(0).get_value()[T_slice]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareStateOutputPort("control_state", self._state)
        self._zeros_r = np.zeros(r)
        self._zeros_j = np.zeros(j)
        if force_source == "contact_results" and (force_sensor is None) != (j == 0):
            raise ValueError("a force sensor is needed exactly when the task has a force subspace (j ≥ 1)")

    @property
    def trajectory(self) -> DesiredTrajectory:
        return self._traj

    @property
    def controller(self) -> AdaptiveCartesianController:
        """The Cartesian controller whose laws and state layout the update uses (e.g. to unpack its state)."""
        return self._controller

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        s = self._joint_state.Eval(context)
        if not all_finite(s):
            return EventStatus.ReachedTermination(self, "the joint state is not finite (NaN or inf)")
        n, sl = self.n, self.slices
        v_true = s[n:]
        y_true = ydot_true = P_true = None
        if self._measured_state is not None:  # log the plant's truth, control from the sensors' view
            true = self._kin.evaluate(s[:n])
            y_true, ydot_true = true.y.copy(), true.J @ v_true
            P_true = self._measure_P(context, self._contact_results)
            s = self._measured_state.Eval(context)
        q, v = s[:n], s[n:]
        sample = self._kin.evaluate(q)
        y = sample.y
        ydot = sample.J @ v
        P = self._measure_P(context, self._measured_contacts or self._contact_results)
        if P_true is None:
            y_true, ydot_true, P_true = y, ydot, P
        if self._force_noise is not None:  # the force sensor's noise, never in the logged P
            P = P + self._force_noise.Eval(context)
        x_d, xdot_d, xddot_d, P_d = self._traj.sample(context.get_time())
        x = context.get_discrete_state(0).get_value()
        x_new = discrete_state.get_mutable_vector(0).get_mutable_value()
        xc, xc_new = x[sl["controller"]], x_new[sl["controller"]]
        inputs = self._controller.LawInputs(x_d, xdot_d, xddot_d, P_d, y, ydot, P)
        self._controller.StepLaws(inputs, xc, xc_new)
        F = xc_new[: self.m]
        if self._constraint is None:
            T = self._map.command(sample.J, F, q, v)
        else:
            g, dg = self._constraint(q)
            zeros = self._zeros_r  # ψ_d = 0 (23)
            xk, xk_new = x[sl["constraint_controller"]], x_new[sl["constraint_controller"]]
            self._constraint_controller.StepLaws([[zeros, zeros, zeros, g, dg @ v]], xk, xk_new)
            T = self._map.command(sample.J, F, q, v, F_c=xk_new[: self.r], dg_dtheta=dg)
            x_new[sl["psi"]] = g
        x_new[sl["T"]] = T
        x_new[sl["y"]] = y_true
        x_new[sl["ydot"]] = ydot_true
        x_new[sl["P"]] = P_true
        reason = limit_violation(self.limits, v_true, T, P_true)
        if reason:
            return EventStatus.ReachedTermination(self, reason)
        return EventStatus.Succeeded()

    def _measure_P(self, context: Context, port=None) -> np.ndarray:
        """P (j) from the contact results on ``port`` (the plant's by default), or from the force input
        (``force_source``); empty without a force subspace."""
        if self._sensor is None and self.force_source == "contact_results":
            return self._zeros_j
        if self._tau_c is not None:
            q = self._joint_state.Eval(context)[: self.n]
            Jv = self._kin.evaluate(q).Jv_WE
            f_W = np.linalg.solve(Jv @ Jv.T, Jv @ self._tau_c.Eval(context))  # τ_c = Jvᵀ f
            return -self._kin.task_frame.R_force @ f_W
        if self._P_in is not None:
            return self._P_in.Eval(context)
        if self._contact_results is None:
            return self._zeros_j
        return self._sensor.measure((port or self._contact_results).Eval(context))

    def Measure(self, context: Context) -> dict[str, np.ndarray]:
        """y, P (and ψ) from this system's inputs in ``context`` now: the sample the next update takes."""
        q = self._joint_state.Eval(context)[: self.n]
        out = {"y": self._kin.evaluate(q).y.copy(), "P": self._measure_P(context)}  # the plant's truth
        if self._constraint is not None:
            out["psi"] = self._constraint(q)[0]
        return out

    def full_rate_columns(self) -> np.ndarray:
        """The columns of ``control_state`` that the metrics read: T, y, ẏ, P, ψ, then the held F (and F_c).

        With ``simulator.log_decimation`` > 1 these are logged at every sample and the rest (the adaptive
        laws' gains and integrals) one sample in d (:mod:`rrc_drake.diagrams.logs`).
        """
        sl = self.slices
        columns = [np.arange(0, sl["psi"].stop), sl["controller"].start + np.arange(self.m)]
        if self._constraint is not None:
            columns.append(sl["constraint_controller"].start + np.arange(self.r))
        return np.concatenate(columns)

    def Unpack(self, data: np.ndarray, state: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named signals, in the modular diagram's logger names, from a log of ``control_state`` (rows:
        samples) or, with ``state`` given, from its :meth:`full_rate_columns` (``data``) and a decimated log
        of the whole state (``state``, for the adaptive states only)."""
        sl = self.slices
        if state is None:
            state = data
            data = data[:, self.full_rate_columns()]
        m, stop = self.m, sl["psi"].stop
        out = {name: data[:, sl[name]] for name in ("T", "y", "P")}
        out["F"] = data[:, stop : stop + m]
        out["adaptive_state"] = state[:, sl["controller"]]
        if self._constraint is not None:
            out["psi"] = data[:, sl["psi"]]
            out["constraint_state"] = state[:, sl["constraint_controller"]]
            out["F_c"] = data[:, stop + m : stop + m + self.r]
        return out
