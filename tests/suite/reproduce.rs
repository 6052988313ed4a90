//! `exobench reproduce`, reduced: 2 subjects, short trials, end to end.

use std::path::PathBuf;

use exobench::config::pi_definition::load_definitions;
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
    // Three estimators; nine closed-loop trials with the linear regression
    // in the loop (the reference's), nine more with the MLP; twelve findings
    // checked; with two subjects the non-inferiority claim has no interval.
    use exobench::estimate::Kind;
    assert_eq!(s.estimators.len(), 3);
    assert_eq!(s.trials.len(), 18);
    assert!(s.trials[..9].iter().all(|t| t.estimator == Kind::Linear));
    assert!(s.trials[9..].iter().all(|t| t.estimator == Kind::Mlp));
    assert_eq!(
        (
            s.trials[0].condition.as_str(),
            s.trials[9].condition.as_str()
        ),
        ("02", "11")
    );
    let claims: Vec<&str> = s.checks.iter().map(|c| c.claim.as_str()).collect();
    assert_eq!(s.checks.len(), 12, "{claims:#?}");
    for needle in [
        "classifier accuracy above MLP above linear",
        "MLP RMSE below linear",
        "more monotonic",
        "below calibration, cell by cell",
        "sfsm's hardest walking is sfsm_overground",
        "blend's hardest walking is blend_overground",
        "online accuracy above off-line",
        "online RMSE above off-line",
        "neural networks perform better than linear regression",
    ] {
        assert!(
            claims.iter().any(|c| c.contains(needle)),
            "no check {needle}: {claims:#?}"
        );
    }
    // The findings' words come from their templates, every value filled in.
    let unfilled = |t: &str| {
        t.split('{').skip(1).any(|rest| {
            rest.split_once('}').is_some_and(|(name, _)| {
                !name.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c == '_')
            })
        })
    };
    for c in &s.checks {
        for t in [&c.claim, &c.ours, &c.note] {
            assert!(!unfilled(t), "a template's value left out: {t}");
        }
    }
    let force = s
        .checks
        .iter()
        .find(|c| c.claim == "Blend's interaction force below FSM's")
        .unwrap();
    assert!(
        force.ours.starts_with("RMS Blend ") && force.ours.ends_with(" N"),
        "{force:?}"
    );
    let ni = s
        .checks
        .iter()
        .find(|c| c.claim.contains("non-inferiority"))
        .unwrap();
    assert!(ni.ours.contains("fewer than 3 subjects") && !ni.holds);
    assert!(ni.note.contains("the margin: "), "{ni:?}");
    // The training rows: each estimator in the loop on its own data.
    assert_eq!(s.training.len(), 2);
    for t in &s.training {
        assert!((60.0..=100.0).contains(&t.accuracy.mean), "{t:?}");
    }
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
        "| training (whole calibration trial) |",
        "| 83.51 |",
        "| 67.06 |",
        "Table \"OnlineLin\"",
        "### Beyond the paper: the mlp in the loop",
        "### `as_published`",
        "### `transition_aware` (beyond the paper)",
    ] {
        assert!(md.contains(needle), "report lacks {needle}:\n{md}");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rep/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["trials"].as_array().unwrap().len(), 18);
    assert_eq!(json["online"].as_array().unwrap().len(), 3);
    // Every run has its PI files; models were written for the driver.
    let runs = std::fs::read_dir(s.scores_dir.join("trials"))
        .unwrap()
        .count();
    assert_eq!(
        runs,
        2 * 19,
        "per subject: calibration, 9 trials, 9 with the MLP"
    );
    let acc = PiFile::read(
        &s.scores_dir
            .join("trials/subject_02_cond_09_run_01/pi_phase_accuracy.yaml"),
    )
    .unwrap();
    match acc.value {
        PiValue::Vector(v) => assert!(v.value.iter().all(|x| x.is_finite())),
        other => panic!("{other:?}"),
    }
    for m in ["linear", "mlp"] {
        assert!(dir
            .path()
            .join(format!("rep/models/subject_01_{m}.json"))
            .exists());
    }
    // Figures as PNG and SVG, or the report says why there are none.
    match exobench::figure::font() {
        Ok(_) => {
            let drawn = s.figures.as_ref().unwrap();
            assert_eq!(drawn.len(), 8);
            for d in drawn {
                // Named, and described in words in the report, beneath it.
                assert!(!d.title.is_empty() && d.desc.len() > 40, "{d:?}");
                let words = exobench::format::escape::md_cell(&d.desc);
                assert!(md.contains(&words), "{} is not described", d.title);
            }
            let files: Vec<&std::path::PathBuf> = drawn.iter().flat_map(|d| &d.files).collect();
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
            assert!(md.contains("No figures"));
            super::skip::skip(
                &format!("a TrueType font for the figures ({why})"),
                "apt-get install fonts-dejavu-core",
            );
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
    assert!(
        by_condition
            .lines()
            .any(|l| l
                .starts_with("17;blend_1kmh_with_mlp;blend;treadmill;1;pi_phase_accuracy;all;;")),
        "the MLP-in-the-loop trials are their own conditions"
    );
    // Vectors of vectors too: every stride time, per side.
    let table = std::fs::read_to_string(s.scores_dir.join("scores.csv")).unwrap();
    assert!(
        table.contains(";pi_stride_time;left;0;") && table.contains(";pi_stride_time;right;1;"),
        "no stride times in scores.csv"
    );
    // The online sessions (0.3 × 5 + 5 min): trained, swapped, scored every
    // second; the assisted part scored by the indicators.
    assert_eq!(s.online.len(), 3);
    for o in &s.online {
        assert_eq!(o.settled_accuracy.n, 2, "{o:?}");
        assert!(o.cycles >= 3.0, "{o:?}");
        for m in [
            &o.settled_accuracy,
            &o.cumulative_accuracy,
            &o.assisted_accuracy,
        ] {
            assert!((40.0..=100.0).contains(&m.mean), "{o:?}");
        }
        assert!(
            o.peak_rate.mean > 0.0 && o.force_transition.mean > 0.0,
            "{o:?}"
        );
    }
    // The reference's network only observes: the controller ran on the
    // linear regression, so the assisted part's φ̂ is not the network's.
    let published = &s.online[0];
    assert!(!published.drives && published.id == "as_published");
    assert_ne!(
        published.assisted_accuracy.mean, published.network_assisted_accuracy.mean,
        "{published:?}"
    );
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
        // So few pairs allow no exact 95 %: the Walsh averages' extremes, at
        // 75 or 87.5 %; tied differences take the normal approximation's 95 %.
        assert!(
            [0.75, 0.875].contains(&r.ci_level)
                || (r.ci.method.contains("normal") && r.ci_level == 0.95),
            "{p:?}"
        );
        assert!(r.ci.low <= r.hodges_lehmann && r.hodges_lehmann <= r.ci.high);
    }
    // Controllers only within the same walking: FSM, sFSM, Blend at each
    // of 3, with each estimator in the loop.
    let ctl: Vec<_> = s
        .paired
        .iter()
        .filter(|p| p.table.starts_with("controllers"))
        .collect();
    assert_eq!(
        ctl.len(),
        2 * 3 * 3 * 4,
        "2 estimators × 3 pairs × 3 walkings × 4 measures"
    );
    assert!(ctl
        .iter()
        .all(|p| p.a.rsplit('_').next() == p.b.rsplit('_').next()));
    // The future work against the plain MLP, on 5 measures; the reference's
    // online network against the linear regression off-line, on 2.
    let future: Vec<_> = s
        .paired
        .iter()
        .filter(|p| {
            p.table
                .contains("transition_aware against warm_start_driving")
        })
        .collect();
    assert_eq!(future.len(), 5, "{future:?}");
    let offline: Vec<_> = s
        .paired
        .iter()
        .filter(|p| p.table.starts_with("online network (as_published"))
        .collect();
    assert_eq!(offline.len(), 2);
    assert_eq!(offline[0].b, "blend_3.5kmh");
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
    // The same report for a browser: every table, check and figure of the Markdown.
    let html = std::fs::read_to_string(dir.path().join("rep/report.html")).unwrap();
    let md_tables = report.lines().filter(|l| l.starts_with("|---")).count();
    assert!(md_tables >= 5);
    assert_eq!(html.matches("<table>").count(), md_tables);
    let md_rows = report
        .lines()
        .filter(|l| l.starts_with('|') && !l.starts_with("|---"))
        .count();
    assert_eq!(html.matches("<tr>").count(), md_rows);
    for c in &s.checks {
        let claim = c
            .claim
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;");
        assert!(html.contains(&claim), "{claim}");
    }
    let figures = report.matches("![").count();
    assert_eq!(html.matches("<img src=\"figures/").count(), figures);
    assert!(!html.contains("<script>") || html.matches("<script").count() == 1);
    assert!(dir.path().join("rep/style.css").is_file());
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

#[test]
fn a_run_over_seeds_tallies_each_check_from_each_seeds_own_summary() {
    use exobench::reproduce::{reproduce_seeds, seeds_from, SeedsSummary};
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tmp();
    let opts = reduced(&root, dir.path(), 2, 0.2);
    let defs = load_definitions(&root.join("pi_definitions")).unwrap();
    let seeds = seeds_from(7, 2);
    assert_eq!(seeds, [7, 8]);
    let (summary, runs) =
        reproduce_seeds(&opts, &defs, &seeds, &|_, _, _, _| {}).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(summary.seeds, [7, 8]);
    assert_eq!((summary.subjects, summary.folds), (2, 3));
    // Each seed is a reproduction of its own: its folder, its cohort.
    for (s, run) in seeds.iter().zip(&runs) {
        assert_eq!(run.seed, *s);
        let out = dir.path().join(format!("rep/seed_{s}"));
        assert!(out.join("report.md").is_file() && out.join("summary.json").is_file());
        assert!(!out.join("raw").exists() && !out.join("standardized").exists());
    }
    assert_ne!(
        runs[0].estimators[0].rmse.mean,
        runs[1].estimators[0].rmse.mean
    );
    // Every check's verdicts are the seeds' own, in order.
    assert_eq!(summary.checks.len(), runs[0].checks.len());
    for c in &summary.checks {
        let own: Vec<bool> = runs
            .iter()
            .map(|r| {
                r.checks
                    .iter()
                    .find(|k| k.claim == c.claim)
                    .is_some_and(|k| k.holds)
            })
            .collect();
        assert_eq!(c.holds, own, "{}", c.claim);
        assert_eq!(c.holds_on(), own.iter().filter(|h| **h).count());
    }
    // The spread is over the seeds' means.
    for (i, e) in summary.cross_validation.iter().enumerate() {
        let v: Vec<f64> = runs.iter().map(|r| r.estimators[i].accuracy.mean).collect();
        let mean = (v[0] + v[1]) / 2.0;
        assert!((e.accuracy.mean - mean).abs() < 1e-12);
        assert!((e.accuracy.sd - (v[0] - v[1]).abs() / 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(
            (e.accuracy.min, e.accuracy.max),
            (v[0].min(v[1]), v[0].max(v[1]))
        );
    }
    // Both files say the same, and the JSON reads back.
    let json = std::fs::read_to_string(dir.path().join("rep/seeds.json")).unwrap();
    let back: SeedsSummary = serde_json::from_str(&json).unwrap();
    assert_eq!(back, summary);
    let md = std::fs::read_to_string(dir.path().join("rep/seeds.md")).unwrap();
    assert!(md.contains("| finding | 7 | 8 | holds on |"), "{md}");
    for c in &summary.checks {
        assert!(md.contains(&format!("{} of 2 |", c.holds_on())), "{md}");
    }
    // The shipped summary is of 15 subjects: a 2-subject report says so
    // rather than marking its checks with it.
    assert!(runs
        .iter()
        .all(|r| r.checks.iter().all(|c| c.seeds.is_none())));
}

#[test]
fn the_shipped_summary_over_seeds_reads_and_marks_seed_dependent_checks() {
    use exobench::reproduce::{shipped, Check, SeedTally};
    let s = shipped().expect("src/guide/reproduction_seeds.json reads");
    assert!(
        s.seeds.len() >= 6,
        "the shipped summary has {} seeds",
        s.seeds.len()
    );
    assert_eq!(s.subjects, 15);
    for c in &s.checks {
        assert_eq!(c.holds.len(), s.seeds.len(), "{}", c.claim);
    }
    // The reproduction guide shows the shipped table as it is.
    let guide = include_str!("../../src/guide/reproduction.md");
    let table = s.markdown();
    let rows = table.lines().filter(|l| {
        l.starts_with("| ") && !l.starts_with("| finding") && !l.starts_with("| estimator")
    });
    for row in rows {
        assert!(
            guide.contains(row),
            "the reproduction guide lacks the shipped row\n{row}"
        );
    }
    let check = |holds, tally| Check {
        claim: "a claim".into(),
        holds,
        ours: "ours".into(),
        note: String::new(),
        seeds: tally,
    };
    let t = |holds_on| Some(SeedTally { holds_on, of: 6 });
    assert_eq!(check(true, None).line(), "✓ a claim: ours");
    assert_eq!(
        check(true, t(6)).line(),
        "✓ a claim: ours [holds on 6 of 6 seeds]"
    );
    assert_eq!(
        check(true, t(2)).line(),
        "✓ seed-dependent: a claim: ours [holds on 2 of 6 seeds]"
    );
    assert_eq!(
        check(false, t(2)).line(),
        "✗ a claim: ours [holds on 2 of 6 seeds]"
    );
}
