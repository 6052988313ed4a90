//! Every reader ends: work and memory bounded by the input, on the crafted
//! files that once did not (`tests/data/hostile/`, with their generator)
//! and on generated hostile schemas, CDR payloads, timestamps, tables and
//! C3D headers.
//!
//! Work is the library's own step counter (`exobench::budget::ops`) and
//! memory is what the counting allocator (`counting.rs`) saw allocated on
//! the reading thread: counted, never timed. A longer campaign runs the
//! property tests with more cases:
//!
//! ```text
//! EXOBENCH_FUZZ_CASES=5000 cargo test --release hostile
//! ```

use std::path::{Path, PathBuf};

use exobench::budget::SCHEMA_DEPTH;
use exobench::config::limits::Limits;
use exobench::format::table::parse_csv;
use exobench::format::TimeColumn;
use exobench::ingest::{ingest_trial, IngestOptions, Source};
use exobench::read::c3d_source::{check_header, event_times};
use exobench::read::cdr::{Decoded, Plan};
use exobench::read::ros2msg::Registry;
use proptest::prelude::*;

use super::common::{shared_data, tmp, TempDir};
use super::counting::{measure, Cost};

/// Steps of work per input byte, and a fixed allowance (a testbed's
/// validation, a run's files).
const OPS_PER_BYTE: u64 = 64;
const OPS_FIXED: u64 = 200_000;
/// Bytes allocated per input byte, and a fixed allowance.
const ALLOC_PER_BYTE: u64 = 64;
const ALLOC_FIXED: u64 = 16 << 20;

fn within_budget(what: &str, bytes: u64, c: Cost) {
    assert!(
        c.ops <= OPS_PER_BYTE * bytes + OPS_FIXED,
        "{what}: {} steps for {bytes} input bytes",
        c.ops
    );
    assert!(
        c.allocated <= ALLOC_PER_BYTE * bytes + ALLOC_FIXED,
        "{what}: {} bytes allocated for {bytes} input bytes",
        c.allocated
    );
}

/// Cases per property: `EXOBENCH_FUZZ_CASES`, else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("EXOBENCH_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/hostile")
}

/// `key: value` lines of a case's `expected/result.txt`.
fn expected(case: &Path) -> Vec<(String, String)> {
    std::fs::read_to_string(case.join("expected/result.txt"))
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once(": "))
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect()
}

fn opts(out: &TempDir, salvage: bool) -> IngestOptions {
    IngestOptions {
        out: out.path().to_path_buf(),
        salvage,
        force: true,
        min_segment_s: 1.0,
    }
}

