# EUROBENCH gait PI, computed from gait events alone.
id: pi_gait_phase_duration
version: '1.0'
description: Duration of each gait phase as a percentage of the gait cycle, per side.
formula: >
  Gait cycle T_k of side X: time between consecutive X heel strikes.
  stance = (X toe off - X heel strike) / T_k; swing = 100 - stance;
  double support 1 = (other toe off - X heel strike) / T_k, for the other toe off
  immediately following the X heel strike; double support 2 = (X toe off - other
  heel strike) / T_k, likewise; single support = stance - ds1 - ds2. Each is the
  mean over cycles, in %. Pairing `upstream` (default) matches the k-th interval
  with the k-th cycle as the upstream EUROBENCH code does; `cycle` matches each
  interval with the cycle containing it.
inputs:
  - type: gaitEvents
    keys: [l_heel_strike, l_toe_off, r_heel_strike, r_toe_off]
parameters:
  pairing: upstream
output_type: vector
labels: [left stance, left swing, right stance, right swing, left double_support1, left double_support2, left single_support, right double_support1, right double_support2, right single_support]
unit: '%'
aggregations:
  run: mean over gait cycles
  runs: [mean, sd]
  subjects: [mean, sd]
