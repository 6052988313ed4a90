name: amplification
description: hostile input (amplification)
ingest:
  rate_hz: 10000
  max_gap_s: 10
  mcap:
    - topic: /lab/state
      unit: deg
      channels:
        "q[0]": jointAngles.l_hip_y
        "q[1]": jointAngles.l_knee_y
        "q[2]": jointAngles.l_ankle_y
        "q[3]": jointAngles.r_hip_y
        "q[4]": jointAngles.r_knee_y
        "q[5]": jointAngles.r_ankle_y
