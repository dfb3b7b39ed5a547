"""The constants of the compiled dynamics kernel (:func:`rrc_drake.kernels.dynamics.dynamics_terms`), read
off the controller plant and its context once, so that the fast step gets H, V_cc, G without Drake.

:func:`read_dynamics_constants` returns them, or None and the reason when the kernel does not cover the plant
(then the caller keeps Drake's queries, :meth:`~rrc_drake.systems.maps.ControllerModel.terms`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context

from rrc_drake.kernels.dynamics import dynamics_terms
from rrc_drake.kinematics import ChainConstants


@dataclass
class DynamicsConstants:
    """The bodies of the chain for the dynamics kernel (its module docstring for the layout)."""

    inertia: np.ndarray  # (n, 10) [m, m c, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz] about C_i's origin, in C_i
    rotor: np.ndarray  # (n,) the actuators' reflected inertia [kg·m²] (ρ²·I_r)
    gravity: np.ndarray  # (3,) the gravity vector in W [m/s²]

    def terms(
        self, chain: ChainConstants, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H (n×n), V_cc (n,), G (n,)) at θ = q, θ̇ = v (allocating; :meth:`evaluate` writes in place)."""
        n = self.rotor.shape[0]
        H, V_cc, G = np.empty((n, n)), np.empty(n), np.empty(n)
        self.evaluate(
            chain, np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float), H, V_cc, G
        )
        return H, V_cc, G

    def evaluate(
        self,
        chain: ChainConstants,
        q: np.ndarray,
        v: np.ndarray,
        H: np.ndarray,
        V_cc: np.ndarray,
        G: np.ndarray,
    ) -> None:
        """H, V_cc, G at θ = q, θ̇ = v (C-contiguous float arrays) into the given arrays: one kernel call."""
        dynamics_terms(
            q, v, chain.X_pre, chain.axes, chain.kinds, chain.X_post, self.inertia, self.rotor, self.gravity,
            H, V_cc, G,
        )  # fmt: skip


def _moving_joints(plant: MultibodyPlant) -> list:
    return sorted(
        (plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).num_velocities()),
        key=lambda j: j.velocity_start(),
    )


def read_dynamics_constants(
    plant: MultibodyPlant, context: Context, chain: ChainConstants | None, check: bool = True
) -> tuple[DynamicsConstants | None, str]:
    """The kernel's constants for ``plant`` in ``context`` (the controller plant's own context, after its
    ``configure``: its masses, inertias, rotor inertias count), or (None, why not).

    Covered: a fixed-base serial chain of revolute and prismatic joints (``chain``, the serial-chain
    kernel's constants) whose every body is welded either to the world or to one joint's child body (locked
    joints, a hand, a payload); the actuators' reflected inertia ρ²·I_r. Refused: no chain constants, bodies
    off the chain (a branch, a floating body), a kinematic parameter of the context that differs from the
    chain's (they were read in a default context), an invalid inertia, and, with ``check``, any disagreement
    with Drake at a few random states (more than 1e-9 relative to each term's size).
    """
    if chain is None:
        return None, "no serial-chain constants (the kinematics use Drake)"
    n = chain.kinds.shape[0]
    joints = _moving_joints(plant)
    if plant.num_positions() != n or plant.num_velocities() != n or len(joints) != n:
        return None, f"the plant has {plant.num_velocities()} velocities, the chain {n} joints"
    world = plant.world_body()
    covered = {b.index() for b in plant.GetBodiesWeldedTo(world)} | {world.index()}
    previous = plant.world_frame()
    inertia = np.zeros((n, 10))
    for i, joint in enumerate(joints):
        X_pre = plant.CalcRelativeTransform(context, previous, joint.frame_on_parent()).GetAsMatrix4()
        X_post = joint.frame_on_child().CalcPoseInBodyFrame(context).inverse().GetAsMatrix4()
        same = np.allclose(X_pre, chain.X_pre[i], rtol=0, atol=1e-12)
        if not (same and np.allclose(X_post, chain.X_post[i], rtol=0, atol=1e-12)):
            return None, f"joint {joint.name()!r}: the context's frame poses differ from the chain's"
        body = joint.child_body()
        group = [b.index() for b in plant.GetBodiesWeldedTo(body)] or [body.index()]
        if covered & set(group):
            return None, f"body {body.name()!r} is welded to another link of the chain"
        covered |= set(group)
        M = plant.CalcSpatialInertia(context, body.body_frame(), group)
        if M.IsNaN() or not M.IsPhysicallyValid():
            return None, f"body {body.name()!r}: its spatial inertia is not valid"
        I = M.CalcRotationalInertia().CopyToFullMatrix3()
        m = M.get_mass()
        inertia[i, 0] = m
        inertia[i, 1:4] = m * M.get_com()
        inertia[i, 4:] = I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]
        previous = body.body_frame()
    bodies = (plant.get_body(BodyIndex(b)) for b in range(plant.num_bodies()))
    missing = [b.name() for b in bodies if b.index() not in covered]
    if missing:
        return None, f"bodies off the serial chain: {', '.join(missing)}"
    column = {int(joint.index()): i for i, joint in enumerate(joints)}
    rotor = np.zeros(n)
    for a in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(a)
        rotor[column[int(actuator.joint().index())]] += actuator.calc_reflected_inertia(context)
    gravity = np.array(plant.gravity_field().gravity_vector(), dtype=float)
    constants = DynamicsConstants(np.ascontiguousarray(inertia), rotor, gravity)
    if check:
        error = max_relative_error(plant, context, chain, constants, count=3)
        if not error <= 1e-9:
            return None, f"the kernel disagrees with Drake ({error:.3g} relative)"
    return constants, ""


def max_relative_error(
    plant: MultibodyPlant,
    context: Context,
    chain: ChainConstants,
    constants: DynamicsConstants,
    count: int = 10,
    seed: int = 0,
) -> float:
    """The largest error of the kernel's H, V_cc, G against Drake's (CalcMassMatrix, CalcBiasTerm,
    −CalcGravityGeneralizedForces) at ``count`` random states, each relative to the term's largest entry
    (floored at 1e-6; a clone of ``context`` is used)."""
    ctx = context.Clone()
    rng = np.random.default_rng(seed)
    n = chain.kinds.shape[0]
    worst = 0.0
    for _ in range(count):
        q, v = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n)
        plant.SetPositionsAndVelocities(ctx, np.concatenate((q, v)))
        reference = (
            plant.CalcMassMatrix(ctx),
            plant.CalcBiasTerm(ctx),
            -plant.CalcGravityGeneralizedForces(ctx),
        )
        for mine, drake in zip(constants.terms(chain, q, v), reference, strict=True):
            scale = max(float(np.max(np.abs(drake))), 1e-6)  # a term that is zero (G, planar): absolute
            worst = max(worst, float(np.max(np.abs(mine - drake))) / scale)
    return worst
