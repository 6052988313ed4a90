use exobench::protocol::ControllerKind;
use exobench::protocol::{Protocol, SpeedProfile, Terrain};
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
            "online.controller",
        ),
        (
            base.replace("  assisted_s: 300", "  assisted_s: -3"),
            "online.assisted_s",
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
    use exobench::protocol::EstimatorKind as K;
    let p = load();
    assert_eq!(
        p.calibration.estimators,
        vec![K::Linear, K::Mlp, K::MlpClass]
    );
    assert_eq!(p.calibration.in_the_loop, K::Mlp);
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
    .replace("in_the_loop: mlp", "in_the_loop: svm");
    let f = write(dir.path(), "p.yaml", &text);
    let e = Protocol::load(&f).unwrap_err().to_string();
    assert!(e.contains("p.yaml") && e.contains("svm"), "{e}");
    // Each estimator once, at least one.
    for list in ["[]", "[mlp, linear, mlp]"] {
        let text = text
            .replace("in_the_loop: svm", "in_the_loop: mlp")
            .replace(
                "estimators: [linear, mlp, mlp-class]",
                &format!("estimators: {list}"),
            );
        let f = write(dir.path(), "p.yaml", &text);
        let e = Protocol::load(&f).unwrap_err().to_string();
        assert!(e.contains("calibration.estimators"), "{list}: {e}");
    }
}
