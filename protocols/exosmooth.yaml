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
# The online-training sessions, walked by `exobench reproduce` after the
# trials. The first is the reference's (section "Neural Network On-line
# Training"); the others go beyond it. Trained inside the simulated tick so
# that each session is deterministic.
online:
  - id: as_published
    about: 'the reference''s session (section "Neural Network On-line Training"): 5 min unassisted, then 5 min with Blend at 3.5 km/h; the network starts from small random weights, is trained every 20 s on the last 20 s with `trains` for one epoch, and only observes: Blend runs on the linear regression of the closed-loop trials'
    speed_kmh: 3.5
    unassisted_s: 300
    assisted_s: 300
    controller: blend
    start: random
    drives: false
    training: { synchronous: true }
  - id: warm_start_driving
    about: 'the same training, starting from the subject''s calibration MLP, at 2 km/h, with Blend fed by the online network'
    beyond_the_paper: true
    speed_kmh: 2.0
    unassisted_s: 300
    assisted_s: 300
    controller: blend
    start: calibration
    drives: true
    training: { synchronous: true }
  # The reference's future work: "online training can be used to reduce the
  # interaction forces between the user and the robot during the
  # transitions". The session above with the transition term added to the
  # objective, compared with it subject by subject.
  - id: transition_aware
    about: 'the session above with the objective the reference proposes as future work: the phase error plus the step of the estimate around transitions, weighted by the cuff forces and torque rates measured there'
    beyond_the_paper: true
    speed_kmh: 2.0
    unassisted_s: 300
    assisted_s: 300
    controller: blend
    start: calibration
    drives: true
    against: warm_start_driving
    training:
      synchronous: true
      objective: { kind: transitions, weight: 1.0, window_s: 0.15 }
# The estimators cross-validated on each subject's calibration trial; the
# one trained on the whole trial and run in the loop of the closed-loop
# trials, as in the reference's table "OnlineLin"; and one more run in the
# same loop, beyond the reference.
calibration:
  estimators: [linear, mlp, mlp-class]
  in_the_loop: linear
  also_in_the_loop: [mlp]
  non_inferiority:
    estimator: linear
    against: mlp
    accuracy: 2.5
    claim: neural networks perform better than linear regression, yet the linear regression is not significantly worse
    reason: 'the reference''s own table has the linear RMSE 0.14 above the MLP''s, so its claim is about accuracy, where they are 2.01 points apart: a margin of 2.5 points allows that published gap and little more, and is judged on the end of the 95 % interval of the paired difference over subjects'
# What the reference published (../shared/reference/README.md and the
# paper's tables), each with the paper's table or figure label.
published:
  cross_validation:
    cite: 'Table "tab:my-table": 5-fold cross-validation on the calibration trial, averaged over 15 subjects'
    rmse: { linear: 0.51, mlp: 0.37, mlp-class: 0.75 }
    accuracy: { linear: 82.56, mlp: 84.57, mlp-class: 87.04 }
  monotonicity:
    cite: 'Figure "monotone": monotonicity of the estimates'
    value: { linear: 0.0491, mlp: 0.0042 }
  closed_loop:
    cite: 'Table "OnlineLin": the linear regression trained on the whole calibration trial (no cross-validation), in the loop of each controller, averaged over 15 subjects'
    estimator: linear
    training: { rmse: 0.44, accuracy: 83.51 }
    trials:
      fsm_1kmh: { rmse: 0.43, accuracy: 70.23 }
      fsm_3.5kmh: { rmse: 0.43, accuracy: 79.41 }
      fsm_overground: { rmse: 0.53, accuracy: 73.49 }
      sfsm_1kmh: { rmse: 0.43, accuracy: 76.46 }
      sfsm_3.5kmh: { rmse: 0.43, accuracy: 78.65 }
      sfsm_overground: { rmse: 0.56, accuracy: 69.70 }
      blend_1kmh: { rmse: 0.42, accuracy: 74.28 }
      blend_3.5kmh: { rmse: 0.42, accuracy: 77.89 }
      blend_overground: { rmse: 0.53, accuracy: 67.06 }
  online:
    cite: 'Figures "PerformanceTEMP" and "RMSETEMP": accuracy over the last 5 s, on average 87 % after the first 10 s, above the off-line cases (at most 80 %); RMSE slightly larger than off-line'
    session: as_published
    windowed_accuracy: 87
    after_s: 10
    offline_accuracy_at_most: 80
