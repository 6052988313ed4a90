use exobench::format::TrialName;
use proptest::prelude::*;

#[test]
fn parses_full_and_partial_names() {
    let n = TrialName::parse("subject_03_cond_12_run_01_jointAngles.csv").unwrap();
    assert_eq!(n.subject.as_deref(), Some("03"));
    assert_eq!(n.condition.as_deref(), Some("12"));
    assert_eq!(n.run.as_deref(), Some("01"));
    assert_eq!(n.kind, "jointAngles");
    assert_eq!(n.ext, "csv");

    let n = TrialName::parse("cond_5_run_00_wrench_l_thigh.csv").unwrap();
    assert_eq!(
        (n.subject, n.condition.as_deref(), n.kind.as_str()),
        (None, Some("5"), "wrench_l_thigh")
    );

    let n = TrialName::parse("gaitEvents.yaml").unwrap();
    assert_eq!(
        (n.subject, n.condition, n.run, n.kind.as_str()),
        (None, None, None, "gaitEvents")
    );

    let n = TrialName::parse("subject_0_run_0_gaitEvents_speed2kmh.yaml").unwrap();
    assert_eq!(
        (n.subject.as_deref(), n.run.as_deref(), n.kind.as_str()),
        (Some("0"), Some("0"), "gaitEvents_speed2kmh")
    );
}

#[test]
fn parses_metadata_names() {
    let n = TrialName::parse("subject_19_info.yaml").unwrap();
    assert_eq!(
        (n.subject.as_deref(), n.kind.as_str()),
        (Some("19"), "info")
    );
    let n = TrialName::parse("condition_07.yaml").unwrap();
    assert_eq!(
        (n.condition.as_deref(), n.kind.as_str()),
        (Some("07"), "condition")
    );
    assert_eq!(n.to_string(), "condition_07.yaml");
    let n = TrialName::parse("subject_19_condition_2.yaml").unwrap();
    assert_eq!(
        (n.subject.as_deref(), n.condition.as_deref()),
        (Some("19"), Some("2"))
    );
    assert_eq!(n.to_string(), "subject_19_condition_2.yaml");
}

#[test]
fn builds_names() {
    let n = TrialName::new("01", "04", "02", "phase", "csv");
    assert_eq!(n.to_string(), "subject_01_cond_04_run_02_phase.csv");
    assert_eq!(
        n.with_kind("gaitEvents", "yaml").to_string(),
        "subject_01_cond_04_run_02_gaitEvents.yaml"
    );
}

#[test]
fn rejects_bad_names() {
    for bad in [
        "",
        "noext",
        "subject_01_.csv",
        "subject_01_cond_02.csv",
        ".csv",
        "a__b.csv",
    ] {
        let e = TrialName::parse(bad).unwrap_err().to_string();
        assert!(
            e.contains(&format!("`{bad}`")),
            "error for {bad:?} names the file: {e}"
        );
    }
}

fn id() -> impl Strategy<Value = String> {
    "[0-9]{1,3}"
}

proptest! {
    #[test]
    fn build_parse_round_trip(
        s in proptest::option::of(id()),
        c in proptest::option::of(id()),
        r in proptest::option::of(id()),
        kind in "(jointAngles|jointTorques|insoles|phase|gaitEvents|wrench_[lr]_(thigh|shin))",
        ext in "(csv|yaml)",
    ) {
        let n = TrialName { subject: s, condition: c, run: r, kind, ext };
        let text = n.to_string();
        prop_assert_eq!(TrialName::parse(&text).unwrap(), n);
    }

    #[test]
    fn parse_never_panics(s in "\\PC{0,40}") {
        let _ = TrialName::parse(&s);
    }
}
