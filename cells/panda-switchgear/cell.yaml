# Franka Emika Panda with a PG70-like parallel gripper at a switchgear cabling track.
name: panda-switchgear
description: >-
  Franka Panda (7 dof) with a Schunk PG70-like parallel gripper with tactile finger
  pads, routing cables along an aluminium-profile track with snap-in clamps.

robot:
  model: example-robot-data/panda   # the Panda URDF of the example-robot-data package
  rate_hz: 1000                     # libfranka's joint streaming rate

# One entry per arm. Limits from Franka's published "Robot and interface
# specifications" (Panda): joint ranges, velocity, acceleration, jerk, torque.
arms:
  panda:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
             panda_joint5, panda_joint6, panda_joint7]
    flange: panda_link8
    home_rad: [0.0, -0.7853981634, 0.0, -2.3561944902, 0.0, 1.5707963268, 0.7853981634]
    limits:
      position_lo_rad: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
      position_hi_rad: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
      velocity_rad_s: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
      acceleration_rad_s2: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
      jerk_rad_s3: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
      torque_Nm: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]

# A PG70-like parallel gripper on the flange (Schunk PG70 data sheet: 2 x 35 mm
# stroke, 82 mm/s, 200 N gripping force).
gripper:
  stroke_m: 0.070          # total finger opening range
  speed_m_s: 0.082
  force_N: 200.0
  # flange to the finger centre (the tool frame's origin), along the flange z axis
  tcp_offset_m: 0.155
  # the tool frame's yaw about the flange z axis (Panda's hand is mounted at -45 deg)
  tcp_yaw_rad: -0.7853981634

# The work frame (jobs' coordinates) is the robot base frame shifted, axes parallel.
work_frame:
  p_base_work: [0.30, -0.30, 0.00]
  quat_xyzw_base_work: [0.0, 0.0, 0.0, 1.0]

# Where the track lies, in the work frame [m]; every point of a job must be inside.
work_box_m:
  min: [0.00, 0.00, 0.03]
  max: [0.35, 0.50, 0.20]

tool:
  # The tool frame in a point's frame (x along the wiring, z up): turned 180 deg
  # about x, so the fingers point down and close across the cable.
  quat_xyzw_point_tool: [1.0, 0.0, 0.0, 0.0]

# Optional YAML file of label rules merged over the defaults (relative to this folder).
rules: null

# Secondary trajectory parameters (switchgear paper, sec. III.B-C). A point's
# `params:` overrides any of them for its operation.
trajectories:
  epsilon_m: 0.002          # eq. 1: three points closer to a line than this are aligned
  max_step_m: 0.005         # eq. 4: largest distance between two samples
  max_step_rad: 0.05        # eq. 5: largest rotation between two samples
  approach_offset_m: 0.03   # Fix: lateral offset beside the clamp
  approach_side: 1          # Fix: 1 approaches on the left of the wiring, -1 on the right
  lift_height_m: 0.025      # Fix: height over a clamp when the cable is carried over it: the
                            #   fingers' 15 mm below the tool point over the clamp's ~7 mm
                            #   throat, and low enough not to pull the cable back out of the
                            #   clamp before (at 40 mm it did, 10 cm on; README "Parameters")
  uclip_lift_m: 0.04        # U-clip: height over the clip when the cable is carried over it
  overshoot_m: 0.03         # how far past the clamp the cable is lowered in
  insert_depth_m: 0.010     # depth below the point at the bottom of an insertion: 10 mm,
                            #   not 5, so the cable is drawn into the clamp along its whole
                            #   length (README "Parameters")
  corner_blend_m: 0.04      # corner rounding: corner-to-Bezier-end distance (eq. 2)
  # Fingers against the track's fixtures (ours, not the paper's; README "Parameters"):
  finger_half_length_m: 0.015  # half the 30 mm finger pads (sim.gripper.length_m)
  fixture_clearance_m: 0.013   # fingers' front end to the next fixture's point: 10 mm clamp
                               #   half-length (8 mm peg radius) + 3 mm margin
  min_overshoot_m: 0.01        # least overshoot: past the clamp's 10 mm half-length
  peg_clearance_m: 0.018       # CornerFix, rounding at a peg: peg centre to tool point: 8 mm peg
                               #   radius + 6 mm half the closed fingers + 4 mm margin
  max_elongation_m: 0.12       # CornerFix: farthest P_int past the peg: the Panda's tool
                               #   reaches x <= 0.445 m at y = 0 (README "Parameters")
  clamp_top_clearance_m: 0.025  # Fix: where the shortened overshoot leaves the fingers over
                               #   the clamp, stop this high above it: 15 mm pads below the
                               #   tool point + ~8 mm clamp lips + 2 mm margin
  corner_lift_m: 0.025         # CornerFix: the rotation's rise above the clamp: the cable
                               #   over the clamp's lips, the gripper under the corner
                               #   peg's top (30 mm, sim.fixture_height_m)
  max_entry_angle_deg: 20.0    # Fix, CornerFix, U-clip: warn where the cable's straight run
                               #   from the last point that holds it (not a via) is more
                               #   than this off the channel (simulated: 17.7 deg took the
                               #   cable in 5 trials of 6, 28 and 34 deg in none of 6)

