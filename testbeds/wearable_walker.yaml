# The Wearable Walker lower-limb exoskeleton (PERCRO, Scuola Superiore Sant'Anna),
# as used in EXOSMOOTH. Sagittal plane only.
#
# 7 links: two feet, two shanks, two thighs and the pelvis frame; 8 joints:
# ankle, knee and hip on each side plus the two foot-ground contacts that root
# the chain in the LGF (left foot grounded) and RGF (right foot grounded)
# models. Hip and knee flexion are actuated, the ankle is passive.
#
# Lengths a1..a4 and masses m1..m4 are the published figures. Our reading of
# which link each is: a1/m1 the foot (sole to ankle axis), a2/m2 the shank
# (ankle to knee), a3/m3 the thigh (knee to hip), a4/m4 the pelvis frame (hip
# axis up to the back-pack attachment). Centres of mass lie on the line
# between a link's joints at `com_fraction` of its length from the proximal
# joint of the chain rooted at the foot (ankle for the shank, knee for the
# thigh, hip for the pelvis, ankle for the foot); the published figures give
# no finer placement, so mid-length is used. Link inertia about the centre of
# mass: slender rod, m L^2 / 12.
name: wearable_walker
description: Wearable Walker, 6 sagittal joints (hips and knees actuated), 100 Hz logs
links:
  foot:   { length_mm: 95,  mass_kg: 0.2, com_fraction: 0.5 }   # a1, m1
  shank:  { length_mm: 402, mass_kg: 2.9, com_fraction: 0.5 }   # a2, m2
  thigh:  { length_mm: 407, mass_kg: 4.1, com_fraction: 0.5 }   # a3, m3
  pelvis: { length_mm: 474, mass_kg: 1.2, com_fraction: 0.5 }   # a4, m4
# Ranges of motion (deg): flexion positive for hip and knee, dorsiflexion for the ankle.
joints:
  hip:   { min_deg: -30, max_deg: 125, actuated: true }
  knee:  { min_deg: -5,  max_deg: 125, actuated: true }
  ankle: { min_deg: -70, max_deg: 70,  actuated: false }
actuation:
  transmission_ratio: 73.3
  # Rotor inertia seen at the motor shaft; reflected at the joint times ratio^2.
  rotor_inertia_kgm2: 0.000004
  torque_limit_nm: 40.0
  torque_rate_limit_nm_per_s: 6000.0
insoles:
  # 4 force-sensing resistors per sole, in this order.
  sensors: [heel, met1, met5, toe]
  # Contact when the sole's total force rises above `contact_on_n`, released
  # below `contact_off_n` (hysteresis).
  contact_on_n: 40.0
  contact_off_n: 20.0
  max_force_n: 1200.0
cuffs:
  load_cells_per_cuff: 4
  # Cuff position along its segment, fraction of the segment from the proximal
  # joint (hip for the thigh cuff, knee for the shin cuff).
  thigh_position: 0.55
  shin_position: 0.45
rates:
  log_hz: 100
  control_hz: 100
# The host-side safety layer: no good sensor frame for this long stops the
# session (zero torque and the device's own emergency stop).
safety:
  watchdog_ms: 50
# How the real device is reached: one section per transport, read by it
# (`exobench drive --device udp:HOST:PORT` overrides the address).
device:
  udp:
    # The real device's address in the lab; set it there. Loopback by
    # default, so nothing is ever sent elsewhere by accident.
    address: 127.0.0.1:50010
    local: 127.0.0.1:50011
    # The session key both sides share (64 hex digits, mode 0600), relative
    # to the working folder: `exobench keygen --out wearable_walker.key`,
    # then give the same file to the device. Never committed, never recorded.
    key_file: wearable_walker.key
