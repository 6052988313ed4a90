//! `exobench._native`: the library behind the CLI, called from Python.
//! The Python package (`exobench/__init__.py`) turns what these give into
//! polars DataFrames and numpy arrays; here each call hands the library's
//! own result over, as plain lists, bytes of little-endian `f64` (read by
//! `numpy.frombuffer`) and JSON where the library already serializes, so
//! there is one implementation and the numbers are the CLI's.
//!
//! The GIL is released while the library works. An error of the library
//! is raised as `exobench.ExobenchError`, whose arguments are the message
//! and its file, place (line or record) and field where the error has them.
//! A long call works on a thread of its own while the caller's thread
//! watches for Ctrl-C ([`interruptible`]).

use std::path::{Path, PathBuf};
use std::time::Duration;

use exobench::error::{Error, Place};
use exobench::work::Cancel;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

create_exception!(
    _native,
    ExobenchError,
    PyException,
    "An error of exobench's library: `args` are (message, file, place, field)."
);

/// The library's error as a Python exception: (message, file, place, field).
fn py_err(e: Error) -> PyErr {
    let (file, field) = match &e {
        Error::Io { path, .. } => (Some(path.display().to_string()), None),
        Error::Content { path, field, .. } | Error::Limit { path, field, .. } => (
            Some(path.display().to_string()),
            (!field.is_empty()).then(|| field.clone()),
        ),
        _ => (None, None),
    };
    let place = match e.place() {
        Some(Place::Line(l)) | Some(Place::LineColumn(l, _)) => Some(format!("line {l}")),
        Some(Place::Record(r)) => Some(format!("record {r}")),
        Some(Place::Byte(b)) => Some(format!("byte {b}")),
        _ => None,
    };
    ExobenchError::new_err((e.to_string(), file, place, field))
}

/// A text column of many rows and few values: the values, and each row's
/// index into them as little-endian `u32` bytes (so a table of 80 000
/// rows crosses as a few hundred strings, not half a million).
type Coded<'py> = (Vec<String>, Bound<'py, PyBytes>);

/// `texts` coded as [`Coded`].
fn coded<'py, 'a>(py: Python<'py>, texts: impl Iterator<Item = &'a str>) -> Coded<'py> {
    let mut values: Vec<String> = Vec::new();
    let mut index: std::collections::HashMap<&'a str, u32> = std::collections::HashMap::new();
    let mut codes = Vec::new();
    for t in texts {
        let at = *index.entry(t).or_insert_with(|| {
            values.push(t.to_owned());
            values.len() as u32 - 1
        });
        codes.extend_from_slice(&at.to_le_bytes());
    }
    (values, PyBytes::new(py, &codes))
}

/// The scores table as columns: run, subject, condition, pi, row and
/// column [`Coded`], and the values as `f64` bytes.
type ScoreColumns<'py> = ([Coded<'py>; 6], Bound<'py, PyBytes>);
/// A PI value's row label, column label and value.
type PiRow = (String, String, f64);

/// Runs `f` without the GIL, raising its error.
fn free<T: Send>(py: Python<'_>, f: impl FnOnce() -> exobench::Result<T> + Send) -> PyResult<T> {
    py.detach(f).map_err(py_err)
}

/// How often a long call's watching thread looks for a signal: Python's
/// own handlers run only on that thread, and only when it asks.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Runs `f` without the GIL on a thread of its own, while this thread
/// runs Python's signal handlers every [`SIGNAL_POLL`]. When one raises
/// (Ctrl-C's `KeyboardInterrupt`), the work is cancelled: it ends at its
/// next check (a run scored, a fold trained, a session simulated), and
/// that exception is raised once it has ended, so no thread is left
/// writing behind the caller's back.
fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&Cancel) -> exobench::Result<T> + Send,
) -> PyResult<T> {
    let cancel = Cancel::default();
    let (done, signal) = py.detach(|| {
        std::thread::scope(|s| {
            let me = std::thread::current();
            let cancel = &cancel;
            let work = s.spawn(move || {
                let r = f(cancel);
                me.unpark();
                r
            });
            let mut signal = None;
            while !work.is_finished() {
                std::thread::park_timeout(SIGNAL_POLL);
                if signal.is_none() && !work.is_finished() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        cancel.cancel();
                        signal = Some(e);
                    }
                }
            }
            (work.join(), signal)
        })
    });
    let done = done.unwrap_or_else(|p| std::panic::resume_unwind(p));
    match signal {
        Some(e) => Err(e),
        None => done.map_err(py_err),
    }
}

