# Transparency: how abruptly the controller changes its torque at a phase switch.
id: pi_transition_torque_jerk
version: '1.0'
description: Rate of change of the commanded torque of each actuated joint around the ground truth's phase transitions, and its smoothness.
formula: >
  Rate r_i = (τ_i − τ_{i−1}) / (t_i − t_{i−1}) at (t_{i−1} + t_i)/2. A
  transition is a change of the true class between two samples, at their
  midpoint. transition_rms_rate and transition_peak_rate: RMS and max |r|
  over the rates within ± window_s of any transition (N.m/s); max_step:
  max |τ_i − τ_{i−1}| over the trial (N.m); trial_rms_rate: RMS of r over
  the trial (N.m/s); transition_ldlj: mean over transitions of the log
  dimensionless jerk of τ over the window, −ln( D³ / max|τ'|² · ∫ τ'''² dt )
  (Hogan & Sternad 2009; Balasubramanian et al. 2015), −5.32 for a
  minimum-jerk change, about −12 for a step at 100 Hz.
inputs:
  - type: phase
    columns: [phase]
  - type: jointTorques
    columns: [l_hip_y_cmd, l_knee_y_cmd, r_hip_y_cmd, r_knee_y_cmd]
parameters:
  window_s: 0.15
output_type: matrix
row_labels: [l_hip, l_knee, r_hip, r_knee]
col_labels: [transition_rms_rate, transition_peak_rate, max_step, trial_rms_rate, transition_ldlj]
unit: N.m/s, N.m/s, N.m, N.m/s, 1
aggregations:
  run: over the run's transitions and samples
  runs: [mean, sd]
  subjects: [mean, sd]
# Rates, steps and forces: lower is smoother; the LDLJ is negative, nearer zero smoother.
better: { default: lower, transition_ldlj: higher }
# The results site plots the peak torque rate at transitions, averaged over the joints.
headline: transition_peak_rate
# Rates and jerks are differences of nearly equal samples, which keep fewer
# significant digits than the torques: another build that orders the same
# sums otherwise moves them more than the default tolerance allows.
tolerance: { relative: 1.0e-7, absolute: 1.0e-9 }
