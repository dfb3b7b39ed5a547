# Simulation 1, A0 = 0.8, omega = 1.25: longer, faster motion (paper Figures 2d-2e).
# Paper: Colbaugh & Glass, section 5; rrc-drake SPEC §7. Load with rrc_drake.scenario.schema.LoadScenario.
name: sim1b
duration: 2.5132741228718345   # [s]
theta0: [1.0471975511965976, -2.0943951023931953, 2.0943951023931953, -2.0943951023931953]
theta0_start: [1.0471975511965976, -2.0943951023931953, 2.0943951023931953, -2.0943951023931953]
trajectory:
  x0: [2.0]          # x_d(t) = x0 + A0 - A0 cos(omega t) [m]
  A0: [0.8]
  omega: [1.25]
  P_d: [10.0]           # [N]
controllers:
  proposed:
    map: jacobian_transpose      # (16) = (18) with rho = 0, model-free
  wp:
    map: weighted_pseudoinverse   # (27), model-based comparison controller
