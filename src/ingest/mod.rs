//! Ingestion: raw trial logs into standardized trials (`exobench ingest`).
//!
//! Read first: this file (the pipeline), then
//! [`crate::config::ingest_map`] (the testbed's map from topics to
//! standardized channels), and the readers in [`crate::read`]:
//! [`crate::read::mcap_source`] (streaming MCAP reading),
//! [`crate::read::ros2msg`] and [`crate::read::cdr`] (decoding from the
//! stored schema) and [`crate::read::align`] (the common time base, gaps,
//! jitter).
//!
//! For each recording: read the mapped channels, put them on the testbed's
//! grid, split at gaps longer than the limit, derive the ground-truth phase
//! and gait events from the insoles (the testbed's contact thresholds), and
//! write the standardized files and a manifest — every file to a temporary
//! name, then renamed. The manifest records the input's and the testbed's
//! SHA-256 and the tool version; a second run on unchanged inputs finds them
//! equal and does nothing. Inputs are only read.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::config::ingest_map::IngestMap;
use crate::config::testbed::Testbed;
use crate::digest::{sha256, sha256_file, Digest};
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::events::GaitEvents;
use crate::format::info::quote;
use crate::format::number::fmt_f64;
use crate::format::trial::{write_standard, FileKind};
use crate::format::yaml::Yaml;
use crate::format::{Table, TrialName};
use crate::names;
use crate::phase::{ContactDetector, InsolePhase};
use crate::read::align::{prepare_all, resample, ChannelStats, Segment};
use crate::read::{align, c3d_source, mcap_source, table_source};

/// What ingestion needs of a testbed.
#[derive(Debug, Clone)]
pub struct Source {
    /// The testbed file.
    pub path: PathBuf,
    /// Its SHA-256.
    pub sha256: String,
    /// Testbed name.
    pub name: String,
    /// The map.
    pub map: IngestMap,
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Insole contact thresholds (on, off), N.
    pub contact: (f64, f64),
}

impl Source {
    /// Loads a testbed with an `ingest:` section: a device testbed
    /// (`testbeds/wearable_walker.yaml`) or a lab's (no device, just `name`,
    /// `description`, `contact_n` and the map with its `rate_hz`).
    pub fn load(path: &Path) -> Result<Self> {
        let c = crate::defaults::read(path)?;
        let path = c.origin.as_path();
        let doc = Yaml::parse(&c.text, path)?;
        let sha256 = sha256(c.text.as_bytes());
        if doc.get("links").is_none() {
            let lab: LabTestbed = crate::format::yaml::parse_typed(&c.text, path)?;
            lab.ingest.validate(path)?;
            let rate = lab.ingest.rate_hz.ok_or_else(|| {
                Error::in_field(
                    path,
                    "ingest.rate_hz",
                    "a lab testbed must give the output rate",
                )
            })?;
            let contact = lab.contact_n.unwrap_or([20.0, 20.0]);
            return Ok(Source {
                path: path.to_path_buf(),
                sha256,
                name: lab.name,
                rate_hz: rate,
                contact: (contact[0], contact[1]),
                map: lab.ingest,
            });
        }
        let t = Testbed::load(path)?;
        let map = t
            .ingest
            .clone()
            .ok_or_else(|| Error::in_field(path, "ingest", "this testbed has no `ingest:` map"))?;
        Ok(Source {
            path: path.to_path_buf(),
            sha256,
            name: t.name.clone(),
            rate_hz: map.rate_hz.unwrap_or(f64::from(t.rates.log_hz)),
            contact: (t.insoles.contact_on_n, t.insoles.contact_off_n),
            map,
        })
    }
}

/// A lab testbed: no device, only how its files map.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabTestbed {
    /// Identifier.
    pub name: String,
    /// One line about it.
    pub description: String,
    /// Insole contact thresholds [on, off], N, if the lab has insoles.
    #[serde(default)]
    pub contact_n: Option<[f64; 2]>,
    /// The map.
    pub ingest: IngestMap,
}

/// Options of `exobench ingest`.
#[derive(Debug, Clone, Default)]
pub struct IngestOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Keep what precedes a cut or corruption instead of failing.
    pub salvage: bool,
    /// Ingest again even if the manifest says nothing changed.
    pub force: bool,
    /// Segments shorter than this are dropped, s.
    pub min_segment_s: f64,
}

