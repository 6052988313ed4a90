use exobench::format::{Condition, SubjectInfo};

use super::common::{shared_data, tmp, write};

#[test]
fn subject_and_condition_round_trip() {
    let dir = tmp();
    let s = SubjectInfo {
        id: "03".into(),
        age: Some(27.0),
        gender: Some("female".into()),
        height_m: Some(1.76),
        mass_kg: Some(68.5),
        leg_length_m: Some(0.91),
        extra: vec![("notes".into(), "left-handed, 'tall'".into())],
    };
    let p = dir.path().join("subject_03_info.yaml");
    s.write(&p).unwrap();
    assert_eq!(SubjectInfo::read(&p).unwrap(), s);

    let c = Condition {
        controller: "sfsm".into(),
        speed_kmh: Some(3.5),
        terrain: "treadmill".into(),
        protocol_id: "exosmooth_gait_phase".into(),
        protocol_version: "1.0".into(),
        extra: vec![("trial".into(), "3.5 km/h, 30 s".into())],
    };
    let p = dir.path().join("condition_02.yaml");
    c.write(&p).unwrap();
    assert_eq!(Condition::read(&p).unwrap(), c);
    let free = Condition {
        speed_kmh: None,
        terrain: "overground".into(),
        extra: vec![],
        ..c
    };
    free.write(&p).unwrap();
    assert_eq!(Condition::read(&p).unwrap(), free);
}

#[test]
fn reads_upstream_subject_file_and_names_bad_fields() {
    if let Some(data) = shared_data() {
        let s = SubjectInfo::read(
            &data.join("eurobench/pi_bestable/test_data/input/subject_19_info.yaml"),
        )
        .unwrap();
        assert_eq!(
            (s.id.as_str(), s.height_m, s.mass_kg),
            ("19", Some(1.8), Some(71.0))
        );
    }
    let dir = tmp();
    let p = write(
        dir.path(),
        "subject_01_info.yaml",
        "subject_ID: 1\nsubject_height: 17.6\n",
    );
    let e = SubjectInfo::read(&p).unwrap_err().to_string();
    assert!(
        e.contains("subject_01_info.yaml") && e.contains("subject_height"),
        "{e}"
    );
    let p = write(
        dir.path(),
        "condition_01.yaml",
        "controller: pid\nterrain: treadmill\nprotocol_id: x\nprotocol_version: '1'\n",
    );
    let e = Condition::read(&p).unwrap_err().to_string();
    assert!(e.contains("field `controller`") && e.contains("pid"), "{e}");
}
