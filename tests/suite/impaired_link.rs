//! A session that starts over an impaired link: device-sim's server, a
//! seeded proxy that drops, duplicates, reorders and corrupts datagrams in
//! both directions (the handshake's too) and goes silent once, and the
//! driver armed at its first frame (`drive --arm`) with the testbed's
//! watchdog. Shared by the link's tests and `cargo bench --bench drive`,
//! so it names nothing of the test harness.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::{Duration, Instant};

use exobench::config::protocol::{ControllerKind, ControllerParams, SpeedProfile};
use exobench::config::testbed::SimTestbed;
use exobench::control::{Controller, InsolePhaseSource};
use exobench::device::RealClock;
use exobench::driver::safety::{Safety, SafetyConfig};
use exobench::driver::Driver;
use exobench::phase::InsolePhase;
use exobench::sim::device::SimDevice;
use exobench::sim::subject::cohort;
use exobench::tick::BufferRecorder;
use exobench::transport::guard::{Guard, Limits};
use exobench::transport::udp::{DeviceServer, LinkCounters, UdpDevice};
use exobench::transport::wire::Key;

/// What the proxy does to each datagram, in each direction, in percent.
#[derive(Debug, Clone, Copy)]
pub struct Impairment {
    /// Dropped.
    pub loss: u32,
    /// Sent twice.
    pub duplicate: u32,
    /// Held and sent after the next datagram the same way.
    pub reorder: u32,
    /// One bit flipped.
    pub flip: u32,
    /// Everything dropped for this long, s, from a seeded moment.
    pub silence_s: f64,
}

/// The impairments under which the start was found to fail: 5 % lost,
/// 3 % duplicated, 3 % reordered, 2 % with a bit flipped, a 0.3 s silence.
/// Every frame lost, flipped or reordered (held a period) costs its tick
/// its fresh frame: at most 90 % of the ticks have one, less the silence.
pub const LOSSY: Impairment = Impairment {
    loss: 5,
    duplicate: 3,
    reorder: 3,
    flip: 2,
    silence_s: 0.3,
};

/// Milder, with the same kinds: 3 % lost, 3 % duplicated, 2 % reordered,
/// 1 % flipped, a 0.3 s silence; at most 94 % of the ticks fresh, less
/// the silence.
pub const MILD: Impairment = Impairment {
    loss: 3,
    duplicate: 3,
    reorder: 2,
    flip: 1,
    silence_s: 0.3,
};

/// What the proxy did, both directions together.
#[derive(Debug, Default, Clone, Copy)]
pub struct Done {
    /// Datagrams seen.
    pub seen: u64,
    /// Dropped (lost or in the silence).
    pub dropped: u64,
    /// Sent twice.
    pub duplicated: u64,
    /// Sent after the next one.
    pub reordered: u64,
    /// Sent with a bit flipped.
    pub flipped: u64,
}

/// Forwards between the host (whoever is not the device) and `device` on
/// `sock`, impaired as `imp` says under `seed`, until `stop`; the silence
/// starts `silence_at` seconds after the first datagram.
pub fn proxy(
    sock: UdpSocket,
    device: SocketAddr,
    imp: Impairment,
    seed: u64,
    silence_at: f64,
    stop: &AtomicBool,
) -> Done {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    sock.set_read_timeout(Some(Duration::from_millis(1)))
        .unwrap();
    let mut host: Option<SocketAddr> = None;
    // A datagram held for reordering, per direction (0: to the device).
    let mut held: [Option<Vec<u8>>; 2] = [None, None];
    let mut done = Done::default();
    let mut start: Option<Instant> = None;
    let mut buf = [0u8; 2048];
    while !stop.load(Relaxed) {
        let Ok((n, from)) = sock.recv_from(&mut buf) else {
            continue;
        };
        let (way, to) = if from == device {
            match host {
                Some(h) => (1, h),
                None => continue,
            }
        } else {
            host = Some(from);
            (0, device)
        };
        done.seen += 1;
        let t = start
            .get_or_insert_with(Instant::now)
            .elapsed()
            .as_secs_f64();
        let mut d = buf[..n].to_vec();
        let silent = (silence_at..silence_at + imp.silence_s).contains(&t);
        let roll = rng.random_range(0..100);
        let send = |b: &[u8]| {
            let _ = sock.send_to(b, to);
        };
        if silent || roll < imp.loss {
            done.dropped += 1;
            continue;
        }
        let roll = roll - imp.loss;
        if roll < imp.flip {
            let bit = rng.random_range(0..d.len() * 8);
            d[bit / 8] ^= 1 << (bit % 8);
            done.flipped += 1;
            send(&d);
        } else if roll < imp.flip + imp.duplicate {
            done.duplicated += 1;
            send(&d);
            send(&d);
        } else if roll < imp.flip + imp.duplicate + imp.reorder && held[way].is_none() {
            done.reordered += 1;
            held[way] = Some(d);
            continue;
        } else {
            send(&d);
        }
        if let Some(h) = held[way].take() {
            send(&h);
        }
    }
    done
}

