//! `cargo bench --bench cohort`: how long the virtual cohort takes.
//!
//! Prints the time of (1) the simulation alone (driver, controller, device,
//! recorder into memory) for every subject and trial of the EXOSMOOTH
//! protocol, on one thread, and (2) the whole `simulate` command, recordings
//! included, on every core.

use std::path::PathBuf;
use std::time::Instant;

use exobench::config::protocol::Protocol;
use exobench::config::testbed::SimTestbed;
use exobench::sim::subject::cohort;
use exobench::simulate::cohort::{simulate, SimulateOptions};
use exobench::simulate::session::{profile_of, TrialSpec};
use exobench::tick::BufferRecorder;

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let protocol = Protocol::load(&root.join("protocols/exosmooth.yaml")).expect("protocol");
    let (sim, testbed) =
        SimTestbed::load(&root.join("testbeds/wearable_walker_sim.yaml")).expect("testbed");
    let subjects = cohort(
        &sim.population,
        sim.seed,
        protocol.subjects,
        sim.sensors.fsr_gain_sd,
    );

    let start = Instant::now();
    let mut ticks = 0u64;
    for s in &subjects {
        for (i, trial) in protocol.trials.iter().enumerate() {
            let spec = TrialSpec {
                sim: &sim,
                testbed: &testbed,
                subject: s,
                profile: profile_of(&protocol, trial, s),
                params: protocol.controller_of(trial),
                stream: i as u64 + 1,
            };
            let mut rec = BufferRecorder::with_capacity(
                (spec.profile.duration() / spec.period()) as usize + 2,
            );
            ticks += spec.run(&mut rec).expect("trial").ticks;
        }
    }
    let el = start.elapsed().as_secs_f64();
    println!(
        "simulation only, 1 thread: {} subjects x {} trials, {ticks} ticks in {el:.2} s ({:.2} us/tick)",
        subjects.len(),
        protocol.trials.len(),
        el * 1e6 / ticks as f64
    );

    let out = std::env::temp_dir().join(format!("exobench-bench-{}", std::process::id()));
    let workers = exobench::work::cores();
    let opts = SimulateOptions {
        protocol: root.join("protocols/exosmooth.yaml"),
        testbed: root.join("testbeds/wearable_walker_sim.yaml"),
        out: out.clone(),
        subjects: None,
        seed: None,
        workers,
        cancel: Default::default(),
    };
    let start = Instant::now();
    let summary = simulate(&opts, &|_, _| {}).expect("simulate");
    let el = start.elapsed().as_secs_f64();
    let bytes: u64 = summary
        .recordings
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    println!(
        "simulate with recordings, {workers} workers: {} recordings, {:.0} MB, {:.0} s simulated in {el:.2} s",
        summary.recordings.len(),
        bytes as f64 / 1e6,
        summary.simulated_s
    );
    let _ = std::fs::remove_dir_all(&out);
}