# How this device's recordings become standardized trials: the topics of
# exobench's own session recordings, which are also those of the ROS 2
# fixtures (../shared/data/mcap/, written by ../shared/tools/make_ros2_fixture.py);
# /exo/phase exists only in exobench's recordings. Each topic's `type` is
# what a live ROS 2 session (`exobench live --ros2`) subscribes with.
ingest:
  max_gap_s: 0.05
  time: log_time
  mcap:
    - topic: /joint_states
      type: sensor_msgs/msg/JointState
      unit: rad
      channels:
        position[l_hip]: jointAngles.l_hip_y
        position[l_knee]: jointAngles.l_knee_y
        position[l_ankle]: jointAngles.l_ankle_y
        position[r_hip]: jointAngles.r_hip_y
        position[r_knee]: jointAngles.r_knee_y
        position[r_ankle]: jointAngles.r_ankle_y
    - topic: /joint_states
      type: sensor_msgs/msg/JointState
      unit: N.m
      channels:
        effort[l_hip]: jointTorques.l_hip_y
        effort[l_knee]: jointTorques.l_knee_y
        effort[r_hip]: jointTorques.r_hip_y
        effort[r_knee]: jointTorques.r_knee_y
    - topic: /exo/torque_command
      type: sensor_msgs/msg/JointState
      unit: N.m
      channels:
        effort[l_hip]: jointTorques.l_hip_y_cmd
        effort[l_knee]: jointTorques.l_knee_y_cmd
        effort[r_hip]: jointTorques.r_hip_y_cmd
        effort[r_knee]: jointTorques.r_knee_y_cmd
    - topic: /insole/left
      type: std_msgs/msg/Float64MultiArray
      unit: N
      channels: { "data[0]": insoles.l_heel, "data[1]": insoles.l_met1, "data[2]": insoles.l_met5, "data[3]": insoles.l_toe }
    - topic: /insole/right
      type: std_msgs/msg/Float64MultiArray
      unit: N
      channels: { "data[0]": insoles.r_heel, "data[1]": insoles.r_met1, "data[2]": insoles.r_met5, "data[3]": insoles.r_toe }
    - topic: /cuff/l_thigh
      type: geometry_msgs/msg/WrenchStamped
      unit: N
      channels: { wrench.force.x: wrench_l_thigh.force_x, wrench.force.y: wrench_l_thigh.force_y, wrench.force.z: wrench_l_thigh.force_z }
    - topic: /cuff/l_thigh
      type: geometry_msgs/msg/WrenchStamped
      unit: N.m
      channels: { wrench.torque.x: wrench_l_thigh.torque_x, wrench.torque.y: wrench_l_thigh.torque_y, wrench.torque.z: wrench_l_thigh.torque_z }
    - topic: /cuff/l_shin
      type: geometry_msgs/msg/WrenchStamped
      unit: N
      channels: { wrench.force.x: wrench_l_shin.force_x, wrench.force.y: wrench_l_shin.force_y, wrench.force.z: wrench_l_shin.force_z }
    - topic: /cuff/l_shin
      type: geometry_msgs/msg/WrenchStamped
      unit: N.m
      channels: { wrench.torque.x: wrench_l_shin.torque_x, wrench.torque.y: wrench_l_shin.torque_y, wrench.torque.z: wrench_l_shin.torque_z }
    - topic: /cuff/r_thigh
      type: geometry_msgs/msg/WrenchStamped
      unit: N
      channels: { wrench.force.x: wrench_r_thigh.force_x, wrench.force.y: wrench_r_thigh.force_y, wrench.force.z: wrench_r_thigh.force_z }
    - topic: /cuff/r_thigh
      type: geometry_msgs/msg/WrenchStamped
      unit: N.m
      channels: { wrench.torque.x: wrench_r_thigh.torque_x, wrench.torque.y: wrench_r_thigh.torque_y, wrench.torque.z: wrench_r_thigh.torque_z }
    - topic: /cuff/r_shin
      type: geometry_msgs/msg/WrenchStamped
      unit: N
      channels: { wrench.force.x: wrench_r_shin.force_x, wrench.force.y: wrench_r_shin.force_y, wrench.force.z: wrench_r_shin.force_z }
    - topic: /cuff/r_shin
      type: geometry_msgs/msg/WrenchStamped
      unit: N.m
      channels: { wrench.torque.x: wrench_r_shin.torque_x, wrench.torque.y: wrench_r_shin.torque_y, wrench.torque.z: wrench_r_shin.torque_z }
    - topic: /exo/phase
      type: std_msgs/msg/Float64MultiArray
      unit: "1"
      optional: true
      channels: { "data[1]": phase.phase_estimate }
