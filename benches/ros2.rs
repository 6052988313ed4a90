//! `cargo bench --bench ros2`: exobench watching a lab's ROS 2 session,
//! against Eclipse Cyclone DDS (its Python binding) publishing a simulated
//! walk's nine Wearable Walker topics, in a network namespace of the
//! bench's own (root and `pip install cyclonedds` needed, else it says why
//! and stops).
//!
//! 1. At the Wearable Walker's rates (nine topics at 100 Hz) for
//!    `EXOBENCH_BENCH_ROS2_SECONDS` (30): exobench's CPU use, each topic's
//!    publish-to-take latency, and each grid point's delay from its time
//!    to its score (the wait for every channel's next sample included).
//! 2. The same walk replayed 2, 4, 8, 16 and 32 times faster (10 s of
//!    walk each): the messages the peer sent against those exobench took,
//!    and the rate that took.

mod common;
#[path = "../tests/suite/ros2_peer.rs"]
mod ros2_peer;
// The tests' helpers say why they cannot run through this one.
#[allow(dead_code)]
#[path = "../tests/suite/skip.rs"]
mod skip;

use std::time::{Duration, Instant};

use ros2_peer::{count, walk, Domain};

fn main() {
    let seconds: u32 = std::env::var("EXOBENCH_BENCH_ROS2_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let Some(domain) = Domain::start() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("exobench-bench-ros2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    println!("{}", common::machine());
    let long = walk(&dir, seconds);
    let rec = dir.join("rates.mcap");
    let live = domain.watch_until_idle(&rec, "1", &[]);
    let started = Instant::now();
    let peer = domain.publish(&long, &[]);
    assert!(peer.status.success(), "{peer:?}");
    let (code, _, err, peak_kib, cpu_s) =
        live.wait_measured_cpu(Duration::from_secs(u64::from(seconds) + 60));
    let wall = started.elapsed().as_secs_f64();
    assert_eq!(code, Some(0), "{err}");
    println!(
        "Wearable Walker rates (9 topics at 100 Hz), {seconds} s of walk: exobench used {cpu_s:.2} s of CPU over {wall:.1} s ({:.1} % of one core), peak resident {} MiB",
        100.0 * cpu_s / wall,
        peak_kib / 1024
    );
    for l in err.lines().filter(|l| {
        l.starts_with("live: topic")
            || l.starts_with("live: a grid point")
            || l.contains("grid points scored")
    }) {
        println!("  {l}");
    }

    let short = walk(&dir, 10);
    for speed in [2, 4, 8, 16, 32] {
        let rec = dir.join(format!("speed_{speed}.mcap"));
        let live = domain.watch_until_idle(&rec, "1", &[]);
        let t0 = Instant::now();
        let peer = domain.publish(&short, &["--speed", &speed.to_string(), "--settle", "0.5"]);
        let peer_s = t0.elapsed().as_secs_f64();
        let out = String::from_utf8_lossy(&peer.stdout).into_owned();
        // `done N in S s`: what it sent, and how long publishing took.
        let done: Vec<f64> = out
            .lines()
            .find_map(|l| l.strip_prefix("done "))
            .map(|l| {
                l.split_whitespace()
                    .filter_map(|w| w.parse().ok())
                    .collect()
            })
            .unwrap_or_default();
        let (sent, publishing) = (
            done.first().copied().unwrap_or(0.0),
            done.get(1).copied().unwrap_or(1.0),
        );
        let (_, _, err, _, cpu_s) = live.wait_measured_cpu(Duration::from_secs(120));
        let taken: f64 = err
            .lines()
            .filter(|l| l.starts_with("live: topic"))
            .map(|l| count(l, "messages"))
            .sum();
        println!(
            "{speed:>2}x real time: sent {sent:.0}, taken {taken:.0} ({:.2} % lost) at {:.0} messages/s; exobench CPU {cpu_s:.2} s; peer ran {peer_s:.1} s",
            100.0 * (sent - taken).max(0.0) / sent.max(1.0),
            sent / publishing,
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
