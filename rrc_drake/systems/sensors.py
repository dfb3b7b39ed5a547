"""Sensing LeafSystems: what a real robot measures, expressed in the constraint frame C.

- :class:`TaskSpaceSensor`: y_C = f(θ) (1) and ẏ_C = J_C θ̇ (2) from the measured joint state, by kinematics
  only (no numerical differentiation), split into the position subspace x (l) and force subspace z (j).
- :class:`ContactForceSensor`: the contact force P (j) that the tip exerts on the environment, resolved on
  C's force axes, read from the plant's contact-results port. For the paper's frictionless wall this is the
  normal force, P = k·max(0, −z_tip) ≥ 0 (SPEC §2): a positive P means the tip pushes into the wall.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import Body
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics


class TaskSpaceSensor(LeafSystem):
    """Joint state [θ; θ̇] (2n) → y_C, ẏ_C and their subspace parts, by kinematics only.

    Ports:
        input ``joint_state`` (2n): [θ (rad); θ̇ (rad/s)], e.g. the plant's state output.
        outputs ``y``, ``ydot`` (m) [m, m/s]; ``x``, ``xdot`` (l), the position subspace;
        ``z``, ``zdot`` (j), the force subspace (z_C is the penetration for the paper's wall).
    """

    def __init__(self, kinematics: TaskKinematics) -> None:
        super().__init__()
        self._kin = kinematics
        n, m, l = kinematics.n, kinematics.m, kinematics.l
        self._n, self._l = n, l
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * n)
        deps = {self._joint_state.ticket()}
        # One kinematics evaluation serves all six ports: TaskKinematics memoizes on θ.
        self.DeclareVectorOutputPort("y", m, self._calc_y, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("ydot", m, self._calc_ydot, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("x", l, lambda c, o: o.SetFromVector(self._y(c)[:l]), deps)
        self.DeclareVectorOutputPort("xdot", l, lambda c, o: o.SetFromVector(self._ydot(c)[:l]), deps)
        self.DeclareVectorOutputPort("z", m - l, lambda c, o: o.SetFromVector(self._y(c)[l:]), deps)
        self.DeclareVectorOutputPort("zdot", m - l, lambda c, o: o.SetFromVector(self._ydot(c)[l:]), deps)

    def _y(self, context: Context) -> np.ndarray:
        return self._kin.position(self._joint_state.Eval(context)[: self._n])

    def _ydot(self, context: Context) -> np.ndarray:
        s = self._joint_state.Eval(context)
        return self._kin.jacobian(s[: self._n]) @ s[self._n :]

    def _calc_y(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._y(context))

    def _calc_ydot(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._ydot(context))


def force_on_body(contact_results: ContactResults, body: Body) -> np.ndarray:
    """Total point-contact force f_W (3,) [N] that the environment applies to ``body``, in world.

    Drake reports f_Bc_W, the force on body B of each contact pair; the force on A is its negative.
    """
    f_W = np.zeros(3)
    index = body.index()
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        if info.bodyB_index() == index:
            f_W += info.contact_force()
        elif info.bodyA_index() == index:
            f_W -= info.contact_force()
    return f_W


class ContactForceSensor(LeafSystem):
    """Contact results → P (j), the tip's contact force on the environment on C's force axes [N].

    P = R_f (−f_tip,W), with f_tip,W the force the environment applies to the tip body and R_f the force-
    subspace rows of C. The value is read from Drake's contact results (what the plant's contact model
    produced), never recomputed from the geometry or from a stiffness.

    Ports:
        input ``contact_results`` (abstract ContactResults): the plant's contact-results output.
        output ``P`` (j) [N].
    """

    def __init__(self, plant: MultibodyPlant, tip_body: Body, task_frame: TaskFrameConfig) -> None:
        super().__init__()
        if task_frame.j < 1:
            raise ValueError("ContactForceSensor needs a force subspace: TaskFrameConfig.num_position < m")
        self._body = tip_body
        self._R_f = task_frame.R_CW[task_frame.l :]
        self._contact_results = self.DeclareAbstractInputPort(
            name="contact_results", model_value=plant.get_contact_results_output_port().Allocate()
        )
        self.DeclareVectorOutputPort(
            "P", task_frame.j, self._calc_P, prerequisites_of_calc={self._contact_results.ticket()}
        )

    def _calc_P(self, context: Context, output: BasicVector) -> None:
        f_W = force_on_body(self._contact_results.Eval(context), self._body)
        output.SetFromVector(self._R_f @ (-f_W))
