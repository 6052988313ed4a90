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
        let e = exobench::pi::definition::Definition::load(&p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pi_y.yaml") && e.contains(why), "{runs}: {e}");
    }
    for runs in ["[median, sd, count]", "[sum]", "[max, min]"] {
        let p = super::common::write(dir.path(), "pi_y.yaml", &text(runs));
        exobench::pi::definition::Definition::load(&p).unwrap();
    }
}
