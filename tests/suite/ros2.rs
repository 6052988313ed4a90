//! exobench in a ROS 2 graph, against Eclipse Cyclone DDS (its Python
//! binding, `tests/ros2/peer.py`) as the lab's nodes, in a network
//! namespace of the test's own ([`super::ros2_peer`]).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use exobench::config::pi_definition::{embedded_definitions, Tolerance};
use exobench::pi::file::PiFile;

use super::ros2_peer::{count, testbed, topic_line, walk, Domain, LAB_TOPICS, SESSIONS};

#[test]
fn a_lab_session_over_ros2_scores_live_as_its_recording_scores_offline() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 5);
    let rec = dir.path().join("live.mcap");
    let scores = dir.path().join("live_pi");
    let tb = testbed();
    let live = domain.watch(
        &rec,
        &["--scores", scores.to_str().unwrap(), "--domain", "7"],
    );
    let peer = domain.publish(&walk, &["--domain", "7"]);
    let peer_out = String::from_utf8_lossy(&peer.stdout);
    assert!(
        peer.status.success() && peer_out.contains("done 4500"),
        "{peer_out}{}",
        String::from_utf8_lossy(&peer.stderr)
    );
    // Discovery, as the peer saw it: `live` published on no topic.
    assert!(
        peer_out.contains("foreign publications: none"),
        "{peer_out}"
    );
    let (code, out, err) = live.wait(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("live.mcap"), "{out}");
    // Every message of the nine lab topics came through, at 100 Hz.
    for t in LAB_TOPICS {
        let l = topic_line(&err, t);
        assert_eq!(count(l, "messages"), 500.0, "{l}");
        assert_eq!(count(l, "bad"), 0.0, "{l}");
        assert_eq!(count(l, "stalls"), 0.0, "{l}");
        let hz: f64 = l
            .split(" at ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .unwrap();
        assert!((hz - 100.0).abs() < 2.0, "{l}");
    }
    let scored = err
        .lines()
        .find(|l| l.starts_with("live: ") && l.contains("grid points scored"))
        .unwrap();
    assert!(count(scored, "grid points") >= 490.0, "{scored}");

    // The recording, ingested and scored afterwards, gives the same PIs.
    assert_eq!(
        same_scores_offline(dir.path(), &tb, &rec, &scores).0.len(),
        7
    );
}

/// Ingests and scores `rec` with `tb` and compares every live PI file
/// in `scores` with its offline twin, within its definition's tolerance;
/// gives the indicators compared, and what `ingest` said.
pub(super) fn same_scores_offline(
    dir: &Path,
    tb: &Path,
    rec: &Path,
    scores: &Path,
) -> (Vec<String>, String) {
    let std_dir = dir.join("std");
    let ingest = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["ingest", "--testbed"])
        .arg(tb)
        .arg(rec)
        .arg("--out")
        .arg(&std_dir)
        .output()
        .unwrap();
    assert!(ingest.status.success(), "{ingest:?}");
    let scored_dir = dir.join("scored");
    let score = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .arg("score")
        .arg(&std_dir)
        .arg("--out")
        .arg(&scored_dir)
        .output()
        .unwrap();
    assert!(score.status.success(), "{score:?}");
    let offline: Vec<PathBuf> = walkdir(&scored_dir)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "yaml") && p.starts_with(&scored_dir))
        .collect();
    let definitions = embedded_definitions().unwrap();
    let mut compared = Vec::new();
    for f in std::fs::read_dir(scores).unwrap() {
        let f = f.unwrap().path();
        let name = f.file_name().unwrap();
        let off = offline
            .iter()
            .find(|p| p.file_name() == Some(name) && p.to_string_lossy().contains("/trials/"))
            .unwrap_or_else(|| panic!("no offline {name:?} among {offline:?}"));
        let (a, b) = (PiFile::read(&f).unwrap(), PiFile::read(off).unwrap());
        let stem = f.file_stem().unwrap().to_string_lossy();
        let tol = definitions
            .values()
            .find(|d| stem == d.id)
            .and_then(|d| d.tolerance)
            .unwrap_or(Tolerance::DEFAULT);
        if let Some(m) = a.value.mismatch(&b.value, &tol) {
            panic!("{name:?}: live and offline differ: {m}");
        }
        compared.push(stem.into_owned());
    }
    compared.sort();
    (
        compared,
        String::from_utf8_lossy(&ingest.stdout).into_owned(),
    )
}

