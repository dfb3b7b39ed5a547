# The controllers people run today beside the paper's (issue 18, item 4): the proposed model-free controller,
# WP (27), Isaac Lab's hybrid OSC and franka_ros's Cartesian impedance controller (both model-based, tuned on
# the nominal plant: examples/panda_table.yaml) on the Panda circle task, one variation at a time from the
# nominal plant; the controllers are never told (the model-based ones keep the nominal model):
#   nominal
#   plant.payload.mass:     1 / 2 / 3 kg at the hand (0: nominal)
#   plant.mass_scale:       every link ×0.8 / ×1.2
#   plant.wall.stiffness:   3e3 / 3e4 / 1e5 N/m (1e4: nominal)
#   sensors.force_noise_std: 0.5 / 2 N (0: nominal)
#   the table tilted 5° / 10° about x (plant.wall.normal) while every task frame keeps the flat table: an
#     unknown tilt, declared with unknown_wall_tilt_deg (the scenario check would otherwise refuse a force
#     axis that is not −normal)
# 13 cases × 4 controllers = 52 runs of the task's 8 s (two turns; the bounds after 0.5 s). Run: make studies,
# or
#   python -m rrc_drake.sweep examples/sweeps/baselines.yaml --out out/studies/baselines --workers 1
# then the table and the figures per variation: python -m rrc_drake.baseline_study out/studies/baselines
name: baselines
scenario: ../panda_table.yaml
controllers: [proposed, wp, osc, impedance]
cases:
  # the largest variations first (the sweep runs its cases in this order)
  - &nominal {duration: 8.0}
  - {<<: *nominal, plant.payload.mass: 3.0}
  - {<<: *nominal, plant.mass_scale: [0.8]}
  - {<<: *nominal, plant.mass_scale: [1.2]}
  - {<<: *nominal, plant.wall.stiffness: 3.0e3}
  - {<<: *nominal, plant.wall.stiffness: 1.0e5}
  - {<<: *nominal, sensors.force_noise_std: 2.0}
  - {<<: *nominal, unknown_wall_tilt_deg: 12.0, plant.wall.normal: [0.0, -0.17364818, 0.98480775]}
  - {<<: *nominal, plant.payload.mass: 1.0}
  - {<<: *nominal, plant.payload.mass: 2.0}
  - {<<: *nominal, plant.wall.stiffness: 3.0e4}
  - {<<: *nominal, sensors.force_noise_std: 0.5}
  - {<<: *nominal, unknown_wall_tilt_deg: 12.0, plant.wall.normal: [0.0, -0.08715574, 0.99619470]}
seeds: [1]
