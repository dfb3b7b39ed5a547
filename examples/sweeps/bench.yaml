# A small sweep to measure the engine (issue 11, item 5): 16 runs of Simulation 1b (8 wall stiffnesses ×
# proposed, WP), each the full 2.51 s.
#   rrc-drake sweep examples/sweeps/bench.yaml --out out/bench-sweep --bench
name: bench
scenario: ../sim1b.yaml
controllers: [proposed, wp]
grid:
  plant.wall.stiffness: [5.0e3, 7.5e3, 1.0e4, 1.25e4, 1.5e4, 2.0e4, 3.0e4, 4.0e4]
