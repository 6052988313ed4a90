//! The trial PIs: golden values computed independently
//! (`tests/data/trial_pi_small/generate.py`), batch equals streamed sample
//! by sample, the published LDLJ reference values, and the definitions.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exobench::config::pi_definition::{load_definitions, Definition, Param};
use exobench::names::pi as pin;
use exobench::pi::registry::{build, TrialIndicator};
use exobench::pi::sample::{read_trial, TrialSample};
use exobench::pi::torque::ldlj;
use exobench::pi::{PiFile, PiValue};

use super::common::{tmp, write};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn definitions() -> BTreeMap<String, Definition> {
    load_definitions(&root().join("pi_definitions")).unwrap_or_else(|e| panic!("{e}"))
}

fn indicator(defs: &BTreeMap<String, Definition>, id: &str) -> TrialIndicator {
    build(&defs[id], &BTreeMap::new(), Path::new("protocol.yaml"))
        .unwrap()
        .unwrap_or_else(|| panic!("{id} is not a trial PI"))
}

fn golden_samples() -> Vec<TrialSample> {
    read_trial(&root().join("tests/data/trial_pi_small/input/subject_01_cond_02_run_01"))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn flat(v: &PiValue) -> (Vec<f64>, Vec<String>) {
    match v {
        PiValue::Scalar(x) => (vec![*x], vec![]),
        PiValue::Vector(v) => (v.value.clone(), v.label.clone()),
        PiValue::Matrix(m) => (
            m.value.iter().flatten().copied().collect(),
            m.row_label.iter().chain(&m.col_label).cloned().collect(),
        ),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn trial_pis_match_the_independent_golden_values() {
    let defs = definitions();
    let samples = golden_samples();
    assert_eq!(samples.len(), 130);
    for id in pin::TRIAL {
        let mut pi = indicator(&defs, id);
        for s in &samples {
            pi.push(s);
        }
        let got = pi.finish();
        let want =
            PiFile::read(&root().join(format!("tests/data/trial_pi_small/expected/{id}.yaml")))
                .unwrap();
        assert_eq!(got.type_name(), want.value.type_name(), "{id}");
        let ((g, gl), (w, wl)) = (flat(&got), flat(&want.value));
        assert_eq!(gl, wl, "{id}: labels");
        assert_eq!(g.len(), w.len(), "{id}: {g:?} vs {w:?}");
        for (k, (a, b)) in g.iter().zip(&w).enumerate() {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "{id} value {k}: {a} vs expected {b}"
            );
        }
    }
}

/// Every prefix: pushing the samples one by one and asking at each step
/// gives what scoring that prefix as a batch gives.
#[test]
fn batch_equals_streamed_sample_by_sample() {
    let defs = definitions();
    let samples = golden_samples();
    for id in pin::TRIAL {
        let mut live = indicator(&defs, id);
        for k in 0..samples.len() {
            live.push(&samples[k]);
            let mut batch = indicator(&defs, id);
            for s in &samples[..=k] {
                batch.push(s);
            }
            // Through the YAML text, so NaN equals NaN.
            let a = PiFile::new(live.finish()).to_yaml();
            let b = PiFile::new(batch.finish()).to_yaml();
            assert_eq!(a, b, "{id} after {} samples", k + 1);
        }
    }
}

#[test]
fn log_dimensionless_jerk_has_its_published_reference_values() {
    // Minimum jerk from 0 to A over D: x = A(10s³ − 15s⁴ + 6s⁵); its
    // speed-based dimensionless jerk D³/v_peak² ∫ x'''² = 720 / 1.875² = 204.8.
    let (d, a, n) = (0.3, 12.0, 3001);
    let t: Vec<f64> = (0..n).map(|i| d * i as f64 / (n - 1) as f64).collect();
    let x: Vec<f64> = t
        .iter()
        .map(|&ti| {
            let s = ti / d;
            a * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5))
        })
        .collect();
    let v = ldlj(&t, &x).unwrap();
    assert!((v + 204.8f64.ln()).abs() < 0.01, "minimum jerk: {v}");
    // Scale-free: another amplitude, the same value.
    let x2: Vec<f64> = x.iter().map(|v| -3.0 * v + 7.0).collect();
    assert!((ldlj(&t, &x2).unwrap() - v).abs() < 1e-9);
    // A step at 100 Hz within ± 0.15 s is far rougher: third differences
    // Δ, −2Δ, Δ, so D³/peak² · Σ x‴² dt = 6 (D/dt)³.
    let ts: Vec<f64> = (0..31).map(|i| i as f64 * 0.01).collect();
    let step: Vec<f64> = (0..31).map(|i| if i < 15 { 0.0 } else { 10.0 }).collect();
    let s = ldlj(&ts, &step).unwrap();
    assert!(
        (s + (6.0f64 * 30.0f64.powi(3)).ln()).abs() < 1e-9,
        "step: {s}"
    );
    // Nothing moves: no value.
    assert_eq!(ldlj(&ts, &[1.0; 31]), None);
}

