#!/usr/bin/env python3
"""Writes the golden case `gait_pis`: a perfectly periodic gait whose gait
phases are known by construction, and the PI values that follow from that
construction (not from any implementation of the PIs).

Gait: left heel strikes every T seconds; each foot's stance lasts STANCE of
the cycle; the right foot lags the left by half a cycle. Hence double support
1 and 2 each last STANCE - 0.5 of the cycle, single support 1 - STANCE, and
steps come every T/2, so cadence is 120/T steps per minute.

Run from this folder: python3 generate.py
"""
import os

T = 1.2          # gait cycle, s
STANCE = 0.62    # stance fraction
N = 10           # left heel strikes
START = 1.0      # first left heel strike, s

here = os.path.dirname(os.path.abspath(__file__))
os.makedirs(os.path.join(here, "input"), exist_ok=True)
os.makedirs(os.path.join(here, "expected"), exist_ok=True)

l_hs = [START + k * T for k in range(N)]
l_to = [t + STANCE * T for t in l_hs[:-1]]
r_hs = [t + 0.5 * T for t in l_hs[:-1]]
r_to = [t + STANCE * T for t in r_hs[:-1]]

with open(os.path.join(here, "input", "subject_01_cond_01_run_01_gaitEvents.yaml"), "w") as f:
    for key, values in [("l_heel_strike", l_hs), ("l_toe_off", l_to),
                        ("r_heel_strike", r_hs), ("r_toe_off", r_to)]:
        f.write(key + ":\n")
        for v in values:
            f.write("- " + repr(v) + "\n")

ds = (STANCE - 0.5) * 100
single = (1 - STANCE) * 100
side = [STANCE * 100, (1 - STANCE) * 100]
labels = ["left stance", "left swing", "right stance", "right swing",
          "left double_support1", "left double_support2", "left single_support",
          "right double_support1", "right double_support2", "right single_support"]
values = side + side + [ds, ds, single, ds, ds, single]

with open(os.path.join(here, "expected", "pi_gait_phase_duration.yaml"), "w") as f:
    f.write("type: 'vector'\n")
    f.write("label: [" + ", ".join(labels) + "]\n")
    f.write("value: [" + ", ".join(repr(v) for v in values) + "]\n")

with open(os.path.join(here, "expected", "pi_cadence.yaml"), "w") as f:
    f.write("type: 'scalar'\nvalue: " + repr(120.0 / T) + "\n")

with open(os.path.join(here, "expected", "pi_stride_time.yaml"), "w") as f:
    f.write("type: 'vector_of_vector'\nlabel: [left, right]\nvalue:\n")
    f.write("  - value: [" + ", ".join([repr(T)] * (len(l_hs) - 1)) + "]\n")
    f.write("  - value: [" + ", ".join([repr(T)] * (len(r_hs) - 1)) + "]\n")
