//! A whole recorded session, as `exobench drive` runs it: one device (a
//! real one through any transport of [`crate::transport::registry`], the
//! simulated one in process, or the replay of a recording) behind the
//! host-side safety layer, the estimator and controller in the loop,
//! every tick recorded, and a safe end whatever happens: on a stop request
//! (Ctrl-C, SIGTERM: the device's emergency stop), at the session's end or
//! on an error, zero torque with the motors off first, then the recording
//! finished.
//!
//! A session starts disarmed. It arms at its first good frame when the
//! options say so ([`DriveOptions::arm`]), else when the operator asks
//! ([`crate::driver::safety::Operator::arm`]: the terminal panel's `a`
//! key); the panel's `s` key or space is the stop. A replay and the
//! simulator on a virtual clock arm at their first frame: nothing moves.

pub mod observe;
mod open;
mod panel;
pub mod rt;

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::config::pi_definition::embedded_definitions;
use crate::config::protocol::OnlineParams;
use crate::config::protocol::{ControllerKind, ControllerParams};
use crate::config::testbed::{SimTestbed, Testbed};
use crate::control::{Controller, InsolePhaseSource};
use crate::device::{Clock, Device, RealClock, VirtualClock};
use crate::driver::safety::{Operator, Request, Safety, SafetyConfig, SafetyCounts, SafetyEvent};
use crate::driver::{Driver, DriverStats, SessionEnd};
use crate::error::{Error, Result};
use crate::estimate::file::ModelFile;
use crate::estimate::online::{OnlineEstimator, OnlineNet};
use crate::estimate::{AnyModel, ModelPhaseSource};
use crate::foxglove::FoxgloveStream;
use crate::names::meta;
use crate::phase::InsolePhase;
use crate::pi::live::{write_values, Headline, LiveScorer};
use crate::pi::PiValue;
use crate::record::{McapRecorder, RecordingSummary};
use crate::replay::{Comparison, ReplayDevice};
use crate::session::panel::Panel;
use crate::sim::device::SimDevice;
use crate::tick::Backpressure;
use crate::tick::PhaseSource;
use crate::tick::Recorder;
use crate::transport::Opened;

/// Where the sensor frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A real device through a transport: `SCHEME` or `SCHEME:ADDRESS`
    /// ([`crate::transport::registry`]); `None`: the testbed's only device
    /// section.
    Device(Option<String>),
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
    pub foxglove_access: crate::foxglove::Access,
    /// φ̂ from the online trainer (starting from the model, when it is an
    /// MLP), retrained beside the tick as the protocol's `online` defaults
    /// say (every 20 s on the last 20 s, one sequential epoch).
    pub online: bool,
    /// A transport's credentials file (the UDP link's session key);
    /// `None`: the testbed's section's.
    pub secret: Option<PathBuf>,
    /// The device runs the estimator and controller itself (a transport
    /// whose device has [`Device::onboard`]); the host pushes the
    /// network's weights (at the start, then once a second, so a new
    /// network from the online trainer reaches it within a second) and
    /// commands the onboard mode.
    pub onboard: bool,
    /// Arm at the first good frame (the operator's decision, made when
    /// starting); else the session stays disarmed until the operator arms
    /// it through [`DriveOptions::operator`]. Whatever this says, a replay
    /// arms and stops where its recording's operator did (at its first
    /// frame for a recording without the safety layer's state), and the
    /// simulator on a virtual clock arms at its first frame.
    pub arm: bool,
    /// On a bench, with nobody wearing the device: arming is allowed when
    /// a replay fills some of the device's channels (refused otherwise,
    /// naming them). Recorded in the metadata, shown on the panel and in
    /// the live view.
    pub bench: bool,
    /// The network interface ROS 2's traffic keeps to, overriding the
    /// testbed's `device.ros2.interface`.
    pub ros2_interface: Option<String>,
    /// The ROS 2 node name the ROS tools see, overriding the testbed's
    /// `device.ros2.node`.
    pub ros2_node: Option<String>,
    /// Where the operator's arm and stop requests come from (the panel's
    /// keys); the session's own when `None`.
    pub operator: Option<Arc<Operator>>,
    /// The real-time provisions of a session in real time ([`rt`]).
    pub real_time: rt::RealTime,
}

