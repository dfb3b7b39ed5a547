"""The motors behind the joints: their inertia reflected through the gears (``plant.reflected_inertia``).

A geared motor adds ρ²·I_r to its joint's inertia (I_r the rotor's inertia, ρ the gear ratio): for the
xArm7's reductions of 100, a rotor of a few 1e-6 kg·m² weighs more at the wrist than the links beyond it.
URDF ``<mechanicalReduction>`` carries no rotor inertia (Drake ignores it, with a warning), so the scenario
gives the product; Drake's JointActuator holds it as a rotor inertia and a gear ratio.
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Joint

#: The largest plausible reflected rotor inertia [kg·m²] of one joint (large industrial axes reach about 10).
MAX_REFLECTED_INERTIA = 1e3


def check_reflected_inertia(value: list[float], n: int | None = None) -> np.ndarray:
    """``plant.reflected_inertia`` as numbers ≥ 0 [kg·m²]: one, or n (one per actuated joint) if n is given.

    Raises:
        ValueError: naming plant.reflected_inertia.
    """
    try:
        v = np.asarray(value, dtype=float) if not isinstance(value, (str, bool)) else np.zeros((0, 0))
    except (TypeError, ValueError):
        v = np.zeros((0, 0))
    sized = n is None or v.size in (0, 1, n)
    if v.ndim != 1 or not sized or not np.all(np.isfinite(v)) or np.any(v < 0):
        count = "" if n is None else f" or {n} (one per actuated joint, from the base)"
        raise ValueError(
            f"plant.reflected_inertia must be a list of one number ≥ 0 [kg·m²]{count}, got {value!r}"
        )
    if np.any(v > MAX_REFLECTED_INERTIA):
        raise ValueError(
            f"plant.reflected_inertia = {value!r}: at most {MAX_REFLECTED_INERTIA:g} kg·m² per joint (a "
            "rotor's inertia × gear ratio²: the Panda's and the xArm7's are below 1 kg·m²; give the data "
            "sheet's value in kg·m²)"
        )
    return v


def set_reflected_inertia(plant: MultibodyPlant, joints: list[Joint], value: list[float]) -> None:
    """Each of ``joints`` (the arm's moving joints, from the base; not finalized) gets, on its actuator,
    rotor inertia I_r = the given reflected inertia and gear ratio ρ = 1.

    Drake adds ρ²·I_r to the joint's diagonal entry of the mass matrix (JointActuator's reflected inertia)
    and uses ρ for nothing else: the actuation input and its effort limit stay the joint-side torque. Only
    the product matters, so the data sheet's rotor inertia × gear ratio² is stored with ρ = 1. An empty
    list keeps the model's own values (none for a plain URDF).
    """
    inertia = check_reflected_inertia(value, len(joints))
    if inertia.size == 0:
        return
    actuators = {
        int(plant.get_joint_actuator(i).joint().index()): plant.get_joint_actuator(i)
        for i in plant.GetJointActuatorIndices()
    }
    for joint, reflected in zip(joints, np.broadcast_to(inertia, (len(joints),)), strict=True):
        actuator = actuators[int(joint.index())]
        actuator.set_default_gear_ratio(1.0)
        actuator.set_default_rotor_inertia(float(reflected))
