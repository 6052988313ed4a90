"""The scikit-learn side of `cargo bench --bench estimate`.

Reads fold files written by the Rust bench (CSV: six angles, phi, and a
`test` flag), fits MLPRegressor(hidden_layer_sizes=(8, 6, 3),
activation="tanh", solver="lbfgs") on each fold's training rows (inputs
scaled to [-1, 1] like mapminmax), and prints one line per fold: seconds,
test RMSE, test accuracy (threshold 0.1).
"""
import sys
import time

import numpy as np
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import MinMaxScaler


def classify(p):
    return np.where(p > 0.1, 1, np.where(p < -0.1, -1, 0))


for path in sys.argv[1:]:
    d = np.loadtxt(path, delimiter=",", skiprows=1)
    x, y, test = d[:, :6], d[:, 6], d[:, 7] > 0.5
    sx = MinMaxScaler((-1, 1)).fit(x[~test])
    t0 = time.perf_counter()
    m = MLPRegressor(hidden_layer_sizes=(8, 6, 3), activation="tanh", solver="lbfgs",
                     max_iter=1000, random_state=1)
    m.fit(sx.transform(x[~test]), y[~test])
    el = time.perf_counter() - t0
    p = m.predict(sx.transform(x[test]))
    rmse = float(np.sqrt(np.mean((p - y[test]) ** 2)))
    acc = float(np.mean(classify(p) == y[test]))
    print(f"{path}\t{el:.3f}\t{rmse:.4f}\t{acc:.4f}")
