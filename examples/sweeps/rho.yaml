# Simulation 2 with the proposed controller's ρ of map (18) from 0 (map (16), JᵀF alone) to 1: how far the
# null-space term keeps the manipulability at its maximum (min w/w_max) and what it costs in tracking and
# torque. The paper's ρ is 0.1. WP does not depend on ρ (its numbers: rrc-drake reproduce).
#
# Run: rrc-drake sweep examples/sweeps/rho.yaml --out out/studies/rho
name: rho
scenario: ../sim2.yaml
controllers: [proposed]
grid:
  controllers.proposed.rho: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]
