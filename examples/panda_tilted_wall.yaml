# Isaac Lab's OSC tutorial case (scripts/tutorials/05_controllers/run_osc.py, isaac-sim/IsaacLab commit
# 060125979f57): the Panda presses a wall tilted 45° (the tutorial's wall: rotated about y, its normal
# (−0.707, 0, 0.707) facing the robot) with 10 N along the wall's normal, motion on the other five axes (two
# along the wall, three orientation), gravity off as in the tutorial (robot.spawn.rigid_props.disable_gravity).
# The tutorial's OSC gains (controller osc_tutorial: K_p 360 on every motion axis (its first goal; 320–420),
# damping ratio 1, K_f 0.1 on the force axis, inertial decoupling, null space to the joint centres, no gravity
# compensation) and the other controllers (the paper's proposed and WP with panda_table.yaml's gains, the
# tuned OSC and impedance). The tutorial steps between three fixed goals; here the tip draws a 5 cm circle in
# the wall's plane (half a turn in 2 s here), the project's moving target. Run:
#   python -m rrc_drake.cli simulate examples/panda_tilted_wall.yaml --out out/panda_tilted_wall
name: panda_tilted_wall
duration: 2.0        # [s]: half a turn of the circle (kept short: the shared machine)
settle_time: 0.5     # [s]
theta0: [0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854]   # the tool point at (0.45, 0, 0.25) m
theta0_start: [0.0, -0.18483, 0.0, -2.49674, 0.0, 2.31191, 0.7854]
plant:
  model_file: package://example-robot-data/robots/panda_description/urdf/panda_collision.urdf
  locked_joints: [panda_finger_joint1, panda_finger_joint2]
  tip: {frame: panda_hand_tcp, offset: [0.0, 0.0, 0.0], radius: 0.005}
  gravity: [0.0, 0.0, 0.0]     # off, as in the tutorial
  wall:                        # 45° about y, 1 mm from the tool point along its normal
    stiffness: 1.0e4           # [N/m]
    point: [0.45070711, 0.0, 0.24929289]
    normal: [-0.70710678, 0.0, 0.70710678]
task_frame:
  # Along the wall (up its slope), y, and the force axis into the wall (−normal).
  axes: [[0.70710678, 0.0, 0.70710678], [0.0, 1.0, 0.0], [0.70710678, 0.0, -0.70710678]]
  num_position: 2
  orientation_axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]   # hold the hand's orientation
trajectory:
  profile: circle
  circle:
    center: [0.44497475, 0.0]  # [m] in the wall's plane coordinates: the circle starts at the tool point
    radius: 0.05
    period: 4.0
    axes: [0, 1]
    phase0: 0.0
    ramp_time: 0.2
  x0: [0.49497475, 0.0]
  P_d: [10.0]                  # [N] along the wall's normal, into it (the tutorial's 10 N on task z)
controllers:
  proposed:
    map: constrained
    rho: 1.0
    objective: posture
    null_space: auto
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
  wp:
    map: weighted_pseudoinverse
    position: *xy
    orientation: *rot
    force: *normal
  osc_tutorial:                # run_osc.py's OperationalSpaceControllerCfg
    kind: osc
    osc:
      stiffness_position: [360.0]
      stiffness_orientation: [360.0]
      damping_ratio_position: [1.0]
      damping_ratio_orientation: [1.0]
      decoupling: full
      force_stiffness: [0.1]
      nullspace: position
      nullspace_stiffness: 10.0
      nullspace_damping_ratio: 1.0
      nullspace_target: [0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675, 0.0]   # the joint centres
      gravity_compensation: false
  osc:                         # the gains tuned on panda_table.yaml
    kind: osc
    osc:
      stiffness_position: [3000.0]
      stiffness_orientation: [10000.0]
      force_stiffness: [3.0]
  impedance:                   # the gains tuned on panda_table.yaml
    kind: impedance
    impedance:
      translational_stiffness: [50000.0]
      rotational_stiffness: [30.0]
      force_kp: 2.0
      force_ki: 2.0
