name: c3d_long
description: hostile input (c3d_long)
ingest:
  rate_hz: 100
  c3d:
    unit: deg
    points:
      "LHipAngles[0]": jointAngles.l_hip_y
      "LKneeAngles[0]": jointAngles.l_knee_y
      "LAnkleAngles[0]": jointAngles.l_ankle_y
      "RHipAngles[0]": jointAngles.r_hip_y
      "RKneeAngles[0]": jointAngles.r_knee_y
      "RAnkleAngles[0]": jointAngles.r_ankle_y
