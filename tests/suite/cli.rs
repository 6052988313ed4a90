//! The binary, run as a user would.

use std::process::Command;

use exobench::pi::{PiFile, PiValue};

use super::common::{assert_close, shared_data, tmp, write};

fn exobench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_exobench"))
}

#[test]
fn pi_command_follows_the_eurobench_convention() {
    let Some(data) = shared_data() else { return };
    let input = data.join("eurobench/rrd_pi_slope/test/input");
    let out = tmp();
    // Inputs first (several, as run_pi gets them), the output folder last.
    let st = exobench()
        .arg("pi")
        .arg("pi_gait_phase_duration")
        .arg(input.join("subject_00_cond_5_run_00_gaitEvents.yaml"))
        .arg(input.join("subject_00_cond_5_run_00_jointAngles.csv"))
        .arg(out.path())
        .status()
        .unwrap();
    assert!(st.success());
    let got = PiFile::read(&out.path().join("pi_gait_phase_duration.yaml")).unwrap();
    let want =
        PiFile::read(&data.join("eurobench/rrd_pi_slope/test/output/pi_gait_phase_duration.yaml"))
            .unwrap();
    match (got.value, want.value) {
        (PiValue::Vector(g), PiValue::Vector(w)) => {
            for ((l, a), b) in g.label.iter().zip(&g.value).zip(&w.value) {
                assert_close(*a, *b, 0.1, l);
            }
        }
        other => panic!("{other:?}"),
    }
    for name in ["pi_cadence", "pi_stride_time"] {
        let st = exobench()
            .args(["pi", name])
            .arg(input.join("subject_00_cond_5_run_00_gaitEvents.yaml"))
            .arg(out.path())
            .status()
            .unwrap();
        assert!(st.success());
        PiFile::read(&out.path().join(format!("{name}.yaml"))).unwrap();
    }
}

#[test]
fn pi_command_errors_are_clear() {
    let dir = tmp();
    let bad = write(
        dir.path(),
        "subject_01_gaitEvents.yaml",
        "l_heel_strike: [2, 1]\n",
    );
    let o = exobench()
        .args(["pi", "pi_cadence"])
        .arg(&bad)
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    // 1: an error (2 is for usage errors).
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("subject_01_gaitEvents.yaml")
            && err.contains("l_heel_strike")
            && err.contains("record 1"),
        "{err}"
    );
    assert!(!dir.path().join("out").exists(), "no output on error");
    let o = exobench()
        .args(["pi", "pi_unknown"])
        .arg(&bad)
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("pi_gait_phase_duration"));
    // A file that is not there: named, with the system's reason said once.
    let missing = dir.path().join("subject_02_gaitEvents.yaml");
    let o = exobench()
        .args(["pi", "pi_cadence"])
        .arg(&missing)
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    let os = err.split(": ").filter(|p| p.contains("os error")).count();
    assert!(
        err.contains("subject_02_gaitEvents.yaml") && os == 1,
        "{err}"
    );
}

#[test]
fn check_command_reports_and_fails_on_errors() {
    let dir = tmp();
    write(dir.path(), "subject_01_cond_01_run_01_jointAngles.csv", "time;l_hip_y;l_knee_y;l_ankle_y;r_hip_y;r_knee_y;r_ankle_y\n0;1;2;3;4;5;6\n0.01;1;2;3;4;5;6\n0.02;1;2;3;4;5;6\n");
    write(
        dir.path(),
        "subject_01_cond_01_run_01_gaitEvents.yaml",
        "l_heel_strike: [0.005]\nr_heel_strike: []\n",
    );
    let o = exobench().arg("check").arg(dir.path()).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    assert!(
        out.contains("jointAngles, 3 samples at 100.000 Hz") && out.contains("left 1 heel strikes"),
        "{out}"
    );
    assert!(out.contains("2 valid, 0 with errors"), "{out}");

    write(
        dir.path(),
        "subject_01_cond_01_run_01_gaitEvents.yaml",
        "l_heel_strike: [0.5]\n",
    );
    let o = exobench().arg("check").arg(dir.path()).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains("ERROR") && out.contains("outside the recording"),
        "{out}"
    );
}

/// A gait-like trial as EUROBENCH files: 20 s at 100 Hz, a 1 Hz cycle,
/// each foot down 60 % of it (the right half a cycle later).
fn gait_trial(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let mut csv = String::from("time;l_hip_y;l_knee_y;l_ankle_y;r_hip_y;r_knee_y;r_ankle_y\n");
    let leg = |p: f64| {
        let w = std::f64::consts::TAU * p;
        [
            10.0 + 20.0 * w.cos(),
            5.0 + 30.0 * (w - 4.0).sin().max(0.0),
            -5.0 + 10.0 * (w + 0.6).sin(),
        ]
    };
    for i in 0..2000 {
        let t = i as f64 / 100.0;
        let (l, r) = (leg(t.fract()), leg((t + 0.5).fract()));
        csv.push_str(&format!(
            "{t};{};{};{};{};{};{}\n",
            l[0], l[1], l[2], r[0], r[1], r[2]
        ));
    }
    let mut ev = String::new();
    for (key, off) in [
        ("l_heel_strike", 0.0),
        ("l_toe_off", 0.6),
        ("r_heel_strike", 0.5),
        ("r_toe_off", 1.1),
    ] {
        let times: Vec<String> = (0..19).map(|c| format!("{}", c as f64 + off)).collect();
        ev.push_str(&format!("{key}: [{}]\n", times.join(", ")));
    }
    (
        write(dir, "subject_01_cond_01_run_01_jointAngles.csv", &csv),
        write(dir, "subject_01_cond_01_run_01_gaitEvents.yaml", &ev),
    )
}

