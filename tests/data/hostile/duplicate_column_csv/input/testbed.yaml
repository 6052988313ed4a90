name: wide
description: hostile input (wide)
ingest:
  rate_hz: 100
  tables:
    - file: "*_wide.csv"
      unit: deg
      columns:
        "0": jointAngles.l_hip_y
        "1": jointAngles.l_knee_y
        "2": jointAngles.l_ankle_y
        "3": jointAngles.r_hip_y
        "4": jointAngles.r_knee_y
        "5": jointAngles.r_ankle_y
