//! Files from other labs pick no output path: names from a recording's
//! metadata and from file names follow the name grammar, or are refused
//! with an error naming the file and field, and nothing is written outside
//! the output folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exobench::ingest::{ingest_mcap, Source};
use exobench::record::McapRecorder;
use exobench::tick::Backpressure;
use exobench::tick::{Recorder, TickRecord};

use super::common::{ingest_opts, tmp};

fn source() -> Source {
    Source::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml"))
        .unwrap()
}

/// A 2 s recording with `metadata`.
fn recording(path: &Path, metadata: &[(&str, &str)]) {
    let md: BTreeMap<String, String> = metadata
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    let mut rec = McapRecorder::create(path, md, Backpressure::Block).unwrap();
    for i in 0..200 {
        let mut r = TickRecord::default();
        r.frame.time = i as f64 * 0.01;
        r.frame.q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        r.frame.fsr = [100.0; 8];
        rec.record(&r);
    }
    rec.finish().unwrap();
}

/// Every file below `root`, relative to it (links are listed, not followed).
pub fn files_below(root: &Path) -> Vec<PathBuf> {
    fn walk(d: &Path, root: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            if e.file_type().unwrap().is_dir() {
                walk(&p, root, out);
            } else {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut v = Vec::new();
    walk(root, root, &mut v);
    v.sort();
    v
}

#[test]
fn metadata_and_file_names_never_pick_a_path_outside_the_output() {
    let root = tmp();
    let inputs = root.path().join("in/a/b");
    std::fs::create_dir_all(&inputs).unwrap();
    let out = root.path().join("out");
    let hostile = [
        ("subject", "../../../../x/PWNED"),
        ("subject", "/etc"),
        ("subject", ".."),
        ("subject", "01/../../02"),
        ("subject", "a\nb"),
        ("subject", ""),
        ("condition", "../up"),
    ];
    for (i, (field, value)) in hostile.iter().enumerate() {
        let p = inputs.join(format!("rec{i}.mcap"));
        let (s, c) = if *field == "subject" {
            (*value, "01")
        } else {
            ("01", *value)
        };
        recording(&p, &[("subject", s), ("condition", c)]);
        let e = ingest_mcap(&p, &source(), &ingest_opts(&out))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("rec{i}.mcap")) && e.contains(&format!("metadata.{field}")),
            "{value:?}: {e}"
        );
    }
    // A file whose name is only dots names no trial: refused, not `..`.
    let dots = inputs.join("...mcap");
    recording(&dots, &[]);
    let e = ingest_mcap(&dots, &source(), &ingest_opts(&out))
        .unwrap_err()
        .to_string();
    assert!(e.contains("...mcap") && e.contains("names no trial"), "{e}");
    // A good one still goes through, and every file written is below out/.
    let good = inputs.join("rec_ok.mcap");
    recording(&good, &[("subject", "07"), ("condition", "02")]);
    ingest_mcap(&good, &source(), &ingest_opts(&out)).unwrap();
    let written = files_below(root.path());
    for f in &written {
        assert!(
            f.starts_with("out") || f.starts_with("in"),
            "written outside the output folder: {}",
            f.display()
        );
    }
    assert!(written
        .iter()
        .any(|f| f.ends_with("subject_07_cond_02_run_01_jointAngles.csv")));
}
