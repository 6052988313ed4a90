//! Helpers shared by the test modules.

use std::path::PathBuf;

/// `../shared/data` beside the checkout, or `None` (with a message) when a
/// user's clone does not have it.
pub fn shared_data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if p.join("eurobench").is_dir() {
        Some(p)
    } else {
        eprintln!(
            "skipped: ../shared/data is absent (only the project's CI and developers have it)"
        );
        None
    }
}

/// A fresh temporary folder.
pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temporary folder")
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write fixture");
    p
}

/// Asserts `|a - b| <= tol` with a message naming `what`.
pub fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}

/// Ingest options writing to `out`, no salvage, no force, 1 s minimum segment.
pub fn ingest_opts(out: &std::path::Path) -> exobench::ingest::IngestOptions {
    exobench::ingest::IngestOptions {
        out: out.to_path_buf(),
        salvage: false,
        force: false,
        min_segment_s: 1.0,
    }
}
