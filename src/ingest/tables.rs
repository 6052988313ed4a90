//! A trial of table files (CSV, OpenSim `.mot`/`.sto`, C3D) ingested as
//! the testbed's table map pairs them.

use std::path::PathBuf;

use super::manifest::{
    combined_sha, input_of, manifest_path, manifest_text, up_to_date, InputFile,
};
use super::write::write_segment;
use super::{segment_name, to_grid, IngestOptions, IngestReport, Source};
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::events::GaitEvents;
use crate::format::TrialName;
use crate::names;
use crate::read::align::{prepare_all, Segment};
use crate::read::{align, c3d_source, mcap_source, table_source};

/// The base name of a table file: its name with the pattern's fixed suffix removed.
pub(super) fn table_stem(pattern: &str, file: &str) -> String {
    let suffix = pattern.rsplit('*').next().unwrap_or("");
    let stem = file.strip_suffix(suffix).unwrap_or(file);
    stem.rsplit_once('.').map_or(stem, |(a, _)| a).to_owned()
}

/// The inputs of a table trial, found by the map's patterns.
struct Inputs<'a> {
    files: &'a [PathBuf],
    src: &'a Source,
}

impl<'a> Inputs<'a> {
    /// The input whose name matches `pattern`.
    fn find(&self, pattern: &str) -> Result<&'a PathBuf> {
        let files = self.files;
        files
            .iter()
            .find(|p| {
                p.file_name()
                    .is_some_and(|n| table_source::matches(pattern, &n.to_string_lossy()))
            })
            .ok_or_else(|| {
                Error::in_field(
                    &self.src.path,
                    "ingest.tables",
                    format!(
                        "no input file matches `{pattern}` (inputs: {})",
                        files
                            .iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    }

    /// The C3D file among the inputs.
    fn c3d(&self) -> Option<&'a PathBuf> {
        self.files
            .iter()
            .find(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("c3d")))
    }

    /// The trial's first file and its name: from the first table's file
    /// (or the C3D file), its EUROBENCH name or its stem.
    fn trial(&self) -> Result<(&'a PathBuf, TrialName)> {
        let src = self.src;
        let (first_file, stem) = match (src.map.tables.first(), self.c3d()) {
            (Some(t), _) => {
                let f = self.find(&t.file)?;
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
            _ => TrialName::checked(None, &stem.replace('_', "-"), "01", "x", "csv").map_err(
                |m| {
                    Error::in_field(
                        first_file,
                        "",
                        format!("the file name names no trial ({m})"),
                    )
                },
            )?,
        };
        Ok((first_file, name))
    }
}

/// What a table trial's files hold: the mapped channels and their series,
/// then (with a contact map) the left and right plates' series.
#[derive(Default)]
struct Read<'a> {
    used: Vec<&'a PathBuf>,
    channels: Vec<crate::config::ingest_map::Channel>,
    series: Vec<align::Series>,
    events: Option<GaitEvents>,
    cut: Option<String>,
}

/// Reads the tables and the C3D file the map names.
fn read_channels<'a>(inputs: &Inputs<'a>, opts: &IngestOptions) -> Result<Read<'a>> {
    let src = inputs.src;
    let mut r = Read::default();
    for (i, t) in src.map.tables.iter().enumerate() {
        let f = inputs.find(&t.file)?;
        r.used.push(f);
        let table = table_source::read_table(f)?;
        for (c, s) in
            table_source::table_series(f, &table, t, &src.path, &format!("ingest.tables[{i}]"))?
        {
            r.channels.push(c);
            r.series.push(s);
        }
    }
    if let Some(m) = &src.map.c3d {
        let f = inputs.c3d().ok_or_else(|| {
            Error::in_field(&src.path, "ingest.c3d", "no .c3d file among the inputs")
        })?;
        r.used.push(f);
        let read = c3d_source::read_c3d(f, m, &src.path, opts.salvage)?;
        for (c, s) in read.channels {
            r.channels.push(c);
            r.series.push(s);
        }
        r.events = read.events;
        r.cut = read.cut;
    }
    Ok(r)
}

