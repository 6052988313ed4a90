use exobench::format::table::parse_csv;
use exobench::format::validate::{check_time, Tolerance};
use exobench::format::{read_csv, write_csv, Table, TimeColumn};
use proptest::prelude::*;
use std::path::Path;

use super::common::{tmp, write};

fn parse(text: &str) -> exobench::format::CsvFile {
    parse_csv(text.as_bytes(), Path::new("mem.csv"), TimeColumn::Required).unwrap()
}

#[test]
fn reads_both_separators_time_aliases_and_trailing_separators() {
    let a = parse("time;a;b\n0;1;2\n0.01;3;4\n");
    let b = parse("timestamp,a,b\n0,1,2\n0.01,3,4\n");
    let c = parse("\u{feff}Time;a;b;\n0;1;2;\n0.01;3;4;\n");
    let d = parse("time ; a ; b\n 0 ; 1 ; 2 \n\n0.01;3;4\n");
    for f in [&a, &b, &c, &d] {
        assert_eq!(f.table.time, vec![0.0, 0.01]);
        assert_eq!(f.table.columns, vec!["a", "b"]);
        assert_eq!(f.table.data, vec![vec![1.0, 3.0], vec![2.0, 4.0]]);
    }
    // Unicode blanks around cells (a no-break space, an em space, a tab,
    // inside quotes too), and a line of only separators and blanks.
    let e = parse("time,a,b\n\u{a0}0\u{2003},\" 1 \",\t2\n ,\u{a0}, \n0.01,3,4\n");
    for f in [&a, &b, &c, &d, &e] {
        assert_eq!(f.table.time, vec![0.0, 0.01]);
        assert_eq!(f.table.columns, vec!["a", "b"]);
        assert_eq!(f.table.data, vec![vec![1.0, 3.0], vec![2.0, 4.0]]);
        assert!(f.text_columns.is_empty());
    }
    assert_eq!(e.row_lines, vec![2, 4]);
    assert_eq!((a.separator, b.separator), (';', ','));
    assert_eq!(b.time_column.as_deref(), Some("timestamp"));
    assert_eq!(d.row_lines, vec![2, 4], "file lines are kept for messages");
}

#[test]
fn keeps_text_columns_aside() {
    let f = parse("time;limb;x\n0;R;1\n1;L;2\n");
    assert_eq!(f.table.columns, vec!["x"]);
    assert_eq!(
        f.text_columns,
        vec![("limb".to_owned(), vec!["R".to_owned(), "L".to_owned()])]
    );
}

#[test]
fn errors_name_file_line_and_column() {
    let dir = tmp();
    let cases = [
        ("a;b\n1;2\n", "bad1.csv", "field `time`", ":1"),
        ("time;a\n0;1\nx;2\n", "bad2.csv", "field `time`", ":3"),
        ("time;a\n0;1\n1;2;3\n", "bad3.csv", "3 cells", ":3"),
        ("time;a;a\n0;1;2\n", "bad4.csv", "field `a`", "twice"),
        ("", "bad5.csv", "empty", ""),
    ];
    for (text, name, want1, want2) in cases {
        let p = write(dir.path(), name, text);
        let e = read_csv(&p, TimeColumn::Required).unwrap_err().to_string();
        assert!(
            e.contains(name) && e.contains(want1) && e.contains(want2),
            "{name}: {e}"
        );
    }
}

