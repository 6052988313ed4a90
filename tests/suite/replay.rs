//! The replay of recorded sessions, the determinism contract and the safe
//! end of a session (issue 7).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use exobench::config::protocol::ControllerKind;
use exobench::device::{Command, Device, Mode, SensorFrame};
use exobench::driver::SessionEnd;
use exobench::estimate::file::ModelFile;
use exobench::estimate::{AnyModel, AnyParams, Estimator, MlpParams};
use exobench::replay::ReplayDevice;
use exobench::session::{drive, DriveOptions, Source};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sim_source(fast: bool) -> Source {
    Source::Sim {
        testbed: root().join("testbeds/wearable_walker_sim.yaml"),
        subject: 2,
        speed_kmh: 3.0,
        fast,
    }
}

fn options(source: Source, controller: Option<ControllerKind>, record: &Path) -> DriveOptions {
    DriveOptions {
        controller,
        arm: true,
        ..DriveOptions::new(
            source,
            root().join("testbeds/wearable_walker.yaml"),
            record.to_path_buf(),
        )
    }
}

/// An MLP fitted to a short simulated walk, written as a model file: the
/// replay must give the network's floating-point work the same bits.
pub(super) fn mlp_file(dir: &Path) -> PathBuf {
    let session = dir.join("walk.mcap");
    let mut o = options(sim_source(true), Some(ControllerKind::None), &session);
    o.duration = Some(40.0);
    drive(&o, &AtomicBool::new(false)).unwrap();
    let r = ReplayDevice::open(&session).unwrap();
    let mut data = exobench::estimate::Dataset {
        rate_hz: 100.0,
        ..Default::default()
    };
    let t = exobench::config::testbed::Testbed::load(&root().join("testbeds/wearable_walker.yaml"))
        .unwrap();
    let mut det =
        exobench::phase::InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    for t in r.ticks() {
        data.x
            .push(std::array::from_fn(|j| t.frame.q[j].to_degrees()));
        data.y.push(det.update(t.frame.time, &t.frame.fsr).phase);
    }
    let params = MlpParams::default();
    let model = AnyModel::Mlp(params.fit(&data).unwrap());
    let file = dir.join("mlp.json");
    ModelFile::new(AnyParams::Mlp(params), model, vec![], vec![])
        .write(&file)
        .unwrap();
    file
}

