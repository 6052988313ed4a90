use exobench::config::protocol::ControllerKind;
use exobench::config::protocol::{Protocol, SpeedProfile, Terrain};
use std::path::PathBuf;

use super::common::{tmp, write};

fn load() -> Protocol {
    Protocol::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("protocols/exosmooth.yaml"))
        .unwrap()
}

#[test]
fn the_reference_protocol() {
    let p = load();
    assert_eq!(p.subjects, 15);
    assert_eq!(p.trials.len(), 10);
    assert_eq!(
        p.trials[0].speeds_kmh,
        vec![1.0, 2.0, 3.0, 3.5, 3.0, 2.0, 1.0]
    );
    assert_eq!(p.controller_of(&p.trials[0]).kind, ControllerKind::None);
    let kinds: Vec<_> = p.trials[1..]
        .iter()
        .map(|t| (p.controller_of(t).kind, t.terrain))
        .collect();
    for k in [
        ControllerKind::Fsm,
        ControllerKind::Sfsm,
        ControllerKind::Blend,
    ] {
        assert_eq!(kinds.iter().filter(|(c, _)| *c == k).count(), 3);
        assert!(kinds.contains(&(k, Terrain::Overground)));
    }
}

#[test]
fn speed_profiles() {
    let cal = SpeedProfile::treadmill(&[1.0, 2.0, 3.0, 3.5, 3.0, 2.0, 1.0], 30.0, 2.0);
    assert_eq!(cal.duration(), 210.0);
    assert!((cal.speed(15.0) - 1.0 / 3.6).abs() < 1e-12);
    assert!(
        (cal.speed(31.0) - 1.5 / 3.6).abs() < 1e-12,
        "half way through the 2 s ramp"
    );
    assert!((cal.speed(45.0) - 2.0 / 3.6).abs() < 1e-12);
    let og = SpeedProfile::overground(7.0, 3.0, 1.5);
    let n = 100_000;
    let dt = og.duration() / n as f64;
    let dist: f64 = (0..n).map(|i| og.speed((i as f64 + 0.5) * dt) * dt).sum();
    assert!((dist - 7.0).abs() < 1e-3, "{dist} m");
    assert_eq!(og.speed(0.0), 0.0);
    assert!(og.speed(og.duration()).abs() < 1e-12);
    assert!((og.speed(og.duration() / 2.0) - 3.0 / 3.6).abs() < 1e-12);
}