/// Appends the force plates' left and right series (the contact map's).
fn read_plates<'a>(inputs: &Inputs<'a>, r: &mut Read<'a>) -> Result<()> {
    let Some(c) = &inputs.src.map.contact else {
        return Ok(());
    };
    let f = inputs.find(&c.file)?;
    if !r.used.contains(&f) {
        r.used.push(f);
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
        r.series.push(align::Series {
            t: table.csv.table.time.clone(),
            v: v.to_vec(),
        });
    }
    Ok(())
}

/// The events of a trial's own events file (or its C3D file's), within
/// `[a, b]` s.
fn events_within(ev: &GaitEvents, a: f64, b: f64) -> GaitEvents {
    let keep = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|t| *t >= a && *t <= b)
            .collect::<Vec<f64>>()
    };
    GaitEvents {
        l_heel_strike: keep(&ev.l_heel_strike),
        l_toe_off: keep(&ev.l_toe_off),
        r_heel_strike: keep(&ev.r_heel_strike),
        r_toe_off: keep(&ev.r_toe_off),
    }
}

/// Ingests one trial made of table files (`ingest.tables`, and
/// `ingest.contact` for force plates): every map entry takes the input whose
/// name matches its pattern.
pub fn ingest_tables(
    inputs: &[PathBuf],
    src: &Source,
    opts: &IngestOptions,
) -> Result<IngestReport> {
    let inputs = Inputs { files: inputs, src };
    let (first_file, name) = inputs.trial()?;
    let mut read = read_channels(&inputs, opts)?;
    let n_channels = read.channels.len();
    read_plates(&inputs, &mut read)?;
    let events = match &src.map.events {
        Some(e) => {
            let f = inputs.find(&e.file)?;
            read.used.push(f);
            let (ev, _) = GaitEvents::read(f, e.frame_rate)?;
            ev.validate(f, None)?;
            Some(ev)
        }
        None => read.events.take(),
    };
    let inputs_info: Vec<InputFile> = read
        .used
        .iter()
        .map(|p| input_of(p))
        .collect::<Result<_>>()?;
    let mut report = IngestReport {
        input: first_file.clone(),
        cut: read.cut.clone(),
        ..IngestReport::default()
    };
    let mpath = manifest_path(&opts.out, &name);
    if !opts.force && up_to_date(&mpath, &combined_sha(&inputs_info), src) {
        report.up_to_date = true;
        return Ok(report);
    }
    let stats = prepare_all(&mut read.series, src.map.max_gap_s);
    for (k, st) in stats.into_iter().enumerate() {
        let key = match read.channels.get(k) {
            Some(c) => format!("{}.{}", c.kind.type_name(), c.column),
            None => format!("contact.{}", if k == n_channels { "left" } else { "right" }),
        };
        report.channels.insert(key, st);
    }
    let aligned = to_grid(&read.series, src, opts, first_file, &mut report)?;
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
            &opts.out,
            &run,
            &kept,
            &read.channels,
            src,
            plates,
        )?);
        if let (Some(ev), None) = (&events, plates) {
            // The file's own events, normalized, inside this segment's span.
            let inside = events_within(ev, seg.time[0], seg.time[seg.time.len() - 1]);
            let p = opts
                .out
                .join(run.with_kind(names::TYPE_GAIT_EVENTS, "yaml").to_string());
            inside.write(&p)?;
            report.files.push(p);
        }
        report.runs.push(run.run_prefix());
    }
    let data = mcap_source::McapData {
        cut: read.cut,
        ..mcap_source::McapData::default()
    };
    write_atomic(
        &mpath,
        manifest_text(&inputs_info, src, &data, &report).as_bytes(),
    )?;
    report.files.push(mpath);
    Ok(report)
}
