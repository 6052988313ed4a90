# Gait-phase identification: which classes are mistaken for which.
id: pi_phase_confusion
version: '1.0'
description: Confusion matrix of the phase classes, sample counts.
formula: >
  M[i][j] = #{φ = class i and c(φ̂) = class j}, classes left single stance
  (φ = −1), double stance (0), right single stance (+1); c(φ̂) by the
  threshold θ as in pi_phase_accuracy. Rows are the truth.
inputs:
  - type: phase
    columns: [phase, phase_estimate]
parameters:
  theta: 0.1
output_type: matrix
row_labels: [left_single, double, right_single]
col_labels: [left_single, double, right_single]
unit: samples
aggregations:
  run: counts over the run's samples
  runs: [sum]
  subjects: [sum]