/// What ingesting one recording did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IngestReport {
    /// The input.
    pub input: PathBuf,
    /// Nothing to do: the outputs match the inputs already.
    pub up_to_date: bool,
    /// Run prefixes written (one per segment).
    pub runs: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Messages in the recording.
    pub messages: u64,
    /// Where a salvaged recording was cut.
    pub cut: Option<String>,
    /// Per standardized channel (`type.column`): timestamp statistics.
    pub channels: BTreeMap<String, ChannelStats>,
    /// Grid points left out at gaps.
    pub invalid_points: usize,
    /// Segments too short to keep: (start, end), s.
    pub dropped: Vec<(f64, f64)>,
}

/// Whether a file is an MCAP recording: `.mcap`, or the `.mcap.partial`
/// a crashed session recording leaves (read it with `--salvage`).
pub fn is_recording(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "mcap")
        || path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().ends_with(".mcap.partial"))
}

/// The run prefix for a recording: its EUROBENCH name, or subject and
/// condition from its metadata, or its file stem (a crash's `.partial`
/// named as the recording it was to become). Every name follows the name
/// grammar ([`crate::names::grammar`]), or the error names the file and the
/// field it came from: metadata from another lab never picks a path.
fn prefix_of(input: &Path, metadata: &BTreeMap<String, String>) -> Result<TrialName> {
    let file = input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let file = file.strip_suffix(".partial").unwrap_or(&file).to_owned();
    if let Ok(n) = TrialName::parse(&file) {
        if n.subject.is_some() || n.condition.is_some() {
            return Ok(n);
        }
    }
    let (subject, condition) = (
        metadata.get(crate::names::meta::SUBJECT),
        metadata.get(crate::names::meta::CONDITION),
    );
    if let (Some(s), Some(c)) = (subject, condition) {
        return TrialName::checked(Some(s), c, "01", "session", "mcap").map_err(|m| {
            let field = if m.starts_with("subject") {
                crate::names::meta::SUBJECT
            } else {
                crate::names::meta::CONDITION
            };
            Error::in_field(input, format!("metadata.{field}"), m)
        });
    }
    let stem = file
        .strip_suffix(".mcap")
        .unwrap_or(&file)
        .replace('_', "-");
    TrialName::checked(None, &stem, "01", "session", "mcap").map_err(|m| {
        Error::in_field(
            input,
            "",
            format!(
                "the file name names no trial ({m}): name it subject_XX_cond_YY_run_ZZ_<type>.mcap \
                 or give the recording subject and condition metadata"
            ),
        )
    })
}

fn manifest_path(out: &Path, name: &TrialName) -> PathBuf {
    out.join(format!("{}_manifest.yaml", name.run_prefix()))
}

fn up_to_date(manifest: &Path, input_sha: &str, src: &Source) -> bool {
    let Ok(doc) = Yaml::read(manifest) else {
        return false;
    };
    let get = |k: &str| doc.get(k).and_then(Yaml::as_text).unwrap_or_default();
    get("input_sha256") == input_sha
        && get("testbed_sha256") == src.sha256
        && get("tool_version") == env!("CARGO_PKG_VERSION")
}

/// Puts prepared series on the common grid, recording what was left out.
fn align(
    series: &[align::Series],
    src: &Source,
    opts: &IngestOptions,
    input: &Path,
    report: &mut IngestReport,
) -> Result<align::Aligned> {
    // Output cells are bounded by the input's samples times a stated factor.
    let samples: usize = report.channels.values().map(|c| c.samples).sum();
    let per_sample = src.map.limits.rows_per_sample;
    let max_rows = per_sample.saturating_mul(samples) / series.len().max(1);
    let aligned = resample(
        series,
        src.rate_hz,
        src.map.max_gap_s,
        opts.min_segment_s.max(0.0),
        max_rows,
    )
    .map_err(|e| {
        Error::limit(
            input,
            crate::error::Place::File,
            "",
            "rows_per_sample",
            format!(
                "a grid at {} Hz across these samples would hold more than {} rows by {:.3} s:                  over the budget of {per_sample} output cells per input sample ({samples} samples,                  {} channels)",
                src.rate_hz,
                e.limit,
                e.at_s,
                series.len()
            ),
        )
    })?;
    report.invalid_points = aligned.invalid_points;
    report.dropped = aligned.dropped.clone();
    if aligned.segments.is_empty() {
        return Err(Error::in_field(
            input,
            "",
            "no stretch of the trial has every mapped channel without a gap",
        ));
    }
    Ok(aligned)
}

