//! A whole recorded session, as `exobench drive` runs it: one device (the
//! real one over UDP, the simulated one in process, or the replay of a
//! recording), the estimator and controller in the loop, every tick
//! recorded, and a safe end whatever happens: on a stop request (Ctrl-C),
//! at the session's end or on an error, zero torque with the motors off
//! first, then the recording finished.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::control::{Controller, InsolePhaseSource};
use crate::device::replay::{Comparison, ReplayDevice};
use crate::device::udp::{LinkCounters, UdpDevice};
use crate::device::{Clock, Device, RealClock, VirtualClock};
use crate::driver::{Driver, DriverStats, SessionEnd};
use crate::error::{Error, Result};
use crate::estimate::file::ModelFile;
use crate::estimate::online::{OnlineEstimator, OnlineNet};
use crate::estimate::{AnyModel, ModelPhaseSource};
use crate::names::meta;
use crate::phase::InsolePhase;
use crate::pi::definition::embedded_definitions;
use crate::pi::live::{write_values, LiveScorer, LiveView};
use crate::pi::PiValue;
use crate::protocol::OnlineParams;
use crate::protocol::{ControllerKind, ControllerParams};
use crate::record::foxglove::FoxgloveStream;
use crate::record::{Backpressure, McapRecorder, RecordingSummary};
use crate::sim::device::SimDevice;
use crate::testbed::{SimTestbed, Testbed};
use crate::tick::PhaseSource;
use crate::tick::Recorder;

/// Where the sensor frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// The device over UDP at this address.
    Udp(SocketAddr),
    /// The simulated Wearable Walker in process.
    Sim {
        /// The simulated testbed (its `testbed:` names the device testbed).
        testbed: PathBuf,
        /// Which virtual subject walks (1-based).
        subject: u32,
        /// Treadmill speed, km/h.
        speed_kmh: f64,
        /// As fast as possible on a virtual clock (else in real time).
        fast: bool,
    },
    /// A recorded session (`.mcap`) or a standardized trial (its prefix or
    /// one of its files), as fast as possible.
    Replay(PathBuf),
}

/// What to drive and how.
#[derive(Debug, Clone)]
pub struct DriveOptions {
    /// The device.
    pub source: Source,
    /// The device testbed (rates, contact thresholds, limits, network). For
    /// a simulated device, the one its simulated testbed names.
    pub testbed: PathBuf,
    /// The controller; `None`: a replay's recorded controller with its
    /// parameters, else Blend.
    pub controller: Option<ControllerKind>,
    /// A model file for φ̂; `None`: a replay's recorded model if its file is
    /// there, else the insoles' phase.
    pub model: Option<PathBuf>,
    /// The session recording.
    pub record: PathBuf,
    /// Seconds to drive; `None`: until the device finishes (a replay) or 10 s.
    pub duration: Option<f64>,
    /// Where the live scores' PI files go; `None`: beside the recording,
    /// `<recording stem>_pi/`.
    pub scores: Option<PathBuf>,
    /// Show a one-line live panel on the terminal (stderr).
    pub panel: bool,
    /// Stream the session to Foxglove over WebSocket at this address (port
    /// 0 picks one; the address is written to stderr as `foxglove: ws://…`).
    pub foxglove: Option<SocketAddr>,
    /// Who may watch the live view: a token, more origins.
    pub foxglove_access: crate::record::foxglove::Access,
    /// φ̂ from the online trainer (starting from the model, when it is an
    /// MLP), retrained beside the tick as the protocol's `online` defaults
    /// say (every 20 s on the last 20 s, one sequential epoch).
    pub online: bool,
    /// UDP only: the session key's file; `None`: the testbed's
    /// `network.key_file`.
    pub key: Option<PathBuf>,
    /// UDP only: the device runs the estimator and controller itself
    /// ([`crate::device::onboard`]); the host pushes the network's weights
    /// (at the start, then once a second, so a new network from the online
    /// trainer reaches it within a second) and commands the onboard mode.
    pub onboard: bool,
}

