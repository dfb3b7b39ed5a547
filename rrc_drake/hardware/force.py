"""The contact force as a real robot measures it: an F/T sensor message, in the sensor's frame.

- :class:`FtSensorPublisher` (robot side, simulated): the force that the environment applies to the tip body,
  from Drake's contact results, expressed in the sensor frame S, as an ``lcmt_force_torque`` message.
- :class:`FtSensorForce` (controller side): that message → P (j), the force on C's force axes:
  P = R_f (−R_WS f_S), the force that the tool applies to the environment (rrc_drake.systems.sensors).

The other source, the status's external joint torques τ_ext, needs no system here: the fused controller
recovers f from τ_c = J_vᵀ f itself (``force_source = "generalized_contact_forces"``).
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_force_torque
from pydrake.common.value import Value
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from rrc_drake.kinematics import TaskKinematics
from rrc_drake.systems.sensors import force_on_body


class FtSensorPublisher(LeafSystem):
    """Contact results + plant state → ``lcmt_force_torque``: f_S = R_SW f_W on the tip body [N] (no moments:
    point contact at the tip sphere's centre line).

    Ports: inputs ``contact_results`` (abstract), ``state`` (the plant's); output ``lcmt_force_torque``.
    """

    def __init__(self, plant: MultibodyPlant, sensor_frame_name: str, tip_body_name: str) -> None:
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._frame = plant.GetFrameByName(sensor_frame_name)
        self._body = plant.GetBodyByName(tip_body_name)
        self._contacts = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self.DeclareAbstractOutputPort("lcmt_force_torque", lambda: Value(lcmt_force_torque()), self._Calc)

    def _Calc(self, context: Context, output) -> None:
        f_W = force_on_body(self._contacts.Eval(context), self._body)
        self._plant.SetPositionsAndVelocities(self._context, self._state.Eval(context))
        R_WS = self._frame.CalcPoseInWorld(self._context).rotation().matrix()
        f_S = R_WS.T @ f_W
        msg = lcmt_force_torque()
        msg.timestamp = round(context.get_time() * 1e6)
        msg.fx, msg.fy, msg.fz = (float(x) for x in f_S)
        msg.tx = msg.ty = msg.tz = 0.0
        output.set_value(msg)


class FtSensorForce(LeafSystem):
    """``lcmt_force_torque`` (f_S, the force on the sensor, in its frame S) + [θ; θ̇] → P (j) [N], kinematics
    only: P = −R_f R_WS(θ) f_S.

    Ports: inputs ``lcmt_force_torque`` (abstract), ``joint_state`` (2n); output ``P`` (j).
    """

    def __init__(self, kinematics: TaskKinematics, sensor_frame_name: str = "") -> None:
        super().__init__()
        self._kin = kinematics
        plant = kinematics.plant
        self._context = plant.CreateDefaultContext()
        self._frame = plant.GetFrameByName(sensor_frame_name) if sensor_frame_name else kinematics.tip
        self._minus_R_f = -kinematics.task_frame.R_force
        self._msg = self.DeclareAbstractInputPort("lcmt_force_torque", Value(lcmt_force_torque()))
        self._joint_state = self.DeclareVectorInputPort("joint_state", 2 * kinematics.n)
        self.DeclareVectorOutputPort("P", kinematics.j, self._Calc)

    def _Calc(self, context: Context, output: BasicVector) -> None:
        msg = self._msg.Eval(context)
        q = self._joint_state.Eval(context)[: self._kin.n]
        self._kin.plant.SetPositions(self._context, q)
        R_WS = self._frame.CalcPoseInWorld(self._context).rotation().matrix()
        output.SetFromVector(self._minus_R_f @ (R_WS @ np.array([msg.fx, msg.fy, msg.fz])))
