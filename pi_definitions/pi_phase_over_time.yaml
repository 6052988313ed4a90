# Gait-phase identification as a session goes on (online training).
id: pi_phase_over_time
version: '1.0'
description: Accuracy and RMSE over the last seconds and over everything so far, every step of trial time.
formula: >
  Every step_s of trial time t, a row: t; accuracy (%) and RMSE over the
  samples in (t − window_s, t]; accuracy and RMSE over all samples up to t
  (as pi_phase_accuracy "all" with threshold θ, and pi_phase_rmse).
inputs:
  - type: phase
    columns: [phase, phase_estimate]
parameters:
  theta: 0.1
  window_s: 5.0
  step_s: 1.0
output_type: matrix
col_labels: [time, window_accuracy, window_rmse, cumulative_accuracy, cumulative_rmse]
unit: s, %, 1, %, 1
aggregations:
  run: one row per step
  runs: [mean]
  subjects: [mean]
