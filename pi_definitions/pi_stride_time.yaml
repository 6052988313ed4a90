# EUROBENCH gait PI, computed from gait events alone.
id: pi_stride_time
version: '1.0'
description: Duration of every stride (gait cycle), per side.
formula: Differences of consecutive heel strikes of the same side, s.
inputs:
  - type: gaitEvents
    keys: [l_heel_strike, r_heel_strike]
parameters: {}
output_type: vector_of_vector
labels: [left, right]
unit: s
aggregations:
  run: every stride
  runs: [mean, sd]
  subjects: [mean, sd]
