//! Ingestion of MCAP recordings into standardized trials.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::testbed::SimTestbed;
use exobench::digest::sha256_file;
use exobench::format::{read_csv, GaitEvents, TimeColumn};
use exobench::ingest::{ingest_mcap, Source};
use exobench::read::mcap_source::{read_mcap_from, read_mcap_with, McapData, ReadMode};
use exobench::record::McapRecorder;
use exobench::sim::subject::cohort;
use exobench::simulate::session::TrialSpec;
use exobench::tick::Backpressure;
use exobench::tick::{BufferRecorder, Recorder, TickRecord};
use proptest::prelude::*;

use super::common::{ingest_opts as opts, shared_data, tmp, write};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn source() -> Source {
    Source::load(&root().join("testbeds/wearable_walker.yaml")).unwrap()
}

fn column(path: &Path, name: &str) -> Vec<f64> {
    let f = read_csv(path, TimeColumn::Required).unwrap();
    f.table
        .column(name)
        .unwrap_or_else(|| panic!("{}: no {name}", path.display()))
        .to_vec()
}

/// The generator's angle curves (`../shared/tools/make_ros2_fixture.py`), in degrees.
fn fixture_angles(p: f64) -> [f64; 3] {
    let w = std::f64::consts::TAU * p;
    let hip = 10.0 + 20.0 * w.cos();
    let knee = if p > 0.55 {
        5.0 + 30.0 * (std::f64::consts::TAU * (p - 0.55) / 0.9).sin().max(0.0)
    } else {
        5.0 + 8.0 * (w * 2.2).sin().powi(2)
    };
    let ankle = -5.0 + 10.0 * (w + 0.6).sin();
    [hip, knee, ankle]
}

#[test]
fn decodes_the_python_writers_fixtures() {
    let Some(data) = shared_data() else { return };
    for (file, stem, n) in [
        (
            "ros2_walking_10s_100hz.mcap",
            "ros2-walking-10s-100hz",
            1000,
        ),
        (
            "ros2_walking_2s_1khz_lz4.mcap",
            "ros2-walking-2s-1khz-lz4",
            200,
        ),
    ] {
        let out = tmp();
        let r = ingest_mcap(&data.join("mcap").join(file), &source(), &opts(out.path())).unwrap();
        assert_eq!(r.messages, if n == 1000 { 8000 } else { 16000 });
        let p = |kind: &str| out.path().join(format!("cond_{stem}_run_01_{kind}.csv"));
        let t = read_csv(&p("jointAngles"), TimeColumn::Required)
            .unwrap()
            .table;
        assert_eq!(t.len(), n, "{file}");
        for (i, &time) in t.time.iter().enumerate() {
            let (pl, pr) = (
                (time / 1.2).rem_euclid(1.0),
                (time / 1.2 + 0.5).rem_euclid(1.0),
            );
            let want = [fixture_angles(pl), fixture_angles(pr)].concat();
            for (c, w) in want.iter().enumerate() {
                assert!(
                    (t.data[c][i] - w).abs() < 1e-9,
                    "{file} {} at {time}: {} vs {w}",
                    t.columns[c],
                    t.data[c][i]
                );
            }
            // Commanded torque = 3 q_hip, 2 q_knee in the generator (rad).
            let cmd = column(&p("jointTorques"), "l_hip_y_cmd");
            assert!((cmd[i] - 3.0 * want[0].to_radians()).abs() < 1e-9);
        }
        // Cuff: force z = 10 sin(2πt/1.2 + k), force x = 0.1 fz, torque y = 0.01 fz.
        let fz = column(&p("wrench_r_thigh"), "force_z");
        let fx = column(&p("wrench_r_thigh"), "force_x");
        let ty = column(&p("wrench_r_thigh"), "torque_y");
        for (i, &time) in t.time.iter().enumerate() {
            let want = 10.0 * (std::f64::consts::TAU * time / 1.2 + 2.0).sin();
            assert!(
                (fz[i] - want).abs() < 1e-9
                    && (fx[i] - 0.1 * want).abs() < 1e-9
                    && (ty[i] - 0.01 * want).abs() < 1e-9
            );
        }
        // Insoles: the generator's stance is p < 0.6 of a 1.2 s stride.
        let (ev, _) = GaitEvents::read(
            &out.path()
                .join(format!("cond_{stem}_run_01_gaitEvents.yaml")),
            None,
        )
        .unwrap();
        for w in ev.l_heel_strike.windows(2) {
            assert!((w[1] - w[0] - 1.2).abs() < 0.011, "{:?}", ev.l_heel_strike);
        }
        assert!(!ev.l_toe_off.is_empty() && !ev.r_heel_strike.is_empty());
    }
}

