//! `cargo bench --bench ethercat_real`: EtherCAT against drives that
//! behave like real ones (KickCAT's emulator, 4 drives, root needed, else
//! it says why and stops):
//!
//! 1. **The static drift compensation's frames** (`distributed_clocks.
//!    drift_frames`): exobench's 1 000 against ethercrab's default 10 000,
//!    each by the wall time of three disarmed 0.1 s sessions (nearly all
//!    of it bring-up), and by where the frames fell after SYNC0 in an armed
//!    10 s session.
//! 2. **A 60 s armed session on a slow bus with SYNC0**: every drive 300 ms
//!    from SAFE-OP to OP (`KICKCAT_SIM_OP_DELAY_MS`), distributed clocks
//!    on, 1 kHz, Blend, recorded and scored live. It prints what the
//!    session printed: period error, late ticks, the link (exchanges before
//!    OP, lost cycles, round trip, frame after SYNC0) and the safety line.
//!
//! The testbed waits 100 ms for a frame, as the tests' DC session does.

mod common;
#[path = "../tests/suite/kickcat.rs"]
mod kickcat;
// The tests' helpers say why they cannot run through this one.
#[allow(dead_code)]
#[path = "../tests/suite/skip.rs"]
mod skip;

use std::time::Instant;

use kickcat::{drive_args, drives, ecat_testbed, walk_recording, Bus};

/// The testbed at `dir` with distributed clocks, `frames` of drift
/// compensation.
fn dc_testbed(dir: &std::path::Path, walk: &std::path::Path, frames: u32) -> std::path::PathBuf {
    let tb = ecat_testbed(dir, &drives("", "0x03b11002"), walk, 40.0);
    let text = std::fs::read_to_string(&tb)
        .unwrap()
        .replacen(
            "    drives:\n",
            &format!("    distributed_clocks: {{ drift_frames: {frames} }}\n    drives:\n"),
            1,
        )
        .replacen("frame_timeout_ms: 20\n", "frame_timeout_ms: 100\n", 1);
    std::fs::write(&tb, text).unwrap();
    tb
}

/// The session's own lines worth keeping.
fn print_lines(err: &str) {
    for line in err.lines().filter(|l| {
        l.contains("period error")
            || l.starts_with("drive: link:")
            || l.starts_with("drive: safety:")
            || l.contains("ticks recorded")
    }) {
        println!("  {line}");
    }
}

fn main() {
    println!("{}", common::machine());
    let dir = std::env::temp_dir().join(format!("exobench-bench-ecat-real-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let walk = walk_recording(&dir);
    {
        let Some(bus) = Bus::start(4) else {
            return;
        };
        for frames in [1000u32, 10_000] {
            let tb = dc_testbed(&dir, &walk, frames);
            let mut walls = Vec::new();
            for k in 0..3 {
                let rec = dir.join(format!("up_{frames}_{k}.mcap"));
                let t = Instant::now();
                let out = bus.exobench_owned(&drive_args(&tb, &rec, "0.1", false));
                walls.push(t.elapsed().as_secs_f64());
                if !out.status.success() {
                    println!(
                        "{frames} frames: failed:\n{}",
                        String::from_utf8_lossy(&out.stderr)
                    );
                }
            }
            walls.sort_by(f64::total_cmp);
            println!(
                "\ndrift compensation {frames} frames: a 0.1 s disarmed session took {:.2} / {:.2} / {:.2} s (min / median / max of 3)",
                walls[0], walls[1], walls[2]
            );
            let rec = dir.join(format!("armed_{frames}.mcap"));
            let out = bus.exobench_owned(&drive_args(&tb, &rec, "10", true));
            println!("  armed 10 s:");
            print_lines(&String::from_utf8_lossy(&out.stderr));
        }
    }
    let Some(bus) = Bus::start_with(&[None; 4], 300) else {
        return;
    };
    let tb = dc_testbed(&dir, &walk, 1000);
    let rec = dir.join("slow_dc_60.mcap");
    let t = Instant::now();
    let out = bus.exobench_owned(&drive_args(&tb, &rec, "60", true));
    let err = String::from_utf8_lossy(&out.stderr);
    println!(
        "\n60 s armed, every drive 300 ms to OP, SYNC0 on, 1 kHz: exit {:?}, {:.1} s wall",
        out.status.code(),
        t.elapsed().as_secs_f64()
    );
    print_lines(&err);
    if !out.status.success() {
        println!("{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
