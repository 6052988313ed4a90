//! `cargo bench --bench ethercat`: the EtherCAT loop's timing against
//! KickCAT's emulated drives (4 of them, on a veth pair in a network
//! namespace of the bench's own; root, cmake and g++ needed, else it says
//! why and stops).
//!
//! Sessions of `exobench drive --device ethercat:…` in CST with the
//! Blend controller, recorded and scored live, each without and with
//! `--rt-priority 80 --lock-memory`:
//! 1. 1 kHz for `EXOBENCH_BENCH_ECAT_SECONDS` (600);
//! 2. 5 kHz for 60 s (a fifth of that, capped at 60 s, when shortened).
//!
//! Each prints the period error's distribution (p50, p99, p99.9, max), the
//! late ticks (a period or more after due) and the bus round trip of one
//! cycle (p50, p99, p99.9, max), as the session measured them.
//!
//! The testbed waits 200 ms for each frame and tolerates 1000 lost cycles
//! in a row: this measures timing. With the tests' 20 ms, a stall of this
//! virtual machine brings a frame back after its timeout within minutes,
//! and that ends ethercrab's TX/RX loop (ethercrab issue 293). Lost
//! cycles are counted in the link's line.

mod common;
#[path = "../tests/suite/kickcat.rs"]
mod kickcat;
// The tests' helpers say why they cannot run through this one.
#[allow(dead_code)]
#[path = "../tests/suite/skip.rs"]
mod skip;

use kickcat::{drive_args, drives, ecat_testbed, walk_recording, Bus};

fn main() {
    let seconds: f64 = std::env::var("EXOBENCH_BENCH_ECAT_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600.0);
    let Some(bus) = Bus::start(4) else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("exobench-bench-ecat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let walk = walk_recording(&dir);
    println!("{}", common::machine());
    for (hz, secs) in [(1000, seconds), (5000, (seconds / 10.0).min(60.0))] {
        let tb = ecat_testbed(&dir, &drives("", "0x03b11002"), &walk, 40.0);
        let text = std::fs::read_to_string(&tb)
            .unwrap()
            .replace("control_hz: 1000", &format!("control_hz: {hz}"))
            .replace(
                "frame_timeout_ms: 20",
                "frame_timeout_ms: 200\n    wkc_tolerance: 1000",
            );
        std::fs::write(&tb, text).unwrap();
        for rt in [false, true] {
            let rec = dir.join(format!("bench_{hz}_{rt}.mcap"));
            let mut args = drive_args(&tb, &rec, &secs.to_string(), true);
            if rt {
                args.extend(["--rt-priority", "80", "--lock-memory"].map(String::from));
            }
            let out = bus.exobench_owned(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            if !out.status.success() {
                println!("{hz} Hz{}: failed:\n{err}", if rt { " RT" } else { "" });
                continue;
            }
            println!(
                "\n{hz} Hz for {secs} s, {}:",
                if rt {
                    "SCHED_FIFO 80 + mlockall"
                } else {
                    "normal priority"
                }
            );
            for line in err.lines().filter(|l| {
                l.contains("period error")
                    || l.contains("real time:")
                    || l.starts_with("drive: link:")
                    || l.contains("ticks recorded")
            }) {
                println!("  {line}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