/// Each crafted case ends with its expected outcome, within the work and
/// memory budget per input byte.
#[test]
fn every_crafted_case_ends_as_expected_within_budget() {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(fixtures())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    assert!(dirs.len() >= 11, "{dirs:?}");
    for case in &dirs {
        let name = case.file_name().unwrap().to_string_lossy().into_owned();
        let src = Source::load(&case.join("input/testbed.yaml")).unwrap();
        let mut inputs: Vec<PathBuf> = std::fs::read_dir(case.join("input"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| !p.ends_with("testbed.yaml"))
            .collect();
        inputs.sort();
        let bytes: u64 = inputs
            .iter()
            .map(|p| std::fs::metadata(p).unwrap().len())
            .sum();
        let out = tmp();
        let (got, cost) = measure(|| ingest_trial(&inputs, &src, &opts(&out, false)));
        eprintln!(
            "{name}: {bytes} bytes in, {} steps, {} bytes allocated, peak {}",
            cost.ops, cost.allocated, cost.peak
        );
        within_budget(&name, bytes, cost);
        for (key, want) in expected(case) {
            match key.as_str() {
                "error" => {
                    let e = got.as_ref().err().map(ToString::to_string);
                    let e = e.unwrap_or_else(|| panic!("{name}: no error, expected `{want}`"));
                    assert!(e.contains(&want), "{name}: `{e}` lacks `{want}`");
                    assert!(
                        e.contains(&*inputs[0].to_string_lossy()),
                        "{name}: `{e}` names no file"
                    );
                }
                "runs" => {
                    let r = got.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
                    assert_eq!(r.runs.join(", "), want, "{name}");
                }
                "rows" => {
                    let r = got.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
                    let angles = r
                        .files
                        .iter()
                        .find(|f| f.to_string_lossy().ends_with("jointAngles.csv"))
                        .unwrap();
                    let t = exobench::format::read_csv(angles, TimeColumn::Required).unwrap();
                    assert_eq!(t.table.len().to_string(), want, "{name}");
                }
                "salvage_cut" => {
                    let out = tmp();
                    let (r, cost) = measure(|| ingest_trial(&inputs, &src, &opts(&out, true)));
                    within_budget(&name, bytes, cost);
                    let r = r.unwrap_or_else(|e| panic!("{name} with salvage: {e}"));
                    let cut = r.cut.unwrap_or_default();
                    assert!(cut.contains(&want), "{name}: cut `{cut}` lacks `{want}`");
                    let manifest = std::fs::read_to_string(
                        r.files
                            .iter()
                            .find(|f| f.to_string_lossy().ends_with("manifest.yaml"))
                            .unwrap(),
                    )
                    .unwrap();
                    assert!(
                        manifest.contains(&want),
                        "{name}: the manifest records no cut"
                    );
                }
                "events_error" => {
                    let b = std::fs::read(&inputs[0]).unwrap();
                    let e = event_times(&inputs[0], &b).unwrap_err().to_string();
                    assert!(
                        e.contains(&want) && e.contains("EVENT:TIMES"),
                        "{name}: {e}"
                    );
                }
                other => panic!("{name}: unknown expectation `{other}`"),
            }
        }
    }
}

/// A real C3D file cut at 43 %: an error, or with salvage its whole frames
/// with the cut recorded (it once ingested with fewer frames and `cut: null`).
#[test]
fn a_cut_real_c3d_file_is_an_error_or_a_recorded_cut() {
    let Some(data) = shared_data() else { return };
    let f = data.join("c3d/tests/c3d_org_samples/sample_03/gait-pig.c3d");
    let bytes = std::fs::read(&f).unwrap();
    let dir = tmp();
    let cut = dir.path().join("gait-pig.c3d");
    std::fs::write(&cut, &bytes[..bytes.len() * 43 / 100]).unwrap();
    let src = Source::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/c3d_plugin_gait.yaml"),
    )
    .unwrap();
    let whole = check_header(&f, &bytes).unwrap();
    assert_eq!(whole.present, whole.promised);
    let out = tmp();
    let e = ingest_trial(std::slice::from_ref(&cut), &src, &opts(&out, false))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("the header promises {} frames", whole.promised))
            && e.contains("header.last_frame"),
        "{e}"
    );
    let r = ingest_trial(std::slice::from_ref(&cut), &src, &opts(&out, true)).unwrap();
    assert!(
        r.cut.as_deref().is_some_and(|c| c.contains("kept")),
        "{:?}",
        r.cut
    );
}

/// A mapped topic on many channels (each would compile its decoder again)
/// is refused, naming the topic.
#[test]
fn a_topic_on_two_channels_is_refused() {
    let dir = tmp();
    let p = dir.path().join("subject_01_cond_01_run_01_session.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        let mut w = mcap::Writer::new(f).unwrap();
        let s = w
            .add_schema("lab/msg/Q", "ros2msg", b"float64[6] q\n")
            .unwrap();
        for i in 0..2 {
            // Metadata apart, or the writer gives both one channel.
            let meta = [("n".to_owned(), i.to_string())].into_iter().collect();
            let c = w.add_channel(s, "/lab/state", "cdr", &meta).unwrap();
            let mut msg = vec![0u8, 1, 0, 0];
            msg.extend((0..6).flat_map(|k| (k as f64).to_le_bytes()));
            let h = mcap::records::MessageHeader {
                channel_id: c,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            };
            w.write_to_known_channel(&h, &msg).unwrap();
        }
        w.finish().unwrap();
    }
    let src = lab_source(dir.path(), 100, 0.05);
    let out = tmp();
    let e = ingest_trial(std::slice::from_ref(&p), &src, &opts(&out, false))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/lab/state") && e.contains("ambiguous"), "{e}");
}

// --- generated hostile inputs ------------------------------------------------

const PRIMITIVES: [&str; 8] = [
    "bool", "uint8", "int16", "uint32", "float32", "float64", "string", "int64",
];

/// One field of a generated type: (kind, arity), kind < 8 a primitive,
/// else a nested type by offset.
fn field() -> impl Strategy<Value = (usize, u8, u64)> {
    (
        0usize..14,
        0u8..4,
        prop_oneof![Just(1u64), Just(3), Just(1_000_000_000_000), 1u64..100],
    )
}