fn f64_bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let mut b = Vec::with_capacity(v.len() * 8);
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
    PyBytes::new(py, &b)
}

/// The run prefix named by `what`: a prefix (`…/subject_01_cond_01_run_01`),
/// one of its files, or a folder of exactly one run.
fn run_prefix(what: &Path) -> exobench::Result<PathBuf> {
    if what.is_dir() {
        let runs = exobench::pi::engine::find_runs(what)?;
        return match runs.as_slice() {
            [one] => Ok(what.join(one.run_prefix())),
            [] => Err(Error::in_field(
                what,
                "",
                "no standardized run (no *_phase.csv) here",
            )),
            _ => Err(Error::in_field(
                what,
                "",
                format!("{} runs here: name one by its prefix", runs.len()),
            )),
        };
    }
    let name = what
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = what.parent().unwrap_or(Path::new("."));
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let runs = exobench::pi::engine::find_runs(dir)?;
    runs.iter()
        .map(|r| r.run_prefix())
        .find(|p| name == *p || name.starts_with(&format!("{p}_")))
        .map(|p| dir.join(p))
        .ok_or_else(|| Error::in_field(what, "", "not a standardized run, nor one of its files"))
}

/// One trial's standardized files: `{kind: (columns, time bytes, [column
/// bytes])}`, and `"gaitEvents": {list: [times]}` where it has them.
#[pyfunction]
fn read_trial<'py>(py: Python<'py>, what: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    type Files = Vec<(String, exobench::format::Table)>;
    let (prefix, tables, events): (PathBuf, Files, Option<exobench::format::GaitEvents>) =
        free(py, || {
            let prefix = run_prefix(&what)?;
            let stem = prefix
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let dir = prefix.parent().unwrap_or(Path::new(".")).to_path_buf();
            let run = exobench::pi::engine::find_runs(&dir)?
                .into_iter()
                .find(|r| r.run_prefix() == stem)
                .ok_or_else(|| Error::in_field(&prefix, "", "not a standardized run"))?;
            let files = exobench::pi::engine::run_files(&dir, std::slice::from_ref(&run))?;
            let mut tables = Vec::new();
            let mut events = None;
            for (name, path) in files.into_iter().flatten() {
                let kind = name[stem.len() + 1..]
                    .split('.')
                    .next()
                    .unwrap_or("")
                    .to_owned();
                if name.ends_with(".csv") {
                    // A standardized kind is checked as `exobench check`
                    // checks it; another table is read as it is.
                    use exobench::format::{read_csv, read_standard, FileKind, TimeColumn};
                    let table = match FileKind::from_type(&kind) {
                        Some(k) => read_standard(&path, k, Default::default())?.table,
                        None => read_csv(&path, TimeColumn::Required)?.table,
                    };
                    tables.push((kind, table));
                } else if kind == "gaitEvents" && name.ends_with(".yaml") {
                    events = Some(exobench::format::GaitEvents::read(&path, None)?.0);
                }
            }
            Ok((prefix, tables, events))
        })?;
    let out = PyDict::new(py);
    out.set_item("prefix", prefix.display().to_string())?;
    for (kind, t) in tables {
        let cols = PyList::empty(py);
        for c in &t.data {
            cols.append(f64_bytes(py, c))?;
        }
        out.set_item(kind, (t.columns, f64_bytes(py, &t.time), cols))?;
    }
    if let Some(e) = events {
        let d = PyDict::new(py);
        d.set_item("l_heel_strike", e.l_heel_strike)?;
        d.set_item("l_toe_off", e.l_toe_off)?;
        d.set_item("r_heel_strike", e.r_heel_strike)?;
        d.set_item("r_toe_off", e.r_toe_off)?;
        out.set_item("gaitEvents", d)?;
    }
    Ok(out)
}