#[test]
fn every_trial_pi_has_a_definition_that_matches_the_code() {
    let defs = definitions();
    let samples = golden_samples();
    for id in pin::TRIAL {
        let d = &defs[id];
        let mut pi = indicator(&defs, id);
        assert_eq!(pi.name(), id);
        for s in &samples {
            pi.push(s);
        }
        let v = pi.finish();
        assert_eq!(d.output_type, v.type_name(), "{id}");
        match &v {
            PiValue::Vector(x) => assert_eq!(x.label, d.labels, "{id}"),
            PiValue::Matrix(m) => {
                assert_eq!(m.col_label, d.col_labels, "{id}");
                assert_eq!(m.row_label, d.row_labels, "{id}");
            }
            _ => {}
        }
    }
    // The gait PIs are defined too, and are not trial PIs.
    for id in pin::ALL {
        assert!(build(&defs[id], &BTreeMap::new(), Path::new("p.yaml"))
            .unwrap()
            .is_none());
    }
}

#[test]
fn definitions_and_overrides_name_what_is_wrong() {
    let dir = tmp();
    let good =
        std::fs::read_to_string(root().join("pi_definitions/pi_phase_accuracy.yaml")).unwrap();
    let d = dir.path().join("defs");
    std::fs::create_dir(&d).unwrap();
    write(
        &d,
        "pi_phase_accuracy.yaml",
        &format!("{good}colour: blue\n"),
    );
    let e = load_definitions(&d).unwrap_err().to_string();
    assert!(
        e.contains("pi_phase_accuracy.yaml") && e.contains("colour"),
        "{e}"
    );

    // Ranking directions: by label, labels the PI has.
    let defs = load_definitions(&root().join("pi_definitions")).unwrap();
    let jerk = &defs["pi_transition_torque_jerk"];
    use exobench::config::pi_definition::Direction;
    assert_eq!(
        jerk.direction("l_hip", "transition_ldlj"),
        Some(Direction::Higher)
    );
    assert_eq!(jerk.direction("l_hip", "max_step"), Some(Direction::Lower));
    assert_eq!(
        defs["pi_phase_accuracy"].direction("all", ""),
        Some(Direction::Higher)
    );
    assert_eq!(
        defs["pi_phase_confusion"].direction("double", "double"),
        None
    );
    write(
        &d,
        "pi_phase_accuracy.yaml",
        &good.replace("better: higher", "better: { default: higher, alll: lower }"),
    );
    let e = load_definitions(&d).unwrap_err().to_string();
    assert!(
        e.contains("pi_phase_accuracy.yaml") && e.contains("better.alll"),
        "{e}"
    );
    write(
        &d,
        "pi_phase_accuracy.yaml",
        &good.replace("better: higher", "better: sideways"),
    );
    let e = load_definitions(&d).unwrap_err().to_string();
    assert!(e.contains("pi_phase_accuracy.yaml"), "{e}");

    write(
        &d,
        "pi_phase_accuracy.yaml",
        &good.replace("theta: 0.1", "theta_deg: 0.1"),
    );
    let defs = load_definitions(&d).unwrap();
    let e = build(
        &defs["pi_phase_accuracy"],
        &BTreeMap::new(),
        Path::new("p.yaml"),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("pi_phase_accuracy.yaml") && e.contains("parameters.theta"),
        "{e}"
    );

    let defs = definitions();
    let mut o = BTreeMap::new();
    o.insert("thetta".to_string(), Param::Number(0.2));
    let e = build(
        &defs["pi_phase_accuracy"],
        &o,
        Path::new("protocols/mine.yaml"),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("protocols/mine.yaml") && e.contains("thetta"),
        "{e}"
    );
    // A valid override changes the value.
    let mut o = BTreeMap::new();
    o.insert("theta".to_string(), Param::Number(0.9));
    let mut strict = build(&defs["pi_phase_accuracy"], &o, Path::new("p.yaml"))
        .unwrap()
        .unwrap();
    let mut default = indicator(&defs, "pi_phase_accuracy");
    for s in golden_samples() {
        strict.push(&s);
        default.push(&s);
    }
    assert_ne!(strict.finish(), default.finish());
}

