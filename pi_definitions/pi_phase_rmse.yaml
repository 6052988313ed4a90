# Gait-phase identification: how far the estimate is from the truth.
id: pi_phase_rmse
version: '1.0'
description: Root mean square error of the phase estimate against the insoles' ground truth.
formula: >
  RMSE = sqrt( (1/N) Σ (φ̂_i − φ_i)² ) over the samples with both finite.
inputs:
  - type: phase
    columns: [phase, phase_estimate]
parameters: {}
output_type: scalar
unit: '1'
aggregations:
  run: over the run's samples
  runs: [mean, sd]
  subjects: [mean, sd]
better: lower
