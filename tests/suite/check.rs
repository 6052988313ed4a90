use exobench::check::{check_file, expand, CheckOptions};

use super::common::shared_data;

/// `check` reads every CSV and gait-events file under the EUROBENCH data that
/// holds joint angles, wrenches or gait events, with the right rates and
/// event counts; the two trajectory files whose last row jumps back to 0 are
/// reported as malformed, naming the line.
#[test]
fn checks_all_eurobench_files() {
    let Some(data) = shared_data() else { return };
    let root = data.join("eurobench");
    let files = expand(std::slice::from_ref(&root)).unwrap();
    let opts = CheckOptions::default();
    let mut kinds = std::collections::BTreeMap::new();
    for f in &files {
        let rel = f
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .into_owned();
        match check_file(f, &opts) {
            Ok(r) => {
                *kinds.entry(r.kind.clone()).or_insert(0) += 1;
                let want = [
                    (
                        "rrd_pi_slope/test/input/subject_00_cond_5_run_00_jointAngles.csv",
                        1000.0,
                    ),
                    ("pi_ctag/testdata/input/jointAngles.csv", 50.0),
                    (
                        "pi_octave_csic/tests/data/input/subject_10_trial_01.csv",
                        50.0,
                    ),
                    ("pi_bullet/tests/walking/input/wrench_CrutchLeft.csv", 50.0),
                    (
                        "pi_bullet/tests/walking_complete/input/wrench_ShoulderLeft.csv",
                        120.0,
                    ),
                    // Timestamps rounded to 1 ms: 561 samples over 4.667 s.
                    (
                        "pi_bullet/tests/walking_complete/input/wrench_CrutchRight.csv",
                        120.0,
                    ),
                ];
                if let Some((_, rate)) = want.iter().find(|(p, _)| *p == rel) {
                    let s = r.sampling.expect("a time series");
                    assert!((s.rate_hz - rate).abs() < 0.05, "{rel}: {} Hz", s.rate_hz);
                }
                let events = [
                    ("rrd_pi_slope/test/input/subject_00_cond_5_run_00_gaitEvents.yaml", [(3, 2), (4, 3)]),
                    ("pi_bullet/tests/walking/input/gaitEvents.yaml", [(13, 12), (13, 12)]),
                    ("pi_pepato/test_data/input/subject_0_run_0_gaitEvents_speed2kmh.yaml", [(37, 0), (38, 0)]),
                    ("eb_hum_bench/tests/input/2021_02_19/14/1/gaitEvents.yaml", [(10, 9), (9, 8)]),
                    ("pi_csic_irregular/Margin_Stability_octave/tests/data/input/gaitEvents_plano01.csv", [(3, 2), (3, 2)]),
                ];
                if let Some((_, ev)) = events.iter().find(|(p, _)| *p == rel) {
                    assert_eq!(r.events, Some(*ev), "{rel}");
                }
            }
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    rel.ends_with("COM_plano01.csv")
                        || rel.ends_with("FeetTrajectories_plano01.csv"),
                    "unexpected error: {msg}"
                );
                assert!(
                    msg.contains(":340") && msg.contains("time") && msg.contains("goes back"),
                    "{msg}"
                );
            }
        }
    }
    assert!(
        kinds.get("jointAngles").copied().unwrap_or(0) >= 3,
        "{kinds:?}"
    );
    assert!(
        kinds.get("gaitEvents").copied().unwrap_or(0) >= 8,
        "{kinds:?}"
    );
    assert!(kinds.get("wrench").copied().unwrap_or(0) >= 4, "{kinds:?}");
}
