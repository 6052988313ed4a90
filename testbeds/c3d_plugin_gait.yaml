# A Vicon Plug-in Gait session in C3D (e.g. ../shared/data/c3d/.../gait-pig.c3d):
# the model's joint angles, stored as points labelled `<subject>:LHipAngles`
# and so on, x = sagittal (hip and knee flexion, ankle dorsiflexion positive,
# as the standardized files), and the file's Foot Strike / Foot Off events.
name: c3d_plugin_gait
description: Vicon Plug-in Gait joint angles and events from C3D
ingest:
  rate_hz: 100
  max_gap_s: 0.05
  c3d:
    unit: deg
    events: true
    points:
      "LHipAngles[0]": jointAngles.l_hip_y
      "LKneeAngles[0]": jointAngles.l_knee_y
      "LAnkleAngles[0]": jointAngles.l_ankle_y
      "RHipAngles[0]": jointAngles.r_hip_y
      "RKneeAngles[0]": jointAngles.r_knee_y
      "RAnkleAngles[0]": jointAngles.r_ankle_y