#[test]
fn bad_protocols_name_the_key() {
    let dir = tmp();
    let base = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("protocols/exosmooth.yaml"),
    )
    .unwrap();
    for (text, key) in [
        (
            base.replace(
                "controller: fsm, terrain: treadmill, speeds_kmh: [1]",
                "controller: pid, terrain: treadmill, speeds_kmh: [1]",
            ),
            "trials[1].controller",
        ),
        (
            base.replace(
                "speeds_kmh: [3.5], segment_s: 30 }\n  - { id: fsm_overground",
                "speeds_kmh: [35], segment_s: 30 }\n  - { id: fsm_overground",
            ),
            "trials[2].speeds_kmh[0]",
        ),
        (
            base.replace("time_constant_s: 0.08", "time_constant_s: 0.08, tau: 1"),
            "tau",
        ),
        (
            base.replace(
                "distance_m: 7 }\n  - { id: sfsm_1kmh",
                "}\n  - { id: sfsm_1kmh",
            ),
            "trials[3].distance_m",
        ),
        (
            base.replace("  controller: blend\n", "  controller: pid\n"),
            "online[0].controller",
        ),
        (
            base.replace("  assisted_s: 300", "  assisted_s: -3"),
            "online[0].assisted_s",
        ),
        (
            base.replace("against: warm_start_driving", "against: nowhere"),
            "online[2].against",
        ),
        (
            base.replace("id: transition_aware", "id: warm_start_driving"),
            "online[2].id",
        ),
        (
            base.replace("  also_in_the_loop: [mlp]\n", ""),
            "online[1].start",
        ),
        (
            base.replace(
                "      objective: { kind: transitions",
                "      mode: { kind: lm, epochs: 2 }\n      objective: { kind: transitions",
            ),
            "online[2].training.objective",
        ),
        (
            base.replace("window_s: 0.15 }", "window_s: 20 }"),
            "online[2].training.objective.window_s",
        ),
        (
            base.replace("      fsm_1kmh: { rmse", "      fsm_2kmh: { rmse"),
            "published.closed_loop.trials.fsm_2kmh",
        ),
        (
            base.replace("session: as_published", "session: nope"),
            "published.online.session",
        ),
        (
            base.replace("also_in_the_loop: [mlp]", "also_in_the_loop: [linear]"),
            "calibration.also_in_the_loop",
        ),
        (
            base.replace("{ synchronous: true }", "{ synchronous: true, rate: 3 }"),
            "rate",
        ),
        (
            base.replace("    against: mlp\n", "    against: svm\n"),
            "svm",
        ),
        (
            base.replace("    accuracy: 2.5\n", ""),
            "calibration.non_inferiority",
        ),
        (
            base.replace("    accuracy: 2.5\n", "    accuracy: 250\n"),
            "calibration.non_inferiority.accuracy",
        ),
        (
            base.replace(
                "  estimators: [linear, mlp, mlp-class]",
                "  estimators: [mlp, mlp-class]",
            ),
            "calibration.non_inferiority.estimator",
        ),
    ] {
        assert_ne!(text, base);
        let p = write(dir.path(), "p.yaml", &text);
        let e = Protocol::load(&p).unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
}