impl DriveOptions {
    /// A session on `source`, recorded to `record`, with the defaults: the
    /// controller and model a replay recorded (else Blend on the insoles'
    /// phase), 10 s or the replay's length, no panel, no live view, no
    /// online training, disarmed until the operator arms.
    pub fn new(source: Source, testbed: PathBuf, record: PathBuf) -> Self {
        DriveOptions {
            source,
            testbed,
            controller: None,
            model: None,
            record,
            duration: None,
            scores: None,
            panel: false,
            foxglove: None,
            foxglove_access: crate::foxglove::Access::default(),
            online: false,
            secret: None,
            onboard: false,
            arm: false,
            bench: false,
            ros2_interface: None,
            ros2_node: None,
            operator: None,
            real_time: rt::RealTime::default(),
        }
    }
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
    /// The link's own counters by name (none for a device in process).
    pub link: Vec<(&'static str, u64)>,
    /// The safety layer's counts.
    pub safety: SafetyCounts,
    /// The safety layer's events, with their ticks.
    pub safety_events: Vec<SafetyEvent>,
    /// A replay's commands against the recorded ones.
    pub replay: Option<Comparison>,
    /// The controller that ran.
    pub controller: ControllerParams,
    /// The model that gave φ̂, if any.
    pub model: Option<PathBuf>,
    /// The live scores at the end: every trial indicator, by PI name.
    pub scores: BTreeMap<String, PiValue>,
    /// Their headline, as the panel and the live view showed it.
    pub headline: Headline,
    /// Where their PI files were written.
    pub scores_dir: PathBuf,
    /// Ticks live scoring could not keep up with (real time only).
    pub unscored: u64,
    /// What the real-time provisions came to, one line each.
    pub real_time: Vec<String>,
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
    let params = controller_params(opts, &recorded)?;
    let model = opts.model.clone().or_else(|| {
        recorded
            .get(meta::MODEL)
            .map(PathBuf::from)
            .filter(|p| p.is_file())
    });
    let period = replay
        .as_ref()
        .and_then(|r| {
            let named = recorded.get(meta::PERIOD).and_then(|p| p.parse().ok());
            named.or_else(|| r.period())
        })
        .unwrap_or(1.0 / f64::from(testbed.rates.control_hz));
    let ticks = match (opts.duration, &opts.source) {
        (Some(d), _) => Some((d / period).round() as u64),
        (None, Source::Replay(_)) => None,
        (None, _) => Some((10.0 / period).round() as u64),
    };
    // A transport's device is opened before the recording starts: an
    // address or section that is wrong is an error with nothing written.
    let (opened, device_name) = open::open_device(opts, &testbed)?;
    let mut md = metadata(
        &recorded,
        &params,
        period,
        device_name,
        &testbed,
        model.as_deref(),
    );
    let bench_only = open::said(opts, opened.as_ref(), &mut md)?;
    let real_time = matches!(
        opts.source,
        Source::Device(_) | Source::Sim { fast: false, .. }
    );
    // Real time: a full recorder queue drops records (counted) rather than
    // stall the tick; virtual time can wait.
    let bp = if real_time {
        Backpressure::Drop
    } else {
        Backpressure::Block
    };
    let rec = McapRecorder::create(&opts.record, md, bp)?;
    let scorer = LiveScorer::start(&embedded_definitions()?, 0.5, bp)?;
    if let Ok(mut v) = scorer.view_handle().lock() {
        v.bench = opts.bench;
    }
    let operator = opts.operator.clone().unwrap_or_default();
    let panel = opts
        .panel
        .then(|| Panel::start(scorer.view_handle(), operator.clone()));
    let stream = match opts.foxglove {
        Some(a) => Some(live_view(&opts.foxglove_access, a, period, &scorer)?),
        None => None,
    };
    let mut rec = ((rec, scorer), stream);
    let source = phase_source(opts, model.as_deref(), &testbed, period)?;
    let mut opened = opened;
    if opts.onboard {
        open::onboard_possible(opts, opened.as_mut(), source.as_ref())?;
    }
    let controller = Controller::new(params, &testbed);
    let safety = SafetyConfig {
        bench_only,
        ..SafetyConfig::of(&testbed)
    };
    // Last, so that only the tick's threads take the priority: the
    // recorder, scorer and views started above keep the normal one.
    let rt_lines = if real_time && opts.real_time.any() {
        let threads = opened.as_ref().map_or(&[][..], |o| &o.threads[..]);
        match opts.real_time.apply(threads) {
            Ok(lines) => lines,
            // Required and refused: the (empty) recording is finished.
            Err(e) => return finish(opts, rec, panel, Err(e), params, model, Vec::new()),
        }
    } else {
        Vec::new()
    };
    // A replay re-enacts its recording's operator: it arms and stops where
    // the recorded session did. A replay of a recording without the safety
    // layer's state and the simulator on a virtual clock are computations:
    // nothing physical moves, and no operator could press a key in time.
    let script = replay.as_ref().and_then(ReplayDevice::operator_script);
    let arm_at_start = match &opts.source {
        Source::Replay(_) => script.is_none(),
        Source::Sim { fast: true, .. } => true,
        _ => opts.arm,
    };
    let session = Session {
        testbed: &testbed,
        onboard: opts.onboard,
        source,
        controller,
        period,
        safety: if arm_at_start {
            safety.armed_at_start()
        } else {
            safety
        },
        operator,
        script: script.unwrap_or_default(),
        ticks,
        stop,
        sync: opened.as_ref().map_or(0.0, |o| o.frame_sync),
        link: opened.as_ref().map(|o| (o.name.clone(), o.first_frame_s)),
    };
    let chosen = Chosen {
        opened,
        replay,
        sim,
    };
    let outcome = run_on(
        session,
        &opts.source,
        chosen,
        &testbed,
        ticks,
        period,
        &mut rec,
    );
    finish(opts, rec, panel, outcome, params, model, rt_lines)
}

/// What a session ran on.
struct Chosen {
    opened: Option<Opened>,
    replay: Option<ReplayDevice>,
    sim: Option<SimTestbed>,
}

/// The sinks of a session: the recording, the live scores, the live view.
type Sinks = ((McapRecorder, LiveScorer), Option<FoxgloveStream>);

/// A session's outcome, the link's counters and a replay's comparison.
type Outcome = (Ended, Vec<(&'static str, u64)>, Option<Comparison>);

/// Runs the session on the device chosen, on its clock.
fn run_on(
    session: Session<'_>,
    source: &Source,
    chosen: Chosen,
    testbed: &Testbed,
    ticks: Option<u64>,
    period: f64,
    rec: &mut Sinks,
) -> Result<Outcome> {
    match (source, chosen.opened, chosen.replay, chosen.sim) {
        (_, Some(o), _, _) => session
            .run(o.device, RealClock::default(), rec)
            .map(|(r, d)| (r, d.device().link_report(), None)),
        (
            Source::Sim {
                subject,
                speed_kmh,
                fast,
                ..
            },
            _,
            _,
            Some(s),
        ) => {
            let walk = ticks.map_or(3600.0, |n| n as f64 * period);
            let dev = SimDevice::walking(&s, testbed, *subject, *speed_kmh, walk, period)?;
            if *fast {
                session.run(dev, VirtualClock::default(), rec)
            } else {
                session.run(dev, RealClock::default(), rec)
            }
            .map(|(r, _)| (r, Vec::new(), None))
        }
        (Source::Replay(_), _, Some(dev), _) => session
            .run(dev, VirtualClock::default(), rec)
            .map(|(r, d)| (r, Vec::new(), Some(d.device().comparison()))),
        _ => unreachable!(
            "a device is opened, a simulated source has its testbed, a replay its recording"
        ),
    }
}

/// Ends the sinks and writes the scores: zero torque went out already (ok
/// or not), so the recording is finished first, and the session's error
/// reported before the recording's.
fn finish(
    opts: &DriveOptions,
    rec: Sinks,
    panel: Option<Panel>,
    outcome: Result<Outcome>,
    params: ControllerParams,
    model: Option<PathBuf>,
    real_time: Vec<String>,
) -> Result<DriveReport> {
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
    let ((end, stats, safety, safety_events), link, replay) = outcome?;
    let recording = recording?;
    let scores_dir = opts
        .scores
        .clone()
        .unwrap_or_else(|| scores_beside(&recording.path));
    write_values(&scores_dir, &scores)?;
    Ok(DriveReport {
        headline: Headline {
            unscored,
            ..Headline::of(&scores)
        },
        scores,
        scores_dir,
        unscored,
        real_time,
        end,
        stats,
        recording,
        link,
        safety,
        safety_events,
        replay,
        controller: params,
        model,
    })
}

/// Where a session's PI files go by default: `<recording stem>_pi/`
/// beside the recording.
fn scores_beside(recording: &Path) -> PathBuf {
    let stem = recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    recording.with_file_name(format!("{stem}_pi"))
}

/// The controller: the one asked for, else the replayed recording's (its
/// parameters, or its kind with the defaults), else Blend.
fn controller_params(
    opts: &DriveOptions,
    recorded: &BTreeMap<String, String>,
) -> Result<ControllerParams> {
    Ok(
        match (opts.controller, recorded.get(meta::CONTROLLER_PARAMS)) {
            (Some(k), _) => ControllerParams::of(k),
            (None, Some(json)) => serde_json::from_str(json).map_err(|e| {
                Error::in_field(
                    replay_path(opts),
                    meta::CONTROLLER_PARAMS,
                    format!("not controller parameters: {e}"),
                )
            })?,
            (None, None) => {
                let kind = recorded
                    .get(meta::CONTROLLER)
                    .and_then(|n| ControllerKind::from_name(n))
                    .unwrap_or(ControllerKind::Blend);
                ControllerParams::of(kind)
            }
        },
    )
}

/// The recording's metadata: the replayed recording's subject, condition
/// and trial, and what this session ran.
fn metadata(
    recorded: &BTreeMap<String, String>,
    params: &ControllerParams,
    period: f64,
    device: String,
    testbed: &Testbed,
    model: Option<&Path>,
) -> BTreeMap<String, String> {
    let mut md: BTreeMap<String, String> = recorded
        .iter()
        .filter(|(k, _)| [meta::SUBJECT, meta::CONDITION, meta::TRIAL].contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    md.insert(meta::CONTROLLER.into(), params.kind.name().into());
    md.insert(
        meta::CONTROLLER_PARAMS.into(),
        serde_json::to_string(params).unwrap_or_default(),
    );
    md.insert(meta::PERIOD.into(), period.to_string());
    md.insert(meta::DEVICE.into(), device);
    md.insert(meta::TESTBED.into(), testbed.name.clone());
    if let Some(m) = model {
        md.insert(meta::MODEL.into(), m.display().to_string());
    }
    md
}

/// Starts the live view on `addr`, saying where it is (never the token)
/// and warning when it is reachable beyond this machine.
fn live_view(
    access: &crate::foxglove::Access,
    addr: std::net::SocketAddr,
    period: f64,
    scorer: &LiveScorer,
) -> Result<FoxgloveStream> {
    let tokened = access.token.is_some();
    let s = FoxgloveStream::start(
        addr,
        access.clone(),
        1.0 / period,
        Some(scorer.view_handle()),
    )?;
    let hint = if tokened { "/?token=…" } else { "" };
    eprintln!("foxglove: ws://{}{hint}", s.addr());
    if !addr.ip().is_loopback() {
        eprintln!(
            "warning: the live view listens on {addr}, beyond this machine{}",
            if tokened {
                ": only viewers with the token are admitted, but the stream is not \
                 encrypted (keep the network isolated)"
            } else {
                ", with no token: anyone who reaches it sees the session (set a \
                 token, or bind it to 127.0.0.1 unless the network is isolated)"
            }
        );
    }
    Ok(s)
}

/// Where φ̂ comes from: the online trainer (from the model, when it is an
/// MLP), the model, or the insoles.
fn phase_source(
    opts: &DriveOptions,
    model: Option<&Path>,
    testbed: &Testbed,
    period: f64,
) -> Result<Box<dyn PhaseSource>> {
    let loaded = match model {
        Some(m) => Some(ModelFile::read(m)?.model),
        None => None,
    };
    Ok(match (opts.online, loaded) {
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
        (false, None) => Box::new(InsolePhaseSource(detector(testbed))),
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
    safety: SafetyConfig,
    operator: Arc<Operator>,
    /// The operator's requests by tick, re-enacted (a replay's).
    script: Vec<(u64, Request)>,
    ticks: Option<u64>,
    stop: &'a AtomicBool,
    /// Fraction of a period a tick waits for a late frame (a transport's).
    sync: f64,
    /// A transport's link: its name, and how long to wait for its first
    /// frame, s.
    link: Option<(String, f64)>,
}

/// How a session ended, its counters, and its safety layer's counts and
/// events.
type Ended = (SessionEnd, DriverStats, SafetyCounts, Vec<SafetyEvent>);

impl Session<'_> {
    fn run<D: Device, C: Clock, R: Recorder>(
        self,
        dev: D,
        clock: C,
        rec: &mut R,
    ) -> Result<(Ended, Safety<D>)> {
        let every = (1.0 / self.period).round().max(1.0) as u64;
        let onboard = self.onboard;
        let (config, link) = match &self.link {
            Some((name, wait)) => (self.safety.with_first_frame(*wait), name.as_str()),
            None => (self.safety, "device"),
        };
        let safety = Safety::new(dev, config)
            .with_link(link)
            .with_operator(self.operator)
            .with_script(self.script);
        let mut d = Driver::new(
            safety,
            clock,
            self.source,
            self.controller,
            detector(self.testbed),
            self.period,
        )
        .with_frame_sync(self.sync)
        .with_onboard(self.onboard);
        // Between ticks, once a second: the network to an onboard device.
        let end = d.run_session_with(rec, self.ticks, self.stop, |d| {
            if onboard && d.stats().ticks % every == 1 {
                if let Some((version, net)) = d.phase_source().network() {
                    if let Some(o) = d.device_mut().onboard() {
                        o.push_weights(version, &net.sizes, &net.w)?;
                    }
                }
            }
            Ok(())
        })?;
        let stats = d.stats();
        let safety = d.into_device();
        let ended = (end, stats, safety.counts(), safety.events().to_vec());
        Ok((ended, safety))
    }
}