/// Every file below `root`.
fn walkdir(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

/// A linear regression trained on `walk` (ingested into `dir`): its model
/// file.
fn linear_model(dir: &Path, walk: &Path) -> PathBuf {
    let std_dir = dir.join("walk_std");
    let exo = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_exobench"))
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{args:?}: {o:?}");
    };
    exo(&[
        "ingest",
        walk.to_str().unwrap(),
        "--out",
        std_dir.to_str().unwrap(),
    ]);
    let prefix = std_dir.join("cond_walk_run_01");
    let model = dir.join("model.json");
    exo(&[
        "train",
        "--estimator",
        "linear",
        "--angles",
        &format!("{}_jointAngles.csv", prefix.display()),
        "--events",
        &format!("{}_gaitEvents.yaml", prefix.display()),
        "--out",
        model.to_str().unwrap(),
    ]);
    model
}

#[test]
fn with_a_model_exobench_s_estimate_is_scored_and_recorded_where_the_map_reads_it() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 5);
    // A linear regression trained on the walk itself.
    let model = linear_model(dir.path(), &walk);
    let rec = dir.path().join("live.mcap");
    let scores = dir.path().join("live_pi");
    let tb = testbed();
    let live = domain.watch(
        &rec,
        &[
            "--scores",
            scores.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
        ],
    );
    // The lab has no φ̂ of its own here: /exo/phase is exobench's.
    let peer = domain.publish(&walk, &["--skip-phase"]);
    assert!(peer.status.success(), "{peer:?}");
    let (code, _, err) = live.wait(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        !err.contains("live: topic /exo/phase"),
        "not subscribed: {err}"
    );
    // φ̂ is the regression's, not the insoles': well short of 100 %.
    let acc = err
        .lines()
        .find_map(|l| l.strip_prefix("live: phase accuracy "))
        .and_then(|l| l.split(' ').next()?.parse::<f64>().ok())
        .unwrap();
    assert!((60.0..98.0).contains(&acc), "{err}");
    assert_eq!(
        same_scores_offline(dir.path(), &tb, &rec, &scores).0.len(),
        7
    );
}

#[test]
fn bad_messages_a_flood_and_a_publisher_that_vanishes_are_counted_not_fatal() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 6);
    let rec = dir.path().join("hostile.mcap");
    let live = domain.watch(&rec, &[]);
    // A NaN in every 50th joint state, the 61st, 122nd… stamped 30 ms
    // before the one before it and the next with that one's stamp again,
    // the left insole at 100 times its rate, both insoles gone after 4 s,
    // and /exo/phase published with a layout that is not
    // Float64MultiArray's under its name.
    let peer = domain.publish(
        &walk,
        &[
            "--nan-every",
            "50",
            "--flood-x",
            "100",
            "--vanish-after",
            "4",
            "--bad-layout",
            "/exo/phase",
            "--bad-stamps-every",
            "61",
        ],
    );
    let peer_out = String::from_utf8_lossy(&peer.stdout);
    assert!(
        peer.status.success() && peer_out.contains("done"),
        "{peer_out}{}",
        String::from_utf8_lossy(&peer.stderr)
    );
    let (code, _out, err, peak_kib) = live.wait_measured(Duration::from_secs(90));
    // Bad messages: the session ran, and says some of its input was bad.
    assert_eq!(code, Some(3), "{err}");
    let js = topic_line(&err, "/joint_states");
    assert_eq!(count(js, "messages"), 600.0, "{js}");
    assert_eq!(count(js, "bad"), 12.0, "{js}");
    assert!(err.contains("/joint_states.position"), "{err}");
    assert!(err.contains("not a finite number"), "{err}");
    // Out of order (9: 61 × 1..9) and duplicated (8: the next of each,
    // but 550, a NaN) on every channel of the joint states, dropped.
    for c in ["jointAngles.l_hip_y", "jointTorques.r_knee_y"] {
        let line = err
            .lines()
            .find(|l| l.starts_with(&format!("live: channel {c}:")))
            .unwrap_or_else(|| panic!("no line for {c}: {err}"));
        assert!(
            line.contains(": 9 out of order, 8 duplicated, 0 pushed out"),
            "{line}"
        );
    }
    let phase = topic_line(&err, "/exo/phase");
    assert_eq!(count(phase, "bad"), count(phase, "messages"), "{phase}");
    assert!(count(phase, "bad") >= 590.0, "{phase}");
    // The flood: about 100 times the rate, all of it taken or lost in the
    // reader's bounded history, and memory that did not grow with it.
    let flood = topic_line(&err, "/insole/left");
    assert!(count(flood, "messages") > 10_000.0, "{flood}");
    let right = topic_line(&err, "/insole/right");
    assert!(
        (399.0..=401.0).contains(&count(right, "messages")),
        "{right}"
    );
    for t in ["/insole/left", "/insole/right"] {
        let at = err.find(topic_line(&err, t)).unwrap();
        let next = err[at..].lines().nth(1).unwrap();
        assert!(next.contains("silent for the last 2."), "{t}: {next}");
    }
    assert!(!topic_line(&err, "/cuff/r_shin").is_empty());
    let scored = err
        .lines()
        .find(|l| l.contains("grid points scored"))
        .unwrap();
    let points = count(scored, "grid points");
    // The insoles went at 4 s: the grid stops there (required channels).
    assert!((390.0..=405.0).contains(&points), "{scored}");
    // 40 000 messages in bursts of 100 held no more than a quiet session:
    // what is kept is bounded by the grid, not by what arrives.
    eprintln!(
        "peak resident memory under the flood: {} MiB",
        peak_kib / 1024
    );
    assert!(peak_kib < 200 * 1024, "{peak_kib} KiB");
    assert!(rec.is_file());
}