/// Records to MCAP and keeps the ticks in memory too.
struct Tee(McapRecorder, BufferRecorder);
impl Recorder for Tee {
    fn record(&mut self, r: &TickRecord) {
        self.0.record(r);
        self.1.record(r);
    }
}

fn simulated(dir: &Path, secs: f64) -> (PathBuf, Vec<TickRecord>) {
    let (s, t) = SimTestbed::load(&root().join("testbeds/wearable_walker_sim.yaml")).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let spec = TrialSpec {
        sim: &s,
        testbed: &t,
        subject: &c[0],
        profile: SpeedProfile::treadmill(&[3.5], secs, 2.0),
        params: ControllerParams::of(ControllerKind::Sfsm),
        stream: 1,
    };
    let path = dir.join("subject_01_cond_03_run_01_session.mcap");
    let mut tee = Tee(
        McapRecorder::create(&path, BTreeMap::new(), Backpressure::Block).unwrap(),
        BufferRecorder::with_capacity(10_000),
    );
    spec.run(&mut tee).unwrap();
    let Tee(rec, buf) = tee;
    rec.finish().unwrap();
    (path, buf.records)
}

#[test]
fn own_recordings_come_back_as_recorded() {
    let (dir, out) = (tmp(), tmp());
    let (path, ticks) = simulated(dir.path(), 6.0);
    let before = sha256_file(&path).unwrap();
    let r = ingest_mcap(&path, &source(), &opts(out.path())).unwrap();
    assert_eq!(r.runs, vec!["subject_01_cond_03_run_01"]);
    assert_eq!(
        sha256_file(&path).unwrap(),
        before,
        "the input is never modified"
    );
    let p = |kind: &str| out.path().join(format!("subject_01_cond_03_run_01_{kind}"));
    let knee = column(&p("jointAngles.csv"), "r_knee_y");
    let cmd = column(&p("jointTorques.csv"), "l_knee_y_cmd");
    let phase = column(&p("phase.csv"), "phase");
    let est = column(&p("phase.csv"), "phase_estimate");
    let wr = column(&p("wrench_l_shin.csv"), "force_x");
    assert_eq!(knee.len(), ticks.len());
    for (i, t) in ticks.iter().enumerate() {
        assert!((knee[i] - t.frame.q[4].to_degrees()).abs() < 1e-9);
        // Grid and message times agree to the nanosecond, so interpolation moves nothing beyond rounding.
        assert!((cmd[i] - t.control.torque[1]).abs() < 1e-9);
        assert!((est[i] - t.phase_hat).abs() < 1e-9);
        assert!((wr[i] - t.frame.wrench[1][0]).abs() < 1e-9);
        // The ingest detector starts on the same insole samples: same φ after the first tick.
        if i > 0 {
            assert_eq!(phase[i], t.phase, "tick {i}");
        }
    }
}