/// What a session did.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveReport {
    /// Why it ended.
    pub end: SessionEnd,
    /// The driver's counters.
    pub stats: DriverStats,
    /// The recording.
    pub recording: RecordingSummary,
    /// The UDP link's counters.
    pub link: Option<LinkCounters>,
    /// A replay's commands against the recorded ones.
    pub replay: Option<Comparison>,
    /// The controller that ran.
    pub controller: ControllerParams,
    /// The model that gave φ̂, if any.
    pub model: Option<PathBuf>,
    /// The live scores at the end: every trial indicator, by PI name.
    pub scores: BTreeMap<String, PiValue>,
    /// Where their PI files were written.
    pub scores_dir: PathBuf,
    /// Ticks live scoring could not keep up with (real time only).
    pub unscored: u64,
}

/// Runs one session; `stop` ends it early (set it from a signal handler).
pub fn drive(opts: &DriveOptions, stop: &AtomicBool) -> Result<DriveReport> {
    let (testbed, sim) = match &opts.source {
        Source::Sim { testbed, .. } => {
            let (s, t) = SimTestbed::load(testbed)?;
            (t, Some(s))
        }
        _ => (Testbed::load(&opts.testbed)?, None),
    };
    let replay = match &opts.source {
        Source::Replay(p) => Some(ReplayDevice::open_any(p)?),
        _ => None,
    };
    let recorded = replay
        .as_ref()
        .map(|r| r.metadata().clone())
        .unwrap_or_default();
    let params = match (opts.controller, recorded.get(meta::CONTROLLER_PARAMS)) {
        (Some(k), _) => ControllerParams::of(k),
        (None, Some(json)) => serde_json::from_str(json).map_err(|e| {
            Error::in_field(
                replay_path(opts),
                meta::CONTROLLER_PARAMS,
                format!("not controller parameters: {e}"),
            )
        })?,
        (None, None) => {
            let kind = match recorded.get(meta::CONTROLLER).map(String::as_str) {
                Some("none") => ControllerKind::None,
                Some("fsm") => ControllerKind::Fsm,
                Some("sfsm") => ControllerKind::Sfsm,
                _ => ControllerKind::Blend,
            };
            ControllerParams::of(kind)
        }
    };
    let model = opts.model.clone().or_else(|| {
        recorded
            .get(meta::MODEL)
            .map(PathBuf::from)
            .filter(|p| p.is_file())
    });
    let period = match &replay {
        Some(r) => recorded
            .get(meta::PERIOD)
            .and_then(|p| p.parse().ok())
            .or_else(|| r.period())
            .unwrap_or(1.0 / f64::from(testbed.rates.control_hz)),
        None => 1.0 / f64::from(testbed.rates.control_hz),
    };
    let ticks = match (opts.duration, &opts.source) {
        (Some(d), _) => Some((d / period).round() as u64),
        (None, Source::Replay(_)) => None,
        (None, _) => Some((10.0 / period).round() as u64),
    };
    let device_name = match &opts.source {
        Source::Udp(a) => format!("udp:{a}"),
        Source::Sim { .. } => "sim".to_owned(),
        Source::Replay(p) => format!("replay:{}", p.display()),
    };
    let mut md: BTreeMap<String, String> = recorded
        .iter()
        .filter(|(k, _)| [meta::SUBJECT, meta::CONDITION, meta::TRIAL].contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    md.insert(meta::CONTROLLER.into(), params.kind.name().into());
    md.insert(
        meta::CONTROLLER_PARAMS.into(),
        serde_json::to_string(&params).unwrap_or_default(),
    );
    md.insert(meta::PERIOD.into(), period.to_string());
    md.insert(meta::DEVICE.into(), device_name);
    md.insert(meta::TESTBED.into(), testbed.name.clone());
    if let Some(m) = &model {
        md.insert(meta::MODEL.into(), m.display().to_string());
    }
    let real_time = matches!(
        opts.source,
        Source::Udp(_) | Source::Sim { fast: false, .. }
    );
    // Real time: a full recorder queue drops records (counted) rather than
    // stall the tick; virtual time can wait.
    let rec = McapRecorder::create(
        &opts.record,
        md,
        if real_time {
            Backpressure::Drop
        } else {
            Backpressure::Block
        },
    )?;
    let scorer = LiveScorer::start(
        &embedded_definitions()?,
        0.5,
        if real_time {
            Backpressure::Drop
        } else {
            Backpressure::Block
        },
    )?;
    let panel = opts.panel.then(|| Panel::start(scorer.view_handle()));
    let stream = match opts.foxglove {
        Some(a) => {
            let tokened = opts.foxglove_access.token.is_some();
            let s = FoxgloveStream::start(
                a,
                opts.foxglove_access.clone(),
                1.0 / period,
                Some(scorer.view_handle()),
            )?;
            // The token is never printed: the viewer's operator has it.
            let hint = if tokened { "/?token=…" } else { "" };
            eprintln!("foxglove: ws://{}{hint}", s.addr());
            if !a.ip().is_loopback() {
                eprintln!(
                    "warning: the live view listens on {a}, beyond this machine{}",
                    if tokened {
                        ": only viewers with the token are admitted, but the stream is not \
                         encrypted (keep the network isolated)"
                    } else {
                        ", with no token: anyone who reaches it sees the session (set a \
                         token, or bind it to 127.0.0.1 unless the network is isolated)"
                    }
                );
            }
            Some(s)
        }
        None => None,
    };
    let mut rec = ((rec, scorer), stream);
    let loaded = match &model {
        Some(m) => Some(ModelFile::read(m)?.model),
        None => None,
    };
    let source: Box<dyn PhaseSource> = match (opts.online, loaded) {
        (true, m) => {
            let initial = match m {
                Some(AnyModel::Mlp(m)) => Some(OnlineNet {
                    net: m.0.net.clone(),
                    input: m.0.input.clone(),
                    target: m.0.target.clone(),
                }),
                _ => None,
            };
            let contact = (testbed.insoles.contact_on_n, testbed.insoles.contact_off_n);
            Box::new(OnlineEstimator::start(
                &OnlineParams::default(),
                1.0 / period,
                contact,
                initial,
            ))
        }
        (false, Some(m)) => Box::new(ModelPhaseSource(m)),
        (false, None) => Box::new(InsolePhaseSource(detector(&testbed))),
    };
    if opts.onboard && !matches!(opts.source, Source::Udp(_)) {
        return Err(Error::Usage(
            "an onboard controller: only a device over UDP runs one of its own".into(),
        ));
    }
    if opts.onboard && source.network().is_none() && !opts.online {
        return Err(Error::Usage(
            "an onboard controller runs a network: give an MLP model, or train online".into(),
        ));
    }
    let controller = Controller::new(params, &testbed);
    let watchdog = f64::from(testbed.network.watchdog_ms) / 1000.0;
    let session = Session {
        testbed: &testbed,
        onboard: opts.onboard,
        source,
        controller,
        period,
        watchdog,
        ticks,
        stop,
        sync: if matches!(opts.source, Source::Udp(_)) {
            0.5
        } else {
            0.0
        },
    };
    let outcome = match (&opts.source, replay, sim) {
        (Source::Udp(peer), _, _) => {
            let local: SocketAddr = if peer.ip().is_loopback() {
                "127.0.0.1:0".parse().expect("an address")
            } else {
                testbed.network.local.parse().map_err(|_| {
                    Error::in_field(
                        &opts.testbed,
                        "network.local",
                        format!("`{}` is not an address", testbed.network.local),
                    )
                })?
            };
            let key = crate::device::wire::Key::resolve(
                opts.key.as_deref(),
                testbed.network.key_file.as_deref(),
                &opts.testbed,
            )?;
            let dev = UdpDevice::connect(local, *peer, key)?;
            let every = (1.0 / period).round().max(1.0) as u64;
            let onboard = opts.onboard;
            // Between ticks, once a second: the network to an onboard device.
            let push = move |d: &mut Driver<UdpDevice, RealClock, Box<dyn PhaseSource>>| {
                if onboard && d.stats().ticks % every == 1 {
                    if let Some((version, net)) = d.phase_source().network() {
                        d.device_mut().push_weights(version, &net.sizes, &net.w)?;
                    }
                }
                Ok(())
            };
            session
                .run(dev, RealClock::default(), &mut rec, push)
                .map(|(end, stats, d)| (end, stats, Some(d.counters()), None))
        }
        (
            Source::Sim {
                subject,
                speed_kmh,
                fast,
                ..
            },
            _,
            Some(s),
        ) => {
            let walk = ticks.map_or(3600.0, |n| n as f64 * period);
            let dev = SimDevice::walking(&s, &testbed, *subject, *speed_kmh, walk, period)?;
            if *fast {
                session.run(dev, VirtualClock::default(), &mut rec, |_| Ok(()))
            } else {
                session.run(dev, RealClock::default(), &mut rec, |_| Ok(()))
            }
            .map(|(end, stats, _)| (end, stats, None, None))
        }
        (Source::Replay(_), Some(dev), _) => session
            .run(dev, VirtualClock::default(), &mut rec, |_| Ok(()))
            .map(|(end, stats, d)| (end, stats, None, Some(d.comparison()))),
        _ => unreachable!("a simulated source has its testbed, a replay its recording"),
    };
    // Zero torque went out already (ok or not); now finish the recording,
    // and report the session's error before the recording's.
    let ((rec, scorer), stream) = rec;
    if let Some(s) = stream {
        s.stop();
    }
    let recording = rec.finish();
    let unscored = scorer.dropped();
    let scores = scorer.finish();
    if let Some(p) = panel {
        p.stop();
    }
    let (end, stats, link, replay) = outcome?;
    let recording = recording?;
    let scores_dir = opts.scores.clone().unwrap_or_else(|| {
        let stem = recording
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        recording.path.with_file_name(format!("{stem}_pi"))
    });
    write_values(&scores_dir, &scores)?;
    Ok(DriveReport {
        scores,
        scores_dir,
        unscored,
        end,
        stats,
        recording,
        link,
        replay,
        controller: params,
        model,
    })
}

fn replay_path(opts: &DriveOptions) -> &Path {
    match &opts.source {
        Source::Replay(p) => p,
        _ => &opts.record,
    }
}

fn detector(t: &Testbed) -> InsolePhase {
    InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n)
}