/// How one session went.
#[derive(Debug, Clone, Copy)]
pub struct Started {
    /// The proxy's seed.
    pub seed: u64,
    /// Host time of the first armed tick, s (`None`: never armed).
    pub armed_at: Option<f64>,
    /// Ticks run (from the first frame on).
    pub ticks: u64,
    /// Of those, with a fresh frame.
    pub fresh: u64,
    /// Watchdog stops.
    pub watchdog_trips: u64,
    /// The host's link counters.
    pub link: LinkCounters,
    /// What the proxy did.
    pub done: Done,
}

impl Started {
    /// The share of ticks with a fresh frame.
    pub fn fresh_share(&self) -> f64 {
        self.fresh as f64 / self.ticks.max(1) as f64
    }
}

/// One armed Blend session of `seconds` at 100 Hz through the proxy under
/// `seed`: the silence comes at a seeded moment in the first half (the
/// handshake's time included).
pub fn session(imp: Impairment, seed: u64, seconds: f64) -> Started {
    use rand::{Rng, SeedableRng};
    let silence_at =
        rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x51).random_range(0.0..seconds / 2.0);
    session_with(imp, seed, seconds, silence_at)
}

/// [`session`] with the silence `silence_at` seconds after the host's first
/// datagram.
pub fn session_with(imp: Impairment, seed: u64, seconds: f64, silence_at: f64) -> Started {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let dt = 1.0 / f64::from(t.rates.control_hz);
    let watchdog = f64::from(t.safety.watchdog_ms) / 1000.0;
    let key = Key::from_bytes([7; 32]);
    let server = DeviceServer::bind("127.0.0.1:0".parse().unwrap(), key.clone()).unwrap();
    let device = server.local_addr();
    let proxy_sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let proxy_addr = proxy_sock.local_addr().unwrap();
    let (stop_srv, stop_proxy) = (AtomicBool::new(false), AtomicBool::new(false));
    std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let profile = SpeedProfile::treadmill(&[2.5], seconds + 10.0, 1.0);
            let mut sim = SimDevice::new(&s, &t, &c[0], profile, dt, seed);
            let mut guard = Guard::new(Limits::of(&t));
            // device-sim's own watchdog: the testbed's, as on the host.
            server.run(&mut sim, &mut guard, dt, None, watchdog, &stop_srv)
        });
        let stop = &stop_proxy;
        let proxied = scope.spawn(move || proxy(proxy_sock, device, imp, seed, silence_at, stop));
        let dev = UdpDevice::connect("127.0.0.1:0".parse().unwrap(), proxy_addr, key).unwrap();
        let config = SafetyConfig::of(&t).armed_at_start().with_first_frame(5.0);
        let det = || InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        let mut d = Driver::new(
            Safety::new(dev, config).with_link(&format!("udp:{proxy_addr}")),
            RealClock::default(),
            InsolePhaseSource(det()),
            Controller::new(ControllerParams::of(ControllerKind::Blend), &t),
            det(),
            dt,
        )
        .with_frame_sync(0.5);
        let ticks = (seconds / dt).round() as usize;
        let mut rec = BufferRecorder::with_capacity(ticks);
        let end = Instant::now() + Duration::from_secs_f64(seconds);
        while Instant::now() < end {
            d.tick(&mut rec).unwrap();
        }
        d.safe_stop().unwrap();
        stop_srv.store(true, Relaxed);
        srv.join().unwrap().unwrap();
        stop_proxy.store(true, Relaxed);
        let done = proxied.join().unwrap();
        let stats = d.stats();
        Started {
            seed,
            armed_at: rec
                .records
                .iter()
                .find(|r| r.safety.host_state == 1)
                .map(|r| r.host_time),
            ticks: stats.ticks,
            fresh: rec.records.iter().filter(|r| r.fresh).count() as u64,
            watchdog_trips: stats.watchdog_trips,
            link: d.device().counters(),
            done,
        }
    })
}

/// Sessions for `seeds`, `at_once` of them side by side (each is mostly
/// asleep: a tick every 10 ms).
pub fn sessions(
    imp: Impairment,
    seeds: std::ops::RangeInclusive<u64>,
    seconds: f64,
    at_once: usize,
) -> Vec<Started> {
    let seeds: Vec<u64> = seeds.collect();
    let mut out = Vec::new();
    for group in seeds.chunks(at_once.max(1)) {
        std::thread::scope(|scope| {
            let runs: Vec<_> = group
                .iter()
                .map(|&seed| scope.spawn(move || session(imp, seed, seconds)))
                .collect();
            out.extend(runs.into_iter().map(|r| r.join().unwrap()));
        });
    }
    out
}
