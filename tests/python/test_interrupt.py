"""Ctrl-C in a notebook ends a long call: the work stops at its next check
and `KeyboardInterrupt` is raised, with no thread left working."""

import os
import signal
import threading
import time

import pytest

import exobench


def test_ctrl_c_ends_a_long_cv_when_the_fold_in_training_ends(trials, tmp_path):
    a = trials / "subject_01_cond_01_run_01_jointAngles.csv"
    e = trials / "subject_01_cond_01_run_01_gaitEvents.yaml"
    # 40 trials of 5 folds: the whole would take about a minute.
    n = 40
    done = []

    def progress(d, total):
        done.append((d, total))
        if d == 2:
            # The signal a terminal's (or Jupyter's) Ctrl-C sends.
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        exobench.cv([a] * n, [e] * n, estimator="mlp", progress=progress)
    assert done[0] == (1, n * 5)
    # The fold in training when the signal came (the third) ends at its
    # next epoch, unfinished: no fold after the second is reported (one
    # more only if the third trained in less than the watching thread's
    # 50 ms between looks).
    assert 2 <= len(done) <= 3, done
    # The module works on: nothing of the interrupted call is left running.
    folds, (r,) = exobench.cv(a, e, estimator="linear")
    assert len(r["folds"]) == 5 and folds.height == 5


def test_ctrl_c_during_training_leaves_no_model_file(trials, tmp_path):
    a = trials / "subject_01_cond_01_run_01_jointAngles.csv"
    e = trials / "subject_01_cond_01_run_01_gaitEvents.yaml"
    # 20 trials: the training alone would take about 15 s. Interrupted as
    # it begins, it ends at its next epoch, writing nothing.
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            exobench.train([a] * 20, [e] * 20, tmp_path / "model.json", estimator="mlp")
    finally:
        timer.cancel()
    assert not (tmp_path / "model.json").exists()
    # Not a measure of speed: a call that ran its 15 s training out
    # would not have been interrupted.
    assert time.monotonic() - t0 < 10
