# EUROBENCH gait PI, computed from gait events alone.
id: pi_cadence
version: '1.0'
description: Steps per minute.
formula: >
  Mean over consecutive heel strikes of either foot of 60 / (t_{i+1} - t_i).
  Heel strikes of both feet at the same instant make no step and are skipped.
inputs:
  - type: gaitEvents
    keys: [l_heel_strike, r_heel_strike]
parameters: {}
output_type: scalar
unit: steps/min
aggregations:
  run: mean over steps
  runs: [mean, sd]
  subjects: [mean, sd]
