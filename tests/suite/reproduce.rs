//! `exobench reproduce`, reduced: 2 subjects, short trials, end to end.

use std::path::PathBuf;

use exobench::pi::definition::load_definitions;
use exobench::pi::{PiFile, PiValue};
use exobench::reproduce::{reproduce, ReproduceOptions};

use super::common::tmp;

/// A reduced reproduction into `dir/rep`: `subjects`, 3 folds, trials
/// `scale` times as long as the protocol's.
fn reduced(
    root: &std::path::Path,
    dir: &std::path::Path,
    subjects: u32,
    scale: f64,
) -> ReproduceOptions {
    ReproduceOptions {
        protocol: root.join("protocols/exosmooth.yaml"),
        testbed: root.join("testbeds/wearable_walker_sim.yaml"),
        device: root.join("testbeds/wearable_walker.yaml"),
        out: dir.join("rep"),
        subjects: Some(subjects),
        seed: None,
        workers: 2,
        folds: 3,
        duration_scale: scale,
    }
}

#[test]
fn a_reduced_reproduction_writes_report_pi_files_and_plausible_values() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tmp();
    let opts = reduced(&root, dir.path(), 2, 0.3);
    let defs = load_definitions(&root.join("pi_definitions")).unwrap();
    // A stale run from an earlier, larger reproduction must not be scored.
    let stale = dir.path().join("rep/standardized");
    std::fs::create_dir_all(&stale).unwrap();
    for e in std::fs::read_dir(root.join("tests/data/trial_pi_small/input")).unwrap() {
        let p = e.unwrap().path();
        let name = p
            .file_name()
            .unwrap()
            .to_string_lossy()
            .replace("subject_01", "subject_09");
        std::fs::copy(&p, stale.join(name)).unwrap();
    }
    let s = reproduce(&opts, &defs, &|_, _, _| {}).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.subjects, 2);
    // Three estimators, nine closed-loop trials, seven findings checked;
    // with two subjects the non-inferiority claim has no interval.
    assert_eq!(s.estimators.len(), 3);
    assert_eq!(s.trials.len(), 9);
    assert_eq!(s.checks.len(), 7);
    assert!(s.checks[6].ours.contains("fewer than 3 subjects") && !s.checks[6].holds);
    assert!(s
        .paired
        .iter()
        .all(|p| p.result.is_none() && p.p_holm.is_nan()));
    for e in &s.estimators {
        assert_eq!(e.accuracy.n, 2, "{e:?}");
        assert!((50.0..=100.0).contains(&e.accuracy.mean), "{e:?}");
        assert!((0.0..1.0).contains(&e.rmse.mean), "{e:?}");
        assert!(
            e.monotonicity.mean.is_finite() && e.monotonicity.mean >= 0.0,
            "{e:?}"
        );
    }
    for t in &s.trials {
        assert!((30.0..=100.0).contains(&t.accuracy.mean), "{t:?}");
        assert!(t.peak_rate.mean > 0.0 && t.force_rms.mean > 0.0, "{t:?}");
        assert!(t.ldlj.mean < 0.0, "{t:?}");
    }
    // Switching instantly is rougher than smoothing the switch.
    let fsm = s.trials.iter().find(|t| t.trial == "fsm_3.5kmh").unwrap();
    let sfsm = s.trials.iter().find(|t| t.trial == "sfsm_3.5kmh").unwrap();
    assert!(fsm.peak_rate.mean > sfsm.peak_rate.mean, "{fsm:?} {sfsm:?}");
    // The report holds both tables and every finding.
    let md = std::fs::read_to_string(&s.report).unwrap();
    for needle in [
        "| linear |",
        "| mlp-class |",
        "| blend_overground |",
        "82.56",
        "monotonic",
    ] {
        assert!(md.contains(needle), "report lacks {needle}:\n{md}");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rep/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["trials"].as_array().unwrap().len(), 9);
    // Every run has its PI files; models were written for the driver.
    let runs = std::fs::read_dir(s.scores_dir.join("trials"))
        .unwrap()
        .count();
    assert_eq!(runs, 20);
    let acc = PiFile::read(
        &s.scores_dir
            .join("trials/subject_02_cond_09_run_01/pi_phase_accuracy.yaml"),
    )
    .unwrap();
    match acc.value {
        PiValue::Vector(v) => assert!(v.value.iter().all(|x| x.is_finite())),
        other => panic!("{other:?}"),
    }
    assert!(dir.path().join("rep/models/subject_01_mlp.json").exists());
    // Figures as PNG and SVG, or the report says why there are none.
    match exobench::report::font() {
        Ok(_) => {
            let files = s.figures.as_ref().unwrap();
            assert_eq!(files.len(), 16, "{files:?}");
            for f in files {
                let bytes = std::fs::read(f).unwrap();
                assert!(bytes.len() > 5000, "{} is nearly empty", f.display());
                if f.extension().is_some_and(|e| e == "png") {
                    assert_eq!(&bytes[1..4], b"PNG", "{}", f.display());
                    let name = f.file_name().unwrap().to_string_lossy();
                    assert!(
                        md.contains(&format!("figures/{name}")),
                        "{name} not in the report"
                    );
                } else {
                    assert!(String::from_utf8_lossy(&bytes).contains("<svg"));
                }
            }
        }
        Err(why) => {
            eprintln!("figures skipped: {why}");
            assert!(md.contains("No figures"));
        }
    }
    assert!(s.scores_dir.join("scores.csv").exists());
    // The aggregates, per condition across both subjects.
    for f in [
        "scores.parquet",
        "by_subject.csv",
        "by_subject.parquet",
        "by_condition.parquet",
    ] {
        assert!(s.scores_dir.join(f).exists(), "{f}");
    }
    let by_condition = std::fs::read_to_string(s.scores_dir.join("by_condition.csv")).unwrap();
    assert!(
        by_condition.lines().any(|l| l
            .starts_with("08;blend_1kmh;blend;treadmill;1;pi_phase_accuracy;all;;")
            && l.ends_with(";2")),
        "{}",
        &by_condition[..by_condition.len().min(2000)]
    );
    // Vectors of vectors too: every stride time, per side.
    let table = std::fs::read_to_string(s.scores_dir.join("scores.csv")).unwrap();
    assert!(
        table.contains(";pi_stride_time;left;0;") && table.contains(";pi_stride_time;right;1;"),
        "no stride times in scores.csv"
    );
    // The online session (0.3 × 5 + 5 min): trained, swapped, scored every second.
    let o = s
        .online
        .as_ref()
        .expect("the protocol has an online session");
    assert_eq!(o.unassisted_windowed_accuracy.n, 2);
    assert!(o.cycles >= 3.0, "{o:?}");
    for m in [
        &o.unassisted_windowed_accuracy,
        &o.assisted_windowed_accuracy,
        &o.cumulative_accuracy,
    ] {
        assert!((50.0..=100.0).contains(&m.mean), "{o:?}");
    }
    assert!(md.contains("## Online training"), "{md}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s.scores_dir.join("metadata.json")).unwrap())
            .unwrap();
    assert_eq!(meta["more"]["seed"], s.seed.to_string());
    assert_eq!(meta["more"]["testbed_sha256"].as_str().unwrap().len(), 64);
}