/// The name of segment `k` of `n`: the run itself, or `run-k` when a gap split it.
fn segment_name(name: &TrialName, k: usize, n: usize) -> TrialName {
    let mut run = name.clone();
    if n > 1 {
        run.run = Some(format!(
            "{}-{}",
            name.run.clone().unwrap_or_else(|| "01".into()),
            k + 1
        ));
    }
    run
}

/// Ingests one MCAP recording.
pub fn ingest_mcap(input: &Path, src: &Source, opts: &IngestOptions) -> Result<IngestReport> {
    let mut report = IngestReport {
        input: input.to_path_buf(),
        ..IngestReport::default()
    };
    // The manifest's name needs the metadata only for files with no EUROBENCH name.
    let manifest = prefix_of(input, &BTreeMap::new())
        .ok()
        .map(|q| manifest_path(&opts.out, &q));
    // The time base is prepared while reading; a recording whose samples
    // are out of order is read again whole and sorted.
    let grid = mcap_source::Grid {
        rate_hz: src.rate_hz,
        max_gap_s: src.map.max_gap_s,
    };
    let read = || -> Result<mcap_source::McapData> {
        let read = |grid| {
            mcap_source::read_mcap_with(
                input,
                &src.map,
                &src.path,
                opts.salvage,
                mcap_source::ReadMode::Auto,
                grid,
            )
        };
        let data = read(Some(grid))?;
        if data.needs_full_read {
            return read(None);
        }
        Ok(data)
    };
    let (input_sha, mut data) =
        if let Some(manifest) = manifest.filter(|m| !opts.force && m.exists()) {
            // Possibly up to date: the hash decides before anything is read.
            let sha = sha256_file(input)?;
            if up_to_date(&manifest, &sha, src) {
                report.up_to_date = true;
                return Ok(report);
            }
            (sha, read()?)
        } else {
            // Nothing to compare with: hash beside the reading.
            std::thread::scope(|s| {
                let sha = s.spawn(|| sha256_file(input));
                let data = read();
                let sha = sha.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
                Ok::<_, Error>((sha?, data?))
            })?
        };
    let name = prefix_of(input, &data.metadata)?;
    report.messages = data.messages;
    report.cut = data.cut.clone();
    let stats = match data.stats.take() {
        Some(s) => s,
        None => prepare_all(&mut data.series, src.map.max_gap_s),
    };
    for (c, st) in data.channels.iter().zip(stats) {
        let key = format!("{}.{}", c.kind.type_name(), c.column);
        report.channels.insert(key, st);
    }
    if let Some((key, _)) = report.channels.iter().find(|(_, s)| s.samples < 2) {
        return Err(Error::in_field(
            input,
            key.as_str(),
            "fewer than 2 samples: nothing to put on a time base",
        ));
    }
    let aligned = align(&data.series, src, opts, input, &mut report)?;
    for (k, seg) in aligned.segments.iter().enumerate() {
        let run = segment_name(&name, k, aligned.segments.len());
        report.files.extend(write_segment(
            &opts.out,
            &run,
            seg,
            &data.channels,
            src,
            None,
        )?);
        report.runs.push(run.run_prefix());
    }
    let manifest = manifest_text(
        &[(
            input.to_path_buf(),
            std::fs::metadata(input).map_or(0, |m| m.len()),
            input_sha,
        )],
        src,
        &data,
        &report,
    );
    let mpath = manifest_path(&opts.out, &name);
    write_atomic(&mpath, manifest.as_bytes())?;
    report.files.push(mpath);
    Ok(report)
}