#[test]
fn a_topic_published_as_another_type_is_named_with_that_type() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 2);
    let rec = dir.path().join("typed.mcap");
    let live = domain.watch(&rec, &[]);
    let peer = domain.publish(&walk, &["--wrong-type", "/exo/phase"]);
    assert!(peer.status.success(), "{peer:?}");
    let (code, _out, err) = live.wait(Duration::from_secs(60));
    // DDS matches by type name: none of its messages reach exobench, and
    // the report says what the topic is published as.
    assert_eq!(code, Some(3), "{err}");
    let phase = topic_line(&err, "/exo/phase");
    assert_eq!(count(phase, "messages"), 0.0, "{phase}");
    assert!(
        err.contains("also published as std_msgs/msg/Float64: not the testbed's type"),
        "{err}"
    );
    // The rest was scored: /exo/phase is optional in the map.
    let js = topic_line(&err, "/joint_states");
    assert_eq!(count(js, "messages"), 200.0, "{js}");
}

/// The Wearable Walker's testbed with a `device.ros2` section in place of
/// its UDP link: torques to a forward command controller's topic.
pub(super) fn ros2_testbed(dir: &Path, domain: u16) -> PathBuf {
    let text = std::fs::read_to_string(testbed()).unwrap();
    let start = text.find("device:\n  udp:").unwrap();
    let end = text.find("# How this device's recordings").unwrap();
    let section = format!(
        "device:\n  ros2:\n    domain: {domain}\n    command:\n      topic: /effort_controller/commands\n      type: std_msgs/msg/Float64MultiArray\n      joints: [r_hip, r_knee, l_hip, l_knee]\n"
    );
    let p = dir.join("ros2_walker.yaml");
    std::fs::write(&p, format!("{}{section}{}", &text[..start], &text[end..])).unwrap();
    p
}

/// What a driving session sent the peer, checked: at least `at_least`
/// commands at over 90 Hz, four joints each, the layout labelled in the
/// controller's order, within the testbed's 40 N.m, not only zeros, the
/// last one zero. Gives [`received`]'s (state ended, commands).
pub(super) fn driven(got: &Path, at_least: usize) -> (f64, Vec<(f64, Vec<f64>)>) {
    let (state_ended, cmds) = received(got);
    assert!(cmds.len() >= at_least, "{} commands", cmds.len());
    let span = cmds.last().unwrap().0 - cmds[0].0;
    let rate = (cmds.len() - 1) as f64 / span;
    assert!(rate > 90.0, "{rate} Hz over {span} s");
    assert!(cmds.iter().all(|(_, d)| d.len() == 4), "four joints each");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(got).unwrap()).unwrap();
    for c in v["commands"].as_array().unwrap() {
        assert_eq!(
            c[2],
            serde_json::json!(["r_hip,r_knee,l_hip,l_knee"]),
            "{c}"
        );
    }
    assert!(
        cmds.iter().all(|(_, d)| d.iter().all(|x| x.abs() <= 40.0)),
        "a command past the limit"
    );
    assert!(
        cmds.iter().any(|(_, d)| d.iter().any(|x| x.abs() > 1.0)),
        "the controller's torques, not only zeros"
    );
    let last = &cmds.last().unwrap().1;
    assert!(last.iter().all(|x| *x == 0.0), "last command {last:?}");
    (state_ended, cmds)
}

