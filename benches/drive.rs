//! `cargo bench --bench drive`: the live loop's speed.
//!
//! 1. Tick latency at 1 kHz of the MLP estimator and the Blend controller
//!    (the replay of a recorded 1 kHz session as the device, so the
//!    device's own cost is a copy), with live scoring beside it: p50, p99
//!    and max of each tick's work and of the whole tick with its hand-offs,
//!    and allocations per tick (a counting allocator).
//! 2. A 10-minute simulated session at 5 kHz, as fast as possible, recorded
//!    to MCAP: wall time, ticks per second, and the ticks whose work (the
//!    simulated device's step included) took longer than the 200 µs period,
//!    i.e. would have missed their deadline in real time.
//! 3. 5 kHz in real time for `EXOBENCH_BENCH_RT_SECONDS` (60): missed
//!    deadlines and lateness, with recording and live scoring.
//! 4. The UDP round trip over loopback: a command out through `UdpDevice`,
//!    a sensor frame back from an echoing peer, the same encoders, checksums
//!    and sockets as device-sim: p50, p99, max.
//!
//! `EXOBENCH_BENCH_MINUTES` shortens or lengthens the 5 kHz session.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::Instant;

use exobench::config::pi_definition::embedded_definitions;
use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::testbed::{SimTestbed, Testbed};
use exobench::control::{Controller, InsolePhaseSource};
use exobench::device::{Command, Device, VirtualClock};
use exobench::driver::{Driver, Latency};
use exobench::estimate::{AnyModel, Dataset, Estimator, MlpParams, ModelPhaseSource};
use exobench::phase::InsolePhase;
use exobench::pi::live::LiveScorer;
use exobench::record::McapRecorder;
use exobench::replay::ReplayDevice;
use exobench::sim::device::SimDevice;
use exobench::sim::subject::cohort;
use exobench::tick::Backpressure;
use exobench::tick::{BufferRecorder, Recorder};
use exobench::transport::udp::UdpDevice;
use exobench::transport::wire;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

fn us(x: f64) -> f64 {
    x * 1e6
}

fn print_latency(what: &str, l: &Latency) {
    println!(
        "{what}: p50 {:.2} µs, p99 {:.2} µs, max {:.1} µs over {} ticks (bucket upper edges, within 19 %)",
        us(l.quantile(0.5)),
        us(l.quantile(0.99)),
        us(l.max()),
        l.count()
    );
}

fn detector(t: &Testbed) -> InsolePhase {
    InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n)
}

/// Records `seconds` of simulated walking at `rate_hz` (no torque) to `path`.
fn record_walk(sim: &SimTestbed, t: &Testbed, rate_hz: f64, seconds: f64, path: &std::path::Path) {
    let subjects = cohort(&sim.population, sim.seed, 1, sim.sensors.fsr_gain_sd);
    let dt = 1.0 / rate_hz;
    let dev = SimDevice::new(
        sim,
        t,
        &subjects[0],
        SpeedProfile::treadmill(&[2.0, 3.5], seconds / 2.0, 2.0),
        dt,
        1,
    );
    let mut d = Driver::new(
        armed(dev, t),
        VirtualClock::default(),
        InsolePhaseSource(detector(t)),
        Controller::new(ControllerParams::of(ControllerKind::None), t),
        detector(t),
        dt,
    );
    let mut rec =
        McapRecorder::create(path, Default::default(), Backpressure::Block).expect("recorder");
    d.run(&mut rec).expect("walk");
    rec.finish().expect("recording");
}

/// A recorder that measures how long its hand-offs wait.
struct Timed {
    inner: McapRecorder,
    waited: f64,
}

