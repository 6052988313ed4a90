//! The comparisons (`exobench::stats::compare`) against an independent
//! implementation: SciPy and textbook Python (`tests/data/stats/generate.py`,
//! its values stored so that CI needs no SciPy), and values checked by hand.

use std::path::PathBuf;

use exobench::stats::compare::{
    holm, mean_ci, non_inferior, permutation_test, seed_of, signed_rank, tie_groups,
};
use serde_json::Value;

fn load(name: &str) -> Value {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/stats")
        .join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(got: f64, want: &Value, tol: f64, what: &str) {
    let want = want.as_f64().unwrap();
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got} vs SciPy's {want} (tolerance {tol})"
    );
}

#[test]
fn tests_and_intervals_agree_with_scipy() {
    let (d, e) = (load("input/data.json"), load("expected/values.json"));
    let (sa, sb) = (floats(&d["small_a"]), floats(&d["small_b"]));
    // 252 partitions: exact, as SciPy's.
    let t = permutation_test(&sa, &sb, 1).unwrap();
    assert!(t.method.starts_with("exact"), "{}", t.method);
    close(
        t.statistic,
        &e["permutation_small"]["statistic"],
        1e-12,
        "difference",
    );
    close(
        t.p,
        &e["permutation_small"]["p"],
        1e-12,
        "exact permutation p",
    );
    // 15 and 15: random partitions; both find none as extreme: p = 2/10000.
    let (la, lb) = (floats(&d["large_a"]), floats(&d["large_b"]));
    let t = permutation_test(&la, &lb, seed_of("large")).unwrap();
    close(
        t.p,
        &e["permutation_large"]["p"],
        1e-12,
        "random-partition p",
    );
    for name in ["paired", "tied"] {
        let (a, b) = (
            floats(&d[format!("{name}_a")]),
            floats(&d[format!("{name}_b")]),
        );
        let w = signed_rank(&a, &b).unwrap();
        let key = format!("wilcoxon_{name}");
        close(w.test.statistic, &e[&key]["statistic"], 1e-12, &key);
        close(w.test.p, &e[&key]["p"], 1e-12, &key);
        assert_eq!(w.test.method.contains("exact"), name == "paired");
    }
    let (a, b) = (floats(&d["paired_a"]), floats(&d["paired_b"]));
    let w = signed_rank(&a, &b).unwrap();
    let hl = &e["hodges_lehmann_paired"];
    close(w.hodges_lehmann, &hl["estimate"], 1e-12, "Hodges–Lehmann");
    close(w.ci.low, &hl["low"], 1e-12, "its interval's low end");
    close(w.ci.high, &hl["high"], 1e-12, "its high end");
    close(
        w.median_difference,
        &hl["median_difference"],
        1e-12,
        "median difference",
    );
    let ci = mean_ci(&sa, 0).unwrap();
    assert_eq!(ci.method, "t interval");
    close(ci.low, &e["t_interval_small_a"]["low"], 1e-9, "t interval");
    close(
        ci.high,
        &e["t_interval_small_a"]["high"],
        1e-9,
        "t interval",
    );
    // Bootstrap: other random streams, so a Monte Carlo tolerance (a 2.5 %
    // percentile of 9999 resampled means moves by about 2e-4 here).
    let ci = mean_ci(&la, seed_of("large_a")).unwrap();
    assert!(ci.method.contains("bootstrap"));
    close(
        ci.low,
        &e["bootstrap_large_a"]["low"],
        1e-3,
        "bootstrap low",
    );
    close(
        ci.high,
        &e["bootstrap_large_a"]["high"],
        1e-3,
        "bootstrap high",
    );
    assert_eq!(holm(&floats(&d["holm_p"])), floats(&e["holm"]));
    let board: Vec<Vec<f64>> = d["board"].as_array().unwrap().iter().map(floats).collect();
    let refs: Vec<&[f64]> = board.iter().map(Vec::as_slice).collect();
    let groups: Vec<Option<u64>> = tie_groups(&refs, 7)
        .iter()
        .map(|g| g.map(|g| g.group as u64))
        .collect();
    let want: Vec<Option<u64>> = e["tie_groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(Value::as_u64)
        .collect();
    assert_eq!(groups, want);
}

/// The smallest cases, by hand.
#[test]
fn the_smallest_cases_by_hand() {
    // d = 1, 2, 3: Walsh averages 1, 1.5, 2, 2, 2.5, 3; the signed-rank sum
    // takes 0..6 with counts 1 1 1 2 1 1 1 of 8. W = min(6, 0) = 0, so
    // p = 2 · 1/8; P(W ≤ 0) = 1/8 ≥ 0.025 already, so the interval is the
    // first and last Walsh averages.
    let w = signed_rank(&[1.0, 2.0, 3.0], &[0.0, 0.0, 0.0]).unwrap();
    assert_eq!((w.test.statistic, w.test.p), (0.0, 0.25));
    assert_eq!((w.hodges_lehmann, w.ci.low, w.ci.high), (2.0, 1.0, 3.0));
    // Three pairs allow no 95 %: that interval achieves 1 − 2 · 1/8.
    assert_eq!(w.ci_level, 0.75);
    // A margin of 4 (lower is better): the interval's top, 3, is below it.
    assert!(non_inferior(&w, 4.0, true) && !non_inferior(&w, 3.0, true));
    assert!(non_inferior(&w, 0.5, false), "higher is better: 1 > -0.5");
    // Two values: no interval, no test.
    assert!(mean_ci(&[1.0, 2.0], 0).is_none());
    assert!(permutation_test(&[1.0, 2.0], &[3.0, 4.0, 5.0], 0).is_none());
    assert!(signed_rank(&[1.0, 2.0], &[0.0, 0.0]).is_none());
    // Zeros are dropped before the count.
    assert!(signed_rank(&[1.0, 2.0, 3.0], &[1.0, 0.0, 0.0]).is_none());
    // 3 vs 3 identical groups: every partition as extreme, p = 1.
    let t = permutation_test(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], 0).unwrap();
    assert_eq!((t.statistic, t.p), (0.0, 1.0));
    // Holm: 0.01 · 3, then max(0.03, 0.02 · 2), then max(0.04, 0.5 · 1); NaN untouched.
    let h = holm(&[0.02, 0.01, f64::NAN, 0.5]);
    assert_eq!(&h[..2], &[0.04, 0.03]);
    assert!(h[2].is_nan());
    assert_eq!(h[3], 0.5);
}

/// Resampling is seeded: the same comparison gives the same numbers, and
/// another seed other (but close) ones.
#[test]
fn resampling_is_deterministic() {
    let v: Vec<f64> = (0..15).map(|i| (i as f64 * 0.37).sin()).collect();
    let a = mean_ci(&v, seed_of("x")).unwrap();
    assert_eq!(a, mean_ci(&v, seed_of("x")).unwrap());
    let b = mean_ci(&v, seed_of("y")).unwrap();
    assert!(a != b && (a.low - b.low).abs() < 0.05);
}
