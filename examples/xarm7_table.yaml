# A second arm, straight from example-robot-data: the UFactory xArm7 does the Panda's task
# (examples/panda_table.yaml): x and y on a 5 cm circle (4 s period), the tool's orientation held on 3 rows,
# 10 N into a frictionless 1e4 N/m table; m = 6, n = 7, r = 1. The model is xarm7.urdf as shipped: its .stl
# collision meshes are not loaded (plant.link_collisions is false), so no derived file is needed. See
# docs/any-arm.md, "Bringing up a new arm", for how this file was made.
name: xarm7_table
duration: 8.0        # [s]: two turns of the circle
settle_time: 0.5     # [s]: the "after" metrics leave out the first 0.5 s
# theta(0) from a tool pose: the tool point (link_eef) at (0.45, 0, 0.2501) m, 1 mm above the table, its z
# axis pointing down (roll pi), solved by Drake's InverseKinematics within the joint limits, nearest to the
# joint-range centres: [0, 0.12386, 0, 0.85165, 0, 0.72780, 0] (`rrc-drake pose examples/xarm7_table.yaml
# --tool-position 0.45 0 0.2501 --tool-rpy 3.141592653589793 0 0` prints it).
theta0: {tool_position: [0.45, 0.0, 0.2501], tool_rpy: [3.141592653589793, 0.0, 0.0]}
theta0_start: [0.0, 0.124, 0.0, 0.852, 0.0, 0.728, 0.0]
plant:
  model_file: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
  # The URDF welds its base to the world already (world_joint); no joint needs locking.
  tip: {frame: link_eef, offset: [0.0, 0.0, 0.0], radius: 0.005}   # link_eef: the flange, no gripper
  gravity: [0.0, 0.0, -9.81]   # [m/s^2]
  wall:                        # the table: its surface 1 mm below the tool point at theta0
    stiffness: 1.0e4           # [N/m]
    point: [0.0, 0.0, 0.2491]
    normal: [0.0, 0.0, 1.0]
    visual_size: [0.8, 0.8]    # [m]
    visual_center: [0.45, 0.0]
task_frame:
  axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]   # x, y (position), -z (force, into the table)
  num_position: 2
  orientation_axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]   # hold the tool's orientation
trajectory:
  profile: circle
  circle:
    center: [0.40, 0.0]   # [m]: the circle starts at the tool point, (0.45, 0)
    radius: 0.05          # [m]
    period: 4.0           # [s]
    axes: [0, 1]
    phase0: 0.0
    ramp_time: 0.2        # [s]
  x0: [0.45, 0.0]
  P_d: [10.0]             # [N] into the table
controllers:
  proposed:               # model-free: map (18), the posture objective takes up null-space gravity
    acceptance:
      max:
        max_abs_Ep_after_0.5s: 1.0e-3      # [m]
        max_abs_Eo_after_0.5s: 0.01        # [rad]
        max_abs_Ef_after_0.5s: 1.0         # [N]
        max_joint_excursion_rad: 0.5       # [rad] from theta(0)
        saturated_fraction: 0.0
        contact_lost_s_after_0.5s: 0.0     # [s] never off the table
      min:
        min_P_after_0.5s: 5.0              # [N]
    map: constrained
    rho: 1.0
    objective: posture    # theta_nom = theta(0)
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
      # The Panda's K_vp = 5 is unstable at 1 ms on this wrist (6.6e-3 kg*m^2 about the tool axis on the
      # Panda, 1.4e-4 here: its motors' reflected inertia is not in the URDF): the stability check refuses it
      # (a pole at -2.996) and finds K_vp <= 1.53 stable. 0.5 keeps a factor 3 of margin; nothing else of the
      # Panda's gains changes.
      K_vp: {initial: 0.5, k1: 0.0}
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
  jt:                     # map (16) alone, no objective
    map: jacobian_transpose
    position: *xy
    orientation: *rot
    force: *normal
  wp:                     # (27), model-based comparison controller (its model includes gravity)
    map: weighted_pseudoinverse
    position: *xy
    orientation: *rot
    force: *normal
# The Panda's bounds (examples/panda_table.yaml), for the paper's controller: metrics.md shows each bound,
# the value and pass/fail, and a failed bound makes `rrc-drake simulate`/`reproduce` exit 4. jt and wp are
# reported beside it without bounds (wp's model cancels the URDF's joint damping in the null space and its
# self-motion wanders: see the README).