/// What the peer received on the command topic: (when, data).
pub(super) fn received(path: &Path) -> (f64, Vec<(f64, Vec<f64>)>) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cmds = v["commands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c[0].as_f64().unwrap(),
                c[1].as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect(),
            )
        })
        .collect();
    (v["state_ended"].as_f64().unwrap(), cmds)
}

/// The peer, in domain 9, publishing `walk`'s state (but for the
/// commands and φ̂, which are the host's) and writing what comes on the
/// command topic to `got`.
pub(super) fn command_peer(domain: &Domain, walk: &Path, got: &Path) -> Command {
    let mut c = domain.peer("drive", walk);
    c.args([
        "--domain",
        "9",
        "--command-topic",
        "/effort_controller/commands",
        "--out",
    ])
    .arg(got)
    .args(["--skip", "/exo/torque_command,/exo/phase"]);
    c
}

/// `exobench drive --device ros2` in the namespace while the peer
/// publishes `walk`'s state with `peer_args` and records the commands.
fn drive_against_peer(
    domain: &Domain,
    dir: &Path,
    walk: &Path,
    drive_args: &[&str],
    peer_args: &[&str],
) -> (Output, PathBuf) {
    let tb = ros2_testbed(dir, 9);
    drive_with(domain, &tb, dir, walk, drive_args, peer_args)
}

/// [`drive_against_peer`] with the testbed `tb`.
pub(super) fn drive_with(
    domain: &Domain,
    tb: &Path,
    dir: &Path,
    walk: &Path,
    drive_args: &[&str],
    peer_args: &[&str],
) -> (Output, PathBuf) {
    let rec = dir.join("drive.mcap");
    let got = dir.join("commands.json");
    let peer = command_peer(domain, walk, &got)
        .args(peer_args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = domain
        .command(env!("CARGO_BIN_EXE_exobench"))
        .args(["drive", "--device", "ros2", "--no-panel", "--testbed"])
        .arg(tb)
        .arg("--record")
        .arg(&rec)
        .args(drive_args)
        .output()
        .unwrap();
    let peer = peer.wait_with_output().unwrap();
    assert!(
        peer.status.success(),
        "peer: {}{}",
        String::from_utf8_lossy(&peer.stdout),
        String::from_utf8_lossy(&peer.stderr)
    );
    (out, rec)
}

#[test]
fn driving_over_ros2_publishes_nothing_before_the_arm() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 5);
    let (out, _rec) = drive_against_peer(&domain, dir.path(), &walk, &["--duration", "3"], &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let (_, cmds) = received(&dir.path().join("commands.json"));
    assert!(cmds.is_empty(), "{} commands before any arm", cmds.len());
    assert!(err.contains("commands published 0"), "{err}");
    assert!(err.contains("commands held before the arm"), "{err}");
}

