# Another lab's EUROBENCH trial (jointAngles CSV with `<side>_<joint>_<axis>`
# columns in degrees, and a gaitEvents file in any encoding), normalized to
# exobench's conventions: `;` separator, `time` column, sagittal angles as
# `_y` columns, events as block lists. This map is for labs whose sagittal
# axis is `_y` (e.g. rrd_pi_slope's IMU capture).
name: eurobench_sagittal_y
description: EUROBENCH joint angles with the sagittal axis as _y, and their gait events
ingest:
  rate_hz: 100
  max_gap_s: 0.05
  tables:
    - file: "*_jointAngles.csv"
      unit: deg
      columns:
        l_hip_y: jointAngles.l_hip_y
        l_knee_y: jointAngles.l_knee_y
        l_ankle_y: jointAngles.l_ankle_y
        r_hip_y: jointAngles.r_hip_y
        r_knee_y: jointAngles.r_knee_y
        r_ankle_y: jointAngles.r_ankle_y
  events:
    file: "*_gaitEvents.yaml"