/// φ and gait events from each foot's vertical force (sole total or force
/// plate), with contact hysteresis `on`/`off` N, as [`InsolePhase`] does it.
pub fn contact_phase(
    time: &[f64],
    left: &[f64],
    right: &[f64],
    on: f64,
    off: f64,
) -> (Vec<f64>, GaitEvents) {
    let mut feet = [ContactDetector::new(on, off), ContactDetector::new(on, off)];
    let mut ev = GaitEvents::default();
    let mut phase = Vec::with_capacity(time.len());
    let mut last = crate::phase::DOUBLE_STANCE;
    for i in 0..time.len() {
        let mut contact = [false; 2];
        for (k, force) in [left[i], right[i]].into_iter().enumerate() {
            let before = feet[k].contact();
            let now = feet[k].update(force);
            contact[k] = now;
            // The first sample only sets the initial state (detectors start in contact).
            if i > 0 && now != before {
                let list = match (k, now) {
                    (0, true) => &mut ev.l_heel_strike,
                    (0, false) => &mut ev.l_toe_off,
                    (_, true) => &mut ev.r_heel_strike,
                    (_, false) => &mut ev.r_toe_off,
                };
                list.push(time[i]);
            }
        }
        last = InsolePhase::phase_of(contact, last);
        phase.push(last);
    }
    (phase, ev)
}

fn write_segment(
    out: &Path,
    run: &TrialName,
    seg: &Segment,
    channels: &[crate::config::ingest_map::Channel],
    src: &Source,
    plates: Option<(&[f64], &[f64])>,
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut tables: Vec<(PathBuf, FileKind, Table)> = Vec::new();
    // Group the channels by standardized file.
    let mut kinds: Vec<FileKind> = Vec::new();
    for c in channels {
        if !kinds.contains(&c.kind) {
            kinds.push(c.kind.clone());
        }
    }
    let column = |kind: &FileKind, col: &str| {
        channels
            .iter()
            .position(|c| &c.kind == kind && c.column == col)
            .map(|i| &seg.values[i])
    };
    let mut insoles: Option<Vec<[f64; 8]>> = None;
    for kind in &kinds {
        if *kind == FileKind::Phase {
            continue;
        }
        let mut t = Table {
            time: seg.time.clone(),
            ..Table::default()
        };
        for col in kind.required() {
            let v = column(kind, col).ok_or_else(|| {
                Error::in_field(
                    &src.path,
                    "ingest",
                    format!(
                        "{} needs `{col}`, which the map does not give",
                        kind.type_name()
                    ),
                )
            })?;
            t.columns.push((*col).to_owned());
            t.data.push(v.clone());
        }
        for col in kind.optional() {
            if let Some(v) = column(kind, col) {
                t.columns.push((*col).to_owned());
                t.data.push(v.clone());
            }
        }
        if *kind == FileKind::Insoles {
            insoles = Some(
                (0..seg.time.len())
                    .map(|i| std::array::from_fn(|k| t.data[k][i]))
                    .collect(),
            );
        }
        let p = out.join(run.with_kind(&kind.type_name(), "csv").to_string());
        tables.push((p, kind.clone(), t));
    }
    let feet: Option<(Vec<f64>, Vec<f64>, f64, f64)> = match (plates, insoles) {
        (Some((l, r)), _) => {
            let th = src.map.contact.as_ref().map_or(20.0, |c| c.threshold_n);
            Some((l.to_vec(), r.to_vec(), th, th))
        }
        (None, Some(fsr)) => Some((
            fsr.iter().map(|f| f[..4].iter().sum()).collect(),
            fsr.iter().map(|f| f[4..].iter().sum()).collect(),
            src.contact.0,
            src.contact.1,
        )),
        (None, None) => None,
    };
    if let Some((l, r, on, off)) = feet {
        let (phase, ev) = contact_phase(&seg.time, &l, &r, on, off);
        let mut t = Table {
            time: seg.time.clone(),
            columns: vec![names::PHASE.into()],
            data: vec![phase],
        };
        if let Some(est) = column(&FileKind::Phase, names::PHASE_ESTIMATE) {
            t.columns.push(names::PHASE_ESTIMATE.into());
            t.data
                .push(est.iter().map(|x| x.clamp(-1.0, 1.0)).collect());
        }
        let p = out.join(run.with_kind(names::TYPE_PHASE, "csv").to_string());
        tables.push((p, FileKind::Phase, t));
        let p = out.join(run.with_kind(names::TYPE_GAIT_EVENTS, "yaml").to_string());
        ev.write(&p)?;
        files.push(p);
    }
    write_tables(&tables)?;
    files.splice(0..0, tables.into_iter().map(|(p, _, _)| p));
    Ok(files)
}