/// Everything of a session but its device and clock.
struct Session<'a> {
    testbed: &'a Testbed,
    onboard: bool,
    source: Box<dyn PhaseSource>,
    controller: Controller,
    period: f64,
    watchdog: f64,
    ticks: Option<u64>,
    stop: &'a AtomicBool,
    /// Fraction of a period a tick waits for a late frame (UDP only).
    sync: f64,
}

impl Session<'_> {
    fn run<D: Device, C: Clock, R: Recorder>(
        self,
        dev: D,
        clock: C,
        rec: &mut R,
        between: impl FnMut(&mut Driver<D, C, Box<dyn PhaseSource>>) -> Result<()>,
    ) -> Result<(SessionEnd, DriverStats, D)> {
        let mut d = Driver::new(
            dev,
            clock,
            self.source,
            self.controller,
            detector(self.testbed),
            self.period,
        )
        .with_watchdog(self.watchdog)
        .with_frame_sync(self.sync)
        .with_onboard(self.onboard);
        let end = d.run_session_with(rec, self.ticks, self.stop, between)?;
        let stats = d.stats();
        Ok((end, stats, d.into_device()))
    }
}

/// The terminal panel: the live view's line, redrawn every half second.
struct Panel {
    stop: std::sync::Arc<AtomicBool>,
    handle: std::thread::JoinHandle<()>,
}

impl Panel {
    fn start(view: std::sync::Arc<std::sync::Mutex<LiveView>>) -> Panel {
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || {
            use std::io::Write;
            while !s.load(std::sync::atomic::Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(500));
                let line = view.lock().map(|v| v.line()).unwrap_or_default();
                let mut e = std::io::stderr().lock();
                let _ = write!(e, "\r\x1b[2K{line}");
                let _ = e.flush();
            }
            eprintln!();
        });
        Panel { stop, handle }
    }

    fn stop(self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = self.handle.join();
    }
}
