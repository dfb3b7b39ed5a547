# Beyond the paper: a 7-DOF Franka Panda (example-robot-data) under gravity draws a 5 cm circle on a
# frictionless, compliant table, holding the hand's orientation and pressing 10 N into the table.
# m = 6 (x, y; 3 orientation rows; the normal force), n = 7, so r = 1. Issue 9; see the README, "Beyond the
# paper", for how the gains were chosen. Load with rrc_drake.scenario.schema.LoadScenario.
name: panda_table
duration: 8.0        # [s]: two turns of the circle
settle_time: 0.5     # [s]: the "after" metrics leave out the first 0.5 s
# Elbow up, the tool point (panda_hand_tcp) at (0.45, 0, 0.25) m pointing down.
theta0: [0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854]
theta0_start: [0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854]
plant:
  # panda_collision.urdf: panda.urdf's kinematics and inertia (identical H and G, checked in the tests) with
  # primitive collision shapes; panda.urdf's .stl collision meshes cannot enter Drake's point contact.
  model_file: package://example-robot-data/robots/panda_description/urdf/panda_collision.urdf
  locked_joints: [panda_finger_joint1, panda_finger_joint2]
  tip: {frame: panda_hand_tcp, offset: [0.0, 0.0, 0.0], radius: 0.005}
  gravity: [0.0, 0.0, -9.81]   # [m/s^2]: real gravity, in the workspace of the motion
  wall:                        # the table: its surface 1 mm below the tool point at theta0
    stiffness: 1.0e4           # [N/m]
    point: [0.0, 0.0, 0.249]
    normal: [0.0, 0.0, 1.0]
    visual_size: [0.8, 0.8]    # [m]: the drawn table top (contact uses the unbounded half-space)
    visual_center: [0.55, 0.0]
task_frame:
  axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]   # x, y (position), -z (force, into the table)
  num_position: 2
  orientation_axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]   # hold the hand's orientation
trajectory:
  profile: circle
  circle:
    center: [0.40, 0.0]   # [m]: the circle starts at the tool point, (0.45, 0)
    radius: 0.05          # [m]
    period: 4.0           # [s]
    axes: [0, 1]
    phase0: 0.0
    ramp_time: 0.2        # [s]: the angle's rate ramps in, so the motion starts at rest
  x0: [0.45, 0.0]
  P_d: [10.0]             # [N] into the table
