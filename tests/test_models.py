"""Generated planar n-link arms: same conventions and dynamics as models/four_link.urdf
(docs/frames-and-signs.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from rrc_drake import FOUR_LINK_URDF
from rrc_drake.models import planar_arm_urdf, write_planar_arm_urdf


def _plant(urdf: str | Path) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    if isinstance(urdf, Path):
        Parser(plant).AddModels(str(urdf))
    else:
        Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.Finalize()
    return plant


def _closed_form_H(theta: np.ndarray, length=1.0, mass=10.0) -> np.ndarray:
    """docs/frames-and-signs.md: H = Sᵀ[M_ab cos(φ_a − φ_b)]S for a chain of thin rods (length, mass: one or
    one per link).

    With c_a = L_a/2, I_a = m_a L_a²/12 and the mass beyond link a, μ_a = Σ_{k>a} m_k:
    M_aa = I_a + m_a c_a² + L_a² μ_a, M_ab = L_a (m_b c_b + L_b μ_b) for a < b.
    """
    n = theta.size
    L, m = np.broadcast_to(length, (n,)), np.broadcast_to(mass, (n,))
    c, inertia = L / 2, m * L**2 / 12
    beyond = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])
    M = np.empty((n, n))
    for a in range(n):
        M[a, a] = inertia[a] + m[a] * c[a] ** 2 + L[a] ** 2 * beyond[a]
        for b in range(a + 1, n):
            M[a, b] = M[b, a] = L[a] * (m[b] * c[b] + L[b] * beyond[b])
    S = np.tril(np.ones((n, n)))
    phi = S @ theta
    return S.T @ (M * np.cos(phi[:, None] - phi[None, :])) @ S


def test_four_links_equal_the_shipped_model() -> None:
    generated, shipped = _plant(planar_arm_urdf(4)), _plant(FOUR_LINK_URDF)
    cg, cs = generated.CreateDefaultContext(), shipped.CreateDefaultContext()
    assert generated.num_velocities() == shipped.num_velocities() == 4
    assert generated.num_actuators() == shipped.num_actuators() == 4
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v = rng.uniform(-np.pi, np.pi, 4), rng.normal(size=4)
        for plant, ctx in ((generated, cg), (shipped, cs)):
            plant.SetPositions(ctx, q)
            plant.SetVelocities(ctx, v)
        np.testing.assert_allclose(
            generated.CalcMassMatrix(cg), shipped.CalcMassMatrix(cs), rtol=1e-14, atol=1e-12
        )
        np.testing.assert_allclose(
            generated.CalcBiasTerm(cg), shipped.CalcBiasTerm(cs), rtol=1e-12, atol=1e-10
        )
        tips = [
            p.CalcPointsPositions(c, p.GetFrameByName("tip"), np.zeros(3), p.world_frame())
            for p, c in ((generated, cg), (shipped, cs))
        ]
        np.testing.assert_allclose(tips[0], tips[1], atol=1e-14)
    for plant in (generated, shipped):
        damping = [
            plant.get_joint(i).default_damping()
            for i in plant.GetJointIndices()
            if plant.get_joint(i).num_velocities()
        ]
        assert damping == [40.0] * 4


@pytest.mark.parametrize("n", [1, 7, 12])
def test_n_links_match_the_closed_form(n: int) -> None:
    plant = _plant(planar_arm_urdf(n))
    ctx = plant.CreateDefaultContext()
    assert plant.num_velocities() == plant.num_actuators() == n
    theta = np.random.default_rng(n).uniform(-np.pi, np.pi, n)
    plant.SetPositions(ctx, theta)
    np.testing.assert_allclose(plant.CalcMassMatrix(ctx), _closed_form_H(theta), rtol=1e-12, atol=1e-10)
    # Joints about (0, −1, 0): the tip at θ = 0 is (n, 0, 0), and θ̇_1 > 0 moves it toward +z.
    plant.SetPositions(ctx, np.zeros(n))
    tip = plant.GetFrameByName("tip")
    np.testing.assert_allclose(
        plant.CalcPointsPositions(ctx, tip, np.zeros(3), plant.world_frame())[:, 0], [n, 0, 0]
    )
    Jv = plant.CalcJacobianTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, tip, np.zeros(3), plant.world_frame(), plant.world_frame()
    )
    np.testing.assert_allclose(Jv[:, 0], [0, 0, n], atol=1e-14)


def test_only_the_tip_collides() -> None:
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    Parser(plant).AddModelsFromString(planar_arm_urdf(5, tip_radius=0.02), "urdf")
    plant.Finalize()
    counts = {
        plant.GetBodyByName(f"link{i}").name(): len(
            plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"link{i}"))
        )
        for i in range(1, 6)
    }
    assert counts == {"link1": 0, "link2": 0, "link3": 0, "link4": 0, "link5": 1}


def test_parameters_and_file(tmp_path: Path) -> None:
    path = write_planar_arm_urdf(
        3, tmp_path / "sub" / "three.urdf", link_length=0.5, link_mass=2.0, damping=5.0
    )
    plant = _plant(path)
    ctx = plant.CreateDefaultContext()
    theta = np.array([0.2, -0.4, 0.9])
    plant.SetPositions(ctx, theta)
    np.testing.assert_allclose(plant.CalcMassMatrix(ctx), _closed_form_H(theta, 0.5, 2.0), rtol=1e-12)
    assert plant.get_joint(plant.GetJointIndices()[-1]).default_damping() == 5.0
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="number of links"):
            planar_arm_urdf(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="link_length"):
        planar_arm_urdf(3, link_length=0.0)
    with pytest.raises(ValueError, match="damping"):
        planar_arm_urdf(3, damping=float("nan"))


def _joint_dampings(plant: MultibodyPlant) -> list[float]:
    return [
        plant.get_joint(i).default_damping()
        for i in plant.GetJointIndices()
        if plant.get_joint(i).num_velocities()
    ]


def test_per_link_lengths_masses_and_dampings() -> None:
    lengths, masses, dampings = [1.0, 0.7, 0.4, 0.25], [5.0, 3.0, 1.5, 0.5], [4.0, 3.0, 2.0, 0.0]
    plant = _plant(planar_arm_urdf(4, link_length=lengths, link_mass=masses, damping=dampings))
    ctx = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(ctx) == pytest.approx(sum(masses), rel=1e-15)
    assert [plant.GetBodyByName(f"link{i}").default_mass() for i in range(1, 5)] == masses
    assert _joint_dampings(plant) == dampings
    # Stretched out (θ = 0) the tip, at the end of the last link, is at x = Σ l_i.
    tip = plant.GetFrameByName("tip")
    plant.SetPositions(ctx, np.zeros(4))
    np.testing.assert_allclose(
        plant.CalcPointsPositions(ctx, tip, np.zeros(3), plant.world_frame())[:, 0], [sum(lengths), 0, 0]
    )
    np.testing.assert_allclose(
        plant.CalcMassMatrix(ctx), _closed_form_H(np.zeros(4), lengths, masses), rtol=1e-12, atol=1e-12
    )
    # Folded: each joint at the end of its parent link, the tip at the end of the last.
    theta = np.array([0.3, -1.1, 0.8, 2.0])
    plant.SetPositions(ctx, theta)
    phi = np.cumsum(theta)
    # A positive angle turns +x toward +z.
    expected = [np.dot(lengths, np.cos(phi)), 0.0, np.dot(lengths, np.sin(phi))]
    np.testing.assert_allclose(
        plant.CalcPointsPositions(ctx, tip, np.zeros(3), plant.world_frame())[:, 0], expected, atol=1e-14
    )
    np.testing.assert_allclose(
        plant.CalcMassMatrix(ctx), _closed_form_H(theta, lengths, masses), rtol=1e-12, atol=1e-12
    )
    # The tip sphere sits at the tip frame.
    builder = DiagramBuilder()
    scene_plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    Parser(scene_plant).AddModelsFromString(planar_arm_urdf(4, link_length=lengths), "urdf")
    scene_plant.Finalize()
    (geometry,) = scene_plant.GetCollisionGeometriesForBody(scene_plant.GetBodyByName("link4"))
    pose = scene_graph.model_inspector().GetPoseInFrame(geometry)
    np.testing.assert_array_equal(pose.translation(), [0.25, 0.0, 0.0])


def test_lists_of_equal_entries_give_the_scalar_text() -> None:
    assert planar_arm_urdf(
        4, link_length=[1.0] * 4, link_mass=[10.0] * 4, damping=[40] * 4
    ) == planar_arm_urdf(4)
    assert planar_arm_urdf(2, link_length=(0.5, 0.5), link_mass=np.array([2.0, 2.0])) == planar_arm_urdf(
        2, link_length=0.5, link_mass=2.0
    )
    assert "link lengths 1.0, 0.5 m, masses 3.0, 1.0 kg" in planar_arm_urdf(
        2, link_length=[1.0, 0.5], link_mass=[3.0, 1.0]
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (
            {"link_length": [1.0, 1.0]},
            r"link_length must be a number or a list of n = 3 numbers, got 2 entries",
        ),
        (
            {"link_length": [1.0] * 4},
            r"link_length must be a number or a list of n = 3 numbers, got 4 entries",
        ),
        ({"link_mass": []}, r"link_mass must be a number or a list of n = 3 numbers, got 0 entries"),
        ({"damping": [1.0, 2.0]}, r"damping must be a number or a list of n = 3 numbers, got 2 entries"),
        ({"link_length": "1.0"}, r"link_length must be a number or a list of n = 3 numbers, got '1.0'"),
        ({"link_length": None}, r"link_length must be a number or a list of n = 3 numbers, got None"),
        ({"link_length": [1.0, 0.0, 1.0]}, r"link_length\[1\] must be finite and > 0, got 0.0"),
        ({"link_mass": [1.0, 1.0, -2.0]}, r"link_mass\[2\] must be finite and > 0, got -2.0"),
        ({"link_mass": [1.0, float("inf"), 1.0]}, r"link_mass\[1\] must be finite and > 0, got inf"),
        ({"link_length": [1.0, "a", 1.0]}, r"link_length\[1\] must be finite and > 0, got 'a'"),
        ({"damping": [-1.0, 0.0, 1.0]}, r"damping\[0\] must be finite and ≥ 0, got -1.0"),
        ({"link_mass": -1}, r"link_mass must be finite and > 0, got -1"),
        ({"tip_radius": [0.01, 0.01, 0.01]}, r"tip_radius must be a number \[m\] > 0"),
        ({"tip_radius": 0.0}, r"tip_radius must be finite and > 0, got 0.0"),
    ],
)
def test_bad_per_link_arguments_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        planar_arm_urdf(3, **kwargs)
