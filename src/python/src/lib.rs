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
//! watches for Ctrl-C ([`glue::interruptible`]). Read `glue.rs` for how a
//! call crosses, `convert.rs` for what comes back; this file holds the
//! calls.

use std::path::{Path, PathBuf};

use exobench::error::Error;
use exobench::format::naming::TrialName;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

mod convert;
mod glue;

use convert::{coded, f64_bytes, value_dict, PiRow, RunValue, ScoreColumns};
use glue::{free, interruptible, py_err, tell, ExobenchError};

/// The run `what` names, and the folder it is in: a prefix
/// (`…/subject_01_cond_01_run_01`), one of its files, or a folder of
/// exactly one run.
fn named_run(what: &Path) -> exobench::Result<(PathBuf, TrialName)> {
    use exobench::pi::engine::find_runs;
    if what.is_dir() {
        let mut runs = find_runs(what)?;
        return match runs.len() {
            1 => Ok((what.to_path_buf(), runs.remove(0))),
            0 => Err(Error::in_field(
                what,
                "",
                "no standardized run (no *_phase.csv) here",
            )),
            n => Err(Error::in_field(
                what,
                "",
                format!("{n} runs here: name one by its prefix"),
            )),
        };
    }
    let name = what
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = match what.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    find_runs(dir)?
        .into_iter()
        .find(|r| {
            let p = r.run_prefix();
            name == p || name.starts_with(&format!("{p}_"))
        })
        .map(|r| (dir.to_path_buf(), r))
        .ok_or_else(|| Error::in_field(what, "", "not a standardized run, nor one of its files"))
}

/// One trial's standardized files: `{kind: (columns, time bytes, [column
/// bytes])}`, and `"gaitEvents": {list: [times]}` where it has them.
#[pyfunction]
fn read_trial<'py>(py: Python<'py>, what: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    type Files = Vec<(String, exobench::format::Table)>;
    let (prefix, tables, events): (PathBuf, Files, Option<exobench::format::GaitEvents>) =
        free(py, || {
            let (dir, run) = named_run(&what)?;
            let stem = run.run_prefix();
            let prefix = dir.join(&stem);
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
        let workers = exobench::work::cores();
        let (folder, only) = if input.is_dir() {
            (input, None)
        } else {
            let (dir, run) = named_run(&input)?;
            (dir, Some(run.run_prefix()))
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
            // The protocol's parameters of PIs not scored do not apply.
            opts.overrides.retain(|id, _| pis.contains(id));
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

fn estimator_kind(name: &str) -> PyResult<exobench::estimate::Kind> {
    use exobench::estimate::Kind;
    Kind::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
        py_err(Error::Usage(format!(
            "estimator `{name}`: give one of {}",
            names.join(", ")
        )))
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
        ModelFile::of_training(params, model, &map, &angles, &events).write(&out)?;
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
            workers: exobench::work::cores(),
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