/// A `ros2msg` schema of `types` types, each field a primitive or a later
/// type (a DAG; `back` lets some point earlier: a cycle), in any arity.
fn schema_text(types: &[Vec<(usize, u8, u64)>], back: bool) -> String {
    let n = types.len();
    let mut text = String::new();
    for (i, fields) in types.iter().enumerate() {
        if i > 0 {
            text.push_str(&format!("{}\nMSG: lab/T{i}\n", "=".repeat(20)));
        }
        for (k, (kind, arity, count)) in fields.iter().enumerate() {
            let target = if back { kind % n } else { i + 1 + kind % n };
            let ty = if *kind < PRIMITIVES.len() || target >= n {
                PRIMITIVES[kind % PRIMITIVES.len()].to_owned()
            } else {
                format!("lab/T{target}")
            };
            let arr = match arity {
                0 => String::new(),
                1 => format!("[{count}]"),
                2 => "[]".into(),
                _ => "[<=4]".into(),
            };
            text.push_str(&format!("{ty}{arr} f{k}\n"));
        }
    }
    text
}

/// A chain of `depth` nested types, each holding the next twice.
fn deep_text(depth: usize) -> String {
    let mut t = "lab/T1 a\nlab/T1 b\nfloat64 v\n".to_owned();
    for i in 1..depth {
        t.push_str(&format!(
            "{}\nMSG: lab/T{i}\nlab/T{} a\nlab/T{} b\n",
            "=".repeat(20),
            i + 1,
            i + 1
        ));
    }
    t.push_str(&format!(
        "{}\nMSG: lab/T{depth}\nfloat64 x\n",
        "=".repeat(20)
    ));
    t
}

/// Parses, compiles and decodes, counting; returns the cost.
fn schema_round(text: &str, wanted: &[&str], payloads: &[Vec<u8>]) -> Cost {
    let limits = Limits::default();
    let (_, cost) = measure(|| {
        let Ok(reg) = Registry::parse("lab/msg/T0", text, &limits) else {
            return;
        };
        let Ok(plan) = Plan::new(&reg, wanted, &limits) else {
            return;
        };
        let mut d = Decoded::default();
        for p in payloads {
            let _ = plan.decode(p, &mut d);
        }
    });
    cost
}

fn payload() -> impl Strategy<Value = Vec<u8>> {
    (
        prop_oneof![Just(vec![0u8, 1, 0, 0]), Just(vec![0u8, 0, 0, 0])],
        proptest::collection::vec(
            prop_oneof![Just(0u8), Just(1u8), Just(0xff), any::<u8>()],
            0..600,
        ),
    )
        .prop_map(|(mut h, b)| {
            h.extend(b);
            h
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(48)))]

    /// DAGs, cycles, empty types and huge fixed arrays: parsing, compiling
    /// and decoding take steps and memory bounded by schema and payload.
    #[test]
    fn hostile_schemas_and_payloads_stay_within_budget(
        types in proptest::collection::vec(proptest::collection::vec(field(), 0..5), 1..14),
        back in proptest::bool::weighted(0.2),
        payloads in proptest::collection::vec(payload(), 1..4),
        want in proptest::collection::vec("f[0-4](\\.f[0-4]){0,3}", 0..4),
    ) {
        let text = schema_text(&types, back);
        let wanted: Vec<&str> = want.iter().map(String::as_str).collect();
        let bytes = (text.len() + payloads.iter().map(Vec::len).sum::<usize>()) as u64;
        within_budget(&text, bytes, schema_round(&text, &wanted, &payloads));
    }

    /// Types that branch in two at every level, to twice the depth budget:
    /// accepted to the budget, refused past it, never expanded.
    #[test]
    fn branching_schemas_cost_their_size(
        depth in 1usize..(2 * SCHEMA_DEPTH),
        payloads in proptest::collection::vec(payload(), 1..3),
        deep_want in proptest::bool::ANY,
    ) {
        let text = deep_text(depth);
        let path = vec!["a"; depth].join(".") + ".x";
        let wanted: Vec<&str> = if deep_want { vec!["v", path.as_str()] } else { vec!["v"] };
        let bytes = (text.len() + payloads.iter().map(Vec::len).sum::<usize>()) as u64;
        within_budget("branching", bytes, schema_round(&text, &wanted, &payloads));
        let parsed = Registry::parse("lab/msg/T0", &text, &Limits::default());
        // The root is one level more than the chain.
        prop_assert_eq!(parsed.is_ok(), depth < SCHEMA_DEPTH, "depth {}", depth);
    }

    /// Wide headers, long cells, odd encodings and line endings: a table's
    /// checks are linear in its bytes.
    #[test]
    fn hostile_tables_stay_within_budget(
        width in prop_oneof![1usize..50, 1000usize..30_000],
        cell in prop_oneof![Just(1usize), 1000usize..100_000],
        dup in proptest::bool::weighted(0.3),
        encoding in 0u8..5,
    ) {
        let mut names: Vec<String> = (0..width).map(|i| format!("c{i}")).collect();
        if dup {
            names.push("c0".into());
        }
        let mut text = format!("time,{}\n", names.join(","));
        text.push_str(&format!("0,{}\n", "7".repeat(cell)));
        let bytes: Vec<u8> = match encoding {
            0 => text.into_bytes(),
            1 => [&[0xef, 0xbb, 0xbf][..], text.as_bytes()].concat(),
            2 => text.encode_utf16().flat_map(u16::to_le_bytes).collect(),
            3 => text.replace('\n', "\r").into_bytes(),
            // Latin-1: an é as the one byte 0xe9.
            _ => text.bytes().map(|b| if b == b'7' { 0xe9 } else { b }).collect(),
        };
        let (r, cost) = measure(|| parse_csv(&bytes, Path::new("t.csv"), TimeColumn::Required));
        within_budget("table", bytes.len() as u64, cost);
        if let Err(e) = r {
            prop_assert!(e.to_string().len() < 4096, "a short error: {} bytes", e.to_string().len());
        }
    }
}

