#!/usr/bin/env python3
"""Golden case for the trial PIs: a small standardized run (input/) and the
PI values (expected/) computed here from the definitions in
pi_definitions/, independently of the Rust code (plain batch loops, no
streaming). Run from anywhere: python3 tests/data/trial_pi_small/generate.py
"""
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
INP = os.path.join(HERE, "input")
EXP = os.path.join(HERE, "expected")
PREFIX = "subject_01_cond_02_run_01"
RATE = 20.0
N = 130  # 6.5 s
THETA, WIN_S, STEP_S, FRACTION, W = 0.1, 5.0, 1.0, 0.25, 0.15

# A deterministic pseudo-random sequence (no numpy needed).
state = 12345


def rnd():
    global state
    state = (1103515245 * state + 12345) % 2**31
    return state / 2**31 - 0.5


# Truth: strides of 24 samples (1.2 s): left single 9, double 3, right single 9, double 3.
pattern = [-1] * 9 + [0] * 3 + [1] * 9 + [0] * 3
t = [i / RATE for i in range(N)]
phi = [pattern[(i + 4) % 24] for i in range(N)]
phi_hat = [max(-1.0, min(1.0, math.sin(2 * math.pi * (i + 4 - 10.5) / 24.0) * 1.1 + 0.7 * rnd())) for i in range(N)]
tau = [[0.0] * 4 for _ in range(N)]
for i in range(N):
    for j in range(4):
        base = (5.0 + 3 * j) * (1 if phi[i] >= 0 else -1)  # an FSM-like switch
        tau[i][j] = base + 2.0 * math.sin(0.7 * i + j) + 0.5 * rnd()
cuff = [[[0.0] * 3 for _ in range(4)] for _ in range(N)]
for i in range(N):
    for c in range(4):
        cuff[i][c] = [20 * math.sin(0.3 * i + c) + 5 * rnd(), 3 * rnd(), 2.0 + rnd()]


def fmt(x):
    return repr(float(x))


os.makedirs(INP, exist_ok=True)
os.makedirs(EXP, exist_ok=True)
with open(os.path.join(INP, PREFIX + "_phase.csv"), "w") as f:
    f.write("time;phase;phase_estimate\n")
    for i in range(N):
        f.write(f"{fmt(t[i])};{phi[i]};{fmt(phi_hat[i])}\n")
with open(os.path.join(INP, PREFIX + "_jointTorques.csv"), "w") as f:
    f.write("time;l_hip_y;l_knee_y;r_hip_y;r_knee_y;l_hip_y_cmd;l_knee_y_cmd;r_hip_y_cmd;r_knee_y_cmd\n")
    for i in range(N):
        f.write(";".join([fmt(t[i])] + [fmt(0.9 * v) for v in tau[i]] + [fmt(v) for v in tau[i]]) + "\n")
for c, name in enumerate(["l_thigh", "l_shin", "r_thigh", "r_shin"]):
    with open(os.path.join(INP, f"{PREFIX}_wrench_{name}.csv"), "w") as f:
        f.write("time;force_x;force_y;force_z;torque_x;torque_y;torque_z\n")
        for i in range(N):
            f.write(";".join([fmt(t[i])] + [fmt(v) for v in cuff[i][c]] + ["0", "0", "0"]) + "\n")


def cls(v, th):
    return 1 if v > th else (-1 if v < -th else 0)


def rms(v):
    return math.sqrt(sum(x * x for x in v) / len(v))


# Accuracy, confusion, RMSE.
conf = [[0] * 3 for _ in range(3)]
for i in range(N):
    conf[phi[i] + 1][cls(phi_hat[i], THETA) + 1] += 1
acc = [100.0 * sum(conf[k][k] for k in range(3)) / N] + [100.0 * conf[k][k] / sum(conf[k]) for k in range(3)]
rmse = math.sqrt(sum((phi_hat[i] - phi[i]) ** 2 for i in range(N)) / N)

# Over time: a row at the first sample at or after t0 + k * step.
rows = []
next_t = t[0] + STEP_S
for i in range(N):
    if t[i] + 1e-9 >= next_t:
        win = [k for k in range(i + 1) if t[k] > t[i] - WIN_S]
        allk = list(range(i + 1))
        a = lambda ks: 100.0 * sum(1 for k in ks if cls(phi_hat[k], THETA) == phi[k]) / len(ks)
        r = lambda ks: math.sqrt(sum((phi_hat[k] - phi[k]) ** 2 for k in ks) / len(ks))
        rows.append([t[i], a(win), r(win), a(allk), r(allk)])
        next_t += STEP_S