/// Writes a trial's tables on every core (formatting the numbers is most of
/// an ingest's time after the reading); the first error in table order wins.
fn write_tables(tables: &[(PathBuf, FileKind, Table)]) -> Result<()> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(tables.len());
    if workers <= 1 {
        return tables
            .iter()
            .try_for_each(|(p, k, t)| write_standard(p, k, t));
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<(usize, Result<()>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some((p, k, t)) = tables.get(i) else {
                            break;
                        };
                        done.push((i, write_standard(p, k, t)));
                    }
                    done
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut results = results;
    results.sort_by_key(|r| r.0);
    results.into_iter().try_for_each(|(_, r)| r)
}

/// One input of a trial: path, size and SHA-256.
type InputFile = (PathBuf, u64, String);

fn input_of(p: &Path) -> Result<InputFile> {
    let size = std::fs::metadata(p).map_err(|e| Error::io(p, e))?.len();
    Ok((p.to_path_buf(), size, sha256_file(p)?))
}

/// The combined SHA-256 of a trial's inputs (one input: its own).
fn combined_sha(inputs: &[InputFile]) -> String {
    if inputs.len() == 1 {
        return inputs[0].2.clone();
    }
    let mut h = Digest::new();
    for i in inputs {
        h.text(&i.2);
    }
    h.hex()
}

fn manifest_text(
    inputs: &[InputFile],
    src: &Source,
    data: &mcap_source::McapData,
    r: &IngestReport,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "tool: exobench");
    let _ = writeln!(s, "tool_version: '{}'", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "input: {}", quote(&inputs[0].0.display().to_string()));
    let _ = writeln!(s, "input_sha256: '{}'", combined_sha(inputs));
    let _ = writeln!(s, "inputs:");
    for (p, size, sha) in inputs {
        let _ = writeln!(
            s,
            "  - {{path: {}, bytes: {size}, sha256: '{sha}'}}",
            quote(&p.display().to_string())
        );
    }
    let _ = writeln!(s, "testbed: {}", quote(&src.path.display().to_string()));
    let _ = writeln!(s, "testbed_name: {}", quote(&src.name));
    let _ = writeln!(s, "testbed_sha256: '{}'", src.sha256);
    let _ = writeln!(s, "rate_hz: {}", fmt_f64(src.rate_hz));
    let _ = writeln!(s, "max_gap_s: {}", fmt_f64(src.map.max_gap_s));
    let _ = writeln!(
        s,
        "interpolation: linear between the two samples around each grid point, none across a gap"
    );
    let _ = writeln!(s, "messages: {}", data.messages);
    if let Some(ns) = data.start_ns {
        let _ = writeln!(s, "start_ns: {ns}");
    }
    let _ = writeln!(
        s,
        "cut: {}",
        data.cut
            .as_deref()
            .map(quote)
            .unwrap_or_else(|| "null".into())
    );
    let _ = writeln!(s, "metadata:");
    for (k, v) in &data.metadata {
        let _ = writeln!(s, "  {}: {}", quote(k), quote(v));
    }
    let _ = writeln!(s, "topics:");
    for (t, i) in &data.topics {
        let _ = writeln!(
            s,
            "  {}: {{schema: {}, encoding: {}, messages: {}}}",
            quote(t),
            quote(&i.schema),
            quote(&i.encoding),
            i.messages
        );
    }
    let _ = writeln!(s, "channels:");
    for (c, st) in &r.channels {
        let gaps: Vec<String> = st
            .gaps
            .iter()
            .map(|(a, b)| format!("[{}, {}]", fmt_f64(*a), fmt_f64(*b)))
            .collect();
        let _ = writeln!(
            s,
            "  {c}: {{samples: {}, rate_hz: {:.3}, jitter: {:.4}, duplicates: {}, out_of_order: {}, gaps: [{}]}}",
            st.samples, st.rate_hz, st.jitter, st.duplicates, st.out_of_order, gaps.join(", ")
        );
    }
    let _ = writeln!(s, "invalid_grid_points: {}", r.invalid_points);
    let dropped: Vec<String> = r
        .dropped
        .iter()
        .map(|(a, b)| format!("[{}, {}]", fmt_f64(*a), fmt_f64(*b)))
        .collect();
    let _ = writeln!(s, "dropped_segments: [{}]", dropped.join(", "));
    let _ = writeln!(s, "runs: [{}]", r.runs.join(", "));
    let _ = writeln!(s, "outputs:");
    for f in &r.files {
        let _ = writeln!(
            s,
            "  - {}",
            quote(
                &f.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            )
        );
    }
    s
}