impl Recorder for Timed {
    fn record(&mut self, r: &exobench::tick::TickRecord) {
        let t0 = Instant::now();
        self.inner.record(r);
        self.waited += t0.elapsed().as_secs_f64();
    }
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let (sim, t) =
        SimTestbed::load(&root.join("testbeds/wearable_walker_sim.yaml")).expect("testbed");
    let dir = std::env::temp_dir().join(format!("exobench-bench-drive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");

    // 1. Tick latency at 1 kHz: MLP + Blend on replayed frames.
    let walk = dir.join("walk_1khz.mcap");
    record_walk(&sim, &t, 1000.0, 60.0, &walk);
    let replay = ReplayDevice::open(&walk).expect("replay");
    let mut det = detector(&t);
    let mut data = Dataset {
        rate_hz: 1000.0,
        ..Default::default()
    };
    for (i, r) in replay.ticks().iter().enumerate() {
        let phase = det.update(r.frame.time, &r.frame.fsr).phase;
        // Every tenth sample: the 100 Hz the estimators are trained at.
        if i % 10 == 0 {
            data.x
                .push(std::array::from_fn(|j| r.frame.q[j].to_degrees()));
            data.y.push(phase);
        }
    }
    data.rate_hz = 100.0;
    let model = AnyModel::Mlp(MlpParams::default().fit(&data).expect("MLP"));
    let n = replay.ticks().len();
    for round in 0..3 {
        let mut d = Driver::new(
            armed(replay.clone(), &t),
            VirtualClock::default(),
            ModelPhaseSource(model.clone()),
            Controller::new(ControllerParams::of(ControllerKind::Blend), &t),
            detector(&t),
            0.001,
        );
        // The live indicators run on their own thread; the tick hands each
        // record over (as `drive` does), and that hand-off is measured.
        let scorer = LiveScorer::start(
            &embedded_definitions().expect("definitions"),
            0.5,
            Backpressure::Drop,
        )
        .expect("live scoring");
        let mut rec = (BufferRecorder::with_capacity(n + 1), scorer);
        let mut full = Latency::default();
        let before = allocs();
        let start = Instant::now();
        loop {
            let t0 = Instant::now();
            let more = d.tick(&mut rec).expect("replay");
            full.add(t0.elapsed().as_secs_f64());
            if !more {
                break;
            }
        }
        let el = start.elapsed().as_secs_f64();
        let a = allocs() - before;
        let s = d.stats();
        let (_, scorer) = rec;
        let unscored = scorer.dropped();
        let _ = scorer.finish();
        print_latency(
            &format!(
                "round {}: tick work at 1 kHz (MLP 6-8-6-3-1 + Blend, replayed frames)",
                round + 1
            ),
            &s.compute,
        );
        print_latency(
            &format!(
                "round {}: whole tick with the hand-off to the recorder and the live indicators",
                round + 1
            ),
            &full,
        );
        println!(
            "round {}: {} ticks in {:.3} s ({:.2} µs per tick with the loop), {a} allocations ({:.4} per tick); \
             live scoring, as fast as possible, took {} of them ({unscored} left unscored)",
            round + 1,
            s.ticks,
            el,
            us(el / s.ticks as f64),
            a as f64 / s.ticks as f64,
            s.ticks - unscored,
        );
    }

    // 3. 5 kHz in real time: missed deadlines.
    let rt_seconds: f64 = std::env::var("EXOBENCH_BENCH_RT_SECONDS")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(60.0);
    {
        let dt = 1.0 / 5000.0;
        let subjects = cohort(&sim.population, sim.seed, 1, sim.sensors.fsr_gain_sd);
        let dev = SimDevice::new(
            &sim,
            &t,
            &subjects[0],
            SpeedProfile::treadmill(&[3.0], rt_seconds, 2.0),
            dt,
            5,
        );
        let mut d = Driver::new(
            armed(dev, &t),
            exobench::device::RealClock::default(),
            ModelPhaseSource(model.clone()),
            Controller::new(ControllerParams::of(ControllerKind::Blend), &t),
            detector(&t),
            dt,
        );
        let session = dir.join("session_5khz_real_time.mcap");
        let recorder = McapRecorder::create(&session, Default::default(), Backpressure::Drop)
            .expect("recorder");
        let scorer = LiveScorer::start(
            &embedded_definitions().expect("definitions"),
            0.5,
            Backpressure::Drop,
        )
        .expect("live scoring");
        let mut rec = (recorder, scorer);
        d.run(&mut rec).expect("session");
        let (recorder, scorer) = rec;
        let unscored = scorer.dropped();
        let _ = scorer.finish();
        let summary = recorder.finish().expect("recording");
        let s = d.stats();
        println!(
            "{rt_seconds} s at 5 kHz in real time (simulated device, MLP + Blend, recorded, scored live): \
             {} ticks, {} missed deadlines (started more than a period late), {} records dropped, {unscored} ticks unscored",
            s.ticks, s.missed_deadlines, summary.dropped
        );
        print_latency("  start lateness", &s.lateness);
        print_latency("  tick work", &s.compute);
    }

    // 2. Ten minutes at 5 kHz, as fast as possible, recorded.
    let minutes: f64 = std::env::var("EXOBENCH_BENCH_MINUTES")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(10.0);
    let rate = 5000.0;
    let dt = 1.0 / rate;
    let subjects = cohort(&sim.population, sim.seed, 1, sim.sensors.fsr_gain_sd);
    let dev = SimDevice::new(
        &sim,
        &t,
        &subjects[0],
        SpeedProfile::treadmill(&[3.0], minutes * 60.0, 2.0),
        dt,
        2,
    );
    let mut d = Driver::new(
        armed(dev, &t),
        VirtualClock::default(),
        ModelPhaseSource(model.clone()),
        Controller::new(ControllerParams::of(ControllerKind::Blend), &t),
        detector(&t),
        dt,
    );
    let session = dir.join("session_5khz.mcap");
    let mut rec = Timed {
        inner: McapRecorder::create(&session, Default::default(), Backpressure::Block)
            .expect("recorder"),
        waited: 0.0,
    };
    let start = Instant::now();
    let (mut over, mut over_with_wait, mut ticks) = (0u64, 0u64, 0u64);
    loop {
        let t0 = Instant::now();
        rec.waited = 0.0;
        let more = d.tick(&mut rec).expect("tick");
        let total = t0.elapsed().as_secs_f64();
        // As fast as possible the writer thread falls behind and the
        // hand-off waits for it; in real time (5 kHz) it keeps up.
        if total - rec.waited > dt {
            over += 1;
        }
        if total > dt {
            over_with_wait += 1;
        }
        ticks += 1;
        if !more {
            break;
        }
    }
    let summary = rec.inner.finish().expect("recording");
    let el = start.elapsed().as_secs_f64();
    let size = std::fs::metadata(&session).map_or(0, |m| m.len());
    println!(
        "{minutes} min at 5 kHz: {ticks} ticks in {el:.1} s ({:.0} ticks/s, {:.1}x real time); \
         {over} ticks took longer than the 200 µs period (device step, estimator, controller, \
         recorder hand-off; {over_with_wait} with the waits for the writer thread, which real time \
         does not have); recorded {} ticks ({} dropped), {:.1} MB",
        ticks as f64 / el,
        minutes * 60.0 / el,
        summary.ticks,
        summary.dropped,
        size as f64 / 1e6
    );
    print_latency(
        "tick work at 5 kHz (simulated device included)",
        &d.stats().compute,
    );

    // 4. The UDP round trip over loopback, authenticated both ways: a
    // command out through `UdpDevice`, a frame back from an echo that
    // speaks the wire format.
    let key = exobench::transport::wire::Key::from_bytes([1; 32]);
    let peer = UdpSocket::bind("127.0.0.1:0").expect("socket");
    peer.set_read_timeout(Some(std::time::Duration::from_millis(500)))
        .expect("timeout");
    let peer_addr = peer.local_addr().expect("address");
    let mut dev = UdpDevice::connect(
        "127.0.0.1:0".parse().expect("address"),
        peer_addr,
        key.clone(),
    )
    .expect("device");
    let host = dev.local_addr().expect("address");
    let echo_key = key.clone();
    let echo = std::thread::spawn(move || {
        let mut buf = [0u8; wire::MAX_FRAME];
        let mut out = [0u8; wire::SENSOR_FRAME];
        let frame = exobench::device::SensorFrame::default();
        let mut seq = 0;
        while let Ok((n, _)) = peer.recv_from(&mut buf) {
            let Ok((_, s, _)) = wire::open(&echo_key, &buf[..n]) else {
                continue;
            };
            seq += 1;
            let reply = wire::Session {
                sender: 42,
                peer: s.sender,
                seq,
            };
            wire::encode_sensor(&echo_key, &reply, &frame, &Default::default(), &mut out);
            let _ = peer.send_to(&out, host);
        }
    });
    while dev.read().expect("receive").is_none() {}
    let mut rtt = Latency::default();
    let rounds = 20_000u64;
    for i in 0..rounds {
        let t0 = Instant::now();
        dev.write(&Command {
            seq: i,
            torque: [1.0, 2.0, 3.0, 4.0],
            ..Command::default()
        })
        .expect("send");
        while dev.read().expect("receive").is_none() {}
        rtt.add(t0.elapsed().as_secs_f64());
    }
    drop(dev);
    let _ = echo.join();
    print_latency(
        "UDP loopback round trip (command out, frame back, HMAC-SHA256 both ways)",
        &rtt,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `device` behind the safety layer, armed at its first frame (nothing
/// physical moves here).
fn armed<D: exobench::device::Device>(
    device: D,
    t: &exobench::config::testbed::Testbed,
) -> exobench::driver::safety::Safety<D> {
    use exobench::driver::safety::{Safety, SafetyConfig};
    Safety::new(device, SafetyConfig::of(t).armed_at_start())
}
