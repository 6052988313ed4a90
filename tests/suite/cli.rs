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
    assert_eq!(o.status.code(), Some(2));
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