/// Scores standardized runs as `exobench score` does, into `out`: every
/// run of the folder `input`, or the one run `input` names (its prefix or
/// one of its files); with every PI definition, or those named in `pis`.
/// Gives the output folder, the scores table as [`ScoreColumns`], and
/// each run's values as its PI files hold them: (run, pi, value).
/// `progress(done, total)` is called as runs are scored.
#[pyfunction]
#[pyo3(signature = (input, out, protocol=None, definitions=None, pis=None, progress=None))]
fn score<'py>(
    py: Python<'py>,
    input: PathBuf,
    out: PathBuf,
    protocol: Option<PathBuf>,
    definitions: Option<PathBuf>,
    pis: Option<Vec<String>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(String, ScoreColumns<'py>, Vec<RunValue<'py>>)> {
    let r = interruptible(py, |cancel| {
        use exobench::pi::engine::{score_dir_telling, ScoreOptions};
        let protocol = protocol.unwrap_or_else(|| PathBuf::from(exobench::defaults::PROTOCOL));
        let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
        let (folder, only) = if input.is_dir() {
            (input, None)
        } else {
            let prefix = run_prefix(&input)?;
            let name = prefix.file_name().map(|n| n.to_string_lossy().into_owned());
            (
                prefix.parent().unwrap_or(Path::new(".")).to_path_buf(),
                name,
            )
        };
        let mut opts = ScoreOptions::for_protocol(folder, out, protocol, workers)?;
        opts.cancel = cancel.clone();
        opts.only = only;
        let mut defs = exobench::config::pi_definition::definitions_from(definitions.as_deref())?;
        if let Some(pis) = &pis {
            if let Some(unknown) = pis.iter().find(|p| !defs.contains_key(*p)) {
                let known: Vec<&str> = defs.keys().map(String::as_str).collect();
                return Err(Error::Usage(format!(
                    "PI `{unknown}`: no definition has this id (give one of {})",
                    known.join(", ")
                )));
            }
            defs.retain(|id, _| pis.contains(id));
        }
        score_dir_telling(&opts, &defs, &|done, total| tell(&progress, done, total))
    })?;
    let s = &r.scores;
    let text = |f: fn(&exobench::pi::aggregate::Score) -> &str| coded(py, s.iter().map(f));
    let columns = [
        text(|s| &s.run),
        text(|s| &s.subject),
        text(|s| &s.condition),
        text(|s| &s.pi),
        text(|s| &s.row),
        text(|s| &s.column),
    ];
    let values: Vec<f64> = s.iter().map(|s| s.value).collect();
    let mut per_run = Vec::new();
    for run in &r.per_run {
        for (pi, v) in &run.values {
            per_run.push((run.name.run_prefix(), pi.clone(), value_dict(py, v)?));
        }
    }
    Ok((
        r.dir.display().to_string(),
        (columns, f64_bytes(py, &values)),
        per_run,
    ))
}

/// A run's PI value: run prefix, PI, the value as [`value_dict`] gives it.
type RunValue<'py> = (String, String, Bound<'py, PyDict>);

