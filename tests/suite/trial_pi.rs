//! The trial PIs: golden values computed independently
//! (`tests/data/trial_pi_small/generate.py`), batch equals streamed sample
//! by sample, the published LDLJ reference values, and the definitions.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exobench::names::pi as pin;
use exobench::pi::definition::{build, load_definitions, Definition, Param, TrialIndicator};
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
    let built_in = exobench::pi::definition::embedded_definitions().unwrap();
    assert_eq!(
        folder.keys().collect::<Vec<_>>(),
        built_in.keys().collect::<Vec<_>>()
    );
    for (id, d) in &folder {
        let mut b = built_in[id].clone();
        b.path = d.path.clone();
        assert_eq!(&b, d, "{id}");
    }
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