#[test]
fn reruns_do_nothing_until_an_input_changes() {
    let (dir, out) = (tmp(), tmp());
    let (path, _) = simulated(dir.path(), 3.0);
    let src = source();
    let first = ingest_mcap(&path, &src, &opts(out.path())).unwrap();
    assert!(
        !first.up_to_date && first.files.len() == 10,
        "{:?}",
        first.files
    );
    let stamp = std::fs::metadata(&first.files[0])
        .unwrap()
        .modified()
        .unwrap();
    let again = ingest_mcap(&path, &src, &opts(out.path())).unwrap();
    assert!(again.up_to_date);
    assert_eq!(
        std::fs::metadata(&first.files[0])
            .unwrap()
            .modified()
            .unwrap(),
        stamp
    );
    // Another testbed file (same map, different bytes): ingested again.
    let tb = std::fs::read_to_string(root().join("testbeds/wearable_walker.yaml")).unwrap();
    let other = write(dir.path(), "tb.yaml", &format!("{tb}\n# edited\n"));
    let r = ingest_mcap(&path, &Source::load(&other).unwrap(), &opts(out.path())).unwrap();
    assert!(!r.up_to_date);
}

fn tick(t: f64) -> TickRecord {
    let mut r = TickRecord::default();
    r.frame.time = t;
    r.frame.q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
    r.frame.fsr = [100.0; 8];
    r
}

fn write_ticks(path: &Path, times: impl Iterator<Item = f64>) {
    let mut rec = McapRecorder::create(path, BTreeMap::new(), Backpressure::Block).unwrap();
    for t in times {
        rec.record(&tick(t));
    }
    rec.finish().unwrap();
}

#[test]
fn gaps_split_the_run_and_are_reported() {
    let (dir, out) = (tmp(), tmp());
    let p = dir.path().join("subject_02_cond_01_run_01_session.mcap");
    // 3 s, then 0.5 s missing, then 3 s.
    write_ticks(
        &p,
        (0..300)
            .map(|i| i as f64 * 0.01)
            .chain((350..650).map(|i| i as f64 * 0.01)),
    );
    let r = ingest_mcap(&p, &source(), &opts(out.path())).unwrap();
    assert_eq!(
        r.runs,
        vec!["subject_02_cond_01_run_01-1", "subject_02_cond_01_run_01-2"]
    );
    let gaps = &r.channels["jointAngles.l_hip_y"].gaps;
    assert_eq!(gaps.len(), 1);
    assert!(
        (gaps[0].0 - 2.99).abs() < 1e-9 && (gaps[0].1 - 3.5).abs() < 1e-9,
        "{gaps:?}"
    );
    assert!(r.invalid_points >= 49);
    let t = read_csv(
        &out.path()
            .join("subject_02_cond_01_run_01-2_jointAngles.csv"),
        TimeColumn::Required,
    )
    .unwrap();
    assert!(
        (t.table.time[0] - 3.5).abs() < 1e-9,
        "no value invented inside the gap"
    );
    let m = std::fs::read_to_string(out.path().join("subject_02_cond_01_run_01_manifest.yaml"))
        .unwrap();
    assert!(m.contains("gaps: [[2.99, 3.5]]"), "{m}");
}

#[test]
fn duplicated_and_out_of_order_messages_are_counted() {
    let (dir, out) = (tmp(), tmp());
    let p = dir.path().join("subject_03_cond_01_run_01_session.mcap");
    let mut times: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
    times.swap(100, 101);
    times.insert(200, times[199]);
    write_ticks(&p, times.into_iter());
    let r = ingest_mcap(&p, &source(), &opts(out.path())).unwrap();
    let s = &r.channels["insoles.l_toe"];
    assert_eq!((s.out_of_order, s.duplicates, s.samples), (1, 1, 301));
    assert!((s.rate_hz - 100.0).abs() < 1e-6);
}

