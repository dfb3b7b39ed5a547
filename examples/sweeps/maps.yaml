# The five F→T maps on Simulation 1b and Simulation 2, with the same adaptive Cartesian controller (the
# scenario's "proposed" gains); only the map changes (README: the maps table).
#
# - sim1b: jacobian_transpose (16), min_torque (8), min_kinetic_energy (15), weighted_pseudoinverse (27).
#   constrained (18) needs an objective and ρ > 0 to differ from (16): it runs on sim2 only.
# - sim2 (θ(0) = "optimal", the maximizer of the manipulability at the start): all five. θ(0) is found from
#   the objective of a constrained controller, so the sim2 cases whose map is not (18) add one, "objective",
#   with sim2's (18) settings; it is never run (controllers: [proposed]) but gives every map the same θ*(0)
#   and the w/w_max metric.
#
# Run: rrc-drake sweep examples/sweeps/maps.yaml --out out/studies/maps
name: maps
scenario: ../sim1b.yaml
controllers: [proposed]
cases:
  - {controllers.proposed.map: jacobian_transpose}
  - {controllers.proposed.map: min_torque}
  - {controllers.proposed.map: min_kinetic_energy}
  - {controllers.proposed.map: weighted_pseudoinverse}
  - scenario: ../sim2.yaml
    controllers.proposed.map: constrained
  - &sim2
    scenario: ../sim2.yaml
    controllers.proposed.map: jacobian_transpose
    controllers.objective: {map: constrained, rho: 0.1, objective: manipulability_absolute, null_space: partitioned}
  - {<<: *sim2, controllers.proposed.map: min_torque}
  - {<<: *sim2, controllers.proposed.map: min_kinetic_energy}
  - {<<: *sim2, controllers.proposed.map: weighted_pseudoinverse}
