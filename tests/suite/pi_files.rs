use exobench::check::expand;
use exobench::format::yaml::Yaml;
use exobench::pi::{Matrix, PiFile, PiValue, Vector};
use proptest::prelude::*;
use std::path::Path;

use super::common::{shared_data, tmp};

/// Every expected PI output under `../shared/data/eurobench/` reads without error.
#[test]
fn reads_every_upstream_expected_output() {
    let Some(data) = shared_data() else { return };
    let files: Vec<_> = expand(&[data.join("eurobench")])
        .unwrap()
        .into_iter()
        .filter(|p| {
            p.to_string_lossy().contains("/output/") && p.extension().is_some_and(|e| e != "csv")
        })
        .collect();
    assert!(files.len() >= 50, "found {} expected outputs", files.len());
    for f in &files {
        PiFile::read(f).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn reads_upstream_quirks() {
    let p = Path::new("q.yaml");
    let read = |t: &str| PiFile::from_yaml(&Yaml::parse(t, p).unwrap(), p).unwrap();
    assert_eq!(
        read("type: 'scalar'\nvalue: [100.00000]\n").value,
        PiValue::Scalar(100.0)
    );
    assert_eq!(
        read("type: scalar\nvalue: 6.4\n").value,
        PiValue::Scalar(6.4)
    );
    let f = read("type: 'matrix'\nmeasure_unit: '°'\nvalue: [180.00 0.00;\n        0.00 180.00]\n");
    assert_eq!(f.extra, vec![("measure_unit".to_owned(), "°".to_owned())]);
    assert_eq!(
        f.value,
        PiValue::Matrix(Matrix {
            value: vec![vec![180.0, 0.0], vec![0.0, 180.0]],
            ..Matrix::default()
        })
    );
    let f = read("type: 'matrix'\ncol_label: [a, b]\nvalue: [[1.5 2.5],\n   [3 4]]\n");
    assert!(
        matches!(f.value, PiValue::Matrix(ref m) if m.value == vec![vec![1.5, 2.5], vec![3.0, 4.0]] && m.col_label == ["a", "b"])
    );
    let f = read("type: 'vector'\nvalue: [[-0.1, 0.04], [0.05, 0.008]]\n");
    assert!(matches!(f.value, PiValue::Matrix(ref m) if m.value.len() == 2));
    let f = read(
        "type: vector_of_vector\nlabel: [s]\nvalue:\n  - label: [a, b]\n    value: [3, NaN]\n",
    );
    match f.value {
        PiValue::VectorOfVector { label, value } => {
            assert_eq!(label, ["s"]);
            assert_eq!(value[0].value[0], 3.0);
            assert!(value[0].value[1].is_nan());
        }
        other => panic!("{other:?}"),
    }
    let f = read("type: vector_of_matrix\nlabel: [s]\nvalue:\n  - raw_label: [a]\n    col_label: [x, y]\n    value: [[1, 2]]\n");
    assert!(
        matches!(f.value, PiValue::VectorOfMatrix { ref value, .. } if value[0].row_label == ["a"])
    );
}

#[test]
fn rejects_inconsistent_pi_files_with_the_field() {
    let p = Path::new("bad.yaml");
    for (text, want) in [
        (
            "type: 'vector'\nlabel: [a]\nvalue: [1, 2]\n",
            "field `label`",
        ),
        ("type: 'matrix'\nvalue: [[1, 2], [3]]\n", "record 1"),
        ("type: 'tensor'\nvalue: 1\n", "unknown PI type"),
        ("type: 'scalar'\n", "field `value`"),
        ("type: 'scalar'\nvalue: abc\n", "one number"),
    ] {
        let e = PiFile::from_yaml(&Yaml::parse(text, p).unwrap(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.yaml") && e.contains(want), "{text:?}: {e}");
    }
}

#[test]
fn writes_the_spec_format() {
    let v = PiFile::new(PiValue::Vector(Vector {
        label: vec!["left stance".into(), "a: b".into()],
        value: vec![66.2, f64::NAN],
    }));
    assert_eq!(
        v.to_yaml(),
        "type: 'vector'\nlabel: [left stance, 'a: b']\nvalue: [66.2, NaN]\n"
    );
    let m = PiFile::new(PiValue::Matrix(Matrix {
        row_label: vec!["r".into()],
        col_label: vec!["c1".into(), "c2".into()],
        value: vec![vec![1.0, 2.0]],
    }));
    assert_eq!(
        m.to_yaml(),
        "type: 'matrix'\nrow_label: [r]\ncol_label: [c1, c2]\nvalue: [[1, 2]]\n"
    );
    assert_eq!(
        PiFile::new(PiValue::Scalar(88.2)).to_yaml(),
        "type: 'scalar'\nvalue: 88.2\n"
    );
}

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e9f64..1e9,
        Just(f64::NAN),
        Just(0.5),
        any::<f64>().prop_filter("finite", |x| x.is_finite())
    ]
}
fn label() -> impl Strategy<Value = String> {
    "[a-zA-Z0-9_ :,\\[\\]'#-]{1,12}"
}
fn vector() -> impl Strategy<Value = Vector> {
    (1usize..6).prop_flat_map(|n| {
        (
            proptest::collection::vec(num(), n),
            proptest::option::of(proptest::collection::vec(label(), n)),
        )
            .prop_map(|(value, label)| Vector {
                label: label.unwrap_or_default(),
                value,
            })
    })
}
fn matrix() -> impl Strategy<Value = Matrix> {
    (1usize..4, 1usize..4).prop_flat_map(|(r, c)| {
        (
            proptest::collection::vec(proptest::collection::vec(num(), c), r),
            proptest::option::of(proptest::collection::vec(label(), r)),
            proptest::option::of(proptest::collection::vec(label(), c)),
        )
            .prop_map(|(value, rl, cl)| Matrix {
                row_label: rl.unwrap_or_default(),
                col_label: cl.unwrap_or_default(),
                value,
            })
    })
}
fn pi_value() -> impl Strategy<Value = PiValue> {
    prop_oneof![
        num().prop_map(PiValue::Scalar),
        vector().prop_map(PiValue::Vector),
        matrix().prop_map(PiValue::Matrix),
        proptest::collection::vec((label(), vector()), 1..4).prop_map(|v| {
            let (label, value) = v.into_iter().unzip();
            PiValue::VectorOfVector { label, value }
        }),
        proptest::collection::vec((label(), matrix()), 1..3).prop_map(|v| {
            let (label, value) = v.into_iter().unzip();
            PiValue::VectorOfMatrix { label, value }
        }),
        "[a-z ]{1,10}[a-z]".prop_map(PiValue::String),
    ]
}

/// NaN != NaN, so compare through the written text, which is exact.
fn same(a: &PiFile, b: &PiFile) -> bool {
    a.to_yaml() == b.to_yaml()
}

proptest! {
    #[test]
    fn write_read_round_trip_is_exact(v in pi_value()) {
        let dir = tmp();
        let p = dir.path().join("pi.yaml");
        let f = PiFile::new(v);
        f.write(&p).unwrap();
        let back = PiFile::read(&p).unwrap();
        prop_assert!(same(&f, &back), "{}\nread back as\n{}", f.to_yaml(), back.to_yaml());
    }
}

/// Labels that YAML could read as numbers are quoted (found by the round-trip property test).
#[test]
fn number_like_labels_stay_text() {
    let dir = tmp();
    let p = dir.path().join("pi.yaml");
    let labels: Vec<String> = [
        "1_0", "0x10", ".5", "+1", "1e3", "07", "-2", "nan", "yes", "~",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let f = PiFile::new(PiValue::Vector(Vector {
        value: vec![0.0; labels.len()],
        label: labels.clone(),
    }));
    f.write(&p).unwrap();
    match PiFile::read(&p).unwrap().value {
        PiValue::Vector(v) => assert_eq!(v.label, labels),
        other => panic!("{other:?}"),
    }
}
