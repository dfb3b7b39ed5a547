"""The whole digital control subsystem in ONE LeafSystem: the fused configuration of the closed loop.

The modular configuration (:mod:`rrc_drake.diagrams.modular_loop`) wires one Drake system per signal: sensors,
trajectory, the adaptive controllers, the holds and the F→T map; it is the readable reference. In Python
every one of them costs a callback and port crossings per sample. :class:`FusedControlSystem` takes the
*same objects* — the :class:`~rrc_drake.kinematics.TaskKinematics`, the
:class:`~rrc_drake.systems.trajectory.DesiredTrajectory`, the adaptive laws of an
:class:`~rrc_drake.systems.adaptive.AdaptiveCartesianController` (and of an
:class:`~rrc_drake.systems.adaptive.AdaptiveConstraintController`), the map system — packs their constants
into two arrays at build time (:class:`~rrc_drake.kernels.layout.StepConstants`), and runs the whole update
at each sample as ONE compiled call, :func:`rrc_drake.kernels.step.control_step`, which composes the same
kernels in the order the diagram's data flow implies (a test compares the two configurations sample by
sample).

At each sample t_k (period h) the update reads the vector inputs once, computes

    y_k = f(θ_k), ẏ_k = J θ̇_k, P_k, x_d(t_k) …, F_k (laws (4)-(6)), [ψ_k, F_c,k (19)], T_k (map), monitor

and stores T_k with the samples in its discrete state; the output ``T`` is held until t_{k+1}. Map (18)'s
constraint (ψ, ∂g/∂θ) is a second compiled call just before, :func:`rrc_drake.kernels.step.constraint_step`
(compiled only for runs of (18)); it hands singular samples back to the Python
:class:`~rrc_drake.objectives.OptimalityConstraint`, which also serves objectives and bases the kernel does
not cover. The model-based maps' H, V_cc, G come from the compiled dynamics kernel
(:func:`rrc_drake.kernels.dynamics.dynamics_terms`, constants from the controller plant:
:mod:`rrc_drake.systems.dynamics_model`), or from Drake's queries where it does not cover the plant. What
stays Python per sample: a waypoint spline's sample and (force source "contact_results") the contact
results' reading.

Force sources (``force_source``): "generalized_contact_forces" (an input ``generalized_contact_forces``
(n), the plant's τ_c of the arm; P is recovered inside the compiled step from the tip's Jacobian,
:func:`~rrc_drake.kernels.step.force_from_generalized`; exact for a single contact on the tip sphere without
friction), "contact_results" (the abstract port, read by :class:`~rrc_drake.systems.sensors.
ContactForceSensor`: contact anywhere, friction), "force" (an input ``measured_force`` (j): P itself, e.g.
an F/T sensor).

State layout (``control_state`` port): [T (n) | y (m) | ẏ (m) | P (j) | ψ (r) | Cartesian controller state
(its held F first) | constraint controller state (held F_c first) | the runtime monitor's chatter counters
(2n, :class:`~rrc_drake.systems.monitor.ChatterCheck`)], r = 0 without a constraint.
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, EventStatus, LeafSystem

from rrc_drake.kernels import layout as K  # noqa: N812 (the packed layout's names: K.I_*, K.B_*)
from rrc_drake.kernels.layout import StepConstants
from rrc_drake.kernels.step import constraint_step, control_step, force_from_generalized
from rrc_drake.kinematics import TaskKinematics
from rrc_drake.objectives import OptimalityConstraint
from rrc_drake.objectives.constraint import pack_constraint
from rrc_drake.systems.adaptive import AdaptiveCartesianController, AdaptiveConstraintController
from rrc_drake.systems.dynamics_model import DynamicsConstants, read_dynamics_constants
from rrc_drake.systems.maps import (
    KERNEL_FAILURES,
    ConstrainedMap,
    FTMapSystem,
    MinKineticEnergyMap,
    MinTorqueMap,
    WeightedPseudoinverseMap,
    all_finite,
)
from rrc_drake.systems.monitor import ChatterCheck, RuntimeLimits, limit_violation
from rrc_drake.systems.sensors import ContactForceSensor
from rrc_drake.systems.trajectory import DesiredTrajectory

#: The force sources of :class:`FusedControlSystem` (module docstring).
FORCE_SOURCES = ("generalized_contact_forces", "contact_results", "force")

_MAP_KINDS = {
    MinTorqueMap: K.MAP_MIN_TORQUE,
    MinKineticEnergyMap: K.MAP_MIN_KE,
    WeightedPseudoinverseMap: K.MAP_WP,
}


def motion_rows(kinematics: TaskKinematics, tolerance: float = 1e-9) -> np.ndarray:
    """R_c (k×3): orthonormal rows spanning the tip's translational motion (the range of J_v over three
    fixed pseudo-random poses): k = 2 for a planar arm, 3 for a spatial one."""
    rng = np.random.default_rng(1)
    stacked = np.hstack(
        [kinematics.evaluate(rng.uniform(-np.pi, np.pi, kinematics.n)).Jv_WE for _ in range(3)]
    )
    kinematics.forget()  # the memo held a random pose
    U, sv, _ = np.linalg.svd(stacked)
    return np.ascontiguousarray(U[:, sv > tolerance * sv[0]].T)


def _law_block(law) -> list:
    """[W_1, W_2, decay, h | G0 | k1 | k2] of a _TrackingLaw/_ForceLaw (their kernel arguments)."""
    W1, W2, G0, k1, k2, decay, h = law.kernel_args()
    return [[W1, W2, decay, h], G0, k1, k2]


class FusedControlSystem(LeafSystem):
    """Sensing, trajectory, adaptive laws (4)-(6) [and (19)], one F→T map and the monitor check in one 1 ms
    discrete update: one compiled call per sample (module docstring).

    Ports:
        inputs ``joint_state`` (2n): the plant's state [θ; θ̇]; the force input of ``force_source``:
            ``generalized_contact_forces`` (n), ``contact_results`` (abstract) or ``measured_force`` (j).
        outputs ``T`` (n) [N·m], held between samples; ``control_state`` (the discrete state, for loggers).

    Args:
        kinematics: the task kinematics (constraint frame).
        force_sensor: reads P from contact results (force source "contact_results"; it also supplies the
            force axes); None for a task without a force subspace (j = 0).
        trajectory: x_d(t), ẋ_d(t), ẍ_d(t), P_d(t) (not added to a diagram).
        controller: the Cartesian controller whose laws and state layout are used (not added to a diagram).
        ftot_map: the F→T map whose equation, gravity model and effort limits are used (not added).
        constraint: for map (18): (ψ, ∂g/∂θ) = constraint(θ), with ``constraint_controller`` for (19).
        limits: the runtime monitor's limits (:mod:`rrc_drake.systems.monitor`), checked at every sample
            on θ̇_k, T_k and P_k; the first violation ends the simulation (``EventStatus``).
        measured: the controller reads ``measured_joint_state`` (and, force source "contact_results",
            ``measured_contact_results``), the sensors' noisy, delayed view
            (:mod:`rrc_drake.plant.measurement`); the logged y, ẏ, P and the monitor use the plant's.
            With τ_c the force is recovered at the plant's own pose (the measurement has no delay then).
        force_noise: an input ``force_noise`` (j) [N] is added to the measured P.
        force_source: one of :data:`FORCE_SOURCES`.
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
        if force_source not in FORCE_SOURCES:
            raise ValueError(f"force_source must be one of {', '.join(FORCE_SOURCES)}, got {force_source!r}")
        if (constraint is None) != (constraint_controller is None):
            raise ValueError("constraint and constraint_controller go together (map (18) needs both)")
        if isinstance(ftot_map, ConstrainedMap) != (constraint is not None):
            raise ValueError("the constrained map (18) needs a constraint, and only it uses one")
        if constraint_controller is not None and constraint_controller.period != controller.period:
            raise ValueError("the constraint controller must sample with the Cartesian controller's period")
        n, m, l, j = kinematics.n, kinematics.m, kinematics.l, kinematics.j
        if force_source == "contact_results" and (force_sensor is None) != (j == 0):
            raise ValueError(
                "reading P from contact results needs a force sensor exactly when the task has a force "
                "subspace (j ≥ 1)"
            )
        self._kin, self._sensor, self._traj = kinematics, force_sensor, trajectory
        self._controller, self._map = controller, ftot_map
        self._constraint, self._constraint_controller = constraint, constraint_controller
        self.force_source = force_source
        r = constraint.r if constraint is not None else 0
        self.n, self.m, self.l, self.j, self.r = n, m, l, j, r
        self.period = controller.period
        self._chatter = ChatterCheck(self.limits, self.period, n, ftot_map.effort_limits)
        self._x0 = self._declare_layout(controller, constraint_controller)
        self._state = self.DeclareDiscreteState(BasicVector(self._x0))
        self._declare_inputs(plant, measured, force_noise)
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
        self._R_c = motion_rows(kinematics) if j else np.zeros((0, 3))
        self._R_f = kinematics.task_frame.R_force
        self._cf, self._ci = self._pack(kinematics, trajectory, controller, ftot_map, constraint_controller)
        self._buffers()

    # -- build time --------------------------------------------------------------------------------------

    def _declare_layout(self, controller, constraint_controller) -> np.ndarray:
        """The state slices (module docstring) and the initial state."""
        n, m, j, r = self.n, self.m, self.j, self.r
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
        self.slices["monitor"] = slice(c, c + self._chatter.size)  # the chatter check's counters
        parts.append(np.zeros(self._chatter.size))
        return np.concatenate(parts)

    def _declare_inputs(self, plant: MultibodyPlant, measured: bool, force_noise: bool) -> None:
        n, j = self.n, self.j
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * n)
        self._force = self._measured_force = None
        if j and self.force_source == "generalized_contact_forces":
            self._force = self.DeclareVectorInputPort(name="generalized_contact_forces", size=n)
        elif j and self.force_source == "contact_results":
            model = plant.get_contact_results_output_port().Allocate()
            self._force = self.DeclareAbstractInputPort(name="contact_results", model_value=model)
            if measured:
                self._measured_force = self.DeclareAbstractInputPort(
                    name="measured_contact_results", model_value=model
                )
        elif j:
            self._force = self.DeclareVectorInputPort(name="measured_force", size=j)
        self._measured_state = None
        if measured:
            self._measured_state = self.DeclareVectorInputPort(name="measured_joint_state", size=2 * n)
        self._force_noise = self.DeclareVectorInputPort(name="force_noise", size=j) if force_noise else None

    def _pack(self, kin, traj, controller, ftot_map, constraint_controller) -> tuple[np.ndarray, np.ndarray]:
        """The constants of the step (:class:`~rrc_drake.kernels.layout.StepConstants`), handed over by the
        objects' public ``kernel_args()`` (and kinematics' ``chain``) once."""
        n, j = self.n, self.j
        c = StepConstants()
        for index, value in (
            (K.I_N, n), (K.I_M, self.m), (K.I_LP, kin.l_p), (K.I_LO, kin.l_o), (K.I_J, j), (K.I_R, self.r),
            (K.I_K, self._R_c.shape[0]), (K.I_MEASURED, self._measured_state is not None),
            (K.I_NOISE, self._force_noise is not None),
            (K.I_FORCE, self.force_source != "generalized_contact_forces"),
        ):  # fmt: skip
            c.header(index, value)
        for name, index in (("y", K.I_Y), ("ydot", K.I_YDOT), ("P", K.I_P), ("psi", K.I_PSI),
                            ("controller", K.I_CTRL), ("monitor", K.I_MON)):  # fmt: skip
            c.header(index, self.slices[name].start)
        c.header(K.I_CON, self.slices.get("constraint_controller", slice(0, 0)).start)
        chain = kin.chain  # the serial-chain kernel's constants (None: Drake's kinematics, per sample)
        c.header(K.I_CHAIN, chain is not None)
        if chain is not None:
            c.block(K.B_XPRE, chain.X_pre)
            c.block(K.B_AXES, chain.axes)
            c.block(K.B_XPOST, chain.X_post)
            c.block(K.B_XTIP, chain.X_tip)
            c.header(K.I_KINDS, c.int_tail(chain.kinds))
        else:
            for b in (K.B_XPRE, K.B_AXES, K.B_XPOST, K.B_XTIP):
                c.block(b)
        R_CW, p_WCo, R_OW, R_d = kin.kernel_args()
        c.block(K.B_RCW, R_CW)
        c.block(K.B_PWC, p_WCo)
        c.block(K.B_ROW, R_OW)
        c.block(K.B_RD, R_d)
        c.block(K.B_RC, self._R_c)
        c.block(K.B_RF, self._R_f)
        self._pack_trajectory(c, traj)
        laws = {law.output_name: law for law in controller.laws}
        for name, b in (("F_p", K.B_LAW_P), ("F_o", K.B_LAW_O), ("F_f", K.B_LAW_F)):
            c.block(b, *(_law_block(laws[name]) if name in laws else []))
        if constraint_controller is not None:
            c.block(K.B_LAW_C, *_law_block(constraint_controller.laws[0]))
        else:
            c.block(K.B_LAW_C)
        lim = self.limits
        c.block(K.B_LIMITS, [lim.max_joint_speed, lim.max_torque_norm, lim.max_contact_force])
        chatter = self._chatter
        flags = [float(chatter.window), float(lim.check_saturation), float(lim.check_sign_flips)]
        c.block(K.B_CHATTER, flags, chatter.effort)
        self._pack_map(c, ftot_map)
        self._pack_constraint(c, chain is not None)
        return c.pack()

    def _pack_constraint(self, c: StepConstants, chain_kernel: bool) -> None:
        """Map (18)'s constraint by the compiled K.constraint_step where its kernel covers it
        (rrc_drake.kernels.constraint) and the chain kernel gives the joint axes; else ψ, ∂g/∂θ are computed
        in Python per sample."""
        packed = pack_constraint(self._constraint) if self._constraint is not None and chain_kernel else None
        self.constraint_compiled = packed is not None
        if packed is None:
            for b in (K.B_CON_SV, K.B_CON_SW, K.B_CON_TERMS, K.B_CON_B, K.B_CON_MAXCOND):
                c.block(b)
            return
        c.header(K.I_CON_TERMS, packed.count)
        c.header(K.I_CON_NULL, packed.null_kind)
        c.header(K.I_CON_ORIENT, packed.orientation)
        c.block(K.B_CON_SV, packed.S_v)
        c.block(K.B_CON_SW, packed.S_w)
        c.block(K.B_CON_TERMS, packed.terms)
        c.block(K.B_CON_B, packed.B)
        c.block(K.B_CON_MAXCOND, [packed.max_condition])

    def _pack_trajectory(self, c: StepConstants, traj: DesiredTrajectory) -> None:
        profile, P_d0, Pdot_d = traj.kernel_args()
        if traj.profile == "circle":
            hold, a, b, *numbers = profile
            c.header(K.I_TRAJ, K.TRAJ_CIRCLE)
            c.header(K.I_CIRCLE_A, a)
            c.header(K.I_CIRCLE_B, b)
            c.block(K.B_TRAJ, hold, numbers)
        elif traj.profile == "waypoints":  # Drake's spline, sampled in Python
            c.header(K.I_TRAJ, K.TRAJ_WAYPOINTS)
            c.block(K.B_TRAJ)
        else:
            c.header(K.I_TRAJ, K.TRAJ_COSINE)
            c.block(K.B_TRAJ, *profile)
        c.block(K.B_PD0, P_d0)
        c.block(K.B_PDOT, Pdot_d)

    def _pack_map(self, c: StepConstants, ftot_map: FTMapSystem) -> None:
        if isinstance(ftot_map, ConstrainedMap):
            c.header(K.I_MAP, K.MAP_CONSTRAINED)
            c.block(K.B_RHO, [ftot_map.rho])
        else:
            c.header(K.I_MAP, _MAP_KINDS.get(type(ftot_map), K.MAP_JT))
            c.block(K.B_RHO, [0.0])
        self._model = getattr(ftot_map, "model", None)  # the controller plant of a model-based map
        self._gravity = ftot_map.gravity_model
        self._dynamics, self.dynamics_note = self._compiled_model(self._model or self._gravity)
        c.header(K.I_GRAVITY, self._gravity is not None)
        limits = ftot_map.effort_limits
        c.header(K.I_CLIP, limits is not None)
        c.block(K.B_EFFORT, limits if limits is not None else np.zeros(self.n))

    def _compiled_model(self, model) -> tuple[DynamicsConstants | None, str]:
        """The controller model's H, V_cc, G by the compiled kernel (rrc_drake.kernels.dynamics) where it
        covers the controller plant, else Drake's queries (``dynamics_note`` says why; reproduce prints it).
        """
        chain = self._kin.chain
        if model is None:
            return None, ""
        if chain is None:
            return None, "the serial-chain kernel does not cover the arm"
        return read_dynamics_constants(model.plant, model.context, chain)

    def _model_terms(self, q: np.ndarray, v: np.ndarray) -> None:
        """[H | V_cc | V_f | G] at (q, v) into the step's model input: the compiled kernel, or Drake."""
        n, buf = self.n, self._model_buf
        if self._dynamics is None:
            if self._model is not None:
                H, V_cc, V_f, G = self._model.terms(q, v)
                np.concatenate((H.ravel(), V_cc, V_f, G), out=buf)
            else:
                buf[n * n + 2 * n :] = self._gravity.gravity(q)
            return
        self._dynamics.evaluate(self._kin.chain, q, v, *self._model_views)
        if self._model is not None:
            np.multiply(self._model.damping, v, out=buf[n * n + n : n * n + 2 * n])  # V_f

    def _buffers(self) -> None:
        n, m, j, r, l_p = self.n, self.m, self.j, self.r, self._kin.l_p
        self._model_buf = np.zeros(n * n + 3 * n if (self._model or self._gravity) else 0)
        buf = self._model_buf
        if buf.size:  # the kernel's outputs: views of the step's model input
            self._model_views = (buf[: n * n].reshape(n, n), buf[n * n : n * n + n], buf[n * n + 2 * n :])
        self._gdg = np.zeros(r + r * n)
        self._kin_size = m + m * n + 3 * n
        python_kin = not self._ci[K.I_CHAIN]
        waypoints = self._ci[K.I_TRAJ] == K.TRAJ_WAYPOINTS
        self._kin_in = np.zeros(2 * self._kin_size + 3 * l_p if (python_kin or waypoints) else 0)
        python_constraint = self._constraint is not None and not self.constraint_compiled
        self._python_per_sample = bool(self._model_buf.size or python_constraint or self._kin_in.size)
        self._empty_j = np.zeros(j)
        self._empty = np.zeros(0)

    # -- accessors ---------------------------------------------------------------------------------------

    @property
    def trajectory(self) -> DesiredTrajectory:
        return self._traj

    @property
    def controller(self) -> AdaptiveCartesianController:
        """The Cartesian controller whose laws and state layout the update uses (e.g. to unpack its state)."""
        return self._controller

    # -- per sample --------------------------------------------------------------------------------------

    def _read_force(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        """(τ_c or P of the plant, the controller's): the vector the step's force mode reads."""
        if self._force is None:
            return self._empty_j, self._empty_j
        if self.force_source != "contact_results":
            value = self._force.Eval(context)
            return value, value
        P = self._sensor.measure(self._force.Eval(context))
        if self._measured_force is None:
            return P, P
        return P, self._sensor.measure(self._measured_force.Eval(context))

    def _python_inputs(self, context: Context, s: np.ndarray, sm: np.ndarray) -> None:
        """What stays a Drake call in Python (module docstring), into the step's input buffers."""
        n = self.n
        q, v = sm[:n], sm[n:]
        if self._model_buf.size:
            self._model_terms(q, v)
        if self._constraint is not None and not self.constraint_compiled:
            self._given_constraint(q)
        if self._kin_in.size:
            size = self._kin_size
            if not self._ci[K.I_CHAIN]:
                for offset, state in ((0, s), (size, sm)):
                    k = self._kin.evaluate(state[:n])
                    self._kin_in[offset : offset + size] = np.concatenate((k.y, k.J.ravel(), k.Jv_WE.ravel()))
            if self._ci[K.I_TRAJ] == K.TRAJ_WAYPOINTS:
                self._kin_in[2 * size :] = np.concatenate(self._traj.sample(context.get_time())[:3])

    def _given_constraint(self, q: np.ndarray) -> None:
        """ψ, ∂g/∂θ at θ = q from the Python constraint (its exact tests raise), into the step's input."""
        g, dg = self._constraint(q)
        self._gdg[: self.r] = g
        self._gdg[self.r :] = dg.ravel()

    def _compiled_constraint(self, q: np.ndarray) -> None:
        """ψ, ∂g/∂θ at θ = q by the compiled constraint (K.constraint_step); a sample its kernel hands back
        (rrc_drake.kernels.constraint's FALLBACK_*) is decided by the Python constraint."""
        if constraint_step(q, self._cf, self._ci, self._gdg):
            self._given_constraint(q)

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> EventStatus:
        s = self._joint_state.Eval(context)
        sm = s if self._measured_state is None else self._measured_state.Eval(context)
        tau, tau_m = self._read_force(context)
        if self._python_per_sample:
            if not all_finite(s):  # before the model or the constraint sees it
                return EventStatus.ReachedTermination(self, "the joint state is not finite (NaN or inf)")
            self._python_inputs(context, s, sm)
        noise = self._force_noise.Eval(context) if self._force_noise is not None else self._empty_j
        x = context.get_discrete_state(0).get_value()
        x_new = discrete_state.get_mutable_vector(0).get_mutable_value()
        if self.constraint_compiled:
            if not all_finite(sm):
                return EventStatus.ReachedTermination(self, "the joint state is not finite (NaN or inf)")
            self._compiled_constraint(sm[: self.n])
        status = control_step(
            context.get_time(), s, sm, tau, tau_m, noise, self._model_buf, self._gdg, self._kin_in,
            x, x_new, self._cf, self._ci,
        )  # fmt: skip
        if status:
            return self._stopped(status, s, x_new)
        return EventStatus.Succeeded()

    def _stopped(self, status: int, s: np.ndarray, x_new: np.ndarray) -> EventStatus:
        """The EventStatus (or the map's error) for a step's nonzero status."""
        if status == K.STATUS_NOT_FINITE:
            return EventStatus.ReachedTermination(self, "the joint state is not finite (NaN or inf)")
        if status >= K.STATUS_CHATTER:  # K.STATUS_CHATTER · kind + joint (kernels.layout)
            kind, joint = divmod(status, K.STATUS_CHATTER)
            return EventStatus.ReachedTermination(self, self._chatter.reason(kind, joint))
        if status >= K.STATUS_MAP_FAILED:
            raise ValueError(KERNEL_FAILURES[status - K.STATUS_MAP_FAILED])
        reason = limit_violation(self.limits, s[self.n :], x_new[self.slices["T"]], x_new[self.slices["P"]])
        return EventStatus.ReachedTermination(self, reason)

    def _measure_P(self, context: Context, q: np.ndarray) -> np.ndarray:
        """P (j) from this system's force input now, at θ = q (the plant's)."""
        if self._force is None:
            return self._empty_j.copy()
        if self.force_source == "generalized_contact_forces":
            P = np.empty(self.j)
            tau = self._force.Eval(context)
            if not force_from_generalized(self._kin.evaluate(q).Jv_WE, self._R_c, self._R_f, tau, P):
                P[:] = np.nan
            return P
        return self._read_force(context)[0].copy()

    def measure_now(self, context: Context) -> dict[str, np.ndarray]:
        """y, P (and ψ) from this system's inputs in ``context`` now: the sample the next update takes."""
        q = self._joint_state.Eval(context)[: self.n]
        out = {"y": self._kin.evaluate(q).y.copy(), "P": self._measure_P(context, q)}  # the plant's truth
        if self._constraint is not None:
            out["psi"] = self._constraint(q)[0]
        return out

    def full_rate_columns(self) -> np.ndarray:
        """The columns of ``control_state`` that the metrics read: T, y, ẏ, P, ψ, then the held F (and F_c).

        With ``simulator.log_decimation`` > 1 these are logged at every sample and the rest (the adaptive
        laws' gains and integrals) one sample in d (:mod:`rrc_drake.simulation.logs`).
        """
        sl = self.slices
        columns = [np.arange(0, sl["psi"].stop), sl["controller"].start + np.arange(self.m)]
        if self._constraint is not None:
            columns.append(sl["constraint_controller"].start + np.arange(self.r))
        return np.concatenate(columns)

    def unpack_signals(self, data: np.ndarray, state: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named signals, in the modular configuration's logger names, from a log of ``control_state`` (rows:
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