/// The published figures are data in the protocol, each citing the paper's
/// table or figure label, and they are those of `../shared/reference`.
#[test]
fn the_published_figures_are_the_reference_s_with_their_labels() {
    use exobench::config::protocol::EstimatorKind as K;
    let p = load();
    assert_eq!(
        p.calibration.estimators,
        vec![K::Linear, K::Mlp, K::MlpClass]
    );
    // The reference's table "OnlineLin" ran the linear regression in the loop.
    assert_eq!(p.calibration.in_the_loop, K::Linear);
    assert_eq!(p.calibration.also_in_the_loop, vec![K::Mlp]);
    let published = p.published.expect("published figures");
    let cv = published.cross_validation.unwrap();
    assert!(cv.cite.contains("\"tab:my-table\""), "{}", cv.cite);
    assert_eq!(cv.rmse[&K::Linear], 0.51);
    assert_eq!(cv.rmse[&K::Mlp], 0.37);
    assert_eq!(cv.rmse[&K::MlpClass], 0.75);
    assert_eq!(cv.accuracy[&K::Linear], 82.56);
    assert_eq!(cv.accuracy[&K::Mlp], 84.57);
    assert_eq!(cv.accuracy[&K::MlpClass], 87.04);
    let mono = published.monotonicity.unwrap();
    assert!(mono.cite.contains("\"monotone\""), "{}", mono.cite);
    assert_eq!(mono.value[&K::Linear], 0.0491);
    assert_eq!(mono.value[&K::Mlp], 0.0042);
    let cl = published.closed_loop.as_ref().unwrap();
    assert!(cl.cite.contains("\"OnlineLin\""), "{}", cl.cite);
    assert_eq!(cl.estimator, K::Linear);
    assert_eq!((cl.training.rmse, cl.training.accuracy), (0.44, 83.51));
    assert_eq!(cl.trials.len(), 9);
    let online = published.online.as_ref().unwrap();
    assert!(online.cite.contains("PerformanceTEMP") && online.cite.contains("RMSETEMP"));
    assert_eq!(
        (
            online.windowed_accuracy,
            online.after_s,
            online.offline_accuracy_at_most
        ),
        (87.0, 10.0, 80.0)
    );
    // The reference's session as the paper describes it.
    let o = p.online.iter().find(|o| o.id == online.session).unwrap();
    assert!(!o.beyond_the_paper && !o.drives);
    assert_eq!(o.start, exobench::config::protocol::OnlineStart::Random);
    assert_eq!(
        (o.speed_kmh, o.unassisted_s, o.assisted_s),
        (3.5, 300.0, 300.0)
    );
    assert_eq!((o.training.period_s, o.training.epochs), (20.0, 1));
    assert_eq!(
        o.training.mode,
        exobench::config::protocol::OnlineMode::Sequential
    );
    assert!(p
        .online
        .iter()
        .filter(|s| s.id != o.id)
        .all(|s| s.beyond_the_paper));
    // Every cell is the paper's own: its LaTeX table, where it is at hand.
    let tex =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/exosmooth_paper.tex");
    match std::fs::read_to_string(&tex) {
        Ok(text) => {
            let table = &text[..text.find("\\label{OnlineLin}").expect("the table's label")];
            let table = &table[table.rfind("\\begin{tabular}").unwrap()..];
            let cells: Vec<Vec<String>> = table
                .lines()
                .filter(|l| l.contains('&') && l.contains("\\hline"))
                .map(|l| {
                    // Letters, digits and points only: no `\%`, `*`, `\\`.
                    l.split('&')
                        .map(|c| {
                            c.replace("\\hline", "")
                                .chars()
                                .filter(|ch| ch.is_ascii_alphanumeric() || *ch == '.')
                                .collect()
                        })
                        .collect()
                })
                .collect();
            let training = cells.iter().find(|c| c[0] == "Training").unwrap();
            assert_eq!(training[2].parse::<f64>().unwrap(), cl.training.rmse);
            assert_eq!(training[3].parse::<f64>().unwrap(), cl.training.accuracy);
            for (id, c) in &cl.trials {
                let (ctl, speed) = id.split_once('_').unwrap();
                let speed = match speed {
                    "overground" => "free".to_owned(),
                    s => s.trim_end_matches("kmh").to_owned(),
                };
                let row = cells
                    .iter()
                    .find(|r| r[0].eq_ignore_ascii_case(ctl) && r[1] == speed)
                    .unwrap_or_else(|| panic!("{id} not in the paper's table"));
                assert_eq!(row[2].parse::<f64>().unwrap(), c.rmse, "{id}");
                assert_eq!(row[3].parse::<f64>().unwrap(), c.accuracy, "{id}");
            }
        }
        Err(_) => super::skip::skip(
            &format!(
                "the paper's source ({}), to compare the closed-loop cells",
                tex.display()
            ),
            "only the project's CI and developers have ../shared/reference",
        ),
    }
    // Where the reference is at hand, its README quotes the same labels.
    let readme = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/README.md");
    if let Ok(text) = std::fs::read_to_string(readme) {
        for s in [
            "tab:my-table",
            "0.51",
            "82.56",
            "0.37",
            "84.57",
            "0.75",
            "87.04",
            "monotone",
            "0.0491",
            "0.0042",
        ] {
            assert!(text.contains(s), "{s} not in the reference README");
        }
    }
    // An estimator the code does not know is refused, naming the key.
    let dir = tmp();
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("protocols/exosmooth.yaml"),
    )
    .unwrap()
    .replace("in_the_loop: linear", "in_the_loop: svm");
    let f = write(dir.path(), "p.yaml", &text);
    let e = Protocol::load(&f).unwrap_err().to_string();
    assert!(e.contains("p.yaml") && e.contains("svm"), "{e}");
    // Each estimator once, at least one.
    for list in ["[]", "[mlp, linear, mlp]"] {
        let text = text
            .replace("in_the_loop: svm", "in_the_loop: linear")
            .replace(
                "estimators: [linear, mlp, mlp-class]",
                &format!("estimators: {list}"),
            );
        let f = write(dir.path(), "p.yaml", &text);
        let e = Protocol::load(&f).unwrap_err().to_string();
        assert!(e.contains("calibration.estimators"), "{list}: {e}");
    }
}
