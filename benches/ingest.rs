//! `cargo bench --bench ingest`: ingesting a 10-minute, 1 kHz ROS 2
//! recording with every topic of the fixtures, side by side with the
//! official Python reader decoding the same file.
//!
//! The recording is made once under `target/bench-data/` by
//! `../shared/tools/make_ros2_fixture.py` (the Python MCAP writer) when that
//! is at hand, else by exobench's own recorder with the same topics. Prints
//! messages per second for decoding alone and for the whole ingest (decode,
//! time base, standardized files), and the peak resident memory (VmHWM).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use exobench::ingest::{ingest_mcap, IngestOptions, Source};
use exobench::read::mcap_source::{read_mcap, read_mcap_with, ReadMode};

mod common;
use common::peak_rss_mb;

fn recording(root: &Path) -> Option<PathBuf> {
    let dir = root.join("target/bench-data");
    std::fs::create_dir_all(&dir).ok()?;
    let file = dir.join("ros2_10min_1khz.mcap");
    if file.exists() {
        return Some(file);
    }
    let tool = root.join("../shared/tools/make_ros2_fixture.py");
    println!(
        "making a 10-minute, 1 kHz recording with {} (takes a few minutes) ...",
        tool.display()
    );
    let ok = Command::new("python3")
        .arg(&tool)
        .arg(&file)
        .args(["600", "1000"])
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(file)
    } else {
        eprintln!("skipped: could not make the recording (needs python3 with mcap and mcap-ros2-support, and ../shared/tools)");
        None
    }
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let Some(file) = recording(&root) else { return };
    let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    let src = Source::load(&root.join("testbeds/wearable_walker.yaml")).expect("testbed");
    let base_rss = peak_rss_mb();

    // The ingest first: peak memory is a high-water mark, and the decoding
    // runs below hold every decoded sample.
    let out = std::env::temp_dir().join(format!("exobench-ingest-bench-{}", std::process::id()));
    let opts = IngestOptions {
        out: out.clone(),
        salvage: false,
        force: true,
        min_segment_s: 1.0,
    };
    let start = Instant::now();
    let r = ingest_mcap(&file, &src, &opts).expect("ingest");
    let el = start.elapsed().as_secs_f64();
    println!(
        "exobench ingest (decode, 100 Hz time base prepared while reading, {} files): {:.2} s, {:.0} messages/s; peak RSS {:.0} MB ({:.0} MB at start)",
        r.files.len(),
        el,
        r.messages as f64 / el,
        peak_rss_mb(),
        base_rss
    );

    let start = Instant::now();
    let seq = read_mcap_with(
        &file,
        &src.map,
        &src.path,
        false,
        ReadMode::Sequential,
        None,
    )
    .expect("read");
    let el_seq = start.elapsed().as_secs_f64();
    drop(seq);
    let workers = exobench::work::cores();
    let start = Instant::now();
    let data = read_mcap(&file, &src.map, &src.path, false).expect("read");
    let el = start.elapsed().as_secs_f64();
    let js = data.topics.get("/joint_states").map_or(0, |t| t.messages);
    println!(
        "exobench decode, every sample kept: {} messages ({js} JointState, {:.0} MB file): one thread {el_seq:.2} s, {:.0} messages/s; {workers} threads {el:.2} s, {:.0} messages/s, {:.0} JointState/s; peak RSS {:.0} MB",
        data.messages,
        bytes as f64 / 1e6,
        data.messages as f64 / el_seq,
        data.messages as f64 / el,
        js as f64 / el,
        peak_rss_mb()
    );
    drop(data);
    let _ = std::fs::remove_dir_all(&out);

    let script = root.join("benches/ingest_python.py");
    match Command::new("python3").arg(&script).arg(&file).output() {
        Ok(o) if o.status.success() => print!("{}", String::from_utf8_lossy(&o.stdout)),
        _ => eprintln!(
            "skipped the Python comparison: python3 with mcap and mcap-ros2-support is needed"
        ),
    }
}
