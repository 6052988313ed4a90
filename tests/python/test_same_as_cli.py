"""exobench from Python gives what the `exobench` command gives, on the
same input: byte for byte where the command writes a file.

Run by `.ci/run` after `pip install ./src/python`; the binary is
EXOBENCH_BIN, else target/release/exobench (conftest.py)."""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pytest

import exobench
from conftest import DATA, ROOT, exo


def files(root: Path):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_score_writes_the_cli_s_files_and_returns_its_values(trials, tmp_path):
    exo("score", trials, "--out", tmp_path / "cli")
    told = []
    folder, table, pis = exobench.score(trials, out=tmp_path / "py", progress=lambda d, t: told.append((d, t)))
    assert sorted(told) == [(i, 20) for i in range(1, 21)]
    assert Path(folder).is_relative_to(tmp_path / "py")
    cli, py = files(tmp_path / "cli"), files(tmp_path / "py")
    assert cli.keys() == py.keys()
    for k in cli:
        assert cli[k] == py[k], k
    # The tidy frame is the scores table the command wrote.
    csv = next(p for p in (tmp_path / "cli").rglob("scores.csv"))
    written = pl.read_csv(csv, separator=";", schema_overrides={"subject": pl.Utf8, "condition": pl.Utf8, "row": pl.Utf8, "column": pl.Utf8})
    assert table.height == written.height
    assert table["value"].to_list() == pytest.approx(written["value"].to_list(), nan_ok=True, rel=1e-12)
    # Each run's values are its PI files', as `exobench.pi` reads them back.
    assert len(pis) == 20
    run = "subject_01_cond_02_run_01"
    for name, value in pis[run].items():
        path = Path(folder) / "trials" / run / f"{name}.yaml"
        assert path.exists(), path
        assert value["type"] in ("scalar", "vector", "matrix", "vector_of_vector", "vector_of_matrix")
    conf = pis[run]["pi_phase_confusion"]
    assert conf["row_label"] == ["left_single", "double", "right_single"]
    assert sum(map(sum, conf["value"])) > 0


def test_score_of_one_run_and_some_pis_is_the_cli_s_on_those(trials, tmp_path):
    """One run, two PIs: the command's scoring of a folder holding only
    that run, with only those PIs' definitions."""
    run = "subject_02_cond_04_run_01"
    alone = tmp_path / "alone"
    alone.mkdir()
    for p in trials.glob(run + "_*"):
        shutil.copy(p, alone)
    for p in trials.glob("condition_*.yaml"):
        shutil.copy(p, alone)
    defs = tmp_path / "defs"
    defs.mkdir()
    names = ["pi_phase_rmse", "pi_cadence"]
    for n in names:
        shutil.copy(ROOT / "pi_definitions" / f"{n}.yaml", defs)
    exo("score", alone, "--definitions", defs, "--out", tmp_path / "cli")
    folder, table, pis = exobench.score(trials / (run + "_phase.csv"), out=tmp_path / "py", pis=names)
    assert set(pis) == {run} and set(pis[run]) == set(names)
    assert set(table["pi"]) == set(names)
    cli, py = files(tmp_path / "cli"), files(tmp_path / "py")
    assert cli.keys() == py.keys()
    for k in cli:
        if k.name != "metadata.json":  # it names the input folder
            assert cli[k] == py[k], k
    with pytest.raises(exobench.ExobenchError) as e:
        exobench.score(trials, out=tmp_path / "x", pis=["pi_nonesuch"])
    assert "pi_nonesuch" in str(e.value) and "pi_cadence" in str(e.value)
    # A protocol's parameters of a PI not asked for do not stop the others.
    protocol = tmp_path / "protocol.yaml"
    text = (ROOT / "protocols/exosmooth.yaml").read_text()
    protocol.write_text(text + "pi_parameters:\n  pi_monotonicity: { cycle_fraction: 0.5 }\n")
    _, table, _ = exobench.score(alone, out=tmp_path / "p", protocol=protocol, pis=["pi_cadence"])
    assert set(table["pi"]) == {"pi_cadence"}


@pytest.mark.parametrize("case", ["gait_pis", "trial_pi_small"])
def test_each_golden_pi_is_the_cli_s_file(case, tmp_path):
    inputs = sorted((DATA / case / "input").iterdir())
    for expected in sorted((DATA / case / "expected").glob("*.yaml")):
        name = expected.stem
        exo("pi", name, *inputs, tmp_path / "cli")
        value, table, text = exobench.pi(name, inputs, out=tmp_path / "py")
        cli = (tmp_path / "cli" / f"{name}.yaml").read_bytes()
        assert (tmp_path / "py" / f"{name}.yaml").read_bytes() == cli, name
        assert text.encode() == cli, name
        assert table.height >= 1
        assert text.startswith(f"type: '{value['type']}'\n"), name


