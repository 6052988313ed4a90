"""exobench from Python: the library behind the `exobench` command, for a
lab's notebook. Tables come back as polars DataFrames, and the numbers are
the command's: there is one implementation, in Rust (`exobench._native`).

    import exobench
    trial = exobench.read_trial("std/subject_01_cond_01_run_01")
    trial["jointAngles"]            # a polars DataFrame, `time` first
    scored = exobench.score("std", out="outputs")   # .folder, .table, .pis
    exobench.pi("pi_phase_accuracy", ["std/subject_01_cond_01_run_01_phase.csv"]).value
    folds, reports = exobench.cv(["a_jointAngles.csv"], ["a_gaitEvents.yaml"], estimator="linear")

Errors are `exobench.ExobenchError`, with the library's message and its
`file`, `place` (line or record) and `field` where it names them. Ctrl-C
ends a long call (`score`, `cv`, `train`, `ingest`, `simulate`) at the
work's next check and raises `KeyboardInterrupt`.
"""

from __future__ import annotations

import json
import os
from typing import Iterable, NamedTuple, Optional, Sequence, Union

import numpy as np
import polars as pl

from . import _native

__version__ = _native.__version__
#: The build: version, commit and compiler, as `exobench --version` prints it.
__build__ = _native.__build__
__all__ = [
    "CvResult",
    "ExobenchError",
    "Model",
    "PiResult",
    "Scored",
    "cv",
    "ingest",
    "pi",
    "read_trial",
    "score",
    "simulate",
    "train",
    "__build__",
    "__version__",
]

PathLike = Union[str, os.PathLike]


class ExobenchError(_native.ExobenchError):
    """An error of exobench's library."""


def _raise(e: _native.ExobenchError):
    message, file, place, field = e.args
    err = ExobenchError(message)
    err.file, err.place, err.field = file, place, field
    raise err from None


def _call(f, *args, **kwargs):
    try:
        return f(*args, **kwargs)
    except _native.ExobenchError as e:
        _raise(e)


def _paths(x) -> list:
    """One path or several, as strings."""
    if isinstance(x, (str, os.PathLike)):
        return [os.fspath(x)]
    return [os.fspath(p) for p in x]


def _opt(p):
    return None if p is None else os.fspath(p)


def _column(b: bytes) -> np.ndarray:
    return np.frombuffer(b, dtype="<f8")


def read_trial(trial: PathLike) -> dict:
    """One trial's standardized files by kind (`jointAngles`, `jointTorques`,
    `insoles`, `phase`, `wrench_l_thigh`, …) as DataFrames with `time`
    first, and `gaitEvents` as a dict of lists. `trial` is a run's prefix,
    one of its files, or a folder holding one run."""
    raw = _call(_native.read_trial, os.fspath(trial))
    out = {"prefix": raw.pop("prefix")}
    events = raw.pop("gaitEvents", None)
    for kind, (columns, time, data) in raw.items():
        frame = {"time": _column(time)}
        frame.update({c: _column(d) for c, d in zip(columns, data)})
        out[kind] = pl.DataFrame(frame)
    if events is not None:
        out["gaitEvents"] = events
    return out


_SCORE_TEXTS = ("run", "subject", "condition", "pi", "row", "column")


class Scored(NamedTuple):
    """What `score` gives."""

    #: The output folder (`out/<protocol>/<version>/<score id>`).
    folder: str
    #: Every value: run, subject, condition, pi, row, column, value.
    table: pl.DataFrame
    #: Each run's PI values as its PI files hold them: `pis[run][pi]` is
    #: a dict of `type`, `value` and the labels the file has.
    pis: dict