/// A PI value as its PI file holds it: `type`, the labels the file has
/// (`label`, `row_label`, `col_label`) and `value` (a float, a list, a
/// list of rows; a `vector_of_*`'s entries as such dicts, without `type`).
fn value_dict<'py>(py: Python<'py>, v: &exobench::pi::PiValue) -> PyResult<Bound<'py, PyDict>> {
    use exobench::names::pi_file as k;
    use exobench::pi::PiValue;
    let d = PyDict::new(py);
    d.set_item(k::TYPE, v.type_name())?;
    let labels = |d: &Bound<'py, PyDict>, key: &str, l: &[String]| -> PyResult<()> {
        if !l.is_empty() {
            d.set_item(key, l)?;
        }
        Ok(())
    };
    let vector = |d: &Bound<'py, PyDict>, x: &exobench::pi::file::Vector| -> PyResult<()> {
        labels(d, k::LABEL, &x.label)?;
        d.set_item(k::VALUE, &x.value)
    };
    let matrix = |d: &Bound<'py, PyDict>, m: &exobench::pi::file::Matrix| -> PyResult<()> {
        labels(d, k::ROW_LABEL, &m.row_label)?;
        labels(d, k::COL_LABEL, &m.col_label)?;
        d.set_item(k::VALUE, &m.value)
    };
    match v {
        PiValue::Scalar(x) => d.set_item(k::VALUE, x)?,
        PiValue::String(t) => d.set_item(k::VALUE, t)?,
        PiValue::Vector(x) => vector(&d, x)?,
        PiValue::Matrix(m) => matrix(&d, m)?,
        PiValue::VectorOfVector { label, value } => {
            labels(&d, k::LABEL, label)?;
            let entries = PyList::empty(py);
            for x in value {
                let e = PyDict::new(py);
                vector(&e, x)?;
                entries.append(e)?;
            }
            d.set_item(k::VALUE, entries)?;
        }
        PiValue::VectorOfMatrix { label, value } => {
            labels(&d, k::LABEL, label)?;
            let entries = PyList::empty(py);
            for m in value {
                let e = PyDict::new(py);
                matrix(&e, m)?;
                entries.append(e)?;
            }
            d.set_item(k::VALUE, entries)?;
        }
    }
    Ok(d)
}

/// One PI of a run's files, as `exobench pi` (EUROBENCH's `run_pi`): its
/// PI YAML text, written to `out/<name>.yaml` when `out` is given, its
/// value as [`value_dict`] gives it, and its values as (row, column, value).
#[pyfunction]
#[pyo3(signature = (name, inputs, out=None, frame_rate=100.0, pairing="upstream"))]
fn pi<'py>(
    py: Python<'py>,
    name: String,
    inputs: Vec<PathBuf>,
    out: Option<PathBuf>,
    frame_rate: f64,
    pairing: &str,
) -> PyResult<(String, Bound<'py, PyDict>, Vec<PiRow>)> {
    let pairing = match pairing {
        "upstream" => exobench::pi::gait::Pairing::Upstream,
        "cycle" => exobench::pi::gait::Pairing::Cycle,
        other => {
            return Err(py_err(Error::Usage(format!(
                "pairing `{other}`: give `upstream` or `cycle`"
            ))))
        }
    };
    let (yaml, file, rows) = free(py, || {
        let defs = exobench::config::pi_definition::definitions_from(None)?;
        let value = exobench::pi::engine::pi_of_inputs(&name, &inputs, &defs, frame_rate, pairing)?;
        let rows = exobench::pi::engine::flatten(&value);
        let file = exobench::pi::PiFile::new(value);
        if let Some(dir) = out {
            file.write(&dir.join(format!("{name}.yaml")))?;
        }
        Ok((file.to_yaml(), file, rows))
    })?;
    Ok((yaml, value_dict(py, &file.value)?, rows))
}

/// Cross-validates an estimator on trials (pairs of angles and events), as
/// `exobench cv --json`: one report per trial, as JSON. `progress(done,
/// total)` is called as folds end (total: trials × folds). Ctrl-C ends it
/// when the fold in training ends.
#[pyfunction]
#[pyo3(signature = (angles, events, estimator="mlp", folds=5, seed=1, columns="", progress=None))]
#[allow(clippy::too_many_arguments)]
fn cv(
    py: Python<'_>,
    angles: Vec<PathBuf>,
    events: Vec<PathBuf>,
    estimator: &str,
    folds: usize,
    seed: u64,
    columns: &str,
    progress: Option<Py<PyAny>>,
) -> PyResult<Vec<String>> {
    let kind = estimator_kind(estimator)?;
    let columns = columns.to_owned();
    interruptible(py, move |cancel| {
        use exobench::estimate::{cv, data, AnyParams};
        let map = data::ColumnMap::parse(&columns)?;
        let params = AnyParams::defaults(kind, seed);
        let pairs = data::load_pairs(&angles, &events, &map, None)?;
        let total = pairs.len() * folds;
        let mut out = Vec::new();
        for (t, (_, loaded)) in pairs.iter().enumerate() {
            let said = |fold: usize| tell(&progress, t * folds + fold, total);
            let (r, _) = cv::cross_validate_until(&params, &loaded.data, folds, cancel, &said)?;
            out.push(serde_json::to_string(&r).map_err(|e| Error::Data(e.to_string()))?);
        }
        Ok(out)
    })
}

