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
    ] {
        assert_ne!(text, base);
        let p = write(dir.path(), "p.yaml", &text);
        let e = Protocol::load(&p).unwrap_err().to_string();
        assert!(e.contains(key), "{key}: {e}");
    }
}