/// The determinism contract: a session recorded with the simulated device
/// and its replay give identical commands, tick by tick; and a replay with
/// another controller is caught, at the first tick that differs.
#[test]
fn a_simulated_session_and_its_replay_give_identical_commands() {
    let dir = super::common::tmp();
    let model = mlp_file(dir.path());
    let session = dir.path().join("subject_02_cond_01_run_01_session.mcap");
    let mut o = options(sim_source(true), Some(ControllerKind::Blend), &session);
    o.model = Some(model.clone());
    o.duration = Some(20.0);
    let first = drive(&o, &AtomicBool::new(false)).unwrap();
    assert_eq!(first.end, SessionEnd::Ticks);
    assert_eq!(first.recording.ticks, 2000);
    assert_eq!(first.recording.dropped, 0);

    // Replayed with what the recording names: its controller and parameters, its model.
    let replayed = dir.path().join("replayed.mcap");
    let again = drive(
        &options(Source::Replay(session.clone()), None, &replayed),
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(again.end, SessionEnd::DeviceFinished);
    assert_eq!(again.controller.kind, ControllerKind::Blend);
    assert_eq!(again.model.as_deref(), Some(model.as_path()));
    let c = again.replay.unwrap();
    assert_eq!(c.compared, 2000);
    assert!(
        c.identical(),
        "the replay differs from the recording: {} of {} ticks, first at {}",
        c.differing,
        c.compared,
        c.first.unwrap()
    );
    // The replay's own recording holds the same frames, bit for bit.
    let a = ReplayDevice::open(&session).unwrap();
    let b = ReplayDevice::open(&replayed).unwrap();
    assert_eq!(a.ticks().len(), b.ticks().len());
    for (i, (x, y)) in a.ticks().iter().zip(b.ticks()).enumerate() {
        assert_eq!(x.frame, y.frame, "frame of tick {i}");
        assert_eq!(x.command, y.command, "command of tick {i}");
    }

    // Another controller on the same frames: the comparison names where it parts.
    let other = drive(
        &options(
            Source::Replay(session.clone()),
            Some(ControllerKind::Fsm),
            &dir.path().join("fsm.mcap"),
        ),
        &AtomicBool::new(false),
    )
    .unwrap();
    let c = other.replay.unwrap();
    assert!(!c.identical());
    let d = c.first.unwrap();
    assert!(d.tick < 2000);
    assert!(c.differing > 100, "{c:?}");
    assert!(c.max_abs_nm > 0.1, "{c:?}");
    let text = d.to_string();
    assert!(text.starts_with(&format!("tick {}:", d.tick)), "{text}");
}

/// The CLI: `drive --sim --fast` records, `drive --replay` says the commands
/// are identical.
#[test]
fn drive_replay_reports_identical_commands_on_the_command_line() {
    let dir = super::common::tmp();
    let session = dir.path().join("s.mcap");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
            .current_dir(root())
            .arg("drive")
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let s = session.to_str().unwrap();
    run(&[
        "--sim",
        "--fast",
        "--controller",
        "sfsm",
        "--duration",
        "5",
        "--record",
        s,
    ]);
    let r = dir.path().join("r.mcap");
    let text = run(&["--replay", s, "--record", r.to_str().unwrap()]);
    assert!(
        text.contains("replay: 500 commands compared, all identical"),
        "{text}"
    );
    assert!(text.contains("(sfsm"), "{text}");
}

/// A device that fails after a number of reads, and remembers what it was sent.
struct Failing {
    reads: u64,
    fail_at: u64,
    sent: Vec<Command>,
}

impl Device for Failing {
    fn read(&mut self) -> exobench::error::Result<Option<SensorFrame>> {
        self.reads += 1;
        if self.reads > self.fail_at {
            return Err(exobench::error::Error::Usage("the link broke".into()));
        }
        let mut f = SensorFrame {
            seq: self.reads,
            time: self.reads as f64 * 0.01,
            ..SensorFrame::default()
        };
        // Standing on both feet, knees bent: the controller commands torque.
        f.fsr = [150.0; 8];
        f.q = [0.3, 0.6, -0.1, 0.3, 0.6, -0.1];
        Ok(Some(f))
    }
    fn write(&mut self, cmd: &Command) -> exobench::error::Result<()> {
        self.sent.push(*cmd);
        Ok(())
    }
    fn finished(&self) -> bool {
        false
    }
}

/// On an error the driver sends zero torque first, and the recording is
/// finished with every tick before the error; a stop request ends a session
/// the same way.
#[test]
fn an_error_or_a_stop_ends_with_zero_torque_and_a_finished_recording() {
    use exobench::config::protocol::ControllerParams;
    use exobench::config::testbed::Testbed;
    use exobench::control::{Controller, InsolePhaseSource};
    use exobench::device::VirtualClock;
    use exobench::driver::Driver;
    use exobench::phase::InsolePhase;
    use exobench::record::McapRecorder;
    use exobench::tick::Backpressure;
    let t = Testbed::load(&root().join("testbeds/wearable_walker.yaml")).unwrap();
    let dir = super::common::tmp();
    let path = dir.path().join("cut.mcap");
    let mut rec = McapRecorder::create(&path, Default::default(), Backpressure::Block).unwrap();
    let det = || InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let mut d = Driver::new(
        super::common::armed(
            Failing {
                reads: 0,
                fail_at: 150,
                sent: Vec::with_capacity(200),
            },
            &t,
        ),
        VirtualClock::default(),
        InsolePhaseSource(det()),
        Controller::new(ControllerParams::of(ControllerKind::Fsm), &t),
        det(),
        0.01,
    );
    let stop = AtomicBool::new(false);
    let e = d.run_session(&mut rec, None, &stop).unwrap_err();
    assert!(e.to_string().contains("the link broke"), "{e}");
    let sent = &d.device().sent;
    assert_eq!(sent.len(), 151, "150 ticks' commands and the zero command");
    assert!(
        sent[..150]
            .iter()
            .any(|c| c.mode == Mode::Torque && c.torque.iter().any(|x| x.abs() > 0.5)),
        "the controller commanded torque before the error"
    );
    let last = sent.last().unwrap();
    assert_eq!(last.mode, Mode::Off);
    assert_eq!(last.torque, [0.0; 4]);
    let summary = rec.finish().unwrap();
    assert_eq!(summary.ticks, 150);
    assert_eq!(ReplayDevice::open(&path).unwrap().ticks().len(), 150);

    // A stop request: the loop ends at the next tick, with the same zero command.
    let stop = AtomicBool::new(true);
    let mut rec = exobench::tick::BufferRecorder::with_capacity(10);
    let before = d.device().sent.len();
    d.reset_fault();
    let end = d.run_session(&mut rec, None, &stop).unwrap();
    assert_eq!(end, SessionEnd::Stopped);
    // The device's emergency stop (zero torque, for a device without one of
    // its own), then the zero command of the end.
    assert_eq!(d.device().sent.len(), before + 2);
    assert!(d.device().sent[before..]
        .iter()
        .all(|c| c.mode == Mode::Off && c.torque == [0.0; 4]));
}

/// A replay of a damaged recording names the file and where it is damaged;
/// a `.partial` left by a crash replays up to its cut.
#[test]
fn a_damaged_recording_is_named_and_a_partial_one_replays_to_its_cut() {
    let dir = super::common::tmp();
    let session = dir.path().join("s.mcap");
    let mut o = options(sim_source(true), Some(ControllerKind::Fsm), &session);
    o.duration = Some(30.0);
    drive(&o, &AtomicBool::new(false)).unwrap();
    let bytes = std::fs::read(&session).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = ReplayDevice::open(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.mcap") && e.contains("MCAP"), "{e}");
    let partial = dir.path().join("s.mcap.partial");
    std::fs::write(&partial, &bytes[..bytes.len() / 2]).unwrap();
    let r = ReplayDevice::open(&partial).unwrap();
    let n = r.ticks().len();
    assert!((300..3000).contains(&n), "{n} ticks before the cut");
    // From memory, the same ticks as from the file.
    let whole = ReplayDevice::open(&session).unwrap();
    let mem = ReplayDevice::read_from(&session, &bytes[..], false).unwrap();
    assert_eq!(mem.ticks(), whole.ticks());
    assert_eq!(mem.metadata(), whole.metadata());
    let half = ReplayDevice::read_from(&partial, &bytes[..bytes.len() / 2], true).unwrap();
    assert_eq!(half.ticks(), r.ticks());
    // Every tick kept is whole: its frame's time is the tick's.
    for (i, t) in r.ticks().iter().enumerate() {
        assert!((t.frame.time - i as f64 * 0.01).abs() < 1e-9, "tick {i}");
    }
}

/// Spawns `exobench drive --sim` in real time, recording to `record`.
fn spawn_live(record: &Path) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(root())
        .args([
            "drive",
            "--sim",
            "--controller",
            "blend",
            "--duration",
            "60",
        ])
        .arg("--record")
        .arg(record)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the recording in progress holds at least `bytes`.
fn wait_for_bytes(partial: &Path, bytes: u64) {
    let start = std::time::Instant::now();
    while std::fs::metadata(partial).map_or(0, |m| m.len()) < bytes {
        assert!(
            start.elapsed().as_secs() < 60,
            "{} did not grow to {bytes} bytes",
            partial.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Ctrl-C (SIGINT) ends a live session cleanly: the recording is finished
/// under its name and replays; killing the driver outright leaves a
/// `.partial` that `exobench ingest --salvage` still turns into a trial.
#[test]
fn a_live_session_survives_ctrl_c_and_a_kill() {
    let dir = super::common::tmp();
    let session = dir.path().join("subject_03_cond_02_run_01_session.mcap");
    let partial = dir
        .path()
        .join("subject_03_cond_02_run_01_session.mcap.partial");
    let child = spawn_live(&session);
    // The chunks of a live session end twice a second: wait for a few.
    wait_for_bytes(&partial, 20_000);
    let pid = child.id().to_string();
    let status = std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("stopped (signal)"), "{err}");
    assert!(session.is_file() && !partial.exists());
    let r = ReplayDevice::open(&session).unwrap();
    assert!(r.ticks().len() > 50, "{} ticks", r.ticks().len());

    // Killed outright (SIGKILL): no chance to finish.
    let session = dir.path().join("subject_03_cond_03_run_01_session.mcap");
    let partial = dir
        .path()
        .join("subject_03_cond_03_run_01_session.mcap.partial");
    let mut child = spawn_live(&session);
    // About 1.5 s of chunks (a chunk per half second, about 33 kB each), so
    // that what is kept is longer than ingestion's shortest segment (1 s).
    wait_for_bytes(&partial, 100_000);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!session.exists() && partial.is_file());
    let std_dir = dir.path().join("std");
    let ing = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(root())
        .arg("ingest")
        .arg(&partial)
        .arg("--salvage")
        .arg("--out")
        .arg(&std_dir)
        .output()
        .unwrap();
    assert!(
        ing.status.success(),
        "{}: {}{}",
        ing.status,
        String::from_utf8_lossy(&ing.stdout),
        String::from_utf8_lossy(&ing.stderr)
    );
    let angles =
        std::fs::read_to_string(std_dir.join("subject_03_cond_03_run_01_jointAngles.csv")).unwrap();
    let rows = angles.lines().count() - 1;
    assert!(rows > 50, "{rows} rows salvaged");
}

/// Live scoring runs the batch indicators on the ticks as they come: its
/// final values equal batch scoring of the same session once recorded and
/// ingested into standardized files (the insoles' φ and the recorded φ̂,
/// torques and cuff forces on the 100 Hz grid).
#[test]
fn live_scores_equal_batch_scores_of_the_ingested_recording() {
    use exobench::config::pi_definition::embedded_definitions;
    use exobench::pi::registry::build;
    use exobench::pi::PiValue;
    let dir = super::common::tmp();
    let model = mlp_file(dir.path());
    let session = dir.path().join("subject_04_cond_01_run_01_session.mcap");
    let mut o = options(sim_source(true), Some(ControllerKind::Blend), &session);
    o.model = Some(model);
    o.duration = Some(30.0);
    let r = drive(&o, &AtomicBool::new(false)).unwrap();
    assert_eq!(r.unscored, 0);
    // Every trial indicator scored live and written as a PI file.
    let defs = embedded_definitions().unwrap();
    for (name, d) in &defs {
        let trial_pi = build(d, &Default::default(), &d.path).unwrap().is_some();
        assert_eq!(r.scores.contains_key(name), trial_pi, "{name}");
        if trial_pi {
            assert!(
                r.scores_dir.join(format!("{name}.yaml")).is_file(),
                "{name}"
            );
        }
    }
    // The same session in batch: ingest, read the standardized trial, score.
    let std_dir = dir.path().join("std");
    let src =
        exobench::ingest::Source::load(&root().join("testbeds/wearable_walker.yaml")).unwrap();
    exobench::ingest::ingest_mcap(&session, &src, &super::common::ingest_opts(&std_dir)).unwrap();
    let samples =
        exobench::pi::sample::read_trial(&std_dir.join("subject_04_cond_01_run_01")).unwrap();
    assert!((2990..=3001).contains(&samples.len()), "{}", samples.len());
    let flat = |v: &PiValue| -> Vec<f64> {
        match v {
            PiValue::Scalar(x) => vec![*x],
            PiValue::Vector(v) => v.value.clone(),
            PiValue::Matrix(m) => m.value.concat(),
            other => panic!("unexpected {other:?}"),
        }
    };
    for (name, d) in &defs {
        let Some(mut pi) = build(d, &Default::default(), &d.path).unwrap() else {
            continue;
        };
        for s in &samples {
            pi.push(s);
        }
        let (live, batch) = (flat(&r.scores[name]), flat(&pi.finish()));
        assert_eq!(live.len(), batch.len(), "{name}: {live:?} vs {batch:?}");
        for (i, (a, b)) in live.iter().zip(&batch).enumerate() {
            assert!(
                (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                "{name}[{i}]: live {a}, batch {b}"
            );
        }
    }
}

/// A standardized trial replays too: the ingested frames of a recorded
/// session through the same controller give commands close to the recorded
/// ones (not the same bits: the files are on the ingestion grid, rounded,
/// and hold no velocities), and a trial is named by its prefix or any of
/// its files.
#[test]
fn a_standardized_trial_replays_close_to_its_recorded_commands() {
    let dir = super::common::tmp();
    let session = dir.path().join("subject_05_cond_01_run_01_session.mcap");
    let mut o = options(sim_source(true), Some(ControllerKind::Sfsm), &session);
    o.duration = Some(20.0);
    drive(&o, &AtomicBool::new(false)).unwrap();
    let std_dir = dir.path().join("std");
    let src =
        exobench::ingest::Source::load(&root().join("testbeds/wearable_walker.yaml")).unwrap();
    exobench::ingest::ingest_mcap(&session, &src, &super::common::ingest_opts(&std_dir)).unwrap();
    let prefix = std_dir.join("subject_05_cond_01_run_01");
    let by_file =
        ReplayDevice::open_any(&std_dir.join("subject_05_cond_01_run_01_wrench_r_shin.csv"))
            .unwrap();
    let by_prefix = ReplayDevice::open_any(&prefix).unwrap();
    assert_eq!(by_file.ticks(), by_prefix.ticks());
    let n = by_prefix.ticks().len();
    assert!((1990..=2001).contains(&n), "{n} rows");
    let cmd_rms = (by_prefix
        .ticks()
        .iter()
        .flat_map(|t| t.command)
        .map(|x| x * x)
        .sum::<f64>()
        / (4 * n) as f64)
        .sqrt();
    let r = drive(
        &options(
            Source::Replay(prefix),
            Some(ControllerKind::Sfsm),
            &dir.path().join("r.mcap"),
        ),
        &AtomicBool::new(false),
    )
    .unwrap();
    let c = r.replay.unwrap();
    assert_eq!(c.compared as usize, n);
    assert_eq!(c.values as usize, 4 * n);
    eprintln!(
        "trial replay: RMS difference {:.4} N.m of commands RMS {cmd_rms:.3} N.m; {c:?}",
        c.rms_nm()
    );
    assert!(cmd_rms > 1.0, "{cmd_rms}");
    // The files hold no velocities: differentiated angles (rough with the
    // transmission play) change the controller's inertia term, about a
    // quarter of the commands' RMS here; the gravity term, the bulk, stays.
    assert!(c.rms_nm() < 0.3 * cmd_rms, "{} vs {cmd_rms}", c.rms_nm());
    // A missing trial is named.
    let e = ReplayDevice::open_any(&std_dir.join("subject_09_cond_01_run_01"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("subject_09_cond_01_run_01_jointAngles.csv"),
        "{e}"
    );
}
