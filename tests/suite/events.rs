use exobench::format::yaml::Yaml;
use exobench::format::{EventsEncoding, GaitEvents};
use proptest::prelude::*;
use std::path::Path;

use super::common::{tmp, write};

fn from(text: &str) -> GaitEvents {
    let p = Path::new("events.yaml");
    GaitEvents::from_yaml(&Yaml::parse(text, p).unwrap(), p)
        .unwrap()
        .0
}

#[test]
fn reads_every_encoding_found_in_the_wild() {
    let want = vec![0.9, 1.68, 2.8];
    let encodings = [
        "l_heel_strike:\n- 0.9\n- 1.68\n- 2.8\n",
        "l_heel_strike: [0.9, 1.68, 2.8]\n",
        "l_heel_strike: [0.9 1.68 2.8]\n",
        "l_heel_strike: '0.9 1.68 2.8'\n",
        "l_heel_strike:\n  0.9\n  1.68\n  2.8\n",
        "l_heel_strike:\n  vector:\n    0.9\n    1.68\n    2.8\n",
        "l_heel_strike:\n  vector: [0.9, 1.68, 2.8]\n",
    ];
    for text in encodings {
        let e = from(text);
        assert_eq!(e.l_heel_strike, want, "{text:?}");
        assert!(e.r_toe_off.is_empty(), "absent keys read as no events");
    }
}

#[test]
fn reads_gait_cycle_keys_and_frame_csv() {
    let p = Path::new("gaitCycle.yml");
    let doc = Yaml::parse(
        "begin_stance_left: [6.3, 7.5]\nbegin_swing_left: [6.9, 8.1]\n",
        p,
    )
    .unwrap();
    let (e, enc) = GaitEvents::from_yaml(&doc, p).unwrap();
    assert_eq!(enc, EventsEncoding::GaitCycleYaml);
    assert_eq!(
        (e.l_heel_strike, e.l_toe_off),
        (vec![6.3, 7.5], vec![6.9, 8.1])
    );

    let dir = tmp();
    let f = write(
        dir.path(),
        "gaitEvents.csv",
        "r_heel_strike,l_heel_strike,r_toe_off,l_toe_off\n458,406,,\n568,509,,\n,,520,464\n",
    );
    let (e, enc) = GaitEvents::read(&f, Some(100.0)).unwrap();
    assert_eq!(enc, EventsEncoding::CsvFrames);
    assert_eq!(e.r_heel_strike, vec![4.58, 5.68]);
    assert_eq!(e.l_toe_off, vec![4.64]);
    let err = GaitEvents::read(&f, None).unwrap_err().to_string();
    assert!(err.contains("frame rate"), "{err}");
}

#[test]
fn validation_names_the_key_and_record() {
    let p = Path::new("ev.yaml");
    let cases = [
        (
            "l_heel_strike: [1, 0.5]\n",
            "l_heel_strike",
            "record 1",
            "not after",
        ),
        (
            "l_heel_strike: [1, 2]\nl_toe_off: [1.5, 1.7]\n",
            "l_toe_off",
            "record 1",
            "two toe offs",
        ),
        (
            "r_heel_strike: [1, x]\n",
            "r_heel_strike",
            "record 1",
            "not a number",
        ),
    ];
    for (text, key, rec, what) in cases {
        let e = match Yaml::parse(text, p).and_then(|d| GaitEvents::from_yaml(&d, p)) {
            Ok((ev, _)) => ev.validate(p, None).unwrap_err().to_string(),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains(key) && e.contains(rec) && e.contains(what),
            "{text:?}: {e}"
        );
    }
    let ev = from("l_heel_strike: [1, 2]\n");
    let e = ev.validate(p, Some((0.0, 1.5))).unwrap_err().to_string();
    assert!(
        e.contains("outside the recording") && e.contains("record 1"),
        "{e}"
    );
    let e = GaitEvents::from_yaml(&Yaml::parse("foo: [1]\n", p).unwrap(), p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no gait event keys") && e.contains("foo"), "{e}");
}

proptest! {
    #[test]
    fn write_read_round_trip_is_exact(
        gaps in proptest::collection::vec((0.05f64..1.0, 0.05f64..1.0), 0..20),
        start in 0.0f64..5.0,
    ) {
        // Alternating heel strikes and toe offs of one side, any times.
        let mut ev = GaitEvents::default();
        let mut t = start;
        for (a, b) in &gaps {
            ev.l_heel_strike.push(t);
            t += a;
            ev.l_toe_off.push(t);
            t += b;
        }
        ev.r_heel_strike = ev.l_heel_strike.iter().map(|x| x + 0.5).collect();
        let dir = tmp();
        let p = dir.path().join("subject_01_gaitEvents.yaml");
        ev.write(&p).unwrap();
        let (back, _) = GaitEvents::read(&p, None).unwrap();
        prop_assert_eq!(back, ev);
    }
}