#[test]
fn driving_over_ros2_publishes_the_controllers_torques_then_zero_when_the_state_stops() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 8);
    // The lab's state stops after 4 s of a 6 s session: the watchdog (50 ms
    // of no state) stops the session with zero torque.
    let (out, rec) = drive_against_peer(
        &domain,
        dir.path(),
        &walk,
        &["--arm", "--duration", "6"],
        &["--stop-after", "4"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("watchdog tripped 1 times"), "{err}");
    // Armed at the first state, torques at the testbed's 100 Hz for about
    // 4 s, in the controller's joint order; the last word zero.
    let (state_ended, cmds) = driven(&dir.path().join("commands.json"), 350);
    // That zero within the watchdog's time (and a scheduling margin) of
    // the state's end.
    let t_last = cmds.last().unwrap().0;
    let first_zero = cmds
        .iter()
        .rposition(|(_, d)| d.iter().any(|x| *x != 0.0))
        .map_or(0, |i| i + 1);
    let zero_at = cmds[first_zero].0;
    assert!(
        zero_at - state_ended < 0.5 && t_last >= zero_at,
        "zero {:.3} s after the state ended",
        zero_at - state_ended
    );
    // What was published is what the session recorded it commanded, each
    // joint at its place in the controller's order (r_hip, r_knee, l_hip, l_knee).
    let r = exobench::replay::ReplayDevice::open(&rec).unwrap();
    let recorded: Vec<[f64; 4]> = r
        .ticks()
        .iter()
        .filter(|t| t.mode == Some(exobench::device::Mode::Torque))
        .map(|t| t.command)
        .collect();
    let reordered = |c: &[f64; 4]| vec![c[2], c[3], c[0], c[1]];
    let mut matched = 0;
    let mut at = 0;
    for (_, d) in &cmds[..first_zero] {
        if let Some(k) = recorded[at..].iter().position(|c| &reordered(c) == d) {
            at += k + 1;
            matched += 1;
        }
    }
    assert!(
        matched as f64 >= 0.98 * first_zero as f64,
        "{matched} of {first_zero} published commands are the recorded ones, in order"
    );
}

#[test]
fn a_testbed_that_cannot_join_ros2_is_refused_naming_its_field() {
    // No namespace needed: each is refused before any DDS traffic.
    let dir = super::common::tmp();
    let good = std::fs::read_to_string(ros2_testbed(dir.path(), 3)).unwrap();
    let cases: [(&str, &str, &str, &str); 6] = [
        (
            "topic: /effort_controller/commands",
            "topic: effort_controller/commands",
            "device.ros2.command.topic",
            "not an absolute ROS 2 topic name",
        ),
        (
            "type: std_msgs/msg/Float64MultiArray\n      joints",
            "type: trajectory_msgs/msg/JointTrajectory\n      joints",
            "device.ros2.command.type",
            "commands go out as one of std_msgs/msg/Float64MultiArray, sensor_msgs/msg/JointState, control_msgs/msg/JointCommand",
        ),
        (
            "joints: [r_hip, r_knee, l_hip, l_knee]",
            "joints: [r_hip, r_knee, l_hip]",
            "device.ros2.command.joints",
            "`l_knee` is missing",
        ),
        (
            "joints: [r_hip, r_knee, l_hip, l_knee]",
            "joints: [r_hip, r_hip, l_hip, l_knee]",
            "device.ros2.command.joints[1]",
            "named twice",
        ),
        (
            "      type: sensor_msgs/msg/JointState\n      unit: rad",
            "      unit: rad",
            "ingest.mcap[0].type",
            "needs the type of `/joint_states`",
        ),
        (
            "      type: std_msgs/msg/Float64MultiArray\n      unit: N\n      channels: { \"data[0]\": insoles.l_heel",
            "      type: my_msgs/msg/Insole\n      unit: N\n      channels: { \"data[0]\": insoles.l_heel",
            "ingest.mcap[3].type",
            "`my_msgs/msg/Insole` is not built in",
        ),
    ];
    for (from, to, field, want) in cases {
        assert!(good.contains(from), "{from}");
        let p = dir.path().join("bad.yaml");
        std::fs::write(&p, good.replacen(from, to, 1)).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_exobench"))
            .args([
                "drive",
                "--device",
                "ros2",
                "--no-panel",
                "--duration",
                "1",
                "--testbed",
            ])
            .arg(&p)
            .arg("--record")
            .arg(dir.path().join("never.mcap"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{field}: {err}");
        assert!(err.contains(field) && err.contains(want), "{field}: {err}");
        assert!(err.contains("bad.yaml"), "{err}");
        assert!(!dir.path().join("never.mcap").exists(), "{field}");
    }
    // The domain: from the environment, checked.
    let out = Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args([
            "live",
            "--ros2",
            "--idle-timeout",
            "0.1",
            "--no-panel",
            "--testbed",
        ])
        .arg(testbed())
        .arg("--record")
        .arg(dir.path().join("x.mcap"))
        .env("ROS_DOMAIN_ID", "250")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("ROS 2 domain 250"), "{err}");
}

/// `drive --device ros2`, armed, killed with SIGKILL mid-session: its
/// guardian publishes zero torque on the command topic within 100 ms, so
/// the lab's last command is zero; the recording left behind salvages and
/// ingests.
#[test]
fn a_session_killed_mid_command_leaves_zero_torque_behind() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 8);
    let tb = ros2_testbed(dir.path(), 9);
    let rec = dir.path().join("drive.mcap");
    let got = dir.path().join("commands.json");
    let peer = command_peer(&domain, &walk, &got)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut session = domain
        .command(env!("CARGO_BIN_EXE_exobench"))
        .args([
            "drive",
            "--device",
            "ros2",
            "--no-panel",
            "--arm",
            "--duration",
            "8",
        ])
        .arg("--testbed")
        .arg(&tb)
        .arg("--record")
        .arg(&rec)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Commands flow a second or two after the start (discovery, the first
    // state); kill it well into them.
    std::thread::sleep(std::time::Duration::from_secs(5));
    session.kill().unwrap();
    let killed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    let out = session.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let peer = peer.wait_with_output().unwrap();
    assert!(
        peer.status.success(),
        "peer: {}",
        String::from_utf8_lossy(&peer.stderr)
    );
    let (_, cmds) = received(&got);
    let before: Vec<&(f64, Vec<f64>)> = cmds.iter().filter(|(t, _)| *t < killed).collect();
    assert!(
        before.len() > 100 && before.iter().any(|(_, d)| d.iter().any(|x| x.abs() > 0.5)),
        "{} commands before the kill: {err}",
        before.len()
    );
    let (t_last, last) = cmds.last().unwrap();
    assert!(last.iter().all(|x| *x == 0.0), "the last command {last:?}");
    let zero_at = cmds
        .iter()
        .filter(|(t, d)| *t >= killed && d.iter().all(|x| *x == 0.0))
        .map(|(t, _)| *t)
        .next()
        .expect("a zero command after the kill");
    assert!(
        zero_at - killed < 0.1,
        "zero {:.3} s after the kill",
        zero_at - killed
    );
    assert!(
        *t_last - killed < 0.5,
        "commands went on {:.3} s",
        t_last - killed
    );
    // The recording is left as a `.partial`; salvaged, it ingests.
    let partial = dir.path().join("drive.mcap.partial");
    assert!(partial.is_file(), "no {}", partial.display());
    let std_dir = dir.path().join("std");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["ingest", "--salvage"])
        .arg(&partial)
        .arg("--out")
        .arg(&std_dir)
        .arg("--testbed")
        .arg(&tb)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_dir(&std_dir).unwrap().count() > 0);
}

