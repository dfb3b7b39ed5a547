# The robustness study of robustness.yaml with the "after" metrics over t ≥ 0.5 s instead of 0.1 s (the
# issue asks for both windows); the same 648 runs otherwise. Run with make studies.
#
# The grid of issue 11: 3 × 3 × 3 × 4 × 3 = 324 points × 2 controllers = 648 runs of sim1b's full 2.51 s
# (about 5 min on 2 cores):
#   plant.payload.mass:       [0.0, 2.5, 5.0]                # a point mass at the tip [kg], 0–5 kg
#   plant.mass_scale:         [[0.7], [1.0], [1.3]]          # every link's mass and inertia, ±30 %
#   plant.damping_scale:      [[0.5], [1.0], [1.5]]          # every joint's viscous damping, ±50 %
#   plant.wall.stiffness:     [5.0e3, 1.0e4, 2.0e4, 4.0e4]   # [N/m], the paper's is 1e4
#   sensors.force_noise_std:  [0.0, 0.5, 2.0]                # σ of the force sensor's white noise [N]
# with one noise seed (seeds: [1]; each further seed adds 648 runs).
#
# Every field of it loads (check: rrc-drake sweep examples/sweeps/robustness.yaml --out DIR --dry-run), so
# the active grid is the whole grid; where a field is missing (an older scenario schema), leave its line out
# (plant.wall.stiffness alone: 8 runs). Run: make studies, or
#   rrc-drake sweep examples/sweeps/robustness.yaml --out out/studies/robustness
name: robustness_after_0.5s
scenario: ../sim1b.yaml
controllers: [proposed, wp]
grid:
  plant.payload.mass: [0.0, 2.5, 5.0]
  plant.mass_scale: [[0.7], [1.0], [1.3]]
  plant.damping_scale: [[0.5], [1.0], [1.5]]
  plant.wall.stiffness: [5.0e3, 1.0e4, 2.0e4, 4.0e4]
  sensors.force_noise_std: [0.0, 0.5, 2.0]
seeds: [1]
overrides:
  settle_time: 0.5   # the "after" metrics over t ≥ 0.5 s (the issue asks for both windows)
