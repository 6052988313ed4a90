# Another lab's EUROBENCH trial (jointAngles CSV with `<side>_<joint>_<axis>`
# columns in degrees, and a gaitEvents file in any encoding), normalized to
# exobench's conventions: `;` separator, `time` column, sagittal angles as
# `_y` columns, events as block lists. This map is for labs whose sagittal
# axis is `_z` (e.g. pi_octave_csic's overground trials).
name: eurobench_sagittal_z
description: EUROBENCH joint angles with the sagittal axis as _z, and their gait events
ingest:
  rate_hz: 100
  max_gap_s: 0.05
  tables:
    - file: "*.csv"
      unit: deg
      columns:
        l_hip_z: jointAngles.l_hip_y
        l_knee_z: jointAngles.l_knee_y
        l_ankle_z: jointAngles.l_ankle_y
        r_hip_z: jointAngles.r_hip_y
        r_knee_z: jointAngles.r_knee_y
        r_ankle_z: jointAngles.r_ankle_y