/// The base name of a table file: its name with the pattern's fixed suffix removed.
fn table_stem(pattern: &str, file: &str) -> String {
    let suffix = pattern.rsplit('*').next().unwrap_or("");
    let stem = file.strip_suffix(suffix).unwrap_or(file);
    stem.rsplit_once('.').map_or(stem, |(a, _)| a).to_owned()
}

/// Ingests one trial made of table files (`ingest.tables`, and
/// `ingest.contact` for force plates): every map entry takes the input whose
/// name matches its pattern.
pub fn ingest_tables(
    inputs: &[PathBuf],
    src: &Source,
    opts: &IngestOptions,
) -> Result<IngestReport> {
    let find = |pattern: &str| -> Result<&PathBuf> {
        inputs
            .iter()
            .find(|p| {
                p.file_name()
                    .is_some_and(|n| table_source::matches(pattern, &n.to_string_lossy()))
            })
            .ok_or_else(|| {
                Error::in_field(
                    &src.path,
                    "ingest.tables",
                    format!(
                        "no input file matches `{pattern}` (inputs: {})",
                        inputs
                            .iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    };
    let c3d_file = inputs
        .iter()
        .find(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("c3d")));
    let (first_file, stem) = match (src.map.tables.first(), c3d_file) {
        (Some(t), _) => {
            let f = find(&t.file)?;
            (
                f,
                table_stem(
                    &t.file,
                    &f.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                ),
            )
        }
        (None, Some(f)) if src.map.c3d.is_some() => (
            f,
            f.file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        ),
        _ => {
            return Err(Error::in_field(
                &src.path,
                "ingest",
                "no tables or C3D map for these inputs",
            ))
        }
    };
    let name = match TrialName::parse(&format!("{stem}_x.csv")) {
        Ok(n) if n.subject.is_some() || n.condition.is_some() => n,
        _ => TrialName::checked(None, &stem.replace('_', "-"), "01", "x", "csv").map_err(|m| {
            Error::in_field(
                first_file,
                "",
                format!("the file name names no trial ({m})"),
            )
        })?,
    };
    let mut used: Vec<&PathBuf> = Vec::new();
    let mut channels = Vec::new();
    let mut series = Vec::new();
    for (i, t) in src.map.tables.iter().enumerate() {
        let f = find(&t.file)?;
        used.push(f);
        let table = table_source::read_table(f)?;
        for (c, s) in
            table_source::table_series(f, &table, t, &src.path, &format!("ingest.tables[{i}]"))?
        {
            channels.push(c);
            series.push(s);
        }
    }
    let (mut c3d_events, mut c3d_cut) = (None, None);
    if let Some(m) = &src.map.c3d {
        let f = c3d_file.ok_or_else(|| {
            Error::in_field(&src.path, "ingest.c3d", "no .c3d file among the inputs")
        })?;
        used.push(f);
        let read = c3d_source::read_c3d(f, m, &src.path, opts.salvage)?;
        for (c, s) in read.channels {
            channels.push(c);
            series.push(s);
        }
        c3d_events = read.events;
        c3d_cut = read.cut;
    }
    let n_channels = channels.len();
    if let Some(c) = &src.map.contact {
        let f = find(&c.file)?;
        if !used.contains(&f) {
            used.push(f);
        }
        let table = table_source::read_table(f)?;
        if table.csv.time_column.is_none() {
            return Err(Error::in_field(
                f,
                "time",
                "the force-plate table has no time column",
            ));
        }
        for col in [&c.left, &c.right] {
            let v = table.csv.table.column(col).ok_or_else(|| {
                Error::in_field(
                    f,
                    col.as_str(),
                    format!(
                        "the testbed's contact map names this column, but the file has {}",
                        table.csv.header().join(", ")
                    ),
                )
            })?;
            series.push(align::Series {
                t: table.csv.table.time.clone(),
                v: v.to_vec(),
            });
        }
    }
    let events = match &src.map.events {
        Some(e) => {
            let f = find(&e.file)?;
            used.push(f);
            let (ev, _) = GaitEvents::read(f, e.frame_rate)?;
            ev.validate(f, None)?;
            Some(ev)
        }
        None => c3d_events,
    };
    let inputs_info: Vec<InputFile> = used.iter().map(|p| input_of(p)).collect::<Result<_>>()?;
    let mut report = IngestReport {
        input: first_file.clone(),
        cut: c3d_cut.clone(),
        ..IngestReport::default()
    };
    let mpath = manifest_path(&opts.out, &name);
    if !opts.force && up_to_date(&mpath, &combined_sha(&inputs_info), src) {
        report.up_to_date = true;
        return Ok(report);
    }
    let stats = prepare_all(&mut series, src.map.max_gap_s);
    for (k, st) in stats.into_iter().enumerate() {
        let key = match channels.get(k) {
            Some(c) => format!("{}.{}", c.kind.type_name(), c.column),
            None => format!("contact.{}", if k == n_channels { "left" } else { "right" }),
        };
        report.channels.insert(key, st);
    }
    let aligned = align(&series, src, opts, first_file, &mut report)?;
    for (k, seg) in aligned.segments.iter().enumerate() {
        let run = segment_name(&name, k, aligned.segments.len());
        let plates = src.map.contact.as_ref().map(|_| {
            (
                seg.values[n_channels].as_slice(),
                seg.values[n_channels + 1].as_slice(),
            )
        });
        let kept = Segment {
            time: seg.time.clone(),
            values: seg.values[..n_channels].to_vec(),
        };
        report.files.extend(write_segment(
            &opts.out, &run, &kept, &channels, src, plates,
        )?);
        if let (Some(ev), None) = (&events, plates) {
            // The file's own events, normalized, inside this segment's span.
            let (a, b) = (seg.time[0], seg.time[seg.time.len() - 1]);
            let keep = |v: &[f64]| {
                v.iter()
                    .copied()
                    .filter(|t| *t >= a && *t <= b)
                    .collect::<Vec<f64>>()
            };
            let inside = GaitEvents {
                l_heel_strike: keep(&ev.l_heel_strike),
                l_toe_off: keep(&ev.l_toe_off),
                r_heel_strike: keep(&ev.r_heel_strike),
                r_toe_off: keep(&ev.r_toe_off),
            };
            let p = opts
                .out
                .join(run.with_kind(names::TYPE_GAIT_EVENTS, "yaml").to_string());
            inside.write(&p)?;
            report.files.push(p);
        }
        report.runs.push(run.run_prefix());
    }
    let data = mcap_source::McapData {
        cut: c3d_cut,
        ..mcap_source::McapData::default()
    };
    write_atomic(
        &mpath,
        manifest_text(&inputs_info, src, &data, &report).as_bytes(),
    )?;
    report.files.push(mpath);
    Ok(report)
}

/// The trials of a list of inputs: every MCAP recording is a trial of its
/// own; the table files (CSV, `.mot`, `.sto`) of each folder given form one
/// trial, and the table files given by name one more, as the testbed's
/// table map pairs them.
pub fn trials_of_inputs(inputs: &[PathBuf]) -> Result<Vec<Vec<PathBuf>>> {
    let mut trials: Vec<Vec<PathBuf>> = Vec::new();
    let mut named_tables = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let (mcaps, tables): (Vec<PathBuf>, Vec<PathBuf>) =
                expand_inputs(std::slice::from_ref(input))?
                    .into_iter()
                    .partition(|f| is_recording(f));
            trials.extend(mcaps.into_iter().map(|f| vec![f]));
            if !tables.is_empty() {
                trials.push(tables);
            }
        } else if is_recording(input) {
            trials.push(vec![input.clone()]);
        } else {
            named_tables.push(input.clone());
        }
    }
    if !named_tables.is_empty() {
        trials.push(named_tables);
    }
    Ok(trials)
}

/// Ingests one trial of [`trials_of_inputs`]: a recording, or table files.
pub fn ingest_trial(files: &[PathBuf], src: &Source, opts: &IngestOptions) -> Result<IngestReport> {
    match files {
        [one] if is_recording(one) => ingest_mcap(one, src, opts),
        _ => ingest_tables(files, src, opts),
    }
}

/// The inputs below `inputs`: files as given, folders searched (not
/// recursively) for `.mcap`, `.csv`, `.mot` and `.sto` files.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let entries = crate::format::folder::list(p, crate::format::folder::Rule::GIVEN)?;
            out.extend(
                entries
                    .into_iter()
                    .filter(|e| {
                        ["mcap", "csv", "mot", "sto"]
                            .iter()
                            .any(|x| e.is_file_with(x))
                    })
                    .map(|e| e.path),
            );
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}