#[test]
fn bad_recordings_get_clear_errors_and_salvage_keeps_what_came_before() {
    let (dir, out) = (tmp(), tmp());
    let (path, ticks) = simulated(dir.path(), 20.0);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("subject_01_cond_03_run_02_session.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = ingest_mcap(&cut, &source(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run_02_session.mcap") && e.contains("MCAP"),
        "{e}"
    );
    let mut o = opts(out.path());
    o.salvage = true;
    let r = ingest_mcap(&cut, &source(), &o).unwrap();
    let kept = read_csv(
        &out.path().join("subject_01_cond_03_run_02_jointAngles.csv"),
        TimeColumn::Required,
    )
    .unwrap()
    .table
    .len();
    assert!(
        r.cut.is_some() && kept > ticks.len() / 4 && kept < ticks.len(),
        "kept {kept} of {}",
        ticks.len()
    );

    let bad = write(dir.path(), "bad_magic.mcap", "not an mcap file at all");
    let e = ingest_mcap(&bad, &source(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad_magic.mcap") && e.to_lowercase().contains("magic"),
        "{e}"
    );

    // A topic the map needs is missing.
    let tb = std::fs::read_to_string(root().join("testbeds/wearable_walker.yaml")).unwrap();
    let tb2 = write(
        dir.path(),
        "tb.yaml",
        &tb.replace("- topic: /insole/left", "- topic: /insole/left_foot"),
    );
    let e = ingest_mcap(&path, &Source::load(&tb2).unwrap(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/insole/left_foot") && e.contains("has none"),
        "{e}"
    );
    // A field the message type does not have.
    let tb3 = write(
        dir.path(),
        "tb3.yaml",
        &tb.replace(
            "wrench.force.x: wrench_l_shin.force_x",
            "wrench.force.w: wrench_l_shin.force_x",
        ),
    );
    let e = ingest_mcap(&path, &Source::load(&tb3).unwrap(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/cuff/l_shin.wrench.force.w") && e.contains("WrenchStamped"),
        "{e}"
    );
    // A joint name that is not in the message.
    let tb4 = write(
        dir.path(),
        "tb4.yaml",
        &tb.replace("position[l_hip]:", "position[left_hip]:"),
    );
    let e = ingest_mcap(&path, &Source::load(&tb4).unwrap(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("left_hip") && e.contains("record 0") && e.contains("l_knee"),
        "{e}"
    );
}

/// A topic recorded with no message (a lab's node that was down): a cuff
/// is left out of the trial, said, and the rest written; the joint states
/// cannot be, and the error names the channel.
#[test]
fn a_cuff_recorded_without_messages_is_left_out_and_the_angles_cannot_be() {
    let (dir, out) = (tmp(), tmp());
    let (path, ticks) = simulated(dir.path(), 4.0);
    let bytes = std::fs::read(&path).unwrap();
    let without = |topic: &'static str, name: &str| {
        let p = dir.path().join(name);
        rewrite(&bytes, mcap::WriteOptions::new(), &p, move |t, _, d| {
            (t != topic).then(|| d.to_vec())
        });
        p
    };
    let p = without("/cuff/l_thigh", "subject_01_cond_03_run_04_session.mcap");
    let r = ingest_mcap(&p, &source(), &opts(out.path())).unwrap();
    assert_eq!(r.left_out, vec!["wrench_l_thigh."]);
    assert_eq!(r.channels["wrench_l_thigh.force_x"].samples, 0);
    let trial = |kind: &str| out.path().join(format!("subject_01_cond_03_run_04_{kind}"));
    assert!(!trial("wrench_l_thigh.csv").exists());
    assert_eq!(
        column(&trial("wrench_l_shin.csv"), "force_x").len(),
        ticks.len()
    );
    assert_eq!(
        column(&trial("jointAngles.csv"), "r_knee_y").len(),
        ticks.len()
    );
    let manifest = std::fs::read_to_string(trial("manifest.yaml")).unwrap();
    assert!(
        manifest.contains("left_out: [wrench_l_thigh]"),
        "{manifest}"
    );

    let p = without("/joint_states", "subject_01_cond_03_run_05_session.mcap");
    let e = ingest_mcap(&p, &source(), &opts(out.path()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run_05_session.mcap")
            && e.contains("jointAngles.")
            && e.contains("fewer than 2 samples"),
        "{e}"
    );
}

fn small_recording() -> Vec<u8> {
    let dir = tmp();
    let p = dir.path().join("s.mcap");
    write_ticks(&p, (0..150).map(|i| i as f64 * 0.01));
    std::fs::read(&p).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Truncations and bit flips never panic the reader, with or without salvage.
    #[test]
    fn damaged_recordings_never_panic(cut in 0.0f64..1.0, flips in proptest::collection::vec((0.0f64..1.0, 0u8..8), 0..6), salvage in any::<bool>()) {
        let bytes = small_recording();
        let mut b = bytes[..((bytes.len() as f64) * cut) as usize].to_vec();
        for (pos, bit) in flips {
            if !b.is_empty() {
                let i = ((b.len() as f64) * pos) as usize % b.len();
                b[i] ^= 1 << bit;
            }
        }
        let (dir, out) = (tmp(), tmp());
        let p = dir.path().join("subject_09_cond_01_run_01_session.mcap");
        std::fs::write(&p, &b).unwrap();
        let mut o = opts(out.path());
        o.salvage = salvage;
        let _ = ingest_mcap(&p, &source(), &o);
    }
}

/// Every MCAP layout a writer may choose reads the same: chunked or not,
/// zstd, lz4 or uncompressed, with or without the summary (index).
#[test]
fn every_mcap_layout_reads_the_same() {
    let dir = tmp();
    let reference = dir.path().join("subject_04_cond_01_run_01_session.mcap");
    write_ticks(&reference, (0..200).map(|i| i as f64 * 0.01));
    // Re-write the same records with other options.
    let layouts: [(&str, mcap::WriteOptions); 5] = [
        ("unchunked", mcap::WriteOptions::new().use_chunks(false)),
        ("uncompressed", mcap::WriteOptions::new().compression(None)),
        (
            "lz4",
            mcap::WriteOptions::new().compression(Some(mcap::Compression::Lz4)),
        ),
        (
            "unindexed",
            mcap::WriteOptions::new()
                .emit_summary_records(false)
                .emit_summary_offsets(false)
                .emit_message_indexes(false)
                .emit_chunk_indexes(false),
        ),
        (
            "small_chunks",
            mcap::WriteOptions::new().chunk_size(Some(1024)),
        ),
    ];
    let bytes = std::fs::read(&reference).unwrap();
    let want = {
        let out = tmp();
        ingest_mcap(&reference, &source(), &opts(out.path())).unwrap();
        std::fs::read_to_string(out.path().join("subject_04_cond_01_run_01_jointAngles.csv"))
            .unwrap()
    };
    for (name, o) in layouts {
        let p = dir
            .path()
            .join(format!("subject_04_cond_02_run_01_{name}.mcap"));
        rewrite(&bytes, o, &p, |_, _, d| Some(d.to_vec()));
        let out = tmp();
        let r = ingest_mcap(&p, &source(), &opts(out.path())).unwrap();
        assert_eq!(r.messages, 2000, "{name}");
        let got =
            std::fs::read_to_string(out.path().join("subject_04_cond_02_run_01_jointAngles.csv"))
                .unwrap();
        assert_eq!(got, want, "{name}");
    }
}

/// Re-writes a recording's messages with other writer options; `edit` sees
/// each message's topic, index within its topic and bytes, and gives what
/// to write instead, or nothing to leave the message out (its channel
/// stays).
fn rewrite(
    bytes: &[u8],
    o: mcap::WriteOptions,
    p: &Path,
    edit: impl Fn(&str, usize, &[u8]) -> Option<Vec<u8>>,
) {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut w = o
        .create(std::io::BufWriter::new(std::fs::File::create(p).unwrap()))
        .unwrap();
    let mut ids = BTreeMap::new();
    let mut chans: Vec<_> = summary.channels.iter().collect();
    chans.sort_by_key(|(id, _)| **id);
    for (id, ch) in chans {
        let schema = ch.schema.as_ref().unwrap();
        let sid = w
            .add_schema(&schema.name, &schema.encoding, &schema.data)
            .unwrap();
        ids.insert(
            *id,
            w.add_channel(sid, &ch.topic, &ch.message_encoding, &ch.metadata)
                .unwrap(),
        );
    }
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let k = seen.entry(m.channel.topic.clone()).or_default();
        let h = mcap::records::MessageHeader {
            channel_id: ids[&m.channel.id],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        if let Some(data) = edit(&m.channel.topic, *k, &m.data) {
            w.write_to_known_channel(&h, &data).unwrap();
        }
        *k += 1;
    }
    w.finish().unwrap();
}

/// A whole reading with `workers` decoding threads.
fn read_parallel(f: &Path, src: &Source, workers: usize) -> exobench::Result<McapData> {
    read_mcap_with(
        f,
        &src.map,
        &src.path,
        false,
        ReadMode::Parallel(workers),
        None,
    )
}

/// The same messages in chunks of about `size` bytes (zstd).
fn rechunk(bytes: &[u8], size: u64, p: &Path) {
    rewrite(
        bytes,
        mcap::WriteOptions::new().chunk_size(Some(size)),
        p,
        |_, _, d| Some(d.to_vec()),
    );
}

/// Chunks decoded on several threads give exactly what one pass in file
/// order gives, on every layout and on the Python writer's files, and a bad
/// message gives the same error, naming the same record.
#[test]
fn parallel_decoding_equals_sequential() {
    let dir = tmp();
    let reference = dir.path().join("ref.mcap");
    write_ticks(&reference, (0..400).map(|i| i as f64 * 0.01));
    let bytes = std::fs::read(&reference).unwrap();
    let mut files = vec![reference.clone()];
    for (name, o) in [
        (
            "small_zstd",
            mcap::WriteOptions::new().chunk_size(Some(2048)),
        ),
        (
            "small_lz4",
            mcap::WriteOptions::new()
                .chunk_size(Some(2048))
                .compression(Some(mcap::Compression::Lz4)),
        ),
        (
            "small_plain",
            mcap::WriteOptions::new()
                .chunk_size(Some(2048))
                .compression(None),
        ),
        ("unchunked", mcap::WriteOptions::new().use_chunks(false)),
    ] {
        let p = dir.path().join(format!("{name}.mcap"));
        rewrite(&bytes, o, &p, |_, _, d| Some(d.to_vec()));
        files.push(p);
    }
    if let Some(data) = shared_data() {
        for f in [
            "ros2_walking_10s_100hz.mcap",
            "ros2_walking_2s_1khz_lz4.mcap",
        ] {
            files.push(data.join("mcap").join(f));
        }
    }
    let src = source();
    for f in &files {
        let seq =
            read_mcap_with(f, &src.map, &src.path, false, ReadMode::Sequential, None).unwrap();
        assert!(seq.messages > 0, "{}", f.display());
        for workers in [1, 2, 3] {
            let mut par = read_parallel(f, &src, workers).unwrap();
            // Only a parallel reading holds chunks in flight.
            par.in_flight_peak = 0;
            assert!(par == seq, "{} with {workers} workers", f.display());
        }
    }
    // One JointState message cut short, in the middle of a file of many chunks.
    let bad = dir.path().join("bad.mcap");
    rewrite(
        &bytes,
        mcap::WriteOptions::new().chunk_size(Some(2048)),
        &bad,
        |topic, k, d| {
            if topic == "/joint_states" && k == 250 {
                Some(d[..12].to_vec())
            } else {
                Some(d.to_vec())
            }
        },
    );
    let seq = read_mcap_with(&bad, &src.map, &src.path, false, ReadMode::Sequential, None)
        .unwrap_err()
        .to_string();
    assert!(
        seq.contains("record 250") && seq.contains("/joint_states"),
        "{seq}"
    );
    for workers in [1, 2, 3] {
        let par = read_parallel(&bad, &src, workers).unwrap_err().to_string();
        assert_eq!(par, seq, "{workers} workers");
    }
}

/// A recording read from memory is the recording read from its file, in
/// every mode, and its errors name the name it was given.
#[test]
fn a_recording_in_memory_reads_as_its_file() {
    let dir = tmp();
    let p = dir.path().join("mem.mcap");
    write_ticks(&p, (0..300).map(|i| i as f64 * 0.01));
    let bytes = std::fs::read(&p).unwrap();
    let src = source();
    for mode in [ReadMode::Sequential, ReadMode::Parallel(2), ReadMode::Auto] {
        let file = read_mcap_with(&p, &src.map, &src.path, false, mode, None).unwrap();
        let cursor = std::io::Cursor::new(&bytes[..]);
        let mut mem = read_mcap_from(&p, cursor, &src.map, &src.path, false, mode, None).unwrap();
        let mut file = file;
        assert!(file.messages > 0);
        // How much a parallel reading held at once depends on its threads' timing.
        (mem.in_flight_peak, file.in_flight_peak) = (0, 0);
        assert!(mem == file, "{mode:?}");
    }
    let name = Path::new("in-memory.mcap");
    let cut = std::io::Cursor::new(&bytes[..bytes.len() / 2]);
    let e = read_mcap_from(name, cut, &src.map, &src.path, false, ReadMode::Auto, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("in-memory.mcap") && e.contains("MCAP"), "{e}");
}

/// The chunks a parallel reading holds stay within the in-flight budget,
/// whatever the worker count: with a budget of a few chunks, 1 to 8
/// workers hold about as much, and read what one pass in order reads.
#[test]
fn chunks_in_flight_stay_within_the_budget() {
    let dir = tmp();
    let reference = dir.path().join("ref.mcap");
    write_ticks(&reference, (0..1500).map(|i| i as f64 * 0.01));
    let bytes = std::fs::read(&reference).unwrap();
    let p = dir.path().join("chunks.mcap");
    rechunk(&bytes, 4096, &p);
    let tb = std::fs::read_to_string(root().join("testbeds/wearable_walker.yaml")).unwrap();
    let cap = 64 << 10;
    let lab = write(
        dir.path(),
        "lab.yaml",
        &tb.replace(
            "ingest:\n",
            &format!("ingest:\n  limits:\n    in_flight_bytes: {cap}\n"),
        ),
    );
    let src = Source::load(&lab).unwrap();
    assert_eq!(src.map.limits.in_flight_bytes, cap);
    let seq = read_mcap_with(&p, &src.map, &src.path, false, ReadMode::Sequential, None).unwrap();
    let summary = mcap::Summary::read(&std::fs::read(&p).unwrap())
        .unwrap()
        .unwrap();
    assert!(
        summary.chunk_indexes.len() > 40,
        "{} chunks",
        summary.chunk_indexes.len()
    );
    let largest = summary
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_length + c.uncompressed_size) as usize)
        .max()
        .unwrap();
    for workers in [1, 2, 8] {
        let mut par = read_parallel(&p, &src, workers).unwrap();
        eprintln!(
            "{workers} workers: {} bytes in flight at most (cap {cap}, largest chunk {largest})",
            par.in_flight_peak
        );
        assert!(par.in_flight_peak > 0, "read in parallel");
        // The cap, passed only by the decoded samples of the chunks admitted under it.
        assert!(
            par.in_flight_peak <= cap + 2 * largest,
            "{workers} workers: {} bytes in flight",
            par.in_flight_peak
        );
        par.in_flight_peak = 0;
        assert!(par == seq, "{workers} workers");
    }
}

/// The time base prepared while reading (thinned series, online
/// statistics) gives the grid rows and channel statistics of the in-memory
/// preparation of the whole series, in both reading modes.
#[test]
fn streamed_time_base_equals_the_in_memory_one() {
    use exobench::read::align::{prepare_all, resample};
    use exobench::read::mcap_source::Grid;
    let dir = tmp();
    let reference = dir.path().join("ref.mcap");
    // Jittered 100 Hz ticks with a gap, so thinning, gaps and the median all matter.
    let times: Vec<f64> = (0..900)
        .filter(|i| !(400..420).contains(i))
        .map(|i| i as f64 * 0.01 + 0.002 * ((i * 7919) % 13) as f64 / 13.0)
        .collect();
    write_ticks(&reference, times.into_iter());
    let bytes = std::fs::read(&reference).unwrap();
    let small = dir.path().join("small.mcap");
    rechunk(&bytes, 2048, &small);
    let mut files = vec![reference, small];
    if let Some(data) = shared_data() {
        for f in [
            "ros2_walking_10s_100hz.mcap",
            "ros2_walking_2s_1khz_lz4.mcap",
        ] {
            files.push(data.join("mcap").join(f));
        }
    }
    let src = source();
    for f in &files {
        for rate in [100.0, 37.0] {
            let grid = Grid {
                rate_hz: rate,
                max_gap_s: src.map.max_gap_s,
            };
            let mut full =
                read_mcap_with(f, &src.map, &src.path, false, ReadMode::Sequential, None).unwrap();
            let want_stats = prepare_all(&mut full.series, grid.max_gap_s);
            let want = resample(&full.series, rate, grid.max_gap_s, 0.5, usize::MAX).unwrap();
            assert!(!want.segments.is_empty());
            for mode in [ReadMode::Sequential, ReadMode::Parallel(2)] {
                let thin = read_mcap_with(f, &src.map, &src.path, false, mode, Some(grid)).unwrap();
                assert!(!thin.needs_full_read);
                let stats = thin.stats.clone().unwrap();
                let got = resample(&thin.series, rate, grid.max_gap_s, 0.5, usize::MAX).unwrap();
                let what = format!("{} at {rate} Hz, {mode:?}", f.display());
                assert!(got == want, "{what}: rows differ");
                assert_eq!(thin.start_ns, full.start_ns, "{what}");
                for (a, b) in stats.iter().zip(&want_stats) {
                    assert_eq!(
                        (a.samples, a.duplicates, a.out_of_order),
                        (b.samples, b.duplicates, b.out_of_order),
                        "{what}"
                    );
                    assert_eq!(a.gaps, b.gaps, "{what}");
                    assert_eq!(a.rate_hz, b.rate_hz, "{what}");
                    assert!(
                        (a.jitter - b.jitter).abs() < 1e-9 * (1.0 + b.jitter),
                        "{what}: jitter {} vs {}",
                        a.jitter,
                        b.jitter
                    );
                }
                let kept: usize = thin.series.iter().map(|s| s.t.len()).sum();
                let all: usize = full.series.iter().map(|s| s.t.len()).sum();
                if rate < 50.0 {
                    assert!(kept < all, "{what}: {kept} of {all} samples kept");
                }
            }
        }
    }
    // Out of order: the preparation says so, and ingest reads the file again whole.
    let p = dir.path().join("subject_01_cond_01_run_01_shuffled.mcap");
    let mut times: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
    times.swap(100, 101);
    write_ticks(&p, times.into_iter());
    let grid = Grid {
        rate_hz: 100.0,
        max_gap_s: 0.05,
    };
    let thin = read_mcap_with(&p, &src.map, &src.path, false, ReadMode::Auto, Some(grid)).unwrap();
    assert!(thin.needs_full_read);
    let out = tmp();
    let r = ingest_mcap(&p, &src, &opts(out.path())).unwrap();
    assert_eq!(r.channels["insoles.l_toe"].out_of_order, 1);
}
