//! `exobench check`: what a file is and whether it is valid, before scoring.
//!
//! A file is classified by its EUROBENCH name first and by its content
//! second (event keys, `<side>_<joint>_<axis>` columns, wrench columns, a PI
//! `type`), then read with the matching tolerant reader and validated.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::format::events::{EventKind, GaitEvents, Side};
use crate::format::number::fmt_f64;
use crate::format::table::{read_csv, CsvFile, TimeColumn};
use crate::format::trial::{read_joint_angles, read_standard, AngleSource, FileKind};
use crate::format::validate::{check_increasing, check_time, require_finite, Sampling, Tolerance};
use crate::format::yaml::Yaml;
use crate::format::{Condition, SubjectInfo, TrialName};
use crate::names;
use crate::pi::PiFile;

/// Options of the checker.
#[derive(Debug, Clone)]
pub struct CheckOptions {
    /// Where the sagittal joint angles are in joint-angle files, and their unit.
    pub angles: AngleSource,
    /// Frame rate of gait events given as frame indices (CSV), Hz.
    pub frame_rate: f64,
    /// Time-grid tolerance.
    pub tolerance: Tolerance,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            angles: AngleSource::default(),
            frame_rate: 100.0,
            tolerance: Tolerance::default(),
        }
    }
}

/// What the checker found in one valid file.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The file.
    pub path: PathBuf,
    /// What it is, e.g. `jointAngles`, `gaitEvents`, `PI vector`.
    pub kind: String,
    /// The sampling, for time series.
    pub sampling: Option<Sampling>,
    /// Number of columns besides time, for tables.
    pub columns: Vec<String>,
    /// (heel strikes, toe offs) per side, for gait events.
    pub events: Option<[(usize, usize); 2]>,
    /// Further facts, in words.
    pub notes: Vec<String>,
}

impl Report {
    fn new(path: &Path, kind: impl Into<String>) -> Self {
        Report {
            path: path.to_path_buf(),
            kind: kind.into(),
            sampling: None,
            columns: Vec::new(),
            events: None,
            notes: Vec::new(),
        }
    }
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut s = format!("{}: {}", self.path.display(), self.kind);
        if let Some(sm) = &self.sampling {
            let _ = write!(
                s,
                ", {} samples at {:.3} Hz, {:.3} s from {:.3} s",
                sm.samples, sm.rate_hz, sm.duration_s, sm.start_s
            );
        }
        if !self.columns.is_empty() {
            let _ = write!(
                s,
                ", {} columns ({})",
                self.columns.len(),
                self.columns.join(" ")
            );
        }
        if let Some([(lh, lt), (rh, rt)]) = self.events {
            let _ = write!(
                s,
                ", left {lh} heel strikes / {lt} toe offs, right {rh} heel strikes / {rt} toe offs"
            );
        }
        for n in &self.notes {
            let _ = write!(s, "; {n}");
        }
        f.write_str(&s)
    }
}

/// The files below `paths` that `check` reads: the paths themselves, and
/// every `.csv`, `.yaml` and `.yml` file below a folder, in name order.
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            walk(p, &mut out)?;
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Links inside a folder are not followed: the walk stays below the folder
/// and ends, whatever links it holds.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    use crate::format::folder::{list, Kind, Rule};
    for e in list(dir, Rule::BELOW)? {
        match e.kind {
            Kind::Dir => walk(&e.path, out)?,
            Kind::File if matches!(ext(&e.path).as_str(), "csv" | "yaml" | "yml") => {
                out.push(e.path)
            }
            _ => {}
        }
    }
    Ok(())
}

