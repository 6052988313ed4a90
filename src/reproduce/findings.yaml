# The reference's findings as a reproduction reports them (see
# `findings.rs`): for each, the claim, our numbers (`ours`) and, where the
# numbers say more, a note. `{name}` is a value the code fills in, already
# formatted; the code says which values each text has.

accuracy_order:
  claim: classifier accuracy above MLP above linear
  ours: "{cls} % > {mlp} % > {lin} %"

rmse_order:
  claim: MLP RMSE below linear below classifier
  ours: "{mlp} < {lin} < {cls}"
  note: >-
    the published classifier RMSE ({pub_rmse}) is above the largest any classifier
    at its published accuracy can have (every error a left/right swap:
    2·√(1 − {pub_acc}) = {pub_max}), so it was not computed from the same class
    decisions as the accuracy; ours is √(1 − accuracy) = {ours}, i.e. its errors
    are one class step, as a classifier of the angles makes them

monotonicity:
  claim: the MLP more monotonic than the linear fit
  ours: "{mlp} < {lin}"
  note: >-
    an estimate's non-monotonicity over a transition is about its slope there times the
    angle error: the linear fit is shallow everywhere, the MLP ramps from one phase to the
    next over the spread of the contact instants, steeply; the published 0.0042 needs an
    estimate flat but for a step of a sample or two, i.e. contact instants the angles
    predict exactly, which on this testbed makes the networks 91–96 % accurate
    (exobench::guide::simulator)

below_calibration:
  claim: >-
    closed-loop accuracy below calibration, cell by cell ({estimator} in the loop against
    its training row)
  ours: "{below} of {cells} cells below {training} %: {list} %"
  note: >-
    the cells lie from {lo} to {hi} points of the training row, so which side
    a cell falls on is the cohort's draw; the reference's lie 4 to 16 points
    below, a difference between the calibration and the closed-loop trials this
    testbed does not have (exobench::guide::simulator)

hardest_walking:
  claim: "{controller}'s hardest walking is {theirs} (published {published} %, the lowest of {controller}'s)"
  ours: "lowest {ours}: {list} %"
  note: >-
    {controller}'s cells lie within {spread} points of each other here; what makes
    one walking harder in the reference (gait initiation overground, the
    wearer's response to a switch) is not modelled (exobench::guide::simulator)

torque_rate_order:
  claim: FSM the highest transition torque rate, Blend the lowest
  ours: "peak rate FSM {fsm}, sFSM {sfsm}, Blend {blend} N.m/s"
  note: >-
    Blend's weight follows φ̂ sample by sample, and near transitions a steep estimate
    (an MLP's) jumps by tenths between samples, while sFSM filters its switch

blend_force:
  claim: Blend's interaction force below FSM's
  ours: "RMS Blend {blend} N < FSM {fsm} N"

non_inferiority:
  claim: "{claim} (the signed-rank test over subjects, then non-inferiority: {margins})"
  ours: "{estimator} − {against}, Hodges–Lehmann over subjects: {measures}"
  margin: "{measure} {side} by less than {margin}"
  measure: "{measure} {hl} [{low}, {high}] at {level} % (Wilcoxon p {p}, d_z {d_z})"
  too_few: "{measure}: {too_few}"
  reason: "the margin: {reason}"
  not_better: "{against} is not significantly better on every measure with a margin"
  wide: >-
    an end of the interval passes its margin: these subjects do not rule out a larger
    deficit

online_accuracy:
  claim: >-
    online accuracy above off-line: the network's windowed accuracy averaged from {after_s} s
    on (published {published} %) above every closed-loop cell (published at most {offline} %)
  ours: "{mean} ± {sd} % (session `{session}`) against the highest cell, {trial} {best} %"
  note: >-
    {cycles} training cycles of one sequential epoch each do not bring the network to
    the off-line fits here, and on this testbed no estimator of the six angles
    passes about 88 %, so a network of the last 20 s has nothing to gain on them
    (exobench::guide::simulator)

online_rmse:
  claim: online RMSE above off-line ("slightly larger than the one obtained off-line")
  ours: "{mean} ± {sd} against {offline}, the closed-loop cells' mean"
