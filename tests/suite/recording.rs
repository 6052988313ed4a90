//! Session recordings: readable by the official MCAP tools, finished on every
//! exit path, readable up to the cut after a crash, deterministic.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::testbed::SimTestbed;
use exobench::names::topic;
use exobench::record::McapRecorder;
use exobench::sim::subject::cohort;
use exobench::simulate::cohort::{simulate, SimulateOptions};
use exobench::simulate::session::TrialSpec;
use exobench::tick::Backpressure;
use exobench::tick::{Recorder, TickRecord};

use super::common::tmp;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn record_trial(path: &Path, secs: f64) -> u64 {
    let (s, t) = SimTestbed::load(&root().join("testbeds/wearable_walker_sim.yaml")).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let spec = TrialSpec {
        sim: &s,
        testbed: &t,
        subject: &c[0],
        profile: SpeedProfile::treadmill(&[2.0], secs, 2.0),
        params: ControllerParams::of(ControllerKind::Blend),
        stream: 1,
    };
    let mut rec = McapRecorder::create(
        path,
        BTreeMap::from([("subject".into(), "01".into())]),
        Backpressure::Block,
    )
    .unwrap();
    let stats = spec.run(&mut rec).unwrap();
    let summary = rec.finish().unwrap();
    assert_eq!(summary.ticks, stats.ticks);
    assert_eq!(summary.dropped, 0);
    stats.ticks
}

/// Topics and message counts with the mcap crate's streaming reader, which
/// reads a file front to back and stops at a cut.
fn count_topics(bytes: &[u8]) -> (BTreeMap<String, usize>, bool) {
    let mut counts = BTreeMap::new();
    let mut cut = false;
    for m in mcap::MessageStream::new(bytes).unwrap() {
        match m {
            Ok(m) => *counts.entry(m.channel.topic.clone()).or_insert(0) += 1,
            Err(_) => {
                cut = true;
                break;
            }
        }
    }
    (counts, cut)
}

#[test]
fn recording_has_every_topic_every_tick() {
    let dir = tmp();
    let p = dir.path().join("session.mcap");
    let ticks = record_trial(&p, 3.0) as usize;
    assert!(!dir.path().join("session.mcap.partial").exists());
    let (counts, cut) = count_topics(&std::fs::read(&p).unwrap());
    assert!(!cut);
    assert_eq!(counts.len(), 11, "{counts:?}");
    // One safety event: the arm at the first frame.
    assert_eq!(counts[topic::SAFETY], 1, "{counts:?}");
    for t in [
        topic::JOINT_STATES,
        topic::TORQUE_COMMAND,
        topic::INSOLE_LEFT,
        topic::PHASE,
        "/cuff/r_shin",
    ] {
        assert_eq!(counts[t], ticks, "{t}");
    }
}

#[test]
fn a_recording_cut_short_reads_up_to_the_cut() {
    let dir = tmp();
    let p = dir.path().join("session.mcap");
    let ticks = record_trial(&p, 20.0) as usize;
    let bytes = std::fs::read(&p).unwrap();
    let (counts, cut) = count_topics(&bytes[..bytes.len() * 2 / 3]);
    assert!(cut, "the cut is reported");
    let n = counts.get(topic::JOINT_STATES).copied().unwrap_or(0);
    assert!(
        n > ticks / 3 && n < ticks,
        "{n} of {ticks} ticks readable before the cut"
    );
}

#[test]
fn dropping_an_unfinished_recorder_finishes_the_file() {
    let dir = tmp();
    let p = dir.path().join("dropped.mcap");
    {
        let mut rec = McapRecorder::create(&p, BTreeMap::new(), Backpressure::Block).unwrap();
        for i in 0..50 {
            let mut r = TickRecord::default();
            r.frame.time = i as f64 * 0.01;
            rec.record(&r);
        }
        // An error path: the recorder goes out of scope without finish().
    }
    let (counts, cut) = count_topics(&std::fs::read(&p).unwrap());
    assert!(!cut);
    assert_eq!(counts[topic::JOINT_STATES], 50);
    // A complete file has its summary: the indexed reader accepts it.
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary section");
    assert_eq!(summary.stats.map(|s| s.message_count), Some(500));
}

/// The official Python reader (`pip install mcap mcap-ros2-support`, done by
/// `.ci/run`) decodes every topic with the schemas stored in the file.
#[test]
fn the_official_python_reader_decodes_the_recording() {
    let have = Command::new("python3")
        .args(["-c", "import mcap_ros2.decoder"])
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        super::skip::skip("Python's MCAP reader", "pip install mcap mcap-ros2-support");
        return;
    }
    let dir = tmp();
    let p = dir.path().join("session.mcap");
    let ticks = record_trial(&p, 2.0);
    let script = r#"
import sys, collections
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
counts = collections.Counter()
with open(sys.argv[1], "rb") as f:
    r = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, msg in r.iter_decoded_messages():
        counts[channel.topic] += 1
        if channel.topic == "/joint_states":
            assert list(msg.name) == ["l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"], msg.name
            assert len(msg.position) == 6 and abs(msg.position[1]) < 2.5
        if channel.topic == "/exo/torque_command":
            assert len(msg.effort) == 4
        if channel.topic.startswith("/cuff/"):
            assert abs(msg.wrench.force.x) < 1000
        if channel.topic == "/exo/phase":
            assert msg.data[0] in (-1.0, 0.0, 1.0)
for t in sorted(counts):
    print(t, counts[t])
"#;
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&p)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{}",
        text,
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 11, "{text}");
    for l in lines {
        // One safety event: the arm at the first frame.
        let n = if l.starts_with(topic::SAFETY) {
            1
        } else {
            ticks
        };
        assert!(l.ends_with(&format!(" {n}")), "{l}");
    }
}

#[test]
fn simulate_is_deterministic_whatever_the_workers() {
    let (a, b) = (tmp(), tmp());
    let opts = |out: &Path, workers| SimulateOptions {
        protocol: root().join("protocols/exosmooth.yaml"),
        testbed: root().join("testbeds/wearable_walker_sim.yaml"),
        out: out.to_path_buf(),
        subjects: Some(2),
        seed: Some(7),
        workers,
        cancel: Default::default(),
    };
    let sa = simulate(&opts(a.path(), 1), &|_, _| {}).unwrap();
    let sb = simulate(&opts(b.path(), 2), &|_, _| {}).unwrap();
    assert_eq!(sa.recordings.len(), 20);
    assert_eq!(sa.ticks, sb.ticks);
    let mut names: Vec<_> = std::fs::read_dir(a.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(
        names.len(),
        20 + 2 + 10,
        "recordings, subject files, condition files"
    );
    for n in names {
        let x = std::fs::read(a.path().join(&n)).unwrap();
        let y = std::fs::read(b.path().join(&n)).unwrap();
        assert!(x == y, "{n:?} differs between runs");
    }
}
