# ABB YuMi IRB 14000 with a NIST-style fixture board (30 x 40 mounting holes).
name: yumi-nist
description: >-
  ABB YuMi IRB 14000: two 7-axis arms with servo grippers, routing cables on a
  fixture board of 30 columns x 40 rows of mounting holes in front of the robot.

robot:
  model: yumi.urdf          # in this folder; root yumi_body at the robot's foot
  rate_hz: 250              # EGM joint streaming: one message per 4 ms

# Arms in the program's order. Limits: ABB IRB 14000 product specification.
arms:
  right:
    joints: [yumi_joint_1_r, yumi_joint_2_r, yumi_joint_7_r, yumi_joint_3_r,
             yumi_joint_4_r, yumi_joint_5_r, yumi_joint_6_r]
    flange: yumi_link_7_r
    home_rad: [0.0, -2.268928, -2.356194, 0.523599, 0.0, 0.698132, 0.0]
    limits:
      # axes 1, 2, 7, 3, 4, 5, 6 (chain order): ABB IRB 14000 product specification
      position_lo_rad: [-2.940880, -2.504547, -2.940880, -2.155482, -5.061455, -1.535890, -3.996804]
      position_hi_rad: [2.940880, 0.759218, 2.940880, 1.396263, 5.061455, 2.408554, 3.996804]
      velocity_rad_s: [3.141593, 3.141593, 3.141593, 3.141593, 6.981317, 6.981317, 6.981317]
      # ABB publishes no joint acceleration or jerk limits; these are conservative
      # values for a collaborative arm streamed over EGM (see README).
      acceleration_rad_s2: [10.0, 10.0, 10.0, 10.0, 20.0, 20.0, 20.0]
      jerk_rad_s3: [200.0, 200.0, 200.0, 200.0, 400.0, 400.0, 400.0]
      torque_Nm: [300.0, 300.0, 300.0, 300.0, 300.0, 300.0, 300.0]
  left:
    joints: [yumi_joint_1_l, yumi_joint_2_l, yumi_joint_7_l, yumi_joint_3_l,
             yumi_joint_4_l, yumi_joint_5_l, yumi_joint_6_l]
    flange: yumi_link_7_l
    home_rad: [0.0, -2.268928, 2.356194, 0.523599, 0.0, 0.698132, 0.0]
    limits:
      # axes 1, 2, 7, 3, 4, 5, 6 (chain order): ABB IRB 14000 product specification
      position_lo_rad: [-2.940880, -2.504547, -2.940880, -2.155482, -5.061455, -1.535890, -3.996804]
      position_hi_rad: [2.940880, 0.759218, 2.940880, 1.396263, 5.061455, 2.408554, 3.996804]
      velocity_rad_s: [3.141593, 3.141593, 3.141593, 3.141593, 6.981317, 6.981317, 6.981317]
      # ABB publishes no joint acceleration or jerk limits; these are conservative
      # values for a collaborative arm streamed over EGM (see README).
      acceleration_rad_s2: [10.0, 10.0, 10.0, 10.0, 20.0, 20.0, 20.0]
      jerk_rad_s3: [200.0, 200.0, 200.0, 200.0, 400.0, 400.0, 400.0]
      torque_Nm: [300.0, 300.0, 300.0, 300.0, 300.0, 300.0, 300.0]

# ABB smart-gripper TCP: 0.136 m beyond the flange along its z axis.
gripper:
  stroke_m: 0.050           # two fingers, 0..25 mm each
  speed_m_s: 0.020
  # open_m: a release opening less than the stroke (grips take less time). Not set:
  #   on the board examples' simulated trials (seeds 0-2) 30 mm routed 0.40 of the
  #   fixtures with 129 drops and 24 mm 0.37 with 142, against 0.41 and 116 at full stroke
  force_N: 20.0
  tcp_offset_m: 0.136
  tcp_yaw_rad: 0.0

# The board: 40 rows along the robot's y, 30 columns along its x, centred in y at
# x = 0.33 m, on the table at the robot's foot. Hole [column, row] (1-based) lies at
# work-frame ((column - 1) * pitch, (row - 1) * pitch, 0).
board:
  columns: 30
  rows: 40
  pitch_m: 0.010
  center_base_m: [0.33, 0.0, 0.0]
  # Least distance between the centres of two fixtures (the CRAFT paper's clearance Y
  # between fixtures): two pitches, so no two fixtures sit in neighbouring holes.
  clearance_m: 0.020
  # Outer radius r of a round peg (CRAFT Table I); C-clips are taken as the same. A board
  # job's cable must be long enough for the route plus the arc r * |turn| it wraps around
  # each peg and C-clip.
  peg_radius_m: 0.010
  # The plate reaches this far beyond the outermost holes; MOTORCYCLE's slide may
  # pass over it (a waypoint 30 mm beside a fixture in an outer hole lies there).
  rim_m: 0.020
  # The routing difficulty score S of the CRAFT paper, eq. 8, with the values of its
  # Sec. V-1 ("Fixture Routing Difficulty Metric"):
  #   S = w1 (N_u + eta N_b) / N + w2 (sum of turning angles) / theta_max
  # and its four tiers: [0, 0.25) tier 1, [0.25, 0.5) tier 2, [0.5, 0.75) tier 3,
  # 0.75 and above tier 4 (compiler/board/difficulty.py).
  difficulty:
    w1: 0.5                 # weight of the fixture term
    w2: 0.5                 # weight of the turning-angle term
    eta: 2.0                # a bimanual fixture (U-clip, Y-clip) counts as eta unimanual ones
    n_max: 10               # N: the most fixtures in any routing configuration
    theta_max_deg: 1000.0   # theta_max: the largest total turning angle [deg]
    tier_bounds: [0.25, 0.5, 0.75]   # lowest score of tiers 2, 3 and 4

