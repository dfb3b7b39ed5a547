"""The LeafSystems of the controller and their Params: the adaptive laws (4)-(6), (19) (adaptive.py), the
F→T maps (maps.py), the kinematic constraint, the sensors, the trajectory, the runtime monitor, the
controller model's compiled dynamics, the fused control system (fused.py), and the baseline controllers
(baselines/). Each system calls the kernel of its equation; it never builds a diagram.

May import: rrc_drake.objectives, rrc_drake.kinematics, rrc_drake.kernels, rrc_drake.metrics,
rrc_drake.console.
"""