/// Calls a progress callback, if any, with `(done, total)`, holding the
/// GIL for the call only. A callback's own error is its business, not the
/// work's.
fn tell(progress: &Option<Py<PyAny>>, done: usize, total: usize) {
    if let Some(cb) = progress {
        Python::attach(|py| {
            let _ = cb.call1(py, (done, total));
        });
    }
}

fn estimator_kind(name: &str) -> PyResult<exobench::estimate::Kind> {
    use exobench::estimate::Kind;
    Ok(match name {
        "linear" => Kind::Linear,
        "mlp" => Kind::Mlp,
        "mlp-class" => Kind::MlpClass,
        "mlp-softmax" => Kind::MlpSoftmax,
        other => {
            return Err(py_err(Error::Usage(format!(
                "estimator `{other}`: give linear, mlp, mlp-class or mlp-softmax"
            ))))
        }
    })
}

/// Ingests recordings and folders as `exobench ingest` does, into `out`:
/// per trial, (first input, run prefixes written, files written, what was
/// left out), and each failed trial's error message (the command's
/// `ERROR` lines: one bad trial does not stop the others).
#[pyfunction]
#[pyo3(signature = (inputs, out, testbed=None, salvage=false, force=false, min_segment=1.0, progress=None))]
#[allow(clippy::too_many_arguments)]
fn ingest(
    py: Python<'_>,
    inputs: Vec<PathBuf>,
    out: PathBuf,
    testbed: Option<PathBuf>,
    salvage: bool,
    force: bool,
    min_segment: f64,
    progress: Option<Py<PyAny>>,
) -> PyResult<(Vec<IngestRow>, Vec<String>)> {
    interruptible(py, |cancel| {
        use exobench::ingest::{ingest_trial, trials_of_inputs, IngestOptions, Source};
        let testbed = testbed.unwrap_or_else(|| PathBuf::from(exobench::defaults::DEVICE_TESTBED));
        let src = Source::load(&testbed)?;
        let opts = IngestOptions {
            out,
            salvage,
            force,
            min_segment_s: min_segment,
        };
        let (mut done, mut failed) = (Vec::new(), Vec::new());
        let jobs = trials_of_inputs(&inputs)?;
        for (at, job) in jobs.iter().enumerate() {
            cancel.check(|| format!("ingesting, before {}", job[0].display()))?;
            match ingest_trial(job, &src, &opts) {
                Ok(r) => done.push((
                    job[0].display().to_string(),
                    r.runs,
                    r.files.iter().map(|f| f.display().to_string()).collect(),
                    r.left_out,
                )),
                Err(e) => failed.push(e.to_string()),
            }
            tell(&progress, at + 1, jobs.len());
        }
        Ok((done, failed))
    })
}

/// An ingested trial: its first input, run prefixes, files, left out.
type IngestRow = (String, Vec<String>, Vec<String>, Vec<String>);

