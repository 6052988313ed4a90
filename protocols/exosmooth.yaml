# The EXOSMOOTH gait-phase experiment (Lippi, Camardella, Filippeschi,
# Porcini) on the Wearable Walker. Per subject: an unassisted calibration
# trial on the treadmill at 1, 2, 3, 3.5, 3, 2, 1 km/h (30 s each, about 2 s
# speed changes), then FSM, sFSM and Blend at 1 km/h (30 s), 3.5 km/h (30 s)
# and over 7 m of ground at free speed. Trials are conditions 1..10 in order.
id: exosmooth
version: '1.0'
description: Gait-phase identification and FSM / sFSM / Blend transparency control on the Wearable Walker
subjects: 15
ramp_s: 2.0
start_stop_s: 1.5
free_speed: { mean_kmh: 3.0, sd_kmh: 0.3 }
controllers:
  fsm:   { kind: fsm, threshold: 0.1 }
  sfsm:  { kind: sfsm, threshold: 0.1, time_constant_s: 0.08 }
  blend: { kind: blend, law: linear, width: 1.0 }
trials:
  - { id: calibration, controller: none, terrain: treadmill, speeds_kmh: [1, 2, 3, 3.5, 3, 2, 1], segment_s: 30 }
  - { id: fsm_1kmh, controller: fsm, terrain: treadmill, speeds_kmh: [1], segment_s: 30 }
  - { id: fsm_3.5kmh, controller: fsm, terrain: treadmill, speeds_kmh: [3.5], segment_s: 30 }
  - { id: fsm_overground, controller: fsm, terrain: overground, distance_m: 7 }
  - { id: sfsm_1kmh, controller: sfsm, terrain: treadmill, speeds_kmh: [1], segment_s: 30 }
  - { id: sfsm_3.5kmh, controller: sfsm, terrain: treadmill, speeds_kmh: [3.5], segment_s: 30 }
  - { id: sfsm_overground, controller: sfsm, terrain: overground, distance_m: 7 }
  - { id: blend_1kmh, controller: blend, terrain: treadmill, speeds_kmh: [1], segment_s: 30 }
  - { id: blend_3.5kmh, controller: blend, terrain: treadmill, speeds_kmh: [3.5], segment_s: 30 }
  - { id: blend_overground, controller: blend, terrain: overground, distance_m: 7 }
# The online-training session (run by `exobench reproduce` after the trials):
# 5 min unassisted, then 5 min with Blend fed by the online estimate, which
# starts from the subject's calibration MLP and is retrained every 20 s on the
# last 20 s, one sequential epoch per cycle (the reference's scheme). Trained
# inside the simulated tick so that the session is deterministic.
online:
  speed_kmh: 2.0
  unassisted_s: 300
  assisted_s: 300
  controller: blend
  training: { synchronous: true }
# The estimators cross-validated on each subject's calibration trial, and the
# one trained on the whole trial and run in the loop of the closed-loop trials.
calibration:
  estimators: [linear, mlp, mlp-class]
  in_the_loop: mlp
  # The reference concludes the linear regression "is not significantly
  # worse" than the network. Its own table has the linear RMSE 0.14 above
  # the MLP's, so the claim is about accuracy (2.01 points apart there):
  # checked as non-inferiority by 2.5 points, on the end of the 95 %
  # interval of the paired difference over subjects.
  non_inferiority:
    estimator: linear
    against: mlp
    accuracy: 2.5
    claim: the linear regression is not significantly worse than the MLP
# What the reference published (../shared/reference/README.md), each with the
# paper's table or figure label.
published:
  cross_validation:
    cite: 'Table "tab:my-table": 5-fold cross-validation on the calibration trial, averaged over 15 subjects'
    rmse: { linear: 0.51, mlp: 0.37, mlp-class: 0.75 }
    accuracy: { linear: 82.56, mlp: 84.57, mlp-class: 87.04 }
  monotonicity:
    cite: 'Figure "monotone": monotonicity of the estimates'
    value: { linear: 0.0491, mlp: 0.0042 }