/// A command's extra arguments, and environment variables.
type Args = &'static [&'static str];
type Env = &'static [(&'static str, &'static str)];

/// The network DDS keeps to: `--ros2-interface lo`, and ROS 2's LOCALHOST
/// discovery range, each still find the lab's nodes on this host, and
/// score.
#[test]
fn the_ros2_network_named_or_localhost_still_finds_the_lab_on_this_host() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 3);
    let tb = testbed();
    let cases: [(Args, Env); 2] = [
        (&["--ros2-interface", "lo"], &[]),
        (&[], &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")]),
    ];
    for (k, (extra, env)) in cases.iter().enumerate() {
        let rec = dir.path().join(format!("net{k}.mcap"));
        let mut args = vec![
            "--testbed",
            tb.to_str().unwrap(),
            "--record",
            rec.to_str().unwrap(),
            "--idle-timeout",
            "2",
            "--no-panel",
            "--domain",
            "5",
        ];
        args.extend_from_slice(extra);
        let live = domain.live_with(&args, env);
        let peer = domain.publish(&walk, &["--domain", "5"]);
        assert!(
            peer.status.success(),
            "{}",
            String::from_utf8_lossy(&peer.stderr)
        );
        let (code, _out, err) = live.wait(Duration::from_secs(60));
        assert_eq!(code, Some(0), "{extra:?} {env:?}: {err}");
        let scored = err
            .lines()
            .find(|l| l.contains("grid points scored"))
            .unwrap_or_else(|| panic!("{err}"));
        assert!(
            count(scored, "grid points") >= 250.0,
            "{extra:?} {env:?}: {scored}"
        );
    }
}

