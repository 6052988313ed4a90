//! The manifest beside a trial's standardized files: what it was made
//! from (every input's SHA-256, the testbed's) and by, and whether it is
//! up to date.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{IngestReport, Source};
use crate::digest::{sha256_file, Digest};
use crate::error::{Error, Result};
use crate::format::info::quote;
use crate::format::number::fmt_f64;
use crate::format::yaml::Yaml;
use crate::format::TrialName;
use crate::read::mcap_source;

pub(super) fn manifest_path(out: &Path, name: &TrialName) -> PathBuf {
    out.join(format!("{}_manifest.yaml", name.run_prefix()))
}

pub(super) fn up_to_date(manifest: &Path, input_sha: &str, src: &Source) -> bool {
    let Ok(doc) = Yaml::read(manifest) else {
        return false;
    };
    let get = |k: &str| doc.get(k).and_then(Yaml::as_text).unwrap_or_default();
    get("input_sha256") == input_sha
        && get("testbed_sha256") == src.sha256
        && get("tool_version") == env!("CARGO_PKG_VERSION")
}

/// One input of a trial: path, size and SHA-256.
pub(super) type InputFile = (PathBuf, u64, String);

pub(super) fn input_of(p: &Path) -> Result<InputFile> {
    let size = std::fs::metadata(p).map_err(|e| Error::io(p, e))?.len();
    Ok((p.to_path_buf(), size, sha256_file(p)?))
}

/// The combined SHA-256 of a trial's inputs (one input: its own).
pub(super) fn combined_sha(inputs: &[InputFile]) -> String {
    if inputs.len() == 1 {
        return inputs[0].2.clone();
    }
    let mut h = Digest::new();
    for i in inputs {
        h.text(&i.2);
    }
    h.hex()
}

pub(super) fn manifest_text(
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
    let left_out: Vec<&str> = r.left_out.iter().map(|k| k.trim_end_matches('.')).collect();
    let _ = writeln!(s, "left_out: [{}]", left_out.join(", "));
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
