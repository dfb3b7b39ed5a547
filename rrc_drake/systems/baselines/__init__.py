"""The baseline controllers that labs run today, ported for comparison (docs/baselines.md): Isaac Lab's
operational-space controller (:mod:`~rrc_drake.systems.baselines.osc`) and franka_ros's Cartesian impedance
controller (:mod:`~rrc_drake.systems.baselines.impedance`), on a shared base
(:mod:`~rrc_drake.systems.baselines.base`). Model-based: they read the nominal controller model.

May import: the rest of rrc_drake.systems, rrc_drake.objectives, rrc_drake.kinematics, rrc_drake.kernels.
"""