fn ext(p: &Path) -> String {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

fn name_of(p: &Path) -> Option<TrialName> {
    TrialName::parse(&p.file_name()?.to_string_lossy()).ok()
}

/// Checks one file.
pub fn check_file(path: &Path, opts: &CheckOptions) -> Result<Report> {
    match ext(path).as_str() {
        "csv" => check_csv(path, opts),
        "yaml" | "yml" => check_yaml(path, opts),
        other => Err(Error::in_field(
            path,
            "",
            format!("unknown file type `.{other}` (expected .csv, .yaml or .yml)"),
        )),
    }
}

fn looks_like_angles(f: &CsvFile) -> bool {
    f.table.columns.iter().any(|c| {
        names::SIDES.iter().any(|s| {
            names::JOINTS
                .iter()
                .any(|j| c.starts_with(&format!("{s}_{j}_")))
        })
    })
}

fn check_csv(path: &Path, opts: &CheckOptions) -> Result<Report> {
    let f = read_csv(path, TimeColumn::Optional)?;
    let ty = name_of(path).map(|n| n.kind).unwrap_or_default();
    let has = |c: &str| f.header().iter().any(|h| h == c);
    if ty.starts_with(names::TYPE_GAIT_EVENTS) || names::EVENT_KEYS.iter().any(|k| has(k)) {
        let (ev, _) = GaitEvents::read(path, Some(opts.frame_rate))?;
        ev.validate(path, None)?;
        let mut r = events_report(path, &ev);
        r.notes.push(format!(
            "frame indices converted to seconds at {} Hz",
            opts.frame_rate
        ));
        return Ok(r);
    }
    if let Some(kind) = FileKind::from_type(&ty).filter(|k| *k != FileKind::JointAngles) {
        // exobench's own standardized types are checked strictly.
        if kind.required().iter().all(|c| has(c)) {
            let sf = read_standard(path, kind.clone(), opts.tolerance)?;
            let mut r = Report::new(path, kind.type_name());
            r.sampling = Some(sf.sampling);
            r.columns = sf.table.columns;
            return Ok(r);
        }
    }
    let is_angles = ty == names::TYPE_JOINT_ANGLES
        || looks_like_angles(&f)
        || opts.angles.columns.iter().all(|c| has(c));
    let is_wrench =
        ty.starts_with(names::TYPE_WRENCH) || f.table.columns.iter().any(|c| is_wrench_column(c));
    if !is_angles && !is_wrench {
        return table_report(&f, opts);
    }
    let sampling = check_time(&f, opts.tolerance)?;
    if is_angles {
        let src = &opts.angles;
        read_joint_angles(path, src, opts.tolerance)?;
        let mut r = Report::new(path, names::TYPE_JOINT_ANGLES);
        r.sampling = Some(sampling);
        r.columns = f.table.columns.clone();
        r.notes
            .push(format!("sagittal columns {} valid", src.columns.join(" ")));
        return Ok(r);
    }
    let wrench: Vec<&String> = f
        .table
        .columns
        .iter()
        .filter(|c| is_wrench_column(c))
        .collect();
    if wrench.is_empty() {
        return Err(Error::in_field(
            path,
            names::WRENCH_COLUMNS[0],
            format!(
                "a wrench file without force or torque columns (has {})",
                f.header().join(", ")
            ),
        ));
    }
    for c in &wrench {
        require_finite(&f, c)?;
    }
    let mut r = Report::new(path, names::TYPE_WRENCH);
    r.sampling = Some(sampling);
    r.columns = f.table.columns.clone();
    Ok(r)
}

/// Wrench columns, plus the single axial `force` of instrumented crutches.
fn is_wrench_column(c: &str) -> bool {
    names::WRENCH_COLUMNS.contains(&c) || c == "force"
}

/// Any other table: a time series if its time column is uniform, else a
/// table of irregular times (e.g. one row per step), which is no error.
fn table_report(f: &CsvFile, opts: &CheckOptions) -> Result<Report> {
    if f.time_column.is_some() {
        check_increasing(f)?;
    }
    let mut r = Report::new(&f.path, "table");
    r.columns = f.table.columns.clone();
    match check_time(f, opts.tolerance) {
        Ok(s) => r.sampling = Some(s),
        Err(_) if f.time_column.is_some() => {
            let t = &f.table.time;
            r.notes.push(format!(
                "{} rows at irregular times from {} to {} s (not a uniformly sampled series)",
                t.len(),
                t.first().map_or(String::new(), |x| fmt_f64(*x)),
                t.last().map_or(String::new(), |x| fmt_f64(*x)),
            ))
        }
        Err(_) => r.notes.push(format!(
            "{} rows, no time column",
            f.table.data.first().map_or(0, Vec::len)
        )),
    }
    if !f.text_columns.is_empty() {
        let t: Vec<&str> = f.text_columns.iter().map(|(n, _)| n.as_str()).collect();
        r.notes.push(format!("text columns: {}", t.join(" ")));
    }
    Ok(r)
}

fn events_report(path: &Path, ev: &GaitEvents) -> Report {
    let mut r = Report::new(path, names::TYPE_GAIT_EVENTS);
    let c = |s| {
        (
            ev.list(s, EventKind::HeelStrike).len(),
            ev.list(s, EventKind::ToeOff).len(),
        )
    };
    r.events = Some([c(Side::Left), c(Side::Right)]);
    if let Some((a, b)) = ev.span() {
        r.notes.push(format!("events from {a:.3} s to {b:.3} s"));
    }
    r
}

/// The time span of a CSV file of the same run beside `path`, if there is one.
fn recording_span(path: &Path) -> Option<(f64, f64, PathBuf)> {
    let name = name_of(path)?;
    let prefix = name.run_prefix();
    let dir = path.parent()?;
    let candidates = crate::format::folder::list(dir, crate::format::folder::Rule::BELOW).ok()?;
    let mut candidates = candidates
        .into_iter()
        .map(|e| e.path)
        .filter(|p| ext(p) == "csv")
        .filter(|p| name_of(p).is_some_and(|n| n.run_prefix() == prefix));
    candidates.find_map(|p| {
        let f = read_csv(&p, TimeColumn::Required).ok()?;
        let t = &f.table.time;
        Some((*t.first()?, *t.last()?, p.clone()))
    })
}

fn check_yaml(path: &Path, _opts: &CheckOptions) -> Result<Report> {
    let doc = Yaml::read(path)?;
    let ty = name_of(path).map(|n| n.kind).unwrap_or_default();
    if doc.get("type").is_some() {
        let pi = PiFile::read(path)?;
        let mut r = Report::new(path, format!("PI {}", pi.value.type_name()));
        r.notes.push(pi_shape(&pi));
        return Ok(r);
    }
    let is_events = ty.starts_with(names::TYPE_GAIT_EVENTS)
        || names::EVENT_KEYS.iter().any(|k| doc.get(k).is_some())
        || doc.get("begin_stance_left").is_some()
        || doc.get("begin_stance_right").is_some();
    if is_events {
        let (ev, enc) = GaitEvents::from_yaml(&doc, path)?;
        let span = recording_span(path);
        ev.validate(path, span.as_ref().map(|(a, b, _)| (*a, *b)))?;
        let mut r = events_report(path, &ev);
        if enc == crate::format::EventsEncoding::GaitCycleYaml {
            r.notes.push(
                "gait-cycle keys read as heel strike = begin of stance, toe off = begin of swing"
                    .into(),
            );
        }
        if let Some((_, _, p)) = span {
            r.notes
                .push(format!("within the recording of {}", p.display()));
        }
        return Ok(r);
    }
    if ty == names::TYPE_SUBJECT_INFO || doc.get(names::subject::ID).is_some() {
        let s = SubjectInfo::read(path)?;
        let mut r = Report::new(path, "subject info");
        r.notes.push(format!("subject {}", s.id));
        return Ok(r);
    }
    if ty == names::TYPE_CONDITION && doc.get(names::condition::CONTROLLER).is_some() {
        let c = Condition::read(path)?;
        let mut r = Report::new(path, "condition");
        r.notes
            .push(format!("controller {}, {}", c.controller, c.terrain));
        return Ok(r);
    }
    let keys: Vec<String> = doc
        .as_map()
        .map(|m| m.iter().map(|(k, _)| k.clone()).collect())
        .unwrap_or_default();
    let mut r = Report::new(path, "YAML");
    r.notes
        .push(format!("{} keys: {}", keys.len(), keys.join(", ")));
    Ok(r)
}

fn pi_shape(pi: &PiFile) -> String {
    use crate::pi::PiValue as V;
    match &pi.value {
        V::Scalar(x) => format!("value {}", fmt_f64(*x)),
        V::Vector(v) => format!("{} values", v.value.len()),
        V::Matrix(m) => format!(
            "{} x {}",
            m.value.len(),
            m.value.first().map_or(0, Vec::len)
        ),
        V::VectorOfVector { value, .. } => format!("{} vectors", value.len()),
        V::VectorOfMatrix { value, .. } => format!("{} matrices", value.len()),
        V::String(s) => format!("`{s}`"),
    }
}
