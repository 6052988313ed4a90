# Gait-phase estimation: does the estimate move steadily through a transition?
id: pi_monotonicity
version: '1.0'
description: RMSE between the estimate around each double stance and the same samples sorted, mean over transitions.
formula: >
  For each double stance between opposite single stances (φ −1 → 0 → +1 or
  +1 → 0 → −1), the window W of samples within ± cycle_fraction · T̄ / 2 of
  the double stance's midpoint, T̄ the mean stride so far (left single
  stance entry to the next); m = sqrt( (1/|W|) Σ (φ̂_i − s_i)² ), s the
  window's φ̂ sorted in the transition's direction. The PI is the mean of m
  over transitions; 0 is perfectly monotonic. Transitions before the first
  complete stride are not scored.
inputs:
  - type: phase
    columns: [phase, phase_estimate]
parameters:
  cycle_fraction: 0.25
output_type: scalar
unit: '1'
aggregations:
  run: mean over transitions
  runs: [mean, sd]
  subjects: [mean, sd]
better: lower