def score(
    trials: PathLike,
    out: PathLike = "outputs",
    protocol: Optional[PathLike] = None,
    definitions: Optional[PathLike] = None,
    pis: Optional[Sequence[str]] = None,
    progress=False,
) -> Scored:
    """Scores standardized runs as `exobench score` does, writing the same
    files under `out`: every run of the folder `trials`, or the one run
    `trials` names (its prefix, or one of its files); with every PI
    definition, or only the PIs named in `pis`. Returns the output folder,
    a tidy DataFrame of every value and each run's PI values.
    `progress=True` shows the runs scored; a callable gets `(done, total)`."""
    folder, (texts, values), per_run = _call(
        _native.score,
        os.fspath(trials),
        os.fspath(out),
        _opt(protocol),
        _opt(definitions),
        None if pis is None else list(pis),
        _progress("score", progress),
    )
    frame = {name: _decoded(t) for name, t in zip(_SCORE_TEXTS, texts)}
    frame["value"] = _column(values)
    by_run: dict = {}
    for run, pi_name, value in per_run:
        by_run.setdefault(run, {})[pi_name] = value
    return Scored(folder, pl.DataFrame(frame), by_run)


def _decoded(coded) -> pl.Series:
    """A text column sent as its distinct values and each row's index."""
    values, codes = coded
    return pl.Series(values, dtype=pl.Utf8).gather(np.frombuffer(codes, dtype="<u4"))


class PiResult(NamedTuple):
    """What `pi` gives."""

    #: The value as the PI file holds it: `type`, `value` and its labels.
    value: dict
    #: Its numbers: row, column, value.
    table: pl.DataFrame
    #: The PI file's text (what `out/<name>.yaml` holds).
    yaml: str


def pi(
    name: str,
    *inputs: Union[PathLike, Sequence[PathLike]],
    out: Optional[PathLike] = None,
    frame_rate: float = 100.0,
    pairing: str = "upstream",
) -> PiResult:
    """One PI of a run's files, as EUROBENCH's `run_pi` and `exobench pi`:
    returns its value, its numbers as a DataFrame and the PI file's text;
    with `out`, writes `out/<name>.yaml` too."""
    paths = []
    for i in inputs:
        if isinstance(i, (str, os.PathLike)):
            paths.append(os.fspath(i))
        else:
            paths.extend(os.fspath(p) for p in i)
    text, value, rows = _call(_native.pi, name, paths, _opt(out), frame_rate, pairing)
    table = pl.DataFrame(
        rows, schema={"row": pl.Utf8, "column": pl.Utf8, "value": pl.Float64}, orient="row"
    )
    return PiResult(value, table, text)


def cv(
    angles: Union[PathLike, Iterable[PathLike]],
    events: Union[PathLike, Iterable[PathLike]],
    estimator: str = "mlp",
    folds: int = 5,
    seed: int = 1,
    columns: Optional[dict] = None,
    progress=False,
) -> "CvResult":
    """Cross-validates a phase estimator (`linear`, `mlp`, `mlp-class`,
    `mlp-softmax`) on trials, `folds` contiguous folds each, as `exobench
    cv --json` does: a DataFrame of every fold (trial, fold, samples, rmse,
    accuracy, train_seconds) and each trial's report as the command's JSON
    holds it (the folds, their mean, the confusion). `columns` maps the
    six inputs (l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle) to a lab's
    column names, as `--columns` does. `progress=True` shows the folds
    done; a callable gets `(done, total)`. Ctrl-C ends it at the next
    epoch of the fold in training, raising `KeyboardInterrupt`."""
    paths = _paths(angles)
    texts = _call(
        _native.cv, paths, _paths(events), estimator, folds, seed, _spec(columns), _progress("cv", progress)
    )
    reports = [json.loads(r) for r in texts]
    rows = [
        (trial, k + 1, f["samples"], f["rmse"], f["accuracy"], f["train_seconds"])
        for trial, r in zip(paths, reports)
        for k, f in enumerate(r["folds"])
    ]
    table = pl.DataFrame(rows, schema=_CV_SCHEMA, orient="row")
    return CvResult(table, reports)


_CV_SCHEMA = {
    "trial": pl.Utf8,
    "fold": pl.Int64,
    "samples": pl.Int64,
    "rmse": pl.Float64,
    "accuracy": pl.Float64,
    "train_seconds": pl.Float64,
}