/// `exobench cv --estimator linear --json` on these trials; its JSON.
fn cv_json(trials: &[(&std::path::PathBuf, &std::path::PathBuf)]) -> serde_json::Value {
    let mut cmd = exobench();
    cmd.args(["cv", "--estimator", "linear", "--json"]);
    for (angles, events) in trials {
        cmd.arg("--angles").arg(angles).arg("--events").arg(events);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn cv_prints_json_and_train_writes_a_model_file() {
    let dir = tmp();
    let (angles, events) = gait_trial(dir.path());
    let v = cv_json(&[(&angles, &events)]);
    assert_eq!(v["estimator"], "linear");
    assert_eq!(v["folds"].as_array().unwrap().len(), 5);
    let acc = v["mean"]["accuracy"].as_f64().unwrap();
    assert!(
        (0.0..=1.0).contains(&acc) && v["mean"]["rmse"].as_f64().unwrap() > 0.0,
        "{v}"
    );
    assert!(v["folds"][0]["train_seconds"].as_f64().is_some());

    // Two subjects (here the same trial twice): per-subject reports, mean and sd over subjects.
    let o = cv_json(&[(&angles, &events), (&angles, &events)]);
    assert_eq!(o["subjects"].as_array().unwrap().len(), 2);
    assert_eq!(o["mean"]["accuracy"], v["mean"]["accuracy"]);
    assert_eq!(o["sd"]["rmse"].as_f64(), Some(0.0));

    let model = dir.path().join("models/mlp.json");
    let out = exobench()
        .args(["train", "--estimator", "mlp", "--angles"])
        .arg(&angles)
        .arg("--events")
        .arg(&events)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let f = exobench::estimate::file::ModelFile::read(&model).unwrap();
    assert_eq!(f.params.kind(), exobench::estimate::Kind::Mlp);
    assert_eq!(f.inputs[0], "l_hip_y");
    use exobench::estimate::PhaseModel;
    assert!(f
        .model
        .predict(&[10.0, 5.0, -5.0, -10.0, 20.0, 0.0])
        .is_finite());

    // A file that is not a model names itself and the field.
    let bad = write(dir.path(), "bad.json", "{\"format\": \"something-else\"}");
    let e = exobench::estimate::file::ModelFile::read(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.json") && e.contains("format"), "{e}");

    // A weight removed by hand is caught on reading, with the field.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    v["model"]["net"]["w"].as_array_mut().unwrap().pop();
    let cut = write(dir.path(), "cut.json", &v.to_string());
    let e = exobench::estimate::file::ModelFile::read(&cut)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cut.json") && e.contains("model.net.w"), "{e}");
}

#[test]
fn exit_statuses_say_ok_error_usage() {
    let ok = exobench().arg("--version").output().unwrap();
    assert_eq!(ok.status.code(), Some(0));
    // A usage error is clap's: 2.
    let usage = exobench().args(["batch"]).output().unwrap();
    assert_eq!(usage.status.code(), Some(2));
    let usage = exobench().args(["no-such-command"]).output().unwrap();
    assert_eq!(usage.status.code(), Some(2));
    // An error: 1 (a batch whose root is not there could not run at all).
    let dir = tmp();
    let err = exobench()
        .arg("batch")
        .arg(dir.path().join("absent"))
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(
        err.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&err.stderr)
    );
    // The site's options: pseudonyms only with a site, no site of a shard.
    let root = dir.path().join("root");
    std::fs::create_dir_all(&root).unwrap();
    for args in [
        vec!["--pseudonymize"],
        vec!["--site", "s", "--shard", "0/2"],
    ] {
        let usage = exobench()
            .arg("batch")
            .arg(&root)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(usage.status.code(), Some(2), "{args:?}");
    }
    let err = exobench().arg("site").arg(&root).output().unwrap();
    assert_eq!(err.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&err.stderr).contains("not a batch's output folder"));
    // An empty batch still has a site.
    let out = dir.path().join("out");
    let site = dir.path().join("site");
    let ok = exobench()
        .arg("batch")
        .arg(&root)
        .arg("--out")
        .arg(&out)
        .arg("--site")
        .arg(&site)
        .output()
        .unwrap();
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(std::fs::read_to_string(site.join("index.html"))
        .unwrap()
        .contains("0 boards, 0 submissions"));
}