def test_cv_is_the_cli_s_json_but_for_the_training_time(trials):
    a = trials / "subject_01_cond_01_run_01_jointAngles.csv"
    e = trials / "subject_01_cond_01_run_01_gaitEvents.yaml"
    cli = json.loads(exo("cv", "--json", "--estimator", "linear", "--angles", a, "--events", e).stdout)
    folds, (py,) = exobench.cv(a, e, estimator="linear")
    # The frame is the report's folds.
    assert folds["fold"].to_list() == [1, 2, 3, 4, 5]
    assert folds["rmse"].to_list() == [f["rmse"] for f in py["folds"]]
    assert folds["accuracy"].to_list() == [f["accuracy"] for f in py["folds"]]
    assert set(folds["trial"]) == {str(a)}

    def untimed(r):
        r = json.loads(json.dumps(r))
        r["mean"].pop("train_seconds")
        for f in r["folds"]:
            f.pop("train_seconds")
        return r

    assert untimed(py) == untimed(cli)
    assert len(py["folds"]) == 5


def test_read_trial_holds_the_files_numbers(trials):
    t = exobench.read_trial(trials / "subject_01_cond_02_run_01")
    angles = pl.read_csv(trials / "subject_01_cond_02_run_01_jointAngles.csv", separator=";")
    assert t["jointAngles"].columns == angles.columns
    assert t["jointAngles"].equals(angles.cast(pl.Float64))
    assert set(t["gaitEvents"]) == {"l_heel_strike", "l_toe_off", "r_heel_strike", "r_toe_off"}
    # A file of the trial, and a folder of one run, name it too.
    one = exobench.read_trial(trials / "subject_01_cond_02_run_01_phase.csv")
    assert one["prefix"] == t["prefix"]


def test_a_bad_cell_raises_the_named_error(trials, tmp_path):
    for p in trials.glob("subject_01_cond_03_run_01_*"):
        shutil.copy(p, tmp_path)
    f = tmp_path / "subject_01_cond_03_run_01_jointAngles.csv"
    lines = f.read_text().splitlines()
    cells = lines[4].split(";")
    cells[2] = "abc"
    lines[4] = ";".join(cells)
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(exobench.ExobenchError) as e:
        exobench.read_trial(tmp_path / "subject_01_cond_03_run_01")
    assert e.value.file == str(f)
    assert e.value.place == "line 5"
    assert e.value.field == lines[0].split(";")[2]
    assert str(f) in str(e.value)


def test_ingest_writes_the_cli_s_trials(tmp_path):
    exo("simulate", "--subjects", "1", "--out", tmp_path / "sim")
    exo("ingest", "sim", "--out", "cli", cwd=tmp_path)
    os.chdir(tmp_path)
    told = []
    trials, failed = exobench.ingest("sim", out="py", progress=lambda d, t: told.append((d, t)))
    assert failed == []
    assert told == [(i, 10) for i in range(1, 11)]
    assert len(trials) == 10 and all(t["runs"] for t in trials)
    cli, py = files(tmp_path / "cli"), files(tmp_path / "py")
    assert cli.keys() == py.keys()
    for k in cli:
        # A manifest names its outputs by their path.
        assert py[k].replace(b"py/", b"cli/") == cli[k], k


def test_simulate_writes_the_cli_s_recordings(tmp_path):
    exo("simulate", "--subjects", "1", "--seed", "7", "--out", tmp_path / "cli")
    seen = []
    recs = exobench.simulate(tmp_path / "py", subjects=1, seed=7, progress=lambda d, t: seen.append((d, t)))
    assert len(recs) == 10
    assert seen and seen[-1][0] == seen[-1][1]
    cli, py = files(tmp_path / "cli"), files(tmp_path / "py")
    assert cli.keys() == py.keys()
    for k in cli:
        assert py[k] == cli[k], k


def test_train_writes_the_cli_s_model_and_predicts_as_its_weights_say(trials, tmp_path):
    a = trials / "subject_01_cond_01_run_01_jointAngles.csv"
    e = trials / "subject_01_cond_01_run_01_gaitEvents.yaml"
    exo("train", "--estimator", "linear", "--angles", a, "--events", e, "--out", tmp_path / "cli.json")
    m = exobench.train(a, e, tmp_path / "py.json", estimator="linear")
    assert (tmp_path / "py.json").read_bytes() == (tmp_path / "cli.json").read_bytes()
    assert m.estimator == "linear" and len(m.inputs) == 6
    angles = pl.read_csv(a, separator=";")
    phi = m.predict(angles)
    assert phi.shape == (angles.height,)
    # The same as the rows handed over as an array, in input order.
    assert np.array_equal(phi, m.predict(angles.select(m.inputs).to_numpy()))
    # φ̂ = b + w·x, by the weights the model file holds (JSON).
    w = json.loads((tmp_path / "py.json").read_text())["model"]
    w = w.get("linear", w)
    x = angles.select(m.inputs).to_numpy()
    assert phi == pytest.approx(w["b"] + x @ np.array(w["w"]), rel=1e-12, abs=1e-12)
    with pytest.raises(exobench.ExobenchError):
        exobench.Model.load(a)