# Timing and execution (compiler/pipeline.py, MotionParams).
motion:
  tool_tolerance_m: 0.001    # largest tool deviation from the plan the verifier accepts
  tension_setpoint_N: 3.0    # cable tension while sliding, unless the job sets tension_N
  squeeze_m: 0.0015          # fingers close this much narrower than the cable (W_target):
                             #   the pads' skins then pull about 3 N through the grip
  margin: 0.95               # plan to this fraction of every joint limit
  max_tool_speed_m_s: 1.7    # Franka: Cartesian translation velocity limit 1.7 m/s
  max_cable_speed_m_s: 0.2   # top tool speed while the gripper holds the cable

# Closed-loop controllers (switchgear sec. IV; controllers/, runtime/control.py).
controllers:
  wrench:                   # eq. 6-7: external wrench at the tool from joint torques
    damping_Nms_rad: [0.003, 0.003, 0.003, 0.003, 0.003, 0.003, 0.003]  # D (the URDF's)
    qdd_window: 2           # ticks of the difference of qd giving qdd, tau their mean (L/2 late)
    singular_threshold: 0.05  # smallest singular value of J below which J^# is damped
    max_damping: 0.05       # the damping at a singularity
    svd_every: 10           # far from singularities: an SVD every 10 ticks, plain solves between
  filter:                   # of the estimated force along the sliding direction; or
    kind: moving_average    #   {kind: kalman, process_var, measurement_var, initial_var} [N^2]
    window: 20              # samples at the robot's rate: 20 ms at 1 kHz, the PID's period
  tension:                  # Fig. 10: W = W_target + dW on the filtered sliding force
    kp_m_N: 3.0e-4          # [m/N]
    ki_m_Ns: 2.0e-3         # [m/(N s)]
    kd_m_s_N: 0.0           # [m s/N]
    rate_hz: 50.0           # the gripper controller's rate
    derivative_cutoff_hz: 10.0
    anti_windup: conditional  # conditional | back_calculation | none
    tracking_time_s: 0.1    # back-calculation only
  opening:                  # the PID's output range, from the cable's diameter d
    fingers_min_m: 0.0005   # W >= max(this, d - max_squeeze_m)
    max_squeeze_m: 0.0035   #   the skins' 1.5 mm travel each side, and a little more
    max_over_diameter_m: -0.0002  # W <= min(stroke, d + this): vertical fingers hold only
                              #   while they squeeze; wider, the cable falls out
  tactile:                  # sec. IV.C: 5x5 pad, y = m x + n (eq. 8), vertical correction
    rate_hz: 100.0
    pad: {rows: 5, cols: 5, pitch_m: 0.004, kernel_std_m: 0.003, gain_per_N: 1.0,
          noise_std: 0.01, saturation: 5.0, dead: [], seed: 0}
    fit: {floor: 0.05, relative_floor: 0.1, profile_floor: 0.025, outlier_m: 0.003}
    correction: {gain: 0.3, max_offset_m: 0.005, max_step_m: 0.0002, deadband_m: 0.0002,
                 sign: 1}

# How the real cell is reached (runtime/backends; README "Hardware backends").
hardware:
  stop_time_s: 0.5          # a controlled stop must reach rest within this time
  franka:                   # runtime/backends/franka.py: pylibfranka, joint positions at 1 kHz
    host: 172.16.0.2        # the robot's FCI address
    controller_mode: joint_impedance
    rate_limit: true        # limit the stream to arms.panda.limits (not libfranka's FR3 constants)
    realtime: enforce       # libfranka's real-time check: enforce | ignore
    gripper: pg70           # the PG70 below; none: report the commanded opening
  pg70:                     # runtime/backends/pg70.py: SCHUNK Motion Protocol over CAN
    interface: socketcan    # any python-can interface (the tests use virtual)
    channel: can0
    bitrate: 500000
    node_id: 12             # frames 0x500 + id to the module, 0x700 + id from it
    timeout_s: 0.1          # a longer silence of the module is a fault
    state_period_s: 0.01    # the module reports its state every 10 ms
    velocity_m_s: 0.082
    current_A: 2.5
    force_N: 200.0
    stroke_m: 0.070

# The simulated cell (runtime/sim): one MuJoCo step per 1 ms tick; PG70-like parallel
# fingers whose rubber pads pinch the cable (the tension controller's plant).
sim:
  timestep_s: 0.001
  fixture_height_m: 0.03
  settle_s: 1.0
  contact_solref_s: 0.002
  impratio: 10.0            # the pads' friction at its full value while the cable slides slowly
  cables:
    # 10 mm nodes: the 30 mm pads hold three of them. With 20 mm nodes they held one or
    # two, and the squeeze and friction jumped as a node entered or left the pads.
    default: {segment_m: 0.01, mass_per_m_kg: 0.03, young_Pa: 1.0e7, damping: 0.001, friction: 0.4}
  gripper:
    kind: fingers
    length_m: 0.03          # finger pads along the cable; the 5x5 tactile array sits in their middle
    friction: 0.6
    jaw_mass_kg: 0.1
    servo_hz: 100.0         # a PG70 holds its commanded width: stiff against the cable
    pad_stiffness_N_m: 4000.0  # the tactile sensor's silicone taxel chambers, per pad
    pad_travel_m: 0.0015
  servo: {bandwidth_hz: 30.0, damping_ratio: 1.0, armature: 0.01}
