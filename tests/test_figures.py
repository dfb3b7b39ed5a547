"""Figures (rrc_drake/figures/: planar.py, spatial.py, writers.py) and the animation camera
(rrc_drake/figures/animation.py), on short synthetic runs: valid PNGs, the planar/spatial dispatch, the
contact-loss intervals, axis limits from the arm's reach, range groups, and frame_camera on a live Meshcat for
a planar arm and the Panda."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from rrc_drake.figures.planar import (
    ArmPoints,
    contact_loss_intervals,
    is_planar_xz,
    manipulability_events,
    range_groups,
    reach_limits,
    scenario_caption,
)
from rrc_drake.figures.writers import PAPER_LABELS, write_scenario_figures
from rrc_drake.metrics import RunResult
from rrc_drake.scenario.loading import LoadScenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: θ*(0) of Simulation 2 (the maximizer of (29) from examples/sim2.yaml's start), as in docs/paper.md.
THETA_STAR = np.array([1.697136, -math.pi / 2, -0.252680, -math.pi / 2])
SIM1_THETA0 = np.array([math.pi / 3, -2 * math.pi / 3, 2 * math.pi / 3, -2 * math.pi / 3])


def scenario(name: str, duration: float):
    return dataclasses.replace(LoadScenario(filename=EXAMPLES / f"{name}.yaml"), duration=duration)


def synthetic_run(
    scn, controller: str, theta0: np.ndarray, n: int = 400, stop: float | None = None
) -> RunResult:
    """A run-shaped RunResult (the logged signals' names and shapes), without simulating: a small joint
    motion, a start-up transient, a ×20 larger WP, and (for "wp") 0.3 s without contact."""
    duration = scn.duration if stop is None else stop
    t = np.linspace(0.0, duration, n)
    k = len(theta0)
    frame = scn.task_frame
    scale = 20.0 if controller == "wp" else 1.0
    wave = np.sin(2 * np.pi * t / scn.duration)
    theta = theta0 + 0.05 * np.outer(wave, np.ones(k))
    P = np.full((n, frame.j), 10.0)
    if controller == "wp":
        P[(t > 0.5 * scn.duration) & (t < 0.5 * scn.duration + 0.3)] = 0.0
    signals = {
        "t": t,
        "theta": theta,
        "thetadot": np.gradient(theta, t, axis=0),
        "T": 30.0 * scale * (1.0 + 0.2 * wave[:, None]) * np.ones((n, k))
        + 100.0 * np.exp(-t / 0.02)[:, None],
        "E_p": 1e-4 * scale * np.outer(wave, np.ones(frame.l_p)),
        "E_o": 1e-3 * scale * np.outer(np.abs(wave) + 1e-3, np.ones(frame.l_o)),
        "E_f": (10.0 - P) + 0.05 * scale * wave[:, None] + 10.0 * np.exp(-t / 0.02)[:, None],
        "P": P,
        "P_d": np.full((n, frame.j), 10.0),
        "x_d": (scn.trajectory.x0[0] + 0.1 * (1 - np.cos(np.pi * t / scn.duration)))[:, None]
        * np.ones((1, frame.l_p)),
    }
    run = RunResult(scn.name, controller, np.asarray(theta0, dtype=float), signals)
    if stop is not None:
        run.terminated_early, run.stopped_at_s = "joint speed beyond limits.max_joint_speed", float(t[-1])
    return run


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    assert len(data) > 10_000, path


# ------------------------------------------------------------------------------------------------------------
# Helpers.


def test_contact_loss_intervals_on_synthetic_force():
    t = np.arange(0.0, 2.0, 0.01)
    P = np.full_like(t, 10.0)
    P[t < 0.05] = 0.0  # the first approach: before the settle time, not a loss of contact
    P[(t >= 0.5) & (t < 0.8)] = 0.0
    P[np.isclose(t, 1.2)] = 0.0  # a single sample
    P[t >= 1.9] = 0.0  # up to the end
    got = contact_loss_intervals(t, P, after=0.1)
    assert np.allclose(got, [(0.5, 0.79), (1.2, 1.2), (1.9, 1.99)])
    assert np.allclose(contact_loss_intervals(t, P[:, None], after=0.0)[0], (0.0, 0.04))
    assert contact_loss_intervals(t, np.full_like(t, 10.0), after=0.1) == []
    assert contact_loss_intervals(t, np.zeros((len(t), 0))) == []  # no force subspace


def test_range_groups_split_ranges_that_differ_by_ten():
    assert range_groups({"proposed": 0.5, "wp": 12.0}) == [["proposed"], ["wp"]]
    assert range_groups({"proposed": 0.5, "wp": 0.52}) == [["proposed", "wp"]]
    assert range_groups({"proposed": 0.2, "jt": 575.0, "wp": 0.21}) == [["proposed", "wp"], ["jt"]]


def test_reach_limits_contain_every_joint_point():
    scn = scenario("sim2", 2.5)
    arm = ArmPoints(scn)
    rng = np.random.default_rng(0)
    thetas = THETA_STAR + rng.uniform(-math.pi, math.pi, size=(50, 4))
    points = arm(thetas)[..., [0, 2]].reshape(-1, 2)
    reach = arm.reach(THETA_STAR)
    assert reach == pytest.approx(4.0)  # four 1 m links
    base = arm(THETA_STAR)[0, [0, 2]]
    (x0, x1), (z0, z1) = reach_limits(points, base, reach)
    assert np.all((points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= z0) & (points[:, 1] <= z1))
    # Never beyond the reach (plus the pad), and tight around a single pose.
    assert x0 >= base[0] - 1.07 * reach and x1 <= base[0] + 1.07 * reach
    pose = arm(THETA_STAR)[:, [0, 2]]
    (x0, x1), (z0, z1) = reach_limits(pose, base, reach)
    assert x1 - x0 < np.ptp(pose[:, 0]) + 0.13 * reach and z1 - z0 < np.ptp(pose[:, 1]) + 0.13 * reach


def test_planar_spatial_dispatch():
    assert is_planar_xz(scenario("sim1a", 1.0), SIM1_THETA0)
    panda = scenario("panda_table", 1.0)
    assert not is_planar_xz(panda, np.asarray(panda.theta0, dtype=float))


def test_captions_name_the_paper_simulations():
    assert scenario_caption(scenario("sim1a", 1.0)) == "Simulation 1 (A₀ = 0.5, ω = 0.25)"
    assert scenario_caption(scenario("sim1b", 1.0)) == "Simulation 1 (A₀ = 0.8, ω = 1.25)"
    assert scenario_caption(scenario("sim2", 1.0)).startswith("Simulation 2 (A₀ = 0.8, ω = 1.25; ρ = 0.1")
    assert "circle r = 5 cm" in scenario_caption(scenario("panda_table", 1.0))


def test_manipulability_events():
    t = np.linspace(0, 2, 21)
    w_max = np.where(t < 1.5, 2.0, 2.0 - (t - 1.5))
    w = {"proposed": np.where(t < 1.0, 2.0, 1.9), "wp": np.full_like(t, 2.0)}
    events = manipulability_events(t, w_max, w)
    assert [who for who, _ in events] == ["w_max", "proposed"]
    assert np.allclose([te for _, te in events], [1.6, 1.0])


def test_the_paper_measure_is_labelled_honestly():
    """At θ*(0) the absolute-angle measure is 2 and eq. (28) with the joint-angle Jacobian 4.00 (the
    labels of Fig. 3d)."""
    from rrc_drake.diagrams.initial_pose import scenario_kinematics
    from rrc_drake.objectives import Manipulability, SerialChainKinematics

    state = SerialChainKinematics(scenario_kinematics(scenario("sim2", 1.0))).evaluate(THETA_STAR)
    assert Manipulability("absolute").evaluate(state, order=0).G == pytest.approx(2.0, abs=1e-6)
    assert Manipulability("joint").evaluate(state, order=0).G == pytest.approx(4.0, abs=5e-3)


# ------------------------------------------------------------------------------------------------------------
# Figures.


def test_planar_figures_write_pngs(tmp_path):
    scn = scenario("sim2", 2.5)
    runs = {name: synthetic_run(scn, name, THETA_STAR) for name in scn.controllers}
    t_max = runs["proposed"].t[::20]
    for run in runs.values():  # the manipulability signals reproduce.run_scenario adds
        run.signals["w"] = 2.0 - 0.1 * (run.t / run.t[-1]) ** 2
        run.signals["w_max_t"], run.signals["w_max"] = t_max, 2.0 - 0.05 * (t_max / t_max[-1]) ** 2
    write_scenario_figures(scn, runs, tmp_path, PAPER_LABELS["sim2"])
    written = {p.name for p in tmp_path.glob("*.png")}
    assert written == {
        "fig3a_sim2_configurations.png",
        "fig3b_sim2_force_error.png",
        "fig3c_sim2_torque_norm.png",
        "fig3d_sim2_manipulability.png",
        "sim2_position_error.png",
    }
    for name in written:
        assert_png(tmp_path / name)


def test_planar_figures_of_a_stopped_run(tmp_path):
    scn = scenario("sim1b", 2.5)
    runs = {
        "proposed": synthetic_run(scn, "proposed", SIM1_THETA0),
        "wp": synthetic_run(scn, "wp", SIM1_THETA0, stop=1.0),
    }
    write_scenario_figures(scn, runs, tmp_path)
    for kind in ("configurations", "force_error", "torque_norm", "position_error"):
        assert_png(tmp_path / f"sim1b_{kind}.png")


def test_spatial_figures_write_pngs(tmp_path):
    scn = scenario("panda_table", 1.0)
    theta0 = np.asarray(scn.theta0, dtype=float)
    runs = {name: synthetic_run(scn, name, theta0, n=200) for name in ("proposed", "wp")}
    runs["jt"] = synthetic_run(scn, "jt", theta0, n=100, stop=0.6)
    runs["jt"].signals["theta"] = runs["jt"].signals["theta"] + np.linspace(0, 2, 100)[:, None]  # diverging
    write_scenario_figures(scn, runs, tmp_path)
    kinds = (
        "tip_path",
        "contact_force",
        "orientation_error",
        "position_error",
        "joint_excursion",
        "torque_limits",
    )
    assert {p.name for p in tmp_path.glob("*.png")} == {f"panda_table_{k}.png" for k in kinds}
    for kind in kinds:
        assert_png(tmp_path / f"panda_table_{kind}.png")


# ------------------------------------------------------------------------------------------------------------
# The animation camera.


@pytest.fixture(scope="module")
def meshcat():
    from pydrake.geometry import Meshcat

    return Meshcat()  # localhost only


def test_frame_camera_planar_and_panda(meshcat):
    from rrc_drake.figures.animation import DESIRED_PATH, frame_camera, planar_view, spatial_view

    scn = scenario("sim1b", 2.5)
    run = synthetic_run(scn, "wp", SIM1_THETA0, n=100)
    frame_camera(meshcat, scn, SIM1_THETA0)  # before a run: θ(0) and the desired path
    frame_camera(meshcat, scn, SIM1_THETA0, run.signals["theta"], x_d=run.signals["x_d"])
    assert meshcat.HasPath(DESIRED_PATH)
    html = meshcat.StaticHtml()
    assert "<html" in html.lower()
    center, half_w, half_h = planar_view(scn, SIM1_THETA0, run.signals["theta"])
    points = ArmPoints(scn)(run.signals["theta"])[..., [0, 2]].reshape(-1, 2)
    assert np.all(np.abs(points - center) <= [half_w, half_h])  # the window frames every pose

    panda = scenario("panda_table", 1.0)
    theta0 = np.asarray(panda.theta0, dtype=float)
    meshcat.Delete()
    frame_camera(meshcat, panda, theta0)
    assert meshcat.HasPath(DESIRED_PATH)
    camera, target = spatial_view(panda, theta0)
    arm = ArmPoints(panda)(theta0)
    assert np.linalg.norm(camera - target) > np.linalg.norm(arm.max(axis=0) - arm.min(axis=0))
    assert camera[2] > target[2]  # from above


def test_browser_check_rejects_a_blank_page(tmp_path):
    """examples/check_browser.py's test of a screenshot: a blank page fails, a drawn one passes."""
    import matplotlib.pyplot as plt

    spec = importlib.util.spec_from_file_location("check_browser", EXAMPLES / "check_browser.py")
    check_browser = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(check_browser)
    blank, drawn = tmp_path / "blank.png", tmp_path / "drawn.png"
    fig = plt.figure(figsize=(4, 3))
    fig.savefig(blank)
    fig.gca().plot([0, 1], [0, 1], lw=20)
    fig.savefig(drawn)
    plt.close(fig)
    assert "blank" in check_browser.check(blank)
    assert check_browser.check(drawn) == ""
    assert check_browser.check(tmp_path / "missing.png") == "no screenshot written"
