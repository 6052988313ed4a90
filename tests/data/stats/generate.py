#!/usr/bin/env python3
"""Expected values of exobench's comparisons (src/stats/compare.rs), from an
independent implementation: SciPy's `wilcoxon`, `permutation_test`,
`bootstrap` and `t`, and, for what SciPy lacks (Holm's adjustment, the
Hodges–Lehmann interval, tie groups), plain Python written from the
textbook definitions and checked by hand on the smallest case.

input/data.json holds the fixed data; expected/values.json what each
method gives. Resampled values (bootstrap, random partitions) are compared
with a tolerance, as their random streams differ; exact ones to 1e-12.

    python3 -m venv /tmp/sp && /tmp/sp/bin/pip install scipy
    /tmp/sp/bin/python tests/data/stats/generate.py
"""
import itertools
import json
import math
import os

import numpy as np
from scipy import stats

HERE = os.path.dirname(os.path.abspath(__file__))

DATA = {
    # Two labs' subject means, 5 each: 252 partitions, an exact permutation test.
    "small_a": [0.41, 0.47, 0.39, 0.52, 0.44],
    "small_b": [0.55, 0.49, 0.58, 0.61, 0.50],
    # 15 subjects each: random partitions, a bootstrapped interval.
    "large_a": [0.464, 0.431, 0.502, 0.488, 0.447, 0.455, 0.471, 0.439, 0.493, 0.478,
                0.452, 0.466, 0.441, 0.485, 0.459],
    "large_b": [0.341, 0.322, 0.371, 0.359, 0.318, 0.345, 0.337, 0.362, 0.351, 0.329,
                0.348, 0.333, 0.366, 0.327, 0.355],
    # Paired, 10 subjects, no ties or zeros: the exact signed-rank test.
    "paired_a": [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30, 0.95],
    "paired_b": [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29, 1.11],
    # Paired, 15 subjects, with ties and a zero: the normal approximation.
    "tied_a": [5, 7, 6, 8, 5, 9, 7, 6, 8, 7, 6, 5, 9, 8, 7],
    "tied_b": [4, 5, 6, 6, 4, 7, 5, 5, 6, 6, 4, 4, 7, 6, 5],
    # p-values for Holm's adjustment.
    "holm_p": [0.01, 0.04, 0.03, 0.005, 0.20],
    # Five submissions' subject values, best (lowest) first, for tie groups.
    "board": [
        [0.30, 0.32, 0.31, 0.29, 0.33],
        [0.31, 0.33, 0.30, 0.34, 0.32],
        [0.40, 0.42, 0.41, 0.39, 0.43],
        [0.41, 0.40, 0.44, 0.42, 0.39],
        [0.60, 0.62],
    ],
}


def diff_means(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def permutation(a, b):
    r = stats.permutation_test((a, b), diff_means, permutation_type="independent",
                               alternative="two-sided", n_resamples=9999,
                               vectorized=True, rng=np.random.default_rng(0))
    return {"statistic": float(r.statistic), "p": float(r.pvalue)}


def holm(p):
    """Holm (1979): sort ascending, multiply the i-th smallest by (m - i),
    keep the adjusted values non-decreasing, cap at 1."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    out, running = [0.0] * len(p), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        out[i] = running
    return out


def signed_rank_counts(n):
    c = [0] * (n * (n + 1) // 2 + 1)
    for signs in itertools.product([0, 1], repeat=n):
        c[sum(r + 1 for r, s in enumerate(signs) if s)] += 1
    return c


def hodges_lehmann(a, b):
    """The median of the Walsh averages and the exact interval of R's
    wilcox.test(conf.int = TRUE): order statistics qu and M - qu + 1, qu
    the smallest w with P(W <= w) >= 0.025 (at least 1)."""
    d = [x - y for x, y in zip(a, b) if x != y]
    n = len(d)
    walsh = sorted((d[i] + d[j]) / 2 for i in range(n) for j in range(i, n))
    counts = signed_rank_counts(n)
    cum, qu = 0.0, 0
    for w, c in enumerate(counts):
        cum += c / 2 ** n
        if cum >= 0.025:
            qu = w
            break
    qu = max(qu, 1)
    m = len(walsh)
    return {"estimate": float(np.median(walsh)), "low": walsh[qu - 1], "high": walsh[m - qu],
            "median_difference": float(np.median([x - y for x, y in zip(a, b)]))}


def tie_groups(board):
    """Groups down the board: the first untested entry leads; the others
    whose Holm-adjusted p against it is at least 0.05 join it."""
    groups = [None] * len(board)
    g = 0
    while True:
        lead = next((i for i in range(len(board)) if groups[i] is None and len(board[i]) >= 3), None)
        if lead is None:
            return groups
        g += 1
        groups[lead] = g
        rest = [i for i in range(lead + 1, len(board)) if groups[i] is None and len(board[i]) >= 3]
        p = [permutation(board[lead], board[i])["p"] for i in rest]
        for i, adj in zip(rest, holm(p)):
            if adj >= 0.05:
                groups[i] = g


def main():
    d = DATA
    expected = {}
    expected["permutation_small"] = permutation(d["small_a"], d["small_b"])
    expected["permutation_large"] = permutation(d["large_a"], d["large_b"])
    for name in ["paired", "tied"]:
        a, b = d[f"{name}_a"], d[f"{name}_b"]
        method = "exact" if name == "paired" else "approx"
        w = stats.wilcoxon(a, b, zero_method="wilcox", correction=False, method=method)
        expected[f"wilcoxon_{name}"] = {"statistic": float(w.statistic), "p": float(w.pvalue)}
    expected["hodges_lehmann_paired"] = hodges_lehmann(d["paired_a"], d["paired_b"])
    small = d["small_a"]
    lo, hi = stats.t.interval(0.95, len(small) - 1, loc=np.mean(small), scale=stats.sem(small))
    expected["t_interval_small_a"] = {"low": float(lo), "high": float(hi)}
    bs = stats.bootstrap((d["large_a"],), np.mean, n_resamples=9999, method="percentile",
                         confidence_level=0.95, rng=np.random.default_rng(0))
    expected["bootstrap_large_a"] = {"low": float(bs.confidence_interval.low),
                                     "high": float(bs.confidence_interval.high)}
    expected["holm"] = holm(d["holm_p"])
    expected["tie_groups"] = tie_groups(d["board"])
    os.makedirs(os.path.join(HERE, "input"), exist_ok=True)
    os.makedirs(os.path.join(HERE, "expected"), exist_ok=True)
    with open(os.path.join(HERE, "input", "data.json"), "w") as f:
        json.dump(DATA, f, indent=1)
        f.write("\n")
    with open(os.path.join(HERE, "expected", "values.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
