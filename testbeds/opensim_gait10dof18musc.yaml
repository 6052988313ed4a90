# OpenSim's example walking trial (Gait10dof18musc, subject01): inverse
# kinematics (60 Hz, degrees) and the ground reaction forces of two force
# plates (600 Hz, N). No exoskeleton: a lab testbed, only a map.
#
# Sign conventions: OpenSim's hip_flexion and ankle_angle are flexion and
# dorsiflexion positive, as the standardized files; knee_angle is negative in
# flexion (range -120..10 deg in this model), so it is flipped, and so is its
# moment (the generalized force along knee_angle). The standardized
# jointTorques file holds the joints the Wearable Walker actuates (hips and
# knees); the ankle moment has no column there and is left out. The plate
# whose force is `ground_force_v*` is under the right foot, `1_ground_force_v*`
# under the left (ExperimentalData/subject01_walk_grf.xml). Contact above 20 N
# of vertical force.
name: opensim_gait10dof18musc
description: OpenSim Gait10dof18musc example trial, IK angles and force-plate contact
ingest:
  rate_hz: 100
  max_gap_s: 0.05
  tables:
    - file: "*_IK.mot"
      unit: deg
      columns:
        hip_flexion_l: jointAngles.l_hip_y
        knee_angle_l: -jointAngles.l_knee_y
        ankle_angle_l: jointAngles.l_ankle_y
        hip_flexion_r: jointAngles.r_hip_y
        knee_angle_r: -jointAngles.r_knee_y
        ankle_angle_r: jointAngles.r_ankle_y
    - file: "*_ID.sto"
      unit: N.m
      columns:
        hip_flexion_l_moment: jointTorques.l_hip_y
        knee_angle_l_moment: -jointTorques.l_knee_y
        hip_flexion_r_moment: jointTorques.r_hip_y
        knee_angle_r_moment: -jointTorques.r_knee_y
  contact:
    file: "*_grf.mot"
    left: 1_ground_force_vy
    right: ground_force_vy
    threshold_n: 20
