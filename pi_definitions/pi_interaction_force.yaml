# Transparency: how hard the exoskeleton pushes on the wearer.
id: pi_interaction_force
version: '1.0'
description: Interaction force at each cuff, over the trial, per true phase and around phase transitions.
formula: >
  |f| = sqrt(fx² + fy² + fz²) of the cuff's load cell. rms, peak and
  mean_abs of |f| over the trial; rms_left_single, rms_double,
  rms_right_single: RMS of |f| over the samples of each true phase;
  rms_transition: RMS of |f| over the samples within ± window_s of any
  change of the true phase (at the midpoint of the two samples).
inputs:
  - type: phase
    columns: [phase]
  - type: wrench_l_thigh
    columns: [force_x, force_y, force_z]
  - type: wrench_l_shin
    columns: [force_x, force_y, force_z]
  - type: wrench_r_thigh
    columns: [force_x, force_y, force_z]
  - type: wrench_r_shin
    columns: [force_x, force_y, force_z]
parameters:
  window_s: 0.15
output_type: matrix
row_labels: [l_thigh, l_shin, r_thigh, r_shin]
col_labels: [rms, peak, mean_abs, rms_left_single, rms_double, rms_right_single, rms_transition]
unit: N
aggregations:
  run: over the run's samples
  runs: [mean, sd]
  subjects: [mean, sd]
better: lower
# The results site plots the RMS cuff force around transitions, averaged over the cuffs.
headline: rms_transition
