"""Sensing systems: what a real robot measures, expressed in the constraint frame C.

- :class:`TaskSpaceSensor`: y_C = f(θ) (1) and ẏ_C = J_C θ̇ (2) from the measured joint state, by kinematics
  only (no numerical differentiation), split into the position subspace x (l) and force subspace z (j). A
  small Diagram: one Python system computes [y_C; ẏ_C] and C++ Selectors slice it, so the controller's
  reads of x, ẋ, ż (and a logger's of y) cost one Python callback per sample.
- :class:`ContactForceSensor`: the contact force P (j) that the tip exerts on the environment, resolved on
  C's force axes, read from the plant's contact-results port. For the paper's frictionless wall this is the
  normal force, P = k·max(0, −z_tip) ≥ 0 (docs/frames-and-signs.md): a positive P means the tip pushes into
  the wall.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import Body
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Selector, SelectorParams

from rrc_drake.kinematics import TaskFrameConfig, TaskKinematics


def MakeSliceSelector(size: int, parts: Sequence[tuple[str, int]]) -> Selector:
    """A C++ :class:`~pydrake.systems.primitives.Selector` with one input ``u`` (``size``) whose outputs,
    named and sized by ``parts``, are its consecutive slices (exact copies; a part may be empty).

    Unlike Drake's Demultiplexer, whose outputs depend on every source of the context (so anything
    downstream is recomputed whenever the time or the state changes), a Selector's outputs depend on its
    input only: the narrow prerequisites of the Python system upstream carry through.
    """
    if sum(s for _, s in parts) != size or any(s < 0 for _, s in parts):
        raise ValueError(f"slices of sizes {[s for _, s in parts]} do not add up to the input's size {size}")
    params = SelectorParams()
    port = SelectorParams.InputPortParams()
    port.name, port.size = "u", size
    params.inputs = [port]
    outputs, start = [], 0
    for name, part in parts:
        out = SelectorParams.OutputPortParams()
        out.name = name
        selections = []
        for offset in range(start, start + part):
            selection = SelectorParams.OutputSelection()
            selection.input_port_index, selection.input_offset = 0, offset
            selections.append(selection)
        out.selections = selections
        outputs.append(out)
        start += part
    params.outputs = outputs
    return Selector(params)


def AddSplitOutputs(
    builder: DiagramBuilder, port: OutputPort, parts: Sequence[tuple[str, int]], prefix: str = "split"
) -> None:
    """Exports consecutive slices of the vector ``port`` as outputs named ``parts``' names, cut in C++.

    Reading a slice then costs no Python callback (:func:`MakeSliceSelector`).

    Args:
        builder: the builder of the Diagram that exports the slices.
        port: a vector output port of a system in ``builder``.
        parts: (name, size) of each slice, in order; the sizes add up to the port's size.
        prefix: name of the Selector in ``builder``.
    """
    selector = builder.AddNamedSystem(prefix, MakeSliceSelector(port.size(), parts))
    builder.Connect(port, selector.get_input_port())
    for name, _ in parts:
        builder.ExportOutput(selector.GetOutputPort(name), name)


class TaskSpaceKinematics(LeafSystem):
    """Joint state [θ; θ̇] (2n) → [y_C; ẏ_C] (2m), y_C = f(θ) (1), ẏ_C = J_C θ̇ (2), by kinematics only.

    The computing part of :class:`TaskSpaceSensor`: one output, ``y_ydot``, that depends on the input
    ``joint_state`` only, so each change of the joint state costs one kinematics evaluation.
    """

    def __init__(self, kinematics: TaskKinematics) -> None:
        super().__init__()
        self._kin = kinematics
        self._n, self._m = kinematics.n, kinematics.m
        self._joint_state = self.DeclareVectorInputPort(name="joint_state", size=2 * self._n)
        self.DeclareVectorOutputPort(
            "y_ydot", 2 * self._m, self._calc, prerequisites_of_calc={self._joint_state.ticket()}
        )

    def _calc(self, context: Context, output: BasicVector) -> None:
        s = self._joint_state.Eval(context)
        n = self._n
        k = self._kin.evaluate(s[:n])
        output.SetFromVector(np.concatenate((k.y, k.J @ s[n:])))


class TaskSpaceSensor(Diagram):
    """Joint state [θ; θ̇] (2n) → y_C, ẏ_C and their subspace parts, by kinematics only.

    Ports:
        input ``joint_state`` (2n): [θ (rad); θ̇ (rad/s)], e.g. the plant's state output.
        outputs ``y``, ``ydot`` (m) [m, m/s]; ``x``, ``xdot`` (l_p), the translational position axes;
        ``o``, ``odot`` (l_o) [rad, rad/s], the orientation rows (x_o = R_OW·rotvec(R_WE R_dᵀ), ẋ_o = R_OW ω);
        ``z``, ``zdot`` (j), the force subspace (z_C is the penetration for the paper's wall).

    A Diagram of one Python system, :class:`TaskSpaceKinematics` ([y_C; ẏ_C] from one kinematics
    evaluation per change of the joint state), and C++ Selectors that cut it into the six outputs:
    reading any number of the outputs costs one Python callback per sample.
    """

    def __init__(self, kinematics: TaskKinematics) -> None:
        super().__init__()
        self._kin = kinematics
        m, l_p, l_o, j = kinematics.m, kinematics.l_p, kinematics.l_o, kinematics.j
        builder = DiagramBuilder()
        leaf = builder.AddNamedSystem("task_kinematics", TaskSpaceKinematics(kinematics))
        builder.ExportInput(leaf.get_input_port(), "joint_state")
        both = leaf.get_output_port()
        AddSplitOutputs(builder, both, (("y", m), ("ydot", m)), prefix="split_y")
        parts = (("x", l_p), ("o", l_o), ("z", j), ("xdot", l_p), ("odot", l_o), ("zdot", j))
        AddSplitOutputs(builder, both, parts, prefix="split_xz")
        builder.BuildInto(self)

    @property
    def kinematics(self) -> TaskKinematics:
        return self._kin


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
        self._R_f = task_frame.R_force
        self._index = tip_body.index()
        self._minus_R_f = -self._R_f  # P = R_f (−f_W) = (−R_f) f_W, exactly
        self._zero = np.zeros(task_frame.j)
        self._contact_results = self.DeclareAbstractInputPort(
            name="contact_results", model_value=plant.get_contact_results_output_port().Allocate()
        )
        self.DeclareVectorOutputPort(
            "P", task_frame.j, self._calc_P, prerequisites_of_calc={self._contact_results.ticket()}
        )

    def _calc_P(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self.measure(self._contact_results.Eval(context)))

    def measure(self, contact_results: ContactResults) -> np.ndarray:
        """P (j) [N] from one set of contact results (the port's computation, callable without ports)."""
        count = contact_results.num_point_pair_contacts()
        if count == 1:  # the tip on the wall: the usual case, without the general loop
            info = contact_results.point_pair_contact_info(0)
            if info.bodyB_index() == self._index:  # f_W = +f_Bc_W
                return self._minus_R_f @ info.contact_force()
            if info.bodyA_index() == self._index:  # f_W = −f_Bc_W, P = R_f f_Bc_W
                return self._R_f @ info.contact_force()
            count = 0
        if count == 0:  # out of contact: P = 0
            return self._zero.copy()
        return self._minus_R_f @ force_on_body(contact_results, self._body)