/// A network interface that is not here, and ROS 2's discovery range OFF
/// (exobench finds its peers only by discovery), are refused before any
/// DDS traffic, naming them (exit 2).
#[test]
fn a_ros2_network_that_cannot_be_used_is_refused_naming_it() {
    let dir = super::common::tmp();
    let rec = dir.path().join("x.mcap");
    let tb = testbed();
    let cases: [(Args, Env, &str); 3] = [
        (
            &["--ros2-interface", "exb_none0"],
            &[],
            "the ROS 2 interface `exb_none0`: no such network interface here",
        ),
        (
            &[],
            &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")],
            "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF",
        ),
        (
            &[],
            &[("ROS_AUTOMATIC_DISCOVERY_RANGE", "NEARBY")],
            "ROS_AUTOMATIC_DISCOVERY_RANGE `NEARBY`",
        ),
    ];
    for (extra, env, want) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_exobench"))
            .args(["live", "--ros2", "--no-panel", "--testbed"])
            .arg(&tb)
            .arg("--record")
            .arg(&rec)
            .args(extra)
            .envs(env.iter().copied())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{want}: {err}");
        assert!(err.contains(want), "wanted `{want}` in {err}");
        assert!(!rec.exists());
    }
}

/// A lab whose cuff and torque nodes are down: only the joint states and
/// the insoles come (φ̂ is exobench's, from a regression). The cuffs are
/// left out of the grid after 2 s; the interaction force is not scored,
/// and says which topic it lacked; the phase indicators are scored, and
/// the exit is 0. Ingested and scored offline, the recording leaves the
/// same out and scores the same.
#[test]
fn with_only_joint_states_and_insoles_the_phase_indicators_are_scored() {
    let _one = SESSIONS.lock().unwrap_or_else(|e| e.into_inner());
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = super::common::tmp();
    let walk = walk(dir.path(), 6);
    let model = linear_model(dir.path(), &walk);
    let rec = dir.path().join("live.mcap");
    let scores = dir.path().join("live_pi");
    let live = domain.watch(
        &rec,
        &[
            "--scores",
            scores.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
        ],
    );
    let down = "/cuff/l_thigh,/cuff/l_shin,/cuff/r_thigh,/cuff/r_shin,/exo/torque_command";
    let peer = domain.publish(&walk, &["--skip-phase", "--skip", down]);
    assert!(peer.status.success(), "{peer:?}");
    let (code, _, err) = live.wait(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("live: channel wrench_l_thigh.force_x (/cuff/l_thigh) left out of the grid: none of its messages came"),
        "{err}"
    );
    let said = err
        .lines()
        .find(|l| l.starts_with("live: pi_interaction_force not scored: "))
        .unwrap_or_else(|| panic!("{err}"));
    assert!(said.contains("no /cuff/l_thigh message in "), "{said}");
    let scored = err
        .lines()
        .find(|l| l.contains("grid points scored"))
        .unwrap();
    assert!(count(scored, "grid points") >= 300.0, "{scored}");
    let files: Vec<String> = walkdir(&scores)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for pi in [
        "phase_accuracy",
        "phase_rmse",
        "monotonicity",
        "phase_confusion",
    ] {
        assert!(files.iter().any(|f| f.contains(pi)), "no {pi} in {files:?}");
    }
    assert!(
        !files.iter().any(|f| f.contains("interaction_force")),
        "{files:?}"
    );
    // The recording, ingested with the same testbed, leaves the cuffs and
    // the torques out too, and scores the same.
    let (compared, said) = same_scores_offline(dir.path(), &testbed(), &rec, &scores);
    let said = said
        .lines()
        .find(|l| l.contains(": left out "))
        .unwrap_or_else(|| panic!("{said}"));
    assert!(
        said.contains("live.mcap: left out wrench_l_thigh, wrench_l_shin, wrench_r_thigh, wrench_r_shin, jointTorques.l_hip_y_cmd"),
        "{said}"
    );
    assert_eq!(
        compared,
        [
            "pi_monotonicity",
            "pi_phase_accuracy",
            "pi_phase_confusion",
            "pi_phase_over_time",
            "pi_phase_rmse"
        ]
    );
}
