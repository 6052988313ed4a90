# Gait-phase identification: how often the estimate's class is right.
id: pi_phase_accuracy
version: '1.0'
description: Share of samples whose phase class from the estimate equals the insoles' ground truth, overall and per true class.
formula: >
  Class of the estimate c(φ̂) = +1 if φ̂ > θ, −1 if φ̂ < −θ, else 0; the truth
  φ ∈ {−1, 0, +1} from the insoles. all = 100 · #{c(φ̂) = φ} / N over the
  samples with both finite; per class k: 100 · #{c(φ̂) = φ = k} / #{φ = k}
  (recall). A classifier's φ̂ is already its class.
inputs:
  - type: phase
    columns: [phase, phase_estimate]
parameters:
  theta: 0.1
output_type: vector
labels: [all, left_single, double, right_single]
unit: '%'
aggregations:
  run: over the run's samples
  runs: [mean, sd]
  subjects: [mean, sd]
better: higher
# The results site plots the accuracy over all samples.
headline: all