/// Trains an estimator on trials as `exobench train` does and writes the
/// model file `out`.
#[pyfunction]
#[pyo3(signature = (angles, events, out, estimator="mlp", seed=1, columns=""))]
fn train(
    py: Python<'_>,
    angles: Vec<PathBuf>,
    events: Vec<PathBuf>,
    out: PathBuf,
    estimator: &str,
    seed: u64,
    columns: &str,
) -> PyResult<String> {
    let kind = estimator_kind(estimator)?;
    let columns = columns.to_owned();
    interruptible(py, move |cancel| {
        use exobench::estimate::{data, file::ModelFile, AnyParams};
        let map = data::ColumnMap::parse(&columns)?;
        let loaded = data::load_pairs(&angles, &events, &map, None)?;
        let all = data::concat(loaded.into_iter().map(|(_, l)| l));
        let params = AnyParams::defaults(kind, seed);
        // A Ctrl-C during the training ends it at its next epoch, and
        // leaves no model file.
        let model = params.fit_until(&all, cancel)?;
        let trained_on = angles
            .iter()
            .chain(&events)
            .map(|p| p.display().to_string())
            .collect();
        ModelFile::new(params, model, map.0.to_vec(), trained_on).write(&out)?;
        Ok(out.display().to_string())
    })
}

/// A model file, loaded: what the driver loads.
#[pyclass(frozen)]
struct Model {
    file: exobench::estimate::file::ModelFile,
}

#[pymethods]
impl Model {
    /// Reads and checks a model file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Model> {
        let file = free(py, || exobench::estimate::file::ModelFile::read(&path))?;
        Ok(Model { file })
    }

    /// The input columns, in input order, as the training files named them.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.file.inputs.clone()
    }

    /// The estimator's name.
    #[getter]
    fn estimator(&self) -> &'static str {
        self.file.params.kind().name()
    }

    /// φ̂ of each row of `angles`: little-endian `f64` bytes of rows of
    /// six angles (deg, in input order); gives φ̂ the same way.
    fn predict<'py>(&self, py: Python<'py>, angles: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        use exobench::estimate::{PhaseModel, INPUTS};
        if !angles.len().is_multiple_of(8 * INPUTS) {
            return Err(py_err(Error::Data(format!(
                "{} bytes are not rows of {INPUTS} float64 angles",
                angles.len()
            ))));
        }
        let phi: Vec<f64> = py.detach(|| {
            angles
                .chunks_exact(8 * INPUTS)
                .map(|row| {
                    let x: [f64; INPUTS] = std::array::from_fn(|k| {
                        let b: [u8; 8] = row[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]);
                        f64::from_le_bytes(b)
                    });
                    self.file.model.predict(&x)
                })
                .collect()
        });
        Ok(f64_bytes(py, &phi))
    }
}

/// Simulates a protocol's cohort as `exobench simulate` does, into `out`:
/// the recordings written. `progress(done, total)` is called as sessions
/// end, with the GIL taken for the call only.
#[pyfunction]
#[pyo3(signature = (out, subjects=None, seed=None, protocol=None, testbed=None, progress=None))]
fn simulate(
    py: Python<'_>,
    out: PathBuf,
    subjects: Option<u32>,
    seed: Option<u64>,
    protocol: Option<PathBuf>,
    testbed: Option<PathBuf>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Vec<String>> {
    interruptible(py, move |cancel| {
        use exobench::simulate::cohort::{simulate, SimulateOptions};
        let opts = SimulateOptions {
            protocol: protocol.unwrap_or_else(|| PathBuf::from(exobench::defaults::PROTOCOL)),
            testbed: testbed.unwrap_or_else(|| PathBuf::from(exobench::defaults::SIM_TESTBED)),
            out,
            subjects,
            seed,
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cancel: cancel.clone(),
        };
        let s = simulate(&opts, &|done, total| tell(&progress, done, total))?;
        Ok(s.recordings
            .iter()
            .map(|p| p.display().to_string())
            .collect())
    })
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ExobenchError", m.py().get_type::<ExobenchError>())?;
    m.add("__version__", exobench::version::VERSION)?;
    m.add("__build__", exobench::version::BUILD)?;
    m.add_function(wrap_pyfunction!(read_trial, m)?)?;
    m.add_function(wrap_pyfunction!(score, m)?)?;
    m.add_function(wrap_pyfunction!(pi, m)?)?;
    m.add_function(wrap_pyfunction!(cv, m)?)?;
    m.add_function(wrap_pyfunction!(ingest, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_class::<Model>()?;
    Ok(())
}