# Monotonicity.
left_entries, mono = [], []
before, ds_start = None, None
for i in range(1, N):
    p, c = phi[i - 1], phi[i]
    if p == c:
        continue
    if c == -1:
        left_entries.append(t[i])
    if p != 0 and c == 0:
        before, ds_start = p, t[i]
    elif p == 0 and c != 0:
        if before is not None and before == -c and len(left_entries) >= 2:
            stride = (left_entries[-1] - left_entries[0]) / (len(left_entries) - 1)
            half = 0.5 * FRACTION * stride
            centre = 0.5 * (ds_start + t[i])
            if t[-1] >= centre + half - 1e-9:
                w = [phi_hat[k] for k in range(N) if abs(t[k] - centre) <= half + 1e-9]
                s = sorted(w, reverse=(c < before))
                mono.append(math.sqrt(sum((a - b) ** 2 for a, b in zip(w, s)) / len(w)))
        before = None
    else:
        before = None
monotonicity = sum(mono) / len(mono)

# Transitions at midpoints; union windows.
trans = [0.5 * (t[i - 1] + t[i]) for i in range(1, N) if phi[i] != phi[i - 1]]
near = lambda x: any(abs(c - x) <= W + 1e-9 for c in trans)


def ldlj(ts, x):
    d = ts[-1] - ts[0]
    dt = d / (len(x) - 1)
    peak = max(abs(x[k + 1] - x[k]) / dt for k in range(len(x) - 1))
    j2 = sum(((x[k + 3] - 3 * x[k + 2] + 3 * x[k + 1] - x[k]) / dt**3) ** 2 * dt for k in range(len(x) - 3))
    return -math.log(d**3 / peak**2 * j2)


jerk = []
for j in range(4):
    rates = [((tau[i][j] - tau[i - 1][j]) / (t[i] - t[i - 1]), 0.5 * (t[i] + t[i - 1])) for i in range(1, N)]
    nr = [r for r, m in rates if near(m)]
    steps = [abs(tau[i][j] - tau[i - 1][j]) for i in range(1, N)]
    ld = []
    for c in trans:
        if t[-1] + 1e-9 >= c + W:
            ks = [k for k in range(N) if abs(t[k] - c) <= W + 1e-9]
            ld.append(ldlj([t[k] for k in ks], [tau[k][j] for k in ks]))
    jerk.append([rms(nr), max(abs(r) for r in nr), max(steps), rms([r for r, _ in rates]), sum(ld) / len(ld)])

force = []
for c in range(4):
    m = [math.sqrt(sum(v * v for v in cuff[i][c])) for i in range(N)]
    row = [rms(m), max(m), sum(m) / N]
    for k in (-1, 0, 1):
        row.append(rms([m[i] for i in range(N) if phi[i] == k]))
    row.append(rms([m[i] for i in range(N) if near(t[i])]))
    force.append(row)


def flow(v):
    return "[" + ", ".join(fmt(x) for x in v) + "]"


def labels(v):
    return "[" + ", ".join(f"'{x}'" for x in v) + "]"


def write(name, text):
    with open(os.path.join(EXP, name + ".yaml"), "w") as f:
        f.write(text)


CL = ["left_single", "double", "right_single"]
write("pi_phase_accuracy", f"type: 'vector'\nlabel: {labels(['all'] + CL)}\nvalue: {flow(acc)}\n")
write("pi_phase_confusion", f"type: 'matrix'\nrow_label: {labels(CL)}\ncol_label: {labels(CL)}\nvalue: [{', '.join(flow(r) for r in conf)}]\n")
write("pi_phase_rmse", f"type: 'scalar'\nvalue: {fmt(rmse)}\n")
write("pi_phase_over_time", f"type: 'matrix'\ncol_label: {labels(['time', 'window_accuracy', 'window_rmse', 'cumulative_accuracy', 'cumulative_rmse'])}\nvalue: [{', '.join(flow(r) for r in rows)}]\n")
write("pi_monotonicity", f"type: 'scalar'\nvalue: {fmt(monotonicity)}\n")
write("pi_transition_torque_jerk", f"type: 'matrix'\nrow_label: {labels(['l_hip', 'l_knee', 'r_hip', 'r_knee'])}\ncol_label: {labels(['transition_rms_rate', 'transition_peak_rate', 'max_step', 'trial_rms_rate', 'transition_ldlj'])}\nvalue: [{', '.join(flow(r) for r in jerk)}]\n")
write("pi_interaction_force", f"type: 'matrix'\nrow_label: {labels(['l_thigh', 'l_shin', 'r_thigh', 'r_shin'])}\ncol_label: {labels(['rms', 'peak', 'mean_abs', 'rms_left_single', 'rms_double', 'rms_right_single', 'rms_transition'])}\nvalue: [{', '.join(flow(r) for r in force)}]\n")
print(f"{N} samples, {len(trans)} transitions, {len(mono)} monotonicity windows, {len(rows)} rows over time")