#[test]
fn a_run_whose_files_disagree_on_time_names_the_file_and_line() {
    let dir = tmp();
    let src = root().join("tests/data/trial_pi_small/input");
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.path().join(p.file_name().unwrap())).unwrap();
    }
    let f = dir
        .path()
        .join("subject_01_cond_02_run_01_wrench_r_shin.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Drop the sixth data row: the file is one sample short and shifted.
    let cut: Vec<&str> = lines[..6].iter().chain(&lines[7..]).copied().collect();
    std::fs::write(&f, cut.join("\n") + "\n").unwrap();
    let e = read_trial(&dir.path().join("subject_01_cond_02_run_01"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("wrench_r_shin.csv"), "{e}");
}

#[test]
fn built_in_definitions_are_the_folder_s() {
    let folder = definitions();
    let built_in = exobench::config::pi_definition::embedded_definitions().unwrap();
    assert_eq!(
        folder.keys().collect::<Vec<_>>(),
        built_in.keys().collect::<Vec<_>>()
    );
    for (id, d) in &folder {
        let mut b = built_in[id].clone();
        assert!(
            b.path.starts_with("builtin:pi_definitions"),
            "{}",
            b.path.display()
        );
        b.path = d.path.clone();
        assert_eq!(&b, d, "{id}");
    }
    // Their digest is the same: it is of the content, not of the path.
    use exobench::config::pi_definition::definitions_digest;
    assert_eq!(definitions_digest(&folder), definitions_digest(&built_in));
}

#[test]
fn the_score_command_writes_every_pi_of_every_run_and_a_table() {
    let dir = tmp();
    let out = dir.path().join("out");
    let run = |out: &Path| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
            .current_dir(root())
            .arg("score")
            .arg(root().join("tests/data/trial_pi_small/input"))
            .arg("--out")
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        PathBuf::from(String::from_utf8_lossy(&o.stdout).trim())
    };
    let scored = run(&out);
    assert!(
        scored.starts_with(out.join("exosmooth/1.0")),
        "{}",
        scored.display()
    );
    let trial = scored.join("trials/subject_01_cond_02_run_01");
    for id in pin::TRIAL {
        let got = PiFile::read(&trial.join(format!("{id}.yaml"))).unwrap();
        let want =
            PiFile::read(&root().join(format!("tests/data/trial_pi_small/expected/{id}.yaml")))
                .unwrap();
        let ((g, _), (w, _)) = (flat(&got.value), flat(&want.value));
        for (a, b) in g.iter().zip(&w) {
            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{id}: {a} vs {b}");
        }
    }
    // The run has no gait events: no gait PIs, and nothing invented.
    assert!(!trial.join("pi_cadence.yaml").exists());
    let table = std::fs::read_to_string(scored.join("scores.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines[0], "run;subject;condition;pi;row;column;value");
    assert!(
        lines.contains(&"subject_01_cond_02_run_01;01;02;pi_phase_accuracy;all;;82.3076923076923"),
        "{}",
        &table[..400]
    );
    // What was scored, with what, is recorded.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scored.join("metadata.json")).unwrap())
            .unwrap();
    assert_eq!(meta["exobench"], env!("CARGO_PKG_VERSION"));
    assert_eq!(
        meta["inputs_sha256"].as_object().unwrap().len(),
        6,
        "{meta}"
    );
    assert_eq!(meta["protocol"]["id"], "exosmooth");
    assert_eq!(meta["protocol"]["sha256"].as_str().unwrap().len(), 64);
    assert!(meta["pi_definitions"]["ids"].as_array().unwrap().len() >= 10);
    // The same inputs score into the same folder.
    assert_eq!(run(&out), scored);
}

#[test]
fn scores_aggregate_per_subject_then_across_subjects() {
    use exobench::pi::aggregate::Score;
    use exobench::pi::aggregate::{write_aggregates, ConditionInfo};
    use exobench::stats::Stat;
    use polars_io::prelude::{ParquetReader, SerReader};

    let score = |subject: &str, condition: &str, run: u32, row: &str, value: f64| Score {
        run: format!("subject_{subject}_cond_{condition}_run_{run:02}"),
        subject: subject.into(),
        condition: condition.into(),
        pi: "pi_x".into(),
        row: row.into(),
        column: String::new(),
        value,
    };
    // Condition 01: subject 01 has two runs (mean 2), 02 one (4), 03 one (9).
    // Condition 02 (no condition file): one subject.
    let scores = vec![
        score("01", "01", 1, "a", 1.0),
        score("01", "01", 2, "a", 3.0),
        score("02", "01", 1, "a", 4.0),
        score("03", "01", 1, "a", 9.0),
        score("01", "01", 1, "b", 10.0),
        score("01", "02", 1, "a", 7.5),
    ];
    let conds = BTreeMap::from([(
        "01".to_owned(),
        ConditionInfo {
            trial: "fsm_1kmh".into(),
            controller: "fsm".into(),
            terrain: "treadmill".into(),
            speed_kmh: Some(1.0),
        },
    )]);
    let dir = tmp();
    // pi_x declares the mean and the largest value over runs, then the
    // mean, sd and median over subjects: that is what is computed.
    let def = super::common::write(
        dir.path(),
        "pi_x.yaml",
        "id: pi_x\nversion: '1'\ndescription: x\nformula: x\ninputs:\n  - type: phase\n    columns: [phase]\nparameters: {}\n\
         output_type: vector\nunit: '1'\naggregations:\n  run: x\n  runs: [mean, max]\n  \
         subjects: [mean, sd, median]\n",
    );
    let defs = BTreeMap::from([(
        "pi_x".to_owned(),
        exobench::config::pi_definition::Definition::load(&def).unwrap(),
    )]);
    let groups = write_aggregates(&scores, &conds, &defs, dir.path()).unwrap();
    let g = |c: &str, row: &str, st: Stat| {
        groups
            .iter()
            .find(|g| g.condition == c && g.row == row && g.statistic == st)
            .unwrap_or_else(|| panic!("no group {c} {row} {st:?}: {groups:?}"))
    };
    let a = g("01", "a", Stat::Mean);
    assert_eq!(a.info.controller, "fsm");
    assert_eq!(a.info.speed_kmh, Some(1.0));
    assert_eq!(a.subjects, 3);
    // Subjects' values: the mean of their runs, 2, 4 and 9.
    assert!((a.value - 5.0).abs() < 1e-12, "{a:?}");
    let sd = (((2.0f64 - 5.0).powi(2) + 1.0 + 16.0) / 2.0).sqrt();
    assert!((g("01", "a", Stat::Sd).value - sd).abs() < 1e-12);
    assert_eq!(g("01", "a", Stat::Median).value, 4.0);
    let b = g("01", "b", Stat::Mean);
    // One subject: no spread to report (the one MeanSd's rule).
    assert_eq!((b.subjects, b.value), (1, 10.0));
    assert!(g("01", "b", Stat::Sd).value.is_nan());
    let c = g("02", "a", Stat::Mean);
    assert_eq!(c.info, ConditionInfo::default());
    assert_eq!(groups.len(), 9, "3 groups × 3 statistics");

    let by_subject = std::fs::read_to_string(dir.path().join("by_subject.csv")).unwrap();
    let lines: Vec<&str> = by_subject.lines().collect();
    assert_eq!(
        lines[0],
        "condition;trial;controller;terrain;speed_kmh;subject;pi;row;column;statistic;value;runs"
    );
    for line in [
        "01;fsm_1kmh;fsm;treadmill;1;01;pi_x;a;;mean;2;2",
        "01;fsm_1kmh;fsm;treadmill;1;01;pi_x;a;;max;3;2",
    ] {
        assert!(lines.contains(&line), "{line} in {by_subject}");
    }
    let by_condition = std::fs::read_to_string(dir.path().join("by_condition.csv")).unwrap();
    assert!(
        by_condition.contains("\n02;;;;;pi_x;a;;sd;NaN;1\n")
            && by_condition.contains("\n02;;;;;pi_x;a;;mean;7.5;1\n"),
        "{by_condition}"
    );
    // The Parquet tables hold the same numbers.
    let read = |name: &str| {
        let f = std::fs::File::open(dir.path().join(name)).unwrap();
        ParquetReader::new(f).finish().unwrap()
    };
    let tidy = read("scores.parquet");
    assert_eq!(tidy.height(), scores.len());
    let values: Vec<f64> = tidy
        .column("value")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    assert_eq!(values, scores.iter().map(|s| s.value).collect::<Vec<_>>());
    let cond = read("by_condition.parquet");
    assert_eq!(cond.height(), 9);
    assert_eq!(
        cond.column("subjects").unwrap().u32().unwrap().get(0),
        Some(3)
    );
}
