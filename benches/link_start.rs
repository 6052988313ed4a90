//! `cargo bench --bench link_start`: how long an armed session takes to
//! arm over an impaired UDP link, and what share of its ticks have a fresh
//! frame. Each of 20 proxy seeds runs one session of device-sim's server
//! and the driver (`drive --arm`, the testbed's 50 ms watchdog) through a
//! proxy that loses, duplicates, reorders and corrupts datagrams both
//! ways and goes silent once (the tests' proxy: `tests/suite/impaired_link.rs`).
//! Printed per impairment: time to the first armed tick (p50, max over the
//! seeds) and the fresh share (min, p50).

mod common;
#[allow(dead_code)]
#[path = "../tests/suite/impaired_link.rs"]
mod impaired_link;

use impaired_link::{sessions, Impairment, LOSSY, MILD};

fn report(name: &str, imp: Impairment, seconds: f64) {
    let runs = sessions(imp, 1..=20, seconds, 20);
    let mut armed: Vec<f64> = runs
        .iter()
        .map(|r| r.armed_at.unwrap_or(f64::INFINITY))
        .collect();
    let mut fresh: Vec<f64> = runs.iter().map(|r| r.fresh_share()).collect();
    armed.sort_by(f64::total_cmp);
    fresh.sort_by(f64::total_cmp);
    let p50 = |v: &[f64]| (v[(v.len() - 1) / 2] + v[v.len() / 2]) / 2.0;
    println!(
        "{name} ({}% lost, {}% duplicated, {}% reordered, {}% flipped, a {} s silence; {} seeds of {seconds} s):",
        imp.loss, imp.duplicate, imp.reorder, imp.flip, imp.silence_s, runs.len()
    );
    println!(
        "  first armed tick: p50 {:.0} ms, max {:.0} ms; never armed: {}",
        p50(&armed) * 1e3,
        armed.last().copied().unwrap_or(f64::NAN) * 1e3,
        runs.iter().filter(|r| r.armed_at.is_none()).count()
    );
    println!(
        "  ticks with a fresh frame: min {:.1} %, p50 {:.1} %, max {:.1} %; watchdog stops per session: {}",
        fresh[0] * 100.0,
        p50(&fresh) * 100.0,
        fresh[fresh.len() - 1] * 100.0,
        runs.iter().map(|r| r.watchdog_trips).max().unwrap_or(0)
    );
}

fn main() {
    println!("{}", common::machine());
    report("lossy", LOSSY, 10.0);
    report("mild", MILD, 10.0);
}