/// An MCAP recording whose log times are `times` (ns), one 6-value message each.
fn recording(dir: &Path, times: &[u64]) -> PathBuf {
    let p = dir.join("subject_01_cond_01_run_01_session.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
    // Unchunked: read in one pass on this thread, where the counters are.
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .create(f)
        .unwrap();
    let s = w
        .add_schema("lab/msg/Q", "ros2msg", b"float64[6] q\n")
        .unwrap();
    let c = w
        .add_channel(s, "/lab/state", "cdr", &Default::default())
        .unwrap();
    let mut msg = vec![0u8, 1, 0, 0];
    msg.extend((0..6).flat_map(|k| (k as f64).to_le_bytes()));
    for (i, &t) in times.iter().enumerate() {
        let h = mcap::records::MessageHeader {
            channel_id: c,
            sequence: i as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&h, &msg).unwrap();
    }
    w.finish().unwrap();
    p
}

fn lab_source(dir: &Path, rate: u32, gap: f64) -> Source {
    let channels: String = exobench::names::JOINT_ANGLE_COLUMNS
        .iter()
        .enumerate()
        .map(|(i, j)| format!("        \"q[{i}]\": jointAngles.{j}\n"))
        .collect();
    let text = format!(
        "name: lab\ndescription: generated\ningest:\n  rate_hz: {rate}\n  max_gap_s: {gap}\n  mcap:\n    - topic: /lab/state\n      unit: deg\n      channels:\n{channels}"
    );
    let p = dir.join("lab.yaml");
    std::fs::write(&p, text).unwrap();
    Source::load(&p).unwrap()
}

/// Log times of a hostile kind: monotone, reversed, sparse, far off, repeated.
fn times() -> impl Strategy<Value = Vec<u64>> {
    (0u8..6, 2usize..300, any::<u64>()).prop_map(|(kind, n, seed)| {
        let step = 10_000_000u64;
        let mut v: Vec<u64> = (0..n as u64).map(|i| 1_000_000_000 + i * step).collect();
        match kind {
            0 => {}
            1 => v.reverse(),
            2 => v
                .iter_mut()
                .enumerate()
                .for_each(|(i, t)| *t = 1 + i as u64 * 9_000_000_000),
            3 => {
                let far = v[n - 1] + (seed % 1_000_000_000) * 1_000_000_000;
                v.push(far);
            }
            4 => v.iter_mut().for_each(|t| *t = 5),
            _ => v
                .iter_mut()
                .for_each(|t| *t = seed.wrapping_mul(*t) % (u64::MAX / 2)),
        }
        v
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(24)))]

    /// Whatever the log times, ingesting them at up to 10 kHz with gaps up
    /// to 10 s takes work and memory bounded by the recording.
    #[test]
    fn hostile_timestamps_stay_within_budget(
        t in times(),
        rate in prop_oneof![Just(100u32), Just(10_000)],
        gap in prop_oneof![Just(0.05f64), Just(10.0)],
    ) {
        let dir = tmp();
        let p = recording(dir.path(), &t);
        let src = lab_source(dir.path(), rate, gap);
        let bytes = std::fs::metadata(&p).unwrap().len();
        let out = tmp();
        let (_, cost) = measure(|| ingest_trial(std::slice::from_ref(&p), &src, &opts(&out, false)));
        within_budget("timestamps", bytes, cost);
    }
}

