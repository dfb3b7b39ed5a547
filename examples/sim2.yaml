# Simulation 2: manipulability maximization with map (18), rho = 0.1 (paper Figures 3a-3d).
# Paper: Colbaugh & Glass, section 5; rrc-drake SPEC §7. Load with rrc_drake.scenario.schema.LoadScenario.
name: sim2
duration: 2.5132741228718345   # [s]
theta0: optimal   # theta*(0) from (29), integrated from theta0_start
theta0_start: [1.5707963267948966, -1.5707963267948966, 0.0, -1.5707963267948966]   # the "arch", tip at (2, 0); see README
trajectory:
  x0: [1.7320508075688772]          # x_d(t) = x0 + A0 - A0 cos(omega t) [m]
  A0: [0.8]
  omega: [1.25]
  P_d: [10.0]           # [N]
controllers:
  proposed:
    map: constrained             # (18), model-free
    rho: 0.1
    objective: manipulability_absolute   # the measure the paper used (SPEC §6)
    null_space: partitioned      # A from (24)
  wp:
    map: weighted_pseudoinverse   # (27), model-based comparison controller