#[test]
fn time_validation_reports_rate_and_the_bad_line() {
    let f = parse("time;a\n0;1\n0.01;1\n0.02;1\n0.03;1\n");
    let s = check_time(&f, Tolerance::default()).unwrap();
    assert!(
        (s.rate_hz - 100.0).abs() < 1e-9 && s.samples == 4 && (s.duration_s - 0.03).abs() < 1e-12
    );

    let dup = parse("time;a\n0;1\n0.01;1\n0.01;1\n0.02;1\n");
    let e = check_time(&dup, Tolerance::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains(":4") && e.contains("repeats"), "{e}");

    let back = parse("time;a\n0;1\n0.02;1\n0.01;1\n");
    let e = check_time(&back, Tolerance::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains(":4") && e.contains("goes back"), "{e}");

    // One dropped sample in 100 Hz data.
    let mut text = String::from("time;a\n");
    for i in (0..50).filter(|i| *i != 20) {
        text.push_str(&format!("{};1\n", i as f64 / 100.0));
    }
    let gap = parse(&text);
    let e = check_time(&gap, Tolerance::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("not uniform") && e.contains("Hz") && e.contains(":22"),
        "{e}"
    );

    // Timestamps rounded to 1 ms at 120 Hz are uniform within tolerance.
    let mut text = String::from("time;a\n");
    for i in 0..240 {
        text.push_str(&format!("{:.3};1\n", i as f64 / 120.0));
    }
    let s = check_time(&parse(&text), Tolerance::default()).unwrap();
    assert!((s.rate_hz - 120.0).abs() < 0.05, "{}", s.rate_hz);
}

#[test]
fn writer_is_strict_and_atomic() {
    let dir = tmp();
    let mut t = Table::with_columns(&["a"]);
    t.push_row(0.0, &[1.0]);
    t.push_row(0.01, &[f64::NAN]);
    let p = dir.path().join("x.csv");
    let e = write_csv(&p, &t).unwrap_err().to_string();
    assert!(e.contains("field `a`") && e.contains("record 1"), "{e}");
    assert!(!p.exists(), "nothing written on error");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(leftovers.is_empty(), "no temporary file left behind");

    let mut t = Table::with_columns(&["a", "b"]);
    t.push_row(0.0, &[1.5, -0.0]);
    t.push_row(0.01, &[1e-7, 123456.789]);
    write_csv(&p, &t).unwrap();
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        "time;a;b\n0;1.5;0\n0.01;0.0000001;123456.789\n"
    );
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6f64..1e6,
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        Just(0.0),
        Just(1e-300),
    ]
}

proptest! {
    #[test]
    fn write_read_round_trip_is_exact(
        rows in proptest::collection::vec(proptest::collection::vec(finite(), 3), 1..40),
        t0 in -10.0f64..10.0,
    ) {
        let dir = tmp();
        let mut t = Table::with_columns(&["x", "y", "z"]);
        for (i, r) in rows.iter().enumerate() {
            t.push_row(t0 + i as f64 * 0.01, r);
        }
        let p = dir.path().join("r.csv");
        write_csv(&p, &t).unwrap();
        let back = read_csv(&p, TimeColumn::Required).unwrap();
        // Bitwise equality except the sign of zero, which the format drops.
        let norm = |v: &[f64]| v.iter().map(|x| if *x == 0.0 { 0.0 } else { *x }).collect::<Vec<_>>();
        prop_assert_eq!(norm(&back.table.time), norm(&t.time));
        for c in 0..3 {
            prop_assert_eq!(norm(&back.table.data[c]), norm(&t.data[c]));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]
    /// The fast formatter prints exactly the standard library's plain
    /// decimals (so files written before and after it are byte-identical).
    #[test]
    fn number_format_is_display_s(x in finite(), bits in any::<u64>(), scale in -20i32..20, q in 1u32..12) {
        // Values with few fractional bits are where two shortest forms tie.
        let coarse = (x * 10f64.powi(scale)).round() / f64::from(1u32 << q);
        for x in [x, f64::from_bits(bits), x * 10f64.powi(scale), (x * 1e3).round() / 1e3, coarse] {
            if !x.is_finite() {
                continue;
            }
            let want = if x == 0.0 { "0".to_owned() } else { format!("{x}") };
            let mut got = String::from("a;");
            exobench::format::number::push_f64(&mut got, x);
            prop_assert_eq!(&got[2..], want.as_str());
            prop_assert_eq!(exobench::format::number::fmt_f64(x), want);
        }
    }
}

#[test]
fn number_format_breaks_ties_as_display_does() {
    // Exactly halfway between …735.2 and …735.3, both shortest.
    let x = -(1744422464778735.0 + 0.25);
    assert_eq!(exobench::format::number::fmt_f64(x), format!("{x}"));
}