/// A statistic of no values, or a cross-validation whose model diverged, is
/// NaN; `summary.json` and `estimate --json` write it as itself, and it
/// reads back as NaN (JSON's `null` would not).
#[test]
fn nan_and_infinite_statistics_are_written_as_themselves() {
    use exobench::estimate::cv::{CvReport, Mean};
    use exobench::stats::MeanSd;
    let empty = serde_json::to_value(MeanSd::of_finite(&[f64::NAN])).unwrap();
    assert_eq!(empty["mean"], "NaN");
    assert_eq!(empty["sd"], "NaN");
    assert_eq!(empty["n"], 0);
    let r = CvReport {
        estimator: "mlp".into(),
        samples: 0,
        folds: vec![],
        mean: Mean {
            rmse: f64::NAN,
            accuracy: f64::INFINITY,
            train_seconds: f64::NEG_INFINITY,
        },
        confusion: [[0; 3]; 3],
    };
    let text = serde_json::to_string(&r).unwrap();
    assert!(!text.contains("null"), "{text}");
    let back: CvReport = serde_json::from_str(&text).unwrap();
    assert!(back.mean.rmse.is_nan());
    assert_eq!(back.mean.accuracy, f64::INFINITY);
    assert_eq!(back.mean.train_seconds, f64::NEG_INFINITY);
}

/// With 4 subjects, estimators and controllers are compared subject by
/// subject, Holm-adjusted per table, and the protocol's non-inferiority
/// claim is a named check with the paired intervals.
#[test]
fn a_reproduction_compares_estimators_and_controllers_by_subject() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tmp();
    let opts = reduced(&root, dir.path(), 4, 0.2);
    let defs = load_definitions(&root.join("pi_definitions")).unwrap();
    let s = reproduce(&opts, &defs, &|_, _, _| {}).unwrap_or_else(|e| panic!("{e}"));
    let est: Vec<_> = s
        .paired
        .iter()
        .filter(|p| p.table.starts_with("estimators"))
        .collect();
    // 3 estimators: 3 pairs, on RMSE and accuracy.
    assert_eq!(est.len(), 6);
    for p in &s.paired {
        let r = p.result.unwrap_or_else(|| panic!("{p:?}"));
        // 4 subjects (3 when one difference is 0, as accuracies can tie).
        assert!((3..=4).contains(&r.n), "{p:?}");
        assert!(p.p_holm >= r.test.p && p.p_holm <= 1.0, "{p:?}");
        // So few pairs allow no 95 %: the Walsh averages' extremes, at 75 or 87.5 %.
        assert!([0.75, 0.875].contains(&r.ci_level), "{p:?}");
        assert!(r.ci.low <= r.hodges_lehmann && r.hodges_lehmann <= r.ci.high);
    }
    // Controllers only within the same walking: FSM, sFSM, Blend at each of 3.
    let ctl = s.paired.len() - est.len();
    assert_eq!(ctl, 3 * 3 * 4, "3 pairs × 3 walkings × 4 measures");
    assert!(s
        .paired
        .iter()
        .all(|p| p.table.starts_with("estimators")
            || p.a.rsplit('_').next() == p.b.rsplit('_').next()));
    let ni = s
        .checks
        .iter()
        .find(|c| c.claim.contains("non-inferiority"))
        .expect("the protocol's claim is checked");
    assert!(
        ni.ours.contains("linear − mlp") && ni.ours.contains("Hodges–Lehmann"),
        "{ni:?}"
    );
    let report = std::fs::read_to_string(dir.path().join("rep/report.md")).unwrap();
    assert!(report.contains("## Paired comparisons over subjects") && report.contains("p (Holm)"));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rep/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["paired"].as_array().unwrap().len(), s.paired.len());
    assert!(json["paired"][0]["result"]["test"]["method"]
        .as_str()
        .unwrap()
        .contains("Wilcoxon"));
}