/// The generated C3D file of `c3d_cut`, its header words set at random:
/// the header check and the reader end with bounded memory, never a panic.
#[test]
fn hostile_c3d_headers_end_within_budget() {
    let base =
        std::fs::read(fixtures().join("c3d_cut/input/subject_01_cond_01_run_01.c3d")).unwrap();
    let src = Source::load(&fixtures().join("c3d_cut/input/testbed.yaml")).unwrap();
    let dir = tmp();
    let f = dir.path().join("subject_01_cond_01_run_01.c3d");
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(cases(48)));
    let words = proptest::collection::vec(
        (
            0usize..12,
            prop_oneof![Just(0u16), Just(1), Just(u16::MAX), any::<u16>()],
        ),
        1..4,
    );
    runner
        .run(&(words, proptest::bool::ANY), |(words, salvage)| {
            let mut b = base.clone();
            for (w, v) in words {
                b[2 * w..2 * w + 2].copy_from_slice(&v.to_le_bytes());
            }
            std::fs::write(&f, &b).unwrap();
            let out = tmp();
            let (_, cost) = measure(|| {
                let _ = check_header(&f, &b);
                ingest_trial(std::slice::from_ref(&f), &src, &opts(&out, salvage))
            });
            within_budget("c3d header", b.len() as u64, cost);
            Ok(())
        })
        .unwrap();
}

/// A budget's refusal is an error of its own kind, naming the testbed key
/// that raises it; a damaged binary file's error puts the byte in its place;
/// a transport that does not exist is a usage error (exit 2).
#[test]
fn errors_say_their_kind_and_a_byte_is_a_place() {
    use exobench::error::{ErrorKind, Place};
    for (case, key) in [
        ("schema_branching_40", "ingest.limits.schema_depth"),
        ("output_amplification", "ingest.limits.rows_per_sample"),
    ] {
        let dir = fixtures().join(case);
        let src = Source::load(&dir.join("input/testbed.yaml")).unwrap();
        let mut inputs: Vec<PathBuf> = std::fs::read_dir(dir.join("input"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| !p.ends_with("testbed.yaml"))
            .collect();
        inputs.sort();
        let out = tmp();
        let e = ingest_trial(&inputs, &src, &opts(&out, false)).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Limit, "{case}: {e}");
        assert!(e.to_string().contains(key), "{case}: {e}");
    }
    // An MCAP cut in its middle: the byte where reading stopped.
    let dir = tmp();
    let p = dir.path().join("subject_01_cond_01_run_01_session.mcap");
    let bytes = std::fs::read(crate_fixture_recording()).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let src = Source::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml"),
    )
    .unwrap();
    let e = ingest_trial(std::slice::from_ref(&p), &src, &opts(&tmp(), false)).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Content, "{e}");
    assert!(matches!(e.place(), Some(Place::Byte(b)) if *b > 0), "{e:?}");
    assert!(e.to_string().contains(" (byte "), "{e}");

    let out = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["drive", "--device", "nosuch:1", "--arm", "--record"])
        .arg(dir.path().join("x.mcap"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no transport `nosuch`") && err.contains("udp"),
        "{err}"
    );
    assert!(!dir.path().join("x.mcap").exists(), "nothing recorded");
}

/// A short session recording of the simulated device, made once.
fn crate_fixture_recording() -> PathBuf {
    use exobench::config::protocol::{ControllerKind, ControllerParams, SpeedProfile};
    use exobench::config::testbed::SimTestbed;
    use exobench::record::McapRecorder;
    use exobench::sim::subject::cohort;
    use exobench::simulate::session::TrialSpec;
    use exobench::tick::Backpressure;
    // Under cargo's scratch folder for tests, not a temporary folder: a
    // static is never dropped, so a TempDir here was left behind by every
    // run. The same bytes each time, renamed into place whole.
    static MADE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    MADE.get_or_init(|| {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let (s, t) = SimTestbed::load(&root.join("testbeds/wearable_walker_sim.yaml")).unwrap();
        let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
        let p = dir.join(format!("crate_fixture_{}.mcap", std::process::id()));
        let mut rec = McapRecorder::create(&p, Default::default(), Backpressure::Block).unwrap();
        TrialSpec {
            sim: &s,
            testbed: &t,
            subject: &c[0],
            profile: SpeedProfile::treadmill(&[2.0], 10.0, 1.0),
            params: ControllerParams::of(ControllerKind::Blend),
            stream: 3,
        }
        .run(&mut rec)
        .unwrap();
        rec.finish().unwrap();
        let done = dir.join("crate_fixture.mcap");
        std::fs::rename(&p, &done).unwrap();
        done
    })
    .clone()
}
