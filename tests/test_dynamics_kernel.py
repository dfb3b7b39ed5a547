"""The compiled H, V_cc, G (rrc_drake.kernels.dynamics) against Drake's CalcMassMatrix, CalcBiasTerm and
−CalcGravityGeneralizedForces, on the controller plants the project builds (the 4-link arm, the Panda, the
xArm7 with reflected rotor inertia), and its constants' builder (what it covers, what it refuses)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rrc_drake.diagrams.loop_parts import controller_model_config
from rrc_drake.kinematics import ChainConstants
from rrc_drake.plant.arm_and_wall import MakeControllerPlant, PlantConfig
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, PayloadConfig, set_arm_parameters
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.systems.dynamics_model import (
    DynamicsConstants,
    _moving_joints,
    max_relative_error,
    read_dynamics_constants,
)
from rrc_drake.systems.maps import ControllerModel

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TOLERANCE = 1e-10  # relative to each term's largest entry
XARM_ROTORS = [0.30, 0.30, 0.20, 0.20, 0.10, 0.05, 0.05]  # [kg·m²], not in xarm7.urdf: set here


def _config(name: str) -> PlantConfig:
    config = controller_model_config(LoadScenario(filename=EXAMPLES / name))
    if name == "xarm7_table.yaml":
        config = dataclasses.replace(config, reflected_inertia=XARM_ROTORS)
    return config


def _model(config: PlantConfig, configure=None) -> tuple[ControllerModel, ChainConstants, DynamicsConstants]:
    """The ControllerModel as the project builds it, the chain's constants and the kernel's."""
    model = ControllerModel(MakeControllerPlant(config), configure)
    chain = ChainConstants.From(model.plant, model.plant.GetFrameByName(TIP_FRAME_NAME))
    constants, why = read_dynamics_constants(model.plant, model._context, chain)
    assert constants is not None, why
    return model, chain, constants


CASES = {
    "four_link": lambda: _config("sim1b.yaml"),  # gravity orthogonal to the plane: G = 0
    "four_link_in_plane_gravity": lambda: dataclasses.replace(
        _config("sim1b.yaml"), gravity=[0.0, 0.0, -9.81]
    ),
    "panda": lambda: _config("panda_table.yaml"),
    "xarm7_reflected_inertia": lambda: _config("xarm7_table.yaml"),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request: pytest.FixtureRequest):
    return _model(CASES[request.param]())


def test_kernel_matches_drake(case) -> None:
    model, chain, constants = case
    error = max_relative_error(model.plant, model._context, chain, constants, count=12, seed=1)
    assert error <= TOLERANCE


def test_kernel_matches_controller_model_terms(case) -> None:
    """The same terms as ControllerModel.terms (what the step uses today) at random states."""
    model, chain, constants = case
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, v = rng.uniform(-np.pi, np.pi, model.n), rng.uniform(-3.0, 3.0, model.n)
        H, V_cc, _, G = model.terms(q, v)
        mine = constants.terms(chain, q, v)
        for a, b in zip(mine, (H, V_cc, G), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=TOLERANCE * max(np.max(np.abs(b)), 1e-6))


def test_reflected_inertia_is_on_the_diagonal() -> None:
    _, chain, constants = _model(_config("xarm7_table.yaml"))
    np.testing.assert_allclose(constants.rotor, XARM_ROTORS, rtol=1e-15)
    _, plain_chain, plain = _model(dataclasses.replace(_config("xarm7_table.yaml"), reflected_inertia=[]))
    assert not np.any(plain.rotor)
    q, v = np.linspace(-1.0, 1.0, 7), np.zeros(7)
    H, _, _ = constants.terms(chain, q, v)
    H0, _, _ = plain.terms(plain_chain, q, v)
    np.testing.assert_allclose(H - H0, np.diag(XARM_ROTORS), rtol=0, atol=1e-12)


def test_configure_mass_scale_is_in_the_constants() -> None:
    """``configure`` changes the controller plant's context (set_arm_parameters' mass_scale): the packed
    masses and inertias follow it, and the kernel still matches Drake in that context."""
    config = _config("panda_table.yaml")
    _, _, nominal = _model(config)
    scales = [1.0, 1.5, 1.0, 2.0, 1.0, 1.0, 0.5]
    scaled = dataclasses.replace(config, mass_scale=scales)
    configure = lambda plant, context: set_arm_parameters(plant, context, scaled)  # noqa: E731
    model, chain, constants = _model(config, configure)
    # each link's own spatial inertia is scaled; the hand and fingers welded to link 7 are not
    plant, ctx = model.plant, model._context

    for i, joint in enumerate(_moving_joints(plant)):
        body = joint.child_body()
        own = body.CalcSpatialInertiaInBodyFrame(ctx).get_mass()
        default = body.default_spatial_inertia().get_mass()
        assert own == pytest.approx(scales[i] * default, rel=1e-14)
        extra = nominal.inertia[i, 0] - default  # the bodies welded to it
        assert constants.inertia[i, 0] == pytest.approx(scales[i] * default + extra, rel=1e-14)
    assert not np.allclose(constants.inertia, nominal.inertia)
    assert max_relative_error(plant, ctx, chain, constants, count=10, seed=3) <= TOLERANCE


def test_payload_is_welded_to_the_last_link() -> None:
    config = dataclasses.replace(
        _config("panda_table.yaml"), payload=PayloadConfig(mass=2.0, offset=[0, 0, 0.05])
    )
    model, chain, constants = _model(config)
    _, _, plain = _model(_config("panda_table.yaml"))
    assert constants.inertia[-1, 0] == pytest.approx(plain.inertia[-1, 0] + 2.0, rel=1e-14)
    np.testing.assert_array_equal(constants.inertia[:-1], plain.inertia[:-1])
    assert max_relative_error(model.plant, model._context, chain, constants, count=10, seed=4) <= TOLERANCE


def test_refusals_name_the_reason() -> None:
    model = ControllerModel(MakeControllerPlant(_config("sim1b.yaml")))
    constants, why = read_dynamics_constants(model.plant, model._context, None)
    assert constants is None and "serial-chain" in why
    other = MakeControllerPlant(_config("panda_table.yaml"))
    panda_chain = ChainConstants.From(other, other.GetFrameByName(TIP_FRAME_NAME))
    constants, why = read_dynamics_constants(model.plant, model._context, panda_chain)
    assert constants is None and "7 joints" in why


def _link(name: str, mass: float, xyz: str, ixy: float) -> str:
    return f"""
  <link name="{name}"><inertial><origin xyz="{xyz}" rpy="0.3 -0.2 0.5"/><mass value="{mass}"/>
    <inertia ixx="0.3" iyy="0.25" izz="0.2" ixy="{ixy}" ixz="-0.01" iyz="0.015"/></inertial></link>"""


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, rpy: str, axis: str) -> str:
    limit = '<limit effort="100" lower="-3" upper="3" velocity="10"/>' if kind != "fixed" else ""
    return f"""
  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>"""


SPATIAL_CHAIN_URDF = f"""<robot name="spatial_chain">
  {_link("a", 2.0, "0.1 0.02 0.3", 0.02)}{_link("b", 1.5, "0.0 0.2 -0.1", -0.03)}
  {_link("c", 1.0, "0.05 -0.1 0.2", 0.01)}{_link("tool", 0.7, "0.0 0.0 0.1", 0.0)}
  {_joint("j1", "revolute", "world", "a", "0.1 0 0.2", "0.1 0.2 0.3", "0 0 1")}
  {_joint("j2", "prismatic", "a", "b", "0 0.3 0.4", "-0.4 0.1 0.2", "0.6 0 0.8")}
  {_joint("j3", "revolute", "b", "c", "0.2 -0.1 0.3", "0.5 -0.3 0.1", "0 0.6 0.8")}
  {_joint("weld", "fixed", "c", "tool", "0.1 0.1 0.1", "0.2 0.2 0.2", "1 0 0")}
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <transmission name="t2"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m2"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
</robot>"""


def test_prismatic_joint_and_gear_ratio() -> None:
    """A spatial chain with a prismatic joint, oblique axes, products of inertia, a welded tool, and rotor
    inertia through a gear ratio ρ ≠ 1 set in the context (ρ²·I_r on H's diagonal)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(SPATIAL_CHAIN_URDF, "urdf")
    plant.mutable_gravity_field().set_gravity_vector([0.3, -1.0, -9.81])
    plant.Finalize()
    context = plant.CreateDefaultContext()
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices()]
    assert len(actuators) == 2
    actuators[0].SetRotorInertia(context, 0.02)
    actuators[0].SetGearRatio(context, 3.0)
    actuators[1].SetRotorInertia(context, 0.5)
    chain = ChainConstants.From(plant, plant.GetFrameByName("tool"))
    assert list(chain.kinds) == [0, 1, 0]
    constants, why = read_dynamics_constants(plant, context, chain)
    assert constants is not None, why
    np.testing.assert_allclose(constants.rotor, [0.02 * 9.0, 0.5, 0.0], rtol=1e-15)
    assert constants.inertia[2, 0] == pytest.approx(1.7, rel=1e-15)  # c and the welded tool
    assert max_relative_error(plant, context, chain, constants, count=20, seed=5) <= TOLERANCE
