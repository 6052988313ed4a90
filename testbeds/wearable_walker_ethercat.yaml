# The Wearable Walker on an EtherCAT bus: its hips and knees on 4 CiA 402
# drives in cyclic synchronous torque (CST) at 1 kHz, every drive-side
# limit on. Start a lab's file from this one; the body, insoles, cuffs and
# ingest map are wearable_walker.yaml's (a test keeps them equal).
#
# The drives here are the ones the tests run against: KickCAT's emulation
# of an Ingenia EVS-NET (vendor 0x029c, product 0x03b11002, rated torque
# 1 N.m, a 2^17-count encoder). `exobench ethercat scan IFACE` lists a real
# bus's SubDevices, their identities and PDO maps, to fill in yours.
# Guide: `cargo doc --open`, exobench::guide::ethercat.
name: wearable_walker_ethercat
description: Wearable Walker on 4 CiA 402 EtherCAT drives (CST, 1 kHz), 100 Hz logs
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
  # Each drive's max motor speed 0x6080 comes from this, through the
  # transmission (720 deg/s: 8796 rpm at the motor). A walking knee peaks
  # near 400 deg/s; the limit is for a runaway, not for gait.
  max_joint_speed_deg_s: 720.0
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
  # The bus's cycle: one frame, one tick, every millisecond.
  control_hz: 1000
# The host-side safety layer: no good sensor frame for this long stops the
# session (zero torque and the device's own emergency stop).
safety:
  watchdog_ms: 50
device:
  ethercat:
    # The NIC the bus is on, used for nothing else (`--device
    # ethercat:IFACE` overrides it). Give exobench CAP_NET_RAW (or run it
    # as root) to open it.
    interface: eth1
    # Cycles in a row with a wrong working counter before the stop.
    wkc_tolerance: 3
    # How long a frame may take to come back, ms. About two cycles on a
    # real-time host with a dedicated NIC; the tests' emulator on a loaded
    # 2-core machine needs 20.
    frame_timeout_ms: 2
    # Real drives take tens to hundreds of ms from SAFE-OP to OP, more with
    # distributed clocks; the session waits this long with process data
    # flowing, then names each SubDevice short of OP.
    op_timeout_ms: 10000
    # After the arm, every drive must be in operation enabled in CST
    # (0x6061 = 10) within this; else the stop names the one that is not.
    enable_timeout_ms: 1000
    # Channels no drive gives (insoles, cuffs, ankles): map each to a PDO
    # entry of the SubDevice that measures it, as below, e.g.
    #   sensors:
    #     - { channel: fsr.l_heel, subdevice: { position: 4 },
    #         identity: { vendor: 0x2, product: 0xbbc3052 },
    #         object: '0x6000:11', type: i16, scale: 0.05, offset: -2.0 }
    # or fill them from a recorded walk, on a bench only: arming with
    # replayed channels needs `exobench drive --bench`, since no one
    # wearing the device may be timed by a recording.
    # `exobench drive --sim --fast --record testbeds/walk.mcap` makes one.
    replay: walk.mcap
    # One drive per actuated joint. Limits: every one the drive's
    # dictionary has is written from this testbed before OP, read back and
    # compared; `opt_out: [name, ...]` leaves one out, and the session
    # prints what each drive took. Names: max_torque (0x6072, else
    # 0x60E0/0x60E1), max_current (0x6073), software_position_limits
    # (0x607D), max_motor_speed (0x6080), quick_stop_option (0x605A),
    # abort_connection_option (0x6007), sm_watchdog.
    drives:
      - joint: l_hip
        subdevice: { position: 0 }            # or { alias: N }, from the drive's EEPROM
        identity: { vendor: 0x029c, product: 0x03b11002 }
        counts_per_rev: 131072                # 0x6064 counts per motor revolution
        gear_ratio: 73.3                      # motor turns per joint turn
        rated_torque_mnm: 1000                # 0x6076; read from the drive and compared
        direction: 1                          # -1 where the motor turns against flexion
        velocity_unit: counts_per_s           # 0x606C's unit: counts_per_s, rpm, or a factor
        limits: { opt_out: [] }               # every limit the drive has, as above
      - joint: l_knee
        subdevice: { position: 1 }            # or { alias: N }, from the drive's EEPROM
        identity: { vendor: 0x029c, product: 0x03b11002 }
        counts_per_rev: 131072                # 0x6064 counts per motor revolution
        gear_ratio: 73.3                      # motor turns per joint turn
        rated_torque_mnm: 1000                # 0x6076; read from the drive and compared
        direction: -1                         # -1 where the motor turns against flexion
        velocity_unit: counts_per_s           # 0x606C's unit: counts_per_s, rpm, or a factor
        limits: { opt_out: [] }               # every limit the drive has, as above
      - joint: r_hip
        subdevice: { position: 2 }            # or { alias: N }, from the drive's EEPROM
        identity: { vendor: 0x029c, product: 0x03b11002 }
        counts_per_rev: 131072                # 0x6064 counts per motor revolution
        gear_ratio: 73.3                      # motor turns per joint turn
        rated_torque_mnm: 1000                # 0x6076; read from the drive and compared
        direction: 1                          # -1 where the motor turns against flexion
        velocity_unit: counts_per_s           # 0x606C's unit: counts_per_s, rpm, or a factor
        limits: { opt_out: [] }               # every limit the drive has, as above
      - joint: r_knee
        subdevice: { position: 3 }            # or { alias: N }, from the drive's EEPROM
        identity: { vendor: 0x029c, product: 0x03b11002 }
        counts_per_rev: 131072                # 0x6064 counts per motor revolution
        gear_ratio: 73.3                      # motor turns per joint turn
        rated_torque_mnm: 1000                # 0x6076; read from the drive and compared
        direction: -1                         # -1 where the motor turns against flexion
        velocity_unit: counts_per_s           # 0x606C's unit: counts_per_s, rpm, or a factor
        limits: { opt_out: [] }               # every limit the drive has, as above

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