# The work frame: origin at hole [1, 1], axes parallel to the robot base frame.
# p_base_work = center - ((columns - 1) / 2, (rows - 1) / 2, 0) * pitch.
work_frame:
  p_base_work: [0.185, -0.195, 0.0]
  quat_xyzw_base_work: [0.0, 0.0, 0.0, 1.0]

work_box_m:
  min: [0.0, 0.0, 0.0]
  max: [0.29, 0.39, 0.20]

tool:
  quat_xyzw_point_tool: [1.0, 0.0, 0.0, 0.0]   # fingers down, closing across the cable

rules: null

trajectories:
  epsilon_m: 0.002
  max_step_m: 0.005
  max_step_rad: 0.05
  approach_offset_m: 0.03
  approach_side: 1
  lift_height_m: 0.04
  uclip_lift_m: 0.04
  overshoot_m: 0.03
  insert_depth_m: 0.005
  corner_blend_m: 0.04
  # fingers against a track's fixtures (path jobs only; README "Parameters")
  finger_half_length_m: 0.015
  fixture_clearance_m: 0.013
  min_overshoot_m: 0.01
  peg_clearance_m: 0.018
  max_elongation_m: 0.12
  clamp_top_clearance_m: 0.025
  corner_lift_m: 0.025
  max_entry_angle_deg: 20.0

motion:
  tool_tolerance_m: 0.001
  tension_setpoint_N: 2.0
  squeeze_m: 0.0
  margin: 0.95
  max_tool_speed_m_s: 1.5    # ABB IRB 14000 product specification: max TCP velocity 1.5 m/s
  max_cable_speed_m_s: 0.2   # top tool speed while the gripper holds the cable
  cable_margin: 0.5         # fraction of the joint limits planned to while a gripper holds the cable

# How the real cell is reached (runtime/backends; README "Hardware backends").
hardware:
  stop_time_s: 0.5          # a controlled stop must reach rest within this time
  egm:                      # runtime/backends/egm.py: ABB EGM joint mode over UDP
    bind_address: 192.168.125.100     # this computer on the controller's network; bound, nothing else
    controller_address: 192.168.125.1 # datagrams from any other address are dropped
    period_s: 0.004                   # EGM cycle: one message per 4 ms
    max_consecutive_lost: 3           # cycles in a row without a message before a stop
    max_lost_ratio: 0.05              # and the largest lost fraction of the last loss_window cycles
    loss_window: 250
    arms:                             # one UDP channel per arm; axes: the ABB axis of each
      right: {port: 6511, axes: [1, 2, 7, 3, 4, 5, 6]}   # joint above (7 = external joint 0)
      left: {port: 6512, axes: [1, 2, 7, 3, 4, 5, 6]}

# CRAFT Table I over the planner's defaults (compiler/board/primitives.py).
# lam: G1 slides back to 0.85 of F_i-F_i+1 from F_i, clear of the follower that holds
# the cable half-way (at 0.5 the two grippers would meet). low_m: the cage's centre
# when it takes a 5 mm cable off the board and lays it at a peg (G4, G5): its bottom
# rods (1 mm) 0.5 mm over the board, half the closed cage (7.5 mm) above them.
craft:
  lam: 0.85
  low_m: 0.00625

# The simulated cell (runtime/sim): MuJoCo 2 ms steps, two per 4 ms EGM tick.
sim:
  timestep_s: 0.002
  fixture_height_m: 0.03
  settle_s: 1.0
  contact_solref_s: 0.004
  cables:
    default: {segment_m: 0.02, mass_per_m_kg: 0.03, young_Pa: 1.0e7, damping: 0.002, friction: 0.4}
  gripper:
    kind: cage                # caging jaws the cable slides through (CRAFT's rollers)
    clearance_ratio: 1.5      # closed inner width: 1.5 cable diameters
    bar_radius_m: 0.002
    bottom_bar_radius_m: 0.001
    length_m: 0.05
    friction: 0.05
    jaw_mass_kg: 0.05
    servo_hz: 40.0
  servo: {bandwidth_hz: 25.0, damping_ratio: 1.0, armature: 0.01}
