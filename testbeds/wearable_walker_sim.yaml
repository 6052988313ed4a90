# The simulated Wearable Walker and its virtual population. Every constant's
# source is in the docs of src/sim/ (cargo doc), summarised here.
testbed: wearable_walker.yaml        # the device simulated, relative to this file
seed: 20240517
population:
  subjects: 15
  height_mean_m: 1.76                # the reference cohort: 1.76 +- 0.04 m
  height_sd_m: 0.04
  leg_length_ratio: 0.530            # trochanteric height / stature (Winter 2009, tab. 4.1)
  bmi_mean: 23.5
  bmi_sd: 2.0
  offset_sd_deg: 2.0                 # personal joint-angle offsets
  amplitude_sd: 0.06                 # personal range-of-motion scale
  asymmetry_sd: 0.03                 # left/right amplitude difference
  cadence_sd: 0.04                   # personal cadence scale
  stride_cv: 0.025                   # stride-to-stride duration variability (Hausdorff 2005: 1-3 %)
  stride_amplitude_cv: 0.03          # stride-to-stride amplitude variability
  contact_timing_sd_s: 0.05          # contact instants around the kinematics (calibrated: exobench::guide::simulator)
  contact_shift_sd_s: 0.08           # a slow lag of all contacts against the angles ...
  contact_shift_tau_s: 2.0           # ... with this correlation time (calibrated: exobench::guide::simulator)
sensors:
  angle_noise_deg: 0.01              # per-sample: encoder quantization, electrical noise
  angle_play_deg: 0.2                # slowly varying: transmission play, cuff give (calibrated: exobench::guide::simulator) ...
  angle_play_tau_s: 0.2              # ... with this correlation time
  trial_offset_deg: 2.0              # per trial: cuffs re-tightened (between-session sagittal hip/knee error, McGinley et al. 2009: mostly < 2-4 deg)
  fsr_noise_n: 4.0
  fsr_drift_n_per_sqrt_s: 1.0        # baseline drift intensity ...
  fsr_drift_tau_s: 20.0              # ... returning to zero with this time constant (sd 3.2 N per sensor)
  fsr_gain_sd: 0.15                  # sensor-to-sensor gain spread
  fsr_coverage: 0.25                 # share of the sole load the 4 FSRs register (calibrated: exobench::guide::simulator)
  fsr_missed_contact_prob: 0.15      # per sensor and stance: reads nothing (calibrated: exobench::guide::simulator)
  fsr_spurious_prob: 0.02            # per sensor and swing: a brief false reading
  load_cell_noise_n: 0.6
  torque_noise_nm: 0.08
human:
  # Effective impedance with which the wearer holds the intended trajectory
  # against a disturbance (reflex and voluntary tracking, not the passive
  # joint): a few degrees for a residual of tens of N.m (cf. joint
  # quasi-stiffness in gait, Shamaei et al. 2013: 2 to 8 N.m/deg for the knee
  # and hip of a 75 kg adult). With the leg's own inertia (Winter's tables)
  # the damping gives a damping ratio of about 0.5.
  hip_stiffness_nm_per_rad: 600.0
  knee_stiffness_nm_per_rad: 450.0
  hip_damping_nms_per_rad: 50.0
  knee_damping_nms_per_rad: 16.0
  # Soft-tissue and strap compliance of the cuffs.
  cuff_stiffness_n_per_m: 4000.0
  cuff_damping_ns_per_m: 60.0
exo:
  mass_error_sd: 0.05                # true link masses vs the controller's model
  viscous_friction_nms_per_rad: 0.4
  coulomb_friction_nm: 0.3
  actuator_bandwidth_hz: 40.0
