"""``rrc-drake pose``: θ(0) for a tool pose, with its task coordinates, the wall gap and what the gains act on
there (each row group's inertia Λ, the self-motion's, and the largest velocity gain the sample allows:
:mod:`rrc_drake.checks.gain_advice`, docs/any-arm.md step 7)."""

from __future__ import annotations

import numpy as np

from rrc_drake.console import shown
from rrc_drake.diagrams.initial_pose import solve_tool_pose
from rrc_drake.plant.arm_model import TIP_FRAME_NAME
from rrc_drake.scenario.errors import ScenarioError
from rrc_drake.scenario.schema import ToolPose


def print_tool_pose(path: str, tool_position: list[float], tool_rpy: list[float], seed: list[float]) -> int:
    """``rrc-drake pose``: θ for a tool pose on the scenario's arm, its task coordinates and the wall gap.

    The scenario supplies the plant, its tip, the task frame and the wall (its own theta0 is not used, so a
    wrong θ(0) there does not stop this). Prints a ``theta0: [...]`` line to paste into the file.

    Raises:
        ScenarioError: a bad scenario or model names, or a pose that no θ within the limits reaches.
    """
    from rrc_drake.checks.input import check_model
    from rrc_drake.kinematics import TaskKinematics
    from rrc_drake.plant.arm_and_wall import MakeControllerPlant
    from rrc_drake.scenario.schema import wall_surface_coordinates

    scenario, _ = check_model(path)  # the file's own θ(0) is not used
    pose = ToolPose(list(tool_position), list(tool_rpy), list(seed))
    for name, v in (("--tool-position", pose.tool_position), ("--tool-rpy", pose.tool_rpy), ("--seed", seed)):
        if not np.all(np.isfinite(v)):
            raise ScenarioError(f"{name} must be finite numbers, got {shown(v)}")
    plant = MakeControllerPlant(scenario.plant)
    theta = solve_tool_pose(plant, pose)
    kin = TaskKinematics(plant, TIP_FRAME_NAME, scenario.task_frame, theta)
    sample = kin.evaluate(theta)
    frame, wall = scenario.task_frame, scenario.plant.wall
    gap = float(wall.unit_normal @ (sample.p_WE - np.asarray(wall.point, dtype=float)))
    print("theta0: [" + ", ".join(f"{v:.12g}" for v in theta) + "]")
    print(
        f"  # tip point E at {shown(sample.p_WE)} m in world"
        + (f", rpy {shown(pose.tool_rpy)}" if pose.tool_rpy else "")
    )
    rows = [f"x{i + 1}" for i in range(frame.l_p)] + [f"o{i + 1}" for i in range(frame.l_o)]
    rows += [f"z{i + 1}" for i in range(frame.j)]
    coordinates = ", ".join(f"{r} = {v:.6g}" for r, v in zip(rows, sample.y, strict=True))
    print(f"  # task coordinates y_C (x: position [m], o: orientation [rad], z: force [m]): {coordinates}")
    if frame.j:
        print(f"  # wall surface at z = {shown(wall_surface_coordinates(scenario))} m")
    print(f"  # distance of E from the wall surface along its normal: {gap:.6g} m (> 0: off the wall)")
    print_gain_advice(scenario, plant, kin, theta)
    return 0


#: The units of each row group's inertia and velocity gain.
UNITS = {"position": ("kg", "N·s/m"), "orientation": ("kg·m²", "N·m·s/rad"), "force": ("kg", "N·s/m")}


def _joint_names(plant) -> dict[int, str]:
    return {
        plant.get_joint(i).velocity_start(): plant.get_joint(i).name()
        for i in plant.GetJointIndices()
        if plant.get_joint(i).num_velocities() == 1
    }


def print_gain_advice(scenario, plant, kin, theta: np.ndarray) -> None:
    """What the gains act on at θ, from the plant's dynamics (advice, not the model-free controller):

    - per row group of the task frame (position x, orientation o, force z rows), the eigenvalues of
      Λ = (J_s H⁻¹ J_sᵀ)⁻¹ and the largest velocity gain (K_vp; the force law's K_vf) that the controller
      period h allows, K_max = b·coth(b h / 2m) over Λ's eigendirections (2m/h without joint damping);
    - the self-motion's inertia Nᵀ H N (N: the null space of J) and the joint that moves most in it;
    - for each controller of map (18), the bound on its constraint law's K_vp through (∂g/∂θ) N, with the
      null-space basis it runs with.

    :mod:`rrc_drake.checks.gain_advice` has the derivation; the bound leaves out the coupling between the
    laws, the sensors' delay and the wall, which the stability check of ``simulate`` computes.
    """
    from rrc_drake.checks.gain_advice import gain_advice, joint_damping, self_motion
    from rrc_drake.diagrams.loop_parts import MakeNullSpace, MakeObjective, null_space_choice
    from rrc_drake.objectives import OptimalityConstraint
    from rrc_drake.plant.arm_model import set_arm_parameters

    context = plant.CreateDefaultContext()
    set_arm_parameters(plant, context, scenario.plant)
    plant.SetPositions(context, theta)
    H = plant.CalcMassMatrix(context)
    D = joint_damping(plant)
    J = kin.evaluate(theta).J
    frame = scenario.task_frame
    l_p, l_o = frame.l_p, frame.l_o
    rows = {
        "position": slice(0, l_p),
        "orientation": slice(l_p, l_p + l_o),
        "force": slice(l_p + l_o, l_p + l_o + frame.j),
    }
    h = min(c.period for c in scenario.controllers.values())
    print(
        f"  # what the gains act on at this θ (the plant's H and joint damping; the bound for a sample of "
        f"h = {h:g} s: docs/any-arm.md, step 7):"
    )
    for a in gain_advice(J, H, D, rows, h):
        mass, gain = UNITS[a.subspace]
        name = "K_vf" if a.subspace == "force" else "K_vp"
        print(
            f"  #   {a.subspace} rows: Λ eigenvalues {shown(a.inertia)} {mass} (joint damping along them "
            f"{shown(a.damping)}): {name} < {a.max_velocity_gain:.3g} {gain}"
        )
    N, NHN = self_motion(J, H)
    if N.shape[1]:
        w, U = np.linalg.eigh(0.5 * (NHN + NHN.T))
        dq = N @ U[:, 0]
        i = int(np.argmax(np.abs(dq)))
        print(
            f"  #   self-motion (r = {N.shape[1]}): NᵀHN eigenvalues {shown(w)} kg·m² per rad; the lightest "
            f"moves joint {i + 1} ({_joint_names(plant).get(i, '?')}) most ({100 * abs(dq[i]):.0f} %)"
        )
    for name, config in scenario.controllers.items():
        if config.kind != "paper" or config.map != "constrained" or not N.shape[1]:
            continue
        objective = MakeObjective(config, kin, theta)
        basis = MakeNullSpace(config, kin, theta)
        dg = OptimalityConstraint(kin, objective, null_space=basis)(theta)[1]
        (a,) = gain_advice(J, H, D, {}, config.period, dg_dtheta=dg, rho=config.rho)
        chosen = null_space_choice(config, kin, theta)
        print(
            f"  #   controllers.{name}.constraint ((18), ρ = {config.rho:g}, null space "
            f"{config.null_space}: the {chosen['null_space_basis']} basis): Λ_c eigenvalues "
            f"{shown(a.inertia)} (per unit of ψ = A ∂G/∂θ): "
            f"controllers.{name}.constraint.K_vp.initial < {a.max_velocity_gain:.3g}"
        )