controllers:
  proposed:               # model-free: map (18), the posture objective takes up null-space gravity
    # The task's bounds (issue 9): metrics.md shows each bound, the value and pass/fail, and a bound that
    # fails makes `rrc-drake simulate`/`reproduce` exit 4. Keys: metrics.json's ("after" = t >= settle_time).
    # They judge proposed, proposed_hw and wp (the same block, *task_bounds). jt documents its divergence; osc and
    # impedance miss them at every gain tried (docs/baselines.md) and are reported beside, without a verdict.
    acceptance: &task_bounds
      max:
        max_abs_Ep_after_0.5s: 1.0e-3      # [m]
        max_abs_Eo_after_0.5s: 0.01        # [rad]
        max_abs_Ef_after_0.5s: 1.0         # [N]
        max_joint_excursion_rad: 0.5       # [rad] from theta(0), over the whole run
        saturated_fraction: 0.0            # no sample with a joint at its effort limit
        contact_lost_s_after_0.5s: 0.0     # [s] never off the table
      min:
        min_P_after_0.5s: 5.0              # [N] pressing at least half the 10 N set-point at every sample
    map: constrained
    rho: 1.0
    objective: posture    # theta_nom = theta(0)
    null_space: auto      # (24)'s A has norm 7.7 at this pose: 'auto' picks the orthonormal projected basis
    position: &xy
      W_p: 1.0
      W_v: 0.0882
      d_p: {initial: 0.0, k1: 1.0e5}
      K_pp: {initial: 5000.0, k1: 0.0}
      K_vp: {initial: 200.0, k1: 0.0}
      C: {initial: 0.0, k1: 0.0}
      B: {initial: 0.0, k1: 0.0}
      A: {initial: 0.0, k1: 0.0}
    orientation: &rot
      W_p: 1.0
      W_v: 0.05
      d_p: {initial: 0.0, k1: 2000.0}
      K_pp: {initial: 300.0, k1: 0.0}
      K_vp: {initial: 5.0, k1: 0.0}
    force: &normal
      K_I: {initial: 120.0, k1: 3.53}
      K_pf: {initial: 3.0, k1: 0.331}
      K_vf: {initial: 500.0, k1: 0.0}
    constraint:
      W_p: 1.0
      W_v: 0.1
      d_p: {initial: 0.0, k1: 500.0}
      K_pp: {initial: 50.0, k1: 0.0}
      K_vp: {initial: 10.0, k1: 0.0}
  proposed_hw:            # proposed, for the robot (docs/hardware.md): rrc-drake hil / control
    # The Panda's 1 N*m-per-ms torque-rate limit (libfranka, and hardware.max_torque_rate) destabilizes the
    # force loop of `proposed` on the table (the hil run stops at 0.39 s); K_vf 500 -> 1000 (more damping of
    # the approach rate) holds every bound over 8 s with both rate limits on. Simulated here as well.
    map: constrained
    rho: 1.0
    objective: posture
    null_space: auto
    acceptance: *task_bounds
    position: *xy
    orientation: *rot
    force:
      K_I: {initial: 120.0, k1: 3.53}
      K_pf: {initial: 3.0, k1: 0.331}
      K_vf: {initial: 1000.0, k1: 0.0}
    constraint:
      W_p: 1.0
      W_v: 0.1
      d_p: {initial: 0.0, k1: 500.0}
      K_pp: {initial: 50.0, k1: 0.0}
      K_vp: {initial: 10.0, k1: 0.0}
  jt:                     # map (16) alone, no objective: the self-motion drifts under gravity
    map: jacobian_transpose
    # The runtime monitor stops it (a wrist torque held at its 12 N*m limit for limits.chatter_window).
    expected_status: diverged
    position: *xy
    orientation: *rot
    force: *normal
  wp:                     # (27), model-based comparison controller (its model includes gravity)
    map: weighted_pseudoinverse
    acceptance: *task_bounds
    position: *xy
    orientation: *rot
    force: *normal
  # The baselines (issue 18, docs/baselines.md), model-based (the nominal model's M, C·v, g; the firmware's
  # g(q) added). Tuning, on this nominal plant, examples/tune_baselines.py (4 s runs; bounds after 0.5 s):
  # the anchors' defaults first, then a small staged grid, to the smallest max|E_p| that keeps the bounds
  # (1 mm, 0.01 rad, 1 N, 0.5 rad, no saturation, never off the table) and no chatter (the torque's
  # increment changing sign at < 50 % of the samples). No gain set kept every bound; the rule then was: the
  # fewest bounds broken, then the smallest max|E_p|.
  #  osc, defaults (K_p 100, K_f 0.1): E_p 15.4 mm, E_o 0.83 mrad, E_f 1.69 N. Grid K_p {1e3, 3e3, 1e4, 3e4}
  #   × K_o {1e2, 1e3, 3e3, 1e4, 3e4} × K_f {0.1, 1, 3} (17 of its points): E_p is the lag of a
  #   stationary-target law, 2|ẋ_d|/√K_p (2.87 mm at 3e3, 1.60 at 1e4); from K_p 1e4 the motion part
  #   pushes the force axis through Λ (S_m acts after Λ): E_f 4.2–155 N, off the table at K_f < 3.
  #   Chosen K_p 3e3, K_o 1e4, K_f 3: E_p 2.87 mm (the one bound missed), E_o 0.01 mrad, E_f 0.15 N.
  #  impedance, defaults (K 200 N/m, 10 N·m/rad, PI 1/2): E_p 18.7 mm, E_o 27.3 mrad, E_f 7.3 N. Grid
  #   K {2e3, 2e4, 5e4, 1e5} × K_rot {10, 30, 50, 70, 100} × PI {(1, 2), (2, 2), (0.5, 5), (1, 10),
  #   (3, 30)} (14 of its points): K_rot ≥ 50 chatters (D = 2√K on the wrist's small inertia is unstable at
  #   1 ms, the rate limit bounds it to ±1 N·m per sample); k_i ≥ 10 or k_p 3 loses the table (the force
  #   axis has no damping: franka's D is 2√K, zero where K is). Chosen K 5e4, K_rot 30, PI (2, 2): E_p
  #   0.75 mm, E_o 12.3 mrad and E_f 5.6 N missed.
  osc:                    # Isaac Lab's hybrid operational-space controller
    kind: osc
    osc:
      stiffness_position: [3000.0]
      stiffness_orientation: [10000.0]
      force_stiffness: [3.0]
  impedance:              # franka_ros's Cartesian impedance controller + a force PI on the table's normal
    kind: impedance
    impedance:
      translational_stiffness: [50000.0]
      rotational_stiffness: [30.0]
      force_kp: 2.0
      force_ki: 2.0
# The robot side of `rrc-drake control | sim-robot | hil` (docs/hardware.md); unused by simulate.
hardware:
  # drake-franka-driver passes --low_pass_freq (30 Hz by default) to libfranka, which filters every torque
  # command; with it no gain set tried here was stable on the table (6 variants, all stopped within 0.5 s).
  # Run the driver with --low_pass_freq=1000 (libfranka: filter off), as the simulated driver does here.
  driver_low_pass_hz: 1000.0
