"""The simulated robot: the model file, its geometry and notes, the motors, the arm + compliant wall
MultibodyPlant, its sensors and the measurement chain (noise, delay), and the controller plant (the nominal
model that only the model-based maps read).

May import: rrc_drake.systems, rrc_drake.objectives, rrc_drake.kinematics, rrc_drake.models,
rrc_drake.kernels (and the package root's data paths). Never a scenario, a diagram or a job.
"""
