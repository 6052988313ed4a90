//! Ingestion: raw trial logs into standardized trials (`exobench ingest`).
//!
//! Read first: this file (the pipeline of a recording), then its parts
//! (`source.rs` the testbed, `write.rs` the standardized files,
//! `manifest.rs` the manifest, `tables.rs` a trial of table files), then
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
use std::path::{Path, PathBuf};

use crate::config::ingest_map::Channel;
use crate::digest::sha256_file;
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::trial::FileKind;
use crate::format::TrialName;
use crate::read::align::{prepare_all, resample, ChannelStats};
use crate::read::{align, mcap_source};

mod manifest;
mod source;
mod tables;
mod write;

use manifest::{manifest_path, manifest_text, up_to_date};
pub use source::{LabTestbed, Source};
pub use tables::ingest_tables;
pub use write::contact_phase;
use write::write_segment;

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
    /// What was left out: whole files as their channels' prefix
    /// (`wrench_l_thigh.`), single channels by name
    /// (`jointTorques.l_hip_y_cmd`). The recording has no samples of
    /// them, and a trial may lack them.
    pub left_out: Vec<String>,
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

/// Puts prepared series on the common grid, recording what was left out.
pub(super) fn to_grid(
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
pub(super) fn segment_name(name: &TrialName, k: usize, n: usize) -> TrialName {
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

/// Leaves out of the trial each channel with fewer than 2 samples of a
/// file a trial may lack ([`FileKind::can_be_left_out`]), and the whole
/// file when one of its required columns goes: a live session whose cuff
/// or torque-command node was down recorded the topic with no message, and
/// scored without it; so does its recording.
fn leave_out_empty(
    data: &mut mcap_source::McapData,
    stats: &[ChannelStats],
    report: &mut IngestReport,
) {
    let key = |c: &Channel| format!("{}.{}", c.kind.type_name(), c.column);
    let mut gone: Vec<String> = data
        .channels
        .iter()
        .zip(stats)
        .filter(|(c, s)| c.kind.can_be_left_out() && s.samples < 2)
        .map(|(c, _)| key(c))
        .collect();
    if gone.is_empty() {
        return;
    }
    let mut files: Vec<FileKind> = Vec::new();
    for c in &data.channels {
        let required = |col: &&str| gone.contains(&format!("{}.{col}", c.kind.type_name()));
        if !files.contains(&c.kind) && c.kind.required().iter().any(required) {
            files.push(c.kind.clone());
        }
    }
    let prefixes: Vec<String> = files
        .iter()
        .map(|k| format!("{}.", k.type_name()))
        .collect();
    gone.retain(|k| !prefixes.iter().any(|p| k.starts_with(p.as_str())));
    let keep: Vec<bool> = data
        .channels
        .iter()
        .map(|c| !files.contains(&c.kind) && !gone.contains(&key(c)))
        .collect();
    let mut k = keep.iter();
    data.channels.retain(|_| *k.next().unwrap_or(&true));
    let mut k = keep.iter();
    data.series.retain(|_| *k.next().unwrap_or(&true));
    report.left_out = prefixes.into_iter().chain(gone).collect();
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
    for (c, st) in data.channels.iter().zip(&stats) {
        let key = format!("{}.{}", c.kind.type_name(), c.column);
        report.channels.insert(key, st.clone());
    }
    leave_out_empty(&mut data, &stats, &mut report);
    if let Some((key, _)) = report
        .channels
        .iter()
        .find(|(k, s)| s.samples < 2 && !report.left_out.iter().any(|t| k.starts_with(&**t)))
    {
        return Err(Error::in_field(
            input,
            key.as_str(),
            "fewer than 2 samples: nothing to put on a time base",
        ));
    }
    let aligned = to_grid(&data.series, src, opts, input, &mut report)?;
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