class CvResult(NamedTuple):
    """What `cv` gives."""

    #: Every fold of every trial: trial (its angles file), fold (1-based),
    #: samples, rmse, accuracy (0..1), train_seconds.
    folds: pl.DataFrame
    #: Each trial's report, as `exobench cv --json` prints it.
    reports: list


def _spec(columns: Optional[dict]) -> str:
    return ",".join(f"{k}={v}" for k, v in (columns or {}).items())


def ingest(
    inputs: Union[PathLike, Iterable[PathLike]],
    testbed: Optional[PathLike] = None,
    out: PathLike = "outputs/standardized",
    salvage: bool = False,
    force: bool = False,
    min_segment: float = 1.0,
    progress=False,
):
    """Ingests recordings (MCAP files, or folders of them and of tables)
    into standardized trials under `out`, as `exobench ingest` does.
    Returns one dict per trial ingested (`input`, `runs`, `files`,
    `left_out`) and the errors of the trials that failed (a bad trial does
    not stop the others). `progress=True` shows the trials done; a
    callable gets `(done, total)`."""
    done, failed = _call(
        _native.ingest,
        _paths(inputs),
        os.fspath(out),
        _opt(testbed),
        salvage,
        force,
        min_segment,
        _progress("ingest", progress),
    )
    trials = [dict(input=i, runs=r, files=f, left_out=l) for i, r, f, l in done]
    return trials, failed


class Model:
    """A model file (what `exobench train` writes, and the driver loads)."""

    def __init__(self, native):
        self._m = native

    @classmethod
    def load(cls, path: PathLike) -> "Model":
        return cls(_call(_native.Model.load, os.fspath(path)))

    @property
    def inputs(self) -> list:
        """The six input columns, in input order, as the training files named them."""
        return self._m.inputs

    @property
    def estimator(self) -> str:
        return self._m.estimator

    def predict(self, angles) -> np.ndarray:
        """φ̂ of each row of `angles` (deg): a DataFrame holding the
        model's input columns, or an array of rows of six, in input order."""
        if isinstance(angles, pl.DataFrame):
            angles = angles.select(self.inputs).to_numpy()
        x = np.ascontiguousarray(angles, dtype="<f8")
        if x.ndim != 2 or x.shape[1] != 6:
            raise ExobenchError(f"angles of shape {x.shape}: give rows of six")
        return _column(_call(self._m.predict, x.tobytes()))


def train(
    angles: Union[PathLike, Iterable[PathLike]],
    events: Union[PathLike, Iterable[PathLike]],
    out: PathLike,
    estimator: str = "mlp",
    seed: int = 1,
    columns: Optional[dict] = None,
) -> Model:
    """Trains an estimator on trials, as `exobench train` does: writes the
    model file `out` and returns it loaded."""
    path = _call(_native.train, _paths(angles), _paths(events), os.fspath(out), estimator, seed, _spec(columns))
    return Model.load(path)


def _progress(what: str, progress):
    """A progress argument as the module takes it: `True` counts on
    stderr (a notebook shows it under the cell), a callable is called
    with `(done, total)`, anything false shows nothing."""
    if progress is True:
        import sys

        def show(done, total):
            sys.stderr.write(f"\r{what}: {done}/{total}")
            if done == total:
                sys.stderr.write("\n")
            sys.stderr.flush()

        return show
    return progress or None


def simulate(
    out: PathLike = "outputs/sim",
    subjects: Optional[int] = None,
    seed: Optional[int] = None,
    protocol: Optional[PathLike] = None,
    testbed: Optional[PathLike] = None,
    progress=False,
) -> list:
    """Simulates the protocol's cohort on the virtual Wearable Walker into
    `out`, as `exobench simulate` does; returns the recordings written.
    `progress=True` shows the sessions done; a callable gets
    `(done, total)`."""
    return _call(
        _native.simulate, os.fspath(out), subjects, seed, _opt(protocol), _opt(testbed), _progress("simulate", progress)
    )
