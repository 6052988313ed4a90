//! The PI definitions in `pi_definitions/` describe the PIs the code computes.

use exobench::format::yaml::Yaml;
use exobench::format::GaitEvents;
use exobench::names::pi as pin;
use exobench::pi::gait::{gait_pi, Pairing};
use std::path::PathBuf;

#[test]
fn every_gait_pi_has_a_definition_that_matches_the_code() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("pi_definitions");
    let ev = GaitEvents {
        l_heel_strike: vec![0.0, 1.0],
        r_heel_strike: vec![0.5, 1.5],
        ..GaitEvents::default()
    };
    for name in pin::ALL {
        let p = dir.join(format!("{name}.yaml"));
        let doc = Yaml::read(&p).unwrap_or_else(|e| panic!("{e}"));
        let field = |k: &str| {
            doc.get(k)
                .and_then(Yaml::as_text)
                .unwrap_or_else(|| panic!("{}: no `{k}`", p.display()))
        };
        assert_eq!(field("id"), name);
        let computed = gait_pi(name, &ev, Pairing::Upstream).unwrap();
        assert_eq!(field("output_type"), computed.type_name(), "{name}");
        for k in ["version", "description", "formula", "unit"] {
            assert!(!field(k).is_empty(), "{name}: empty `{k}`");
        }
    }
}

/// The aggregation a definition declares is a list of known statistics,
/// led by a level; anything else is refused with the file and field.
#[test]
fn a_definition_s_aggregation_is_checked_when_it_loads() {
    let dir = super::common::tmp();
    let text = |runs: &str| {
        format!(
            "id: pi_y\nversion: '1'\ndescription: y\nformula: y\ninputs:\n  - type: phase\n    columns: [phase]\nparameters: {{}}\n\
             output_type: scalar\nunit: '1'\naggregations:\n  run: y\n  runs: {runs}\n  subjects: [mean]\n"
        )
    };
    for (runs, why) in [
        ("[]", "at least one statistic"),
        ("[sd, mean]", "not sd"),
        ("[count]", "not count"),
        ("[mean, mean]", "named twice"),
        ("[average]", "average"),
        ("mean and sd over runs", "expected sequence"),
    ] {
        let p = super::common::write(dir.path(), "pi_y.yaml", &text(runs));
        let e = exobench::config::pi_definition::Definition::load(&p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pi_y.yaml") && e.contains(why), "{runs}: {e}");
    }
    for runs in ["[median, sd, count]", "[sum]", "[max, min]"] {
        let p = super::common::write(dir.path(), "pi_y.yaml", &text(runs));
        exobench::config::pi_definition::Definition::load(&p).unwrap();
    }
}

#[test]
fn a_definition_s_tolerance_is_checked_and_compares_values() {
    use exobench::config::pi_definition::{Definition, Tolerance};
    use exobench::pi::{Matrix, PiValue, Vector};
    let dir = super::common::tmp();
    let text = |tol: &str| {
        format!(
            "id: pi_t\nversion: '1'\ndescription: t\nformula: t\ninputs:\n  - type: phase\n    columns: [phase]\n\
             output_type: scalar\nunit: '1'\naggregations:\n  run: t\n  runs: [mean]\n  subjects: [mean]\n{tol}"
        )
    };
    for (tol, why) in [
        ("tolerance: { relative: -1.0e-9 }\n", "tolerance.relative"),
        ("tolerance: { absolute: .nan }\n", "tolerance.absolute"),
        ("tolerance: { relativ: 1.0e-9 }\n", "relativ"),
    ] {
        let p = super::common::write(dir.path(), "pi_t.yaml", &text(tol));
        let e = Definition::load(&p).unwrap_err().to_string();
        assert!(e.contains("pi_t.yaml") && e.contains(why), "{tol}: {e}");
    }
    let p = super::common::write(
        dir.path(),
        "pi_t.yaml",
        &text("tolerance: { relative: 1.0e-6 }\n"),
    );
    let d = Definition::load(&p).unwrap();
    assert_eq!(
        d.tolerance(),
        Tolerance {
            absolute: 0.0,
            relative: 1e-6
        }
    );
    let p = super::common::write(dir.path(), "pi_t.yaml", &text(""));
    assert_eq!(
        Definition::load(&p).unwrap().tolerance(),
        Tolerance::DEFAULT
    );
    // The shipped definitions: the jerk states its own, the rest the default.
    let defs = exobench::config::pi_definition::load_definitions(
        &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("pi_definitions"),
    )
    .unwrap();
    assert_eq!(defs["pi_transition_torque_jerk"].tolerance().relative, 1e-7);
    assert_eq!(defs["pi_cadence"].tolerance(), Tolerance::DEFAULT);

    // The comparison: within the tolerance the same, beyond it the place named.
    let tol = Tolerance {
        absolute: 1e-12,
        relative: 1e-6,
    };
    let v = |x: [f64; 2]| {
        PiValue::Vector(Vector {
            label: vec!["a".into(), "b".into()],
            value: x.to_vec(),
        })
    };
    assert_eq!(v([1.0, 2.0]).mismatch(&v([1.0, 2.0 + 1e-7]), &tol), None);
    let e = v([1.0, 2.0]).mismatch(&v([1.0, 2.1]), &tol).unwrap();
    assert!(e.starts_with("b: 2 where 2.1 was expected"), "{e}");
    assert_eq!(v([f64::NAN, 2.0]).mismatch(&v([f64::NAN, 2.0]), &tol), None);
    assert!(v([f64::NAN, 2.0]).mismatch(&v([0.0, 2.0]), &tol).is_some());
    assert!(v([0.0, 2.0]).mismatch(&v([f64::NAN, 2.0]), &tol).is_some());
    assert!(v([f64::INFINITY, 2.0])
        .mismatch(&v([f64::INFINITY, 2.0]), &tol)
        .is_none());
    assert!(v([f64::INFINITY, 2.0])
        .mismatch(&v([f64::NEG_INFINITY, 2.0]), &tol)
        .is_some());
    // Zero expected: only the absolute part allows anything.
    assert!(v([1e-13, 2.0]).mismatch(&v([0.0, 2.0]), &tol).is_none());
    assert!(v([1e-9, 2.0]).mismatch(&v([0.0, 2.0]), &tol).is_some());
    let e = PiValue::Scalar(1.0).mismatch(&v([1.0, 2.0]), &tol).unwrap();
    assert!(e.contains("type scalar where vector"), "{e}");
    let short = PiValue::Vector(Vector {
        label: vec!["a".into()],
        value: vec![1.0],
    });
    let e = short.mismatch(&v([1.0, 2.0]), &tol).unwrap();
    assert!(e.contains("1 values where 2"), "{e}");
    let m = |row: &str, x: f64| {
        PiValue::Matrix(Matrix {
            row_label: vec![row.into()],
            col_label: vec!["c".into()],
            value: vec![vec![x]],
        })
    };
    let e = m("l_hip", 1.0).mismatch(&m("r_hip", 1.0), &tol).unwrap();
    assert!(e.contains("`l_hip/c` where `r_hip/c`"), "{e}");
    let e = m("l_hip", 1.0).mismatch(&m("l_hip", 3.0), &tol).unwrap();
    assert!(e.starts_with("l_hip/c: 1 where 3"), "{e}");
    let s = |t: &str| PiValue::String(t.into());
    assert!(s("ok").mismatch(&s("ok"), &tol).is_none());
    assert!(s("ok").mismatch(&s("no"), &tol).is_some());
}
