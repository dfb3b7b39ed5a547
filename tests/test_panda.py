"""The Franka Panda from example-robot-data (examples/panda_table.yaml): finding and completing the model,
the before_finalize hook, and the table task's bounds on a shortened run."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from rrc_drake.cli import main
from rrc_drake.diagrams.closed_loop import MakeClosedLoop
from rrc_drake.metrics import compute_metrics
from rrc_drake.plant.arm_and_wall import AddArmAndWall, MakeControllerPlant, PlantConfig, TipConfig
from rrc_drake.plant.arm_model import TIP_FRAME_NAME, BaseConfig, plant_effort_limits, resolve_model_file
from rrc_drake.scenario.loading import LoadScenario
from rrc_drake.scenario.schema import FAST_SIMULATOR
from rrc_drake.simulation.simulate import simulate_closed_loop

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PANDA_YAML = EXAMPLES / "panda_table.yaml"
URDF_DIR = "package://example-robot-data/robots/panda_description/urdf/"
PANDA_URDF = URDF_DIR + "panda.urdf"
PANDA_COLLISION_URDF = URDF_DIR + "panda_collision.urdf"
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


def panda_config(model_file: str = PANDA_COLLISION_URDF, **fields) -> PlantConfig:
    fields.setdefault("locked_joints", list(FINGERS))
    return PlantConfig(
        model_file=model_file,
        tip=TipConfig(frame="panda_hand_tcp", radius=0.005),
        gravity=[0.0, 0.0, -9.81],
        **fields,
    )


def random_poses(plant, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return [rng.uniform(lo, hi) for _ in range(count)]


def tip_position(plant, context) -> np.ndarray:
    return plant.CalcRelativeTransform(
        context, plant.world_frame(), plant.GetFrameByName(TIP_FRAME_NAME)
    ).translation()


# ----------------------------------------------------------------------------------------------------------
# 7. The model from the ecosystem
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("url", [PANDA_URDF, PANDA_COLLISION_URDF])
def test_package_urls_resolve_to_files(url):
    path = resolve_model_file(url)
    assert path.is_file() and path.name == url.rsplit("/", 1)[1]
    assert "example-robot-data" in str(path) and path.read_text().lstrip().startswith("<?xml")


BAD_URLS = {
    "unknown package": "package://no-such-package/robots/arm.urdf",
    "missing file": URDF_DIR + "panda_nonexistent.urdf",
}


@pytest.mark.parametrize("case", list(BAD_URLS))
def test_bad_package_urls_name_the_field(case):
    url = BAD_URLS[case]
    with pytest.raises(ValueError, match=r"^plant\.model_file") as info:
        resolve_model_file(url)
    message = str(info.value)
    assert repr(url) in message and "known packages" in message and "example-robot-data" in message
    if case == "unknown package":
        assert "no-such-package" in message.split(repr(url), 1)[1]  # Drake's reason names the package


@pytest.mark.parametrize("case", list(BAD_URLS))
def test_cli_bad_model_url_exits_2_with_one_line(tmp_path, capsys, case):
    path = tmp_path / "bad_url.yaml"
    path.write_text(PANDA_YAML.read_text().replace(PANDA_COLLISION_URDF, BAD_URLS[case]))
    assert BAD_URLS[case] in path.read_text()
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("rrc-drake: error:") and "plant.model_file" in err and BAD_URLS[case] in err
    assert "Traceback" not in err
    assert not out.exists()


def test_panda_urdf_link_collisions_are_refused_naming_the_links():
    """panda.urdf's collision meshes are .stl, which Drake's point contact cannot use: with
    plant.link_collisions the error names the links and the remedy (without: tests/test_model_geometry.py)."""
    with pytest.raises(ValueError, match=r"^plant\.link_collisions") as info:
        AddArmAndWall(DiagramBuilder(), panda_config(PANDA_URDF, link_collisions=True))
    assert "'panda_link1' (link1.stl)" in str(info.value) and "convex .obj" in str(info.value)


def test_panda_urdf_refusal_leaves_the_builder_empty():
    """AddArmAndWall's contract: "Nothing is added to ``builder`` then" (a later Build() would abort on the
    duplicate names 'plant' and 'scene_graph' if the caller retried with another model)."""
    builder = DiagramBuilder()
    with pytest.raises(ValueError, match=r"plant\.link_collisions"):
        AddArmAndWall(builder, panda_config(PANDA_URDF, link_collisions=True))
    assert [system.get_name() for system in builder.GetSystems()] == []


def test_panda_and_panda_collision_have_the_same_dynamics():
    """The same kinematics and inertia: H(θ), G(θ) and the tip agree at random poses (measured: bitwise;
    bound 1e-12 relative)."""
    visual = MakeControllerPlant(panda_config(PANDA_URDF))
    collision = MakeControllerPlant(panda_config(PANDA_COLLISION_URDF))
    contexts = visual.CreateDefaultContext(), collision.CreateDefaultContext()
    for q in random_poses(collision, np.random.default_rng(0), 5):
        values = []
        for plant, context in zip((visual, collision), contexts, strict=True):
            plant.SetPositions(context, q)
            values.append(
                (
                    plant.CalcMassMatrix(context),
                    plant.CalcGravityGeneralizedForces(context),
                    tip_position(plant, context),
                )
            )
        (H_a, g_a, p_a), (H_b, g_b, p_b) = values
        np.testing.assert_allclose(H_a, H_b, rtol=0, atol=1e-12 * np.abs(H_b).max())
        np.testing.assert_allclose(g_a, g_b, rtol=0, atol=1e-12 * np.abs(g_b).max())
        np.testing.assert_allclose(p_a, p_b, rtol=0, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(H_b) > 0) and np.linalg.norm(g_b) > 1.0


def test_locked_fingers_give_seven_joints():
    locked = MakeControllerPlant(panda_config())
    free = MakeControllerPlant(panda_config(locked_joints=[]))
    assert free.num_velocities() == free.num_positions() == 9
    assert locked.num_velocities() == locked.num_positions() == 7 and locked.num_actuators() == 7
    joints = [locked.get_joint(i) for i in locked.GetJointIndices() if locked.get_joint(i).num_velocities()]
    assert sorted(j.name() for j in joints) == [f"panda_joint{i}" for i in range(1, 8)]
    # The fingers are welded at their default position: the tip is where the unlocked arm's is at 0 finger
    # travel.
    q = np.array([0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.6])
    c_locked, c_free = locked.CreateDefaultContext(), free.CreateDefaultContext()
    locked.SetPositions(c_locked, q)
    free.SetPositions(c_free, np.concatenate([q, free.GetDefaultPositions()[7:]]))
    np.testing.assert_allclose(tip_position(locked, c_locked), tip_position(free, c_free), atol=1e-14)


def test_free_base_is_welded_at_plant_base():
    """The Panda's URDF has no world link: its root is welded at plant.base. A pure offset moves the tip by
    it; a pose X_WB moves it to X_WB·p."""
    home = MakeControllerPlant(panda_config())
    xyz = [0.3, -0.2, 0.5]
    shifted = MakeControllerPlant(panda_config(base=BaseConfig(xyz=xyz)))
    X_WB = RigidTransform(RollPitchYaw([0.1, -0.2, 0.7]), [0.3, -0.2, 0.5])
    posed = MakeControllerPlant(panda_config(base=BaseConfig(xyz=xyz, rpy=[0.1, -0.2, 0.7])))
    contexts = [p.CreateDefaultContext() for p in (home, shifted, posed)]
    for q in random_poses(home, np.random.default_rng(1), 3):
        for plant, context in zip((home, shifted, posed), contexts, strict=True):
            plant.SetPositions(context, q)
        p_home = tip_position(home, contexts[0])
        np.testing.assert_allclose(tip_position(shifted, contexts[1]) - p_home, xyz, atol=1e-14)
        np.testing.assert_allclose(tip_position(posed, contexts[2]), X_WB.multiply(p_home), atol=1e-14)


def test_bad_locked_joint_names_the_field():
    with pytest.raises(ValueError, match=r"plant\.locked_joints") as info:
        MakeControllerPlant(panda_config(locked_joints=["panda_finger_joint1", "panda_finger_joint9"]))
    assert "'panda_finger_joint9'" in str(info.value) and "panda_joint7" in str(info.value)
    builder = DiagramBuilder()
    with pytest.raises(ValueError, match=r"plant\.locked_joints"):
        AddArmAndWall(builder, panda_config(locked_joints=["panda_finger_joint9"]))
    assert len(builder.GetSystems()) == 0


# ----------------------------------------------------------------------------------------------------------
# 8. The before_finalize hook
# ----------------------------------------------------------------------------------------------------------


def test_before_finalize_adds_a_welded_body():
    calls = []
    X_WO = RigidTransform(RollPitchYaw([0.0, 0.0, 0.4]), [0.6, 0.1, 0.2])

    def add_obstacle(plant, scene_graph, instance):
        calls.append((plant.is_finalized(), scene_graph, instance))
        obstacles = plant.AddModelInstance("obstacles")
        body = plant.AddRigidBody("obstacle", obstacles, SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
        plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WO)

    builder = DiagramBuilder()
    arm = AddArmAndWall(builder, panda_config(), before_finalize=add_obstacle)
    assert len(calls) == 1
    finalized, scene_graph, instance = calls[0]
    assert finalized is False and arm.plant.is_finalized()
    assert scene_graph is arm.scene_graph and instance == arm.model_instance
    assert arm.plant.HasBodyNamed("obstacle") and arm.plant.num_velocities() == 7  # welded: no new dof
    context = arm.plant.CreateDefaultContext()
    X = arm.plant.EvalBodyPoseInWorld(context, arm.plant.GetBodyByName("obstacle"))
    assert X.IsNearlyEqualTo(X_WO, 1e-14)
    np.testing.assert_array_equal(arm.effort_limits, [87.0] * 4 + [12.0] * 3)


# ----------------------------------------------------------------------------------------------------------
# 9. The Panda table task
# ----------------------------------------------------------------------------------------------------------


def _panda_scenario(duration: float, fast: bool = True):
    scenario = LoadScenario(filename=PANDA_YAML)
    scenario = dataclasses.replace(scenario, duration=duration, settle_time=0.5)
    if fast:  # as rrc_drake.reproduce.run_scenario builds the fused configuration
        simulator = dataclasses.replace(FAST_SIMULATOR, log_period=scenario.simulator.log_period)
        scenario = dataclasses.replace(scenario, simulator=simulator)
    return scenario


def test_panda_table_bounds_on_a_shortened_run():
    """The issue's bounds after 0.5 s of a 1 s run (fused, fast simulator). Measured: max|E_p| 2.1e-4 m
    (bound 1e-3), max|E_o| 1.6e-3 rad (0.01), max|E_f| 0.39 N (1), joint excursion 0.12 rad (0.5), no
    saturation, no loss of contact."""
    scenario = _panda_scenario(1.0)
    run = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
    assert not run.terminated_early and run.sim_time_s == pytest.approx(1.0)
    limits = plant_effort_limits(MakeControllerPlant(scenario.plant))
    metrics = compute_metrics(run, settle_time=0.5, effort_limits=limits)
    assert metrics["num_joints"] == 7
    assert metrics["max_abs_Ep_after_0.5s"] <= 1e-3
    assert metrics["max_abs_Eo_after_0.5s"] <= 0.01
    assert metrics["max_abs_Ef_after_0.5s"] <= 1.0
    assert metrics["max_joint_excursion_rad"] <= 0.5
    assert metrics["saturated_fraction"] == 0.0
    assert metrics["contact_lost_s_after_0.5s"] == 0.0
    # The bounds are not met trivially: the circle has started (x_d moved), the table is pressed.
    s = run.signals
    assert np.linalg.norm(s["x_d"][-1] - s["x_d"][0]) > 0.02
    assert metrics["min_P_after_0.5s"] > 9.0
    assert s["E_f"][0, 0] == pytest.approx(10.0, abs=1e-9)


def test_panda_fused_equals_modular():
    """Map (18) with the posture objective and the projected null space ('auto' at this pose, see
    tests/test_spatial.py::test_auto_null_space_choice): to 1e-12 over 0.05 s."""
    scenario = _panda_scenario(0.05)
    config = scenario.controllers["proposed"]
    assert (config.map, config.objective, config.null_space) == ("constrained", "posture", "auto")
    modular = simulate_closed_loop(MakeClosedLoop(scenario, "proposed"), scenario)
    fused = simulate_closed_loop(MakeClosedLoop(scenario, "proposed", fused=True), scenario)
    assert len(fused.signals["t"]) == 51
    np.testing.assert_array_equal(fused.signals["t"], modular.signals["t"])
    for key in ("state", "T", "F", "y", "P", "E_p", "E_o", "E_f", "adaptive_state", "psi", "F_c"):
        # to rounding: the compiled step's products are loops, not BLAS, and it reads P from τ_c
        scale = max(1.0, float(np.abs(modular.signals[key]).max()))
        np.testing.assert_allclose(
            fused.signals[key], modular.signals[key], rtol=0, atol=1e-12 * scale, err_msg=key
        )
    assert np.abs(modular.signals["psi"]).max() > 0.0  # the constraint moved


@pytest.mark.parametrize("fused", [False, True], ids=["modular", "fused"])
def test_panda_model_free_controllers_never_read_the_dynamics(forbid_dynamics, fused):
    """docs/paper.md on the Panda under gravity: 'proposed' (18) and 'jt' (16) run without H, C(q,v)v, gravity
    or damping; the same controller with gravity_compensation fails under the same patch."""
    scenario = _panda_scenario(0.02)
    forbid_dynamics()
    for controller in ("proposed", "jt"):
        run = simulate_closed_loop(MakeClosedLoop(scenario, controller, fused=fused), scenario)
        assert not run.terminated_early and run.sim_time_s == pytest.approx(0.02)
        assert abs(run.signals["E_f"][-1, 0]) < 10.0  # the force loop is pushing
    compensated = dataclasses.replace(scenario.controllers["jt"], gravity_compensation=True)
    scenario.controllers["jt_gravity"] = compensated
    with pytest.raises(AssertionError, match="dynamic model"):
        simulate_closed_loop(MakeClosedLoop(scenario, "jt_gravity", fused=fused), scenario)
