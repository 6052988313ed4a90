//! A lab's own ROS 2 session watched and scored live (`exobench live
//! --ros2`): exobench joins the domain, subscribes to the topics of the
//! testbed's ingest map, records every message as it came, puts the
//! samples on the testbed's grid as a recording of them would be read
//! ([`crate::read::live`]), and scores each grid point with the same live
//! indicators as `drive` (the panel, the live view, PI files at the end).
//!
//! It publishes on no ROS topic (only `ros_discovery_info`, so the ROS
//! tools list it as a node): the lab's controller drives the exoskeleton. φ is
//! the insoles' (the testbed's contact thresholds), φ̂ the lab's own
//! estimate where the map has one, the torques scored the lab's commands.
//!
//! A message is timed by its DDS source timestamp (the publisher's clock
//! when it wrote it), else by when it was taken, and recorded with that
//! time as its log time: reading the recording afterwards puts the same
//! samples on the same grid. Bad messages (a wrong type, a field missing,
//! a value not finite) are counted per topic with the first error, and
//! recorded as they came.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::config::ingest_map::{IngestMap, Pick};
use crate::config::pi_definition::{embedded_definitions, Definition};
use crate::device::Mode;
use crate::driver::safety::Operator;
use crate::error::{Error, Result};
use crate::estimate::file::ModelFile;
use crate::estimate::ModelPhaseSource;
use crate::format::trial::FileKind;
use crate::ingest::Source;
use crate::names::meta;
use crate::phase::InsolePhase;
use crate::pi::live::{write_values, Headline, LiveScorer};
use crate::pi::PiValue;
use crate::read::live::{live_topics, LeftOut, LiveTopic};
use crate::record::cdr::Cdr;
use crate::record::raw::{RawRecorder, RawTopic};
use crate::session::panel::Panel;
use crate::tick::PhaseSource;
use crate::tick::{Backpressure, ControlOutput, Recorder, TickRecord};
use crate::transport::ros2::dds::Graph;
use crate::transport::ros2::node::{NodeName, DEFAULT_NODE};
use crate::transport::ros2::topics::{Topics, TopicsReport};

/// What to watch and where it goes.
#[derive(Debug, Clone)]
pub struct ObserveOptions {
    /// The lab's testbed: its ingest map names the topics and their types.
    pub testbed: PathBuf,
    /// The ROS 2 domain; `None`: `ROS_DOMAIN_ID`, else 0.
    pub domain: Option<u16>,
    /// The network interface DDS keeps to; `None`: as ROS 2's discovery
    /// settings say.
    pub interface: Option<String>,
    /// The node the ROS tools see (`exobench`, `/lab/exobench`); `None`:
    /// [`crate::transport::ros2::node::DEFAULT_NODE`].
    pub node: Option<String>,
    /// The recording of every message as it came.
    pub record: PathBuf,
    /// Seconds to watch from the first message; `None`: until stopped.
    pub duration: Option<f64>,
    /// Where the PI files go; `None`: beside the recording, `<stem>_pi/`.
    pub scores: Option<PathBuf>,
    /// The one-line live panel on the terminal.
    pub panel: bool,
    /// The Foxglove live view's address.
    pub foxglove: Option<SocketAddr>,
    /// Who may watch the live view.
    pub foxglove_access: crate::foxglove::Access,
    /// A model file for exobench's φ̂ (recorded where the map reads φ̂);
    /// `None`: the lab's own φ̂, where the map has one.
    pub model: Option<PathBuf>,
    /// Stop after this long with no message at all once one has come, s
    /// (`None`: never); before the first, the session waits.
    pub idle_timeout: Option<f64>,
}

/// What a watched session came to.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserveReport {
    /// The domain joined.
    pub domain: u16,
    /// The recording.
    pub recording: PathBuf,
    /// The topics' and channels' counts, and the grid points scored and
    /// skipped.
    pub topics: TopicsReport,
    /// The scores at the end, by PI name.
    pub scores: BTreeMap<String, PiValue>,
    /// Their headline.
    pub headline: Headline,
    /// Where the PI files went.
    pub scores_dir: PathBuf,
    /// The indicators not scored, each with the topic it lacked
    /// (`no /cuff/l_thigh message in 14.0 s`).
    pub unscored_pis: Vec<(String, String)>,
}

/// exobench's own φ̂: the element of the topic's `data` it fills, the
/// message's data (zeros before it), and the model.
type OwnEstimate = (usize, Vec<f64>, ModelPhaseSource);

/// With a model, φ̂ is exobench's: recorded on the topic the map reads φ̂
/// from (the recording's last channel), which is taken out of `topics`
/// (not subscribed to) and returned.
fn own_estimate(
    opts: &ObserveOptions,
    src: &Source,
    topics: &mut Vec<LiveTopic>,
) -> Result<(Option<OwnEstimate>, Option<LiveTopic>)> {
    let Some(m) = &opts.model else {
        return Ok((None, None));
    };
    let (topic, index) = estimate_topic(&src.map, &src.path)?;
    // live_topics gives every topic of the map, this one among them.
    let at = topics
        .iter()
        .position(|t| t.topic == topic)
        .ok_or_else(|| Error::in_field(&src.path, "ingest.mcap", format!("no topic `{topic}`")))?;
    let def = topics.remove(at);
    let data = vec![0.0; index + 1];
    let model = ModelPhaseSource(ModelFile::read(m)?.model);
    Ok((Some((index, data, model)), Some(def)))
}

/// Watches the lab's session until `stop`, the duration or the idle
/// timeout; `ready` is called once the subscriptions exist.
pub fn observe(
    opts: &ObserveOptions,
    stop: &AtomicBool,
    ready: &dyn Fn(u16),
) -> Result<ObserveReport> {
    let src = Source::load(&opts.testbed)?;
    let mut topics = live_topics(&src.map, &src.path)?;
    let (mut estimate, estimate_topic_def) = own_estimate(opts, &src, &mut topics)?;
    let domain = crate::transport::ros2::dds::domain(opts.domain)?;
    let node = NodeName::parse(opts.node.as_deref().unwrap_or(DEFAULT_NODE))?;
    let graph = Graph::join(domain, opts.interface.as_deref())?;
    let mut subs = Topics::subscribe(
        &graph,
        topics,
        &src.map,
        &src.path,
        src.rate_hz,
        Some(LEFT_OUT_AFTER_S),
    )?;
    graph.announce(&node)?;
    let mut md = BTreeMap::new();
    md.insert(meta::DEVICE.into(), format!("ros2:domain {domain}"));
    md.insert(meta::TESTBED.into(), src.name.clone());
    md.insert(meta::PERIOD.into(), (1.0 / src.rate_hz).to_string());
    let raw_topics: Vec<RawTopic> = subs
        .topics()
        .iter()
        .chain(&estimate_topic_def)
        .map(|t| RawTopic {
            topic: t.topic.clone(),
            msg_type: t.msg_type.clone(),
            definition: t.definition.clone(),
        })
        .collect();
    let estimate_channel = subs.topics().len();
    if let Some(m) = &opts.model {
        md.insert(meta::MODEL.into(), m.display().to_string());
    }
    let mut rec = RawRecorder::create(&opts.record, md, &raw_topics)?;
    let definitions = embedded_definitions()?;
    let mut scorer = LiveScorer::start(&definitions, 0.5, Backpressure::Drop)?;
    let panel = opts
        .panel
        .then(|| Panel::start(scorer.view_handle(), Arc::new(Operator::default())));
    let mut stream = opts
        .foxglove
        .map(|a| super::live_view(&opts.foxglove_access, a, 1.0 / src.rate_hz, &scorer))
        .transpose()?;
    ready(domain);

    let mut first_msg: Option<Instant> = None;
    let mut idle_since: Option<Instant> = None;
    let mut phase = InsolePhase::new(src.contact.0, src.contact.1);
    let mut ticks = 0u64;
    let mut cdr = Cdr::default();
    let mut outcome: Result<()> = Ok(());
    'watch: while !stop.load(Ordering::Relaxed) {
        let took = match subs.poll(|k, ns, publish_ns, msg| rec.write(k, ns, publish_ns, msg)) {
            Ok(t) => t,
            Err(e) => {
                outcome = Err(e);
                break;
            }
        };
        while let Some(g) = subs.next_frame() {
            let t = g.frame.time;
            let mut phase_hat = g.phase_hat;
            if let Some((index, data, source)) = &mut estimate {
                phase_hat = source.estimate(&g.frame).clamp(-1.0, 1.0);
                data[*index] = phase_hat;
                if let Err(e) = rec.write(estimate_channel, g.ns, g.ns, cdr.multi_array(data)) {
                    outcome = Err(e);
                    break 'watch;
                }
            }
            let r = TickRecord {
                tick: ticks,
                host_time: t,
                frame: g.frame,
                fresh: true,
                mode: Mode::Off,
                phase: phase.update(t, &g.frame.fsr).phase,
                phase_hat,
                control: ControlOutput {
                    torque: g.command,
                    ..ControlOutput::default()
                },
                ..TickRecord::default()
            };
            scorer.record(&r);
            stream.record(&r);
            ticks += 1;
        }
        let now = Instant::now();
        if took {
            idle_since = Some(now);
            first_msg.get_or_insert(now);
        }
        subs.look_for_other_types(&graph, false);
        if let (Some(d), Some(f)) = (opts.duration, first_msg) {
            if now.duration_since(f).as_secs_f64() >= d {
                break;
            }
        }
        if let (Some(idle), Some(since)) = (opts.idle_timeout, idle_since) {
            if now.duration_since(since).as_secs_f64() >= idle {
                break;
            }
        }
        if !took {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    subs.look_for_other_types(&graph, true);
    let report = subs.report();
    drop(subs);
    if let Some(s) = stream.take() {
        s.stop();
    }
    let recording = rec.finish();
    let unscored = scorer.dropped();
    let mut scores = scorer.finish();
    let unscored_pis = drop_unscored(&mut scores, &definitions, &report, src.rate_hz);
    if let Some(p) = panel {
        p.stop();
    }
    outcome?;
    let recording = recording?;
    let scores_dir = opts
        .scores
        .clone()
        .unwrap_or_else(|| super::scores_beside(&recording));
    write_values(&scores_dir, &scores)?;
    Ok(ObserveReport {
        domain,
        recording,
        topics: report,
        headline: Headline {
            unscored,
            ..Headline::of(&scores)
        },
        scores,
        scores_dir,
        unscored_pis,
    })
}

/// How long a mapped topic may be missing from the start, or silent, while
/// the others come, before the live grid leaves it out: the indicators
/// that read it are then not scored, and the rest are.
pub const LEFT_OUT_AFTER_S: f64 = 2.0;

/// What a left-out topic costs: the indicators that read it, only. Each
/// indicator that reads a channel the grid left out is taken out of
/// `scores` and returned with why (the first such channel's topic).
fn drop_unscored(
    scores: &mut BTreeMap<String, PiValue>,
    definitions: &BTreeMap<String, Definition>,
    report: &TopicsReport,
    rate_hz: f64,
) -> Vec<(String, String)> {
    let seconds = report.points as f64 / rate_hz;
    let mut out = Vec::new();
    for (name, d) in definitions {
        let wants = |channel: &str| {
            d.inputs.iter().any(|i| {
                i.columns
                    .iter()
                    .any(|c| channel.split_once('.') == Some((i.kind.as_str(), c.as_str())))
            })
        };
        if let Some((_, topic, why)) = report.left_out.iter().find(|(c, _, _)| wants(c)) {
            let said = match why {
                LeftOut::Never => format!("no {topic} message in {seconds:.1} s"),
                LeftOut::StoppedAt(t) => format!("{topic} stopped {t:.1} s in"),
            };
            scores.remove(name);
            out.push((name.clone(), said));
        }
    }
    out
}

/// Where the map reads φ̂ from, for recording exobench's: the topic and
/// the element of its `data`. It must be a `std_msgs/msg/Float64MultiArray`
/// `data[i]` (as the Wearable Walker's testbed maps `/exo/phase`); errors
/// name the map's entry.
fn estimate_topic(map: &IngestMap, path: &Path) -> Result<(String, usize)> {
    for (i, e) in map.mcap.iter().enumerate() {
        for c in e.parsed(path, &format!("ingest.mcap[{i}]"))? {
            if c.kind != FileKind::Phase || c.column != crate::names::PHASE_ESTIMATE {
                continue;
            }
            return match (e.msg_type.as_deref(), &c.field[..], &c.pick) {
                (Some(crate::transport::ros2::COMMAND_TYPE), "data", Pick::Index(k)) => {
                    Ok((e.topic.clone(), *k))
                }
                _ => Err(Error::in_field(
                    path,
                    format!("ingest.mcap[{i}]"),
                    "to record exobench's φ̂ here, phase.phase_estimate must be `data[i]` of a \
                     std_msgs/msg/Float64MultiArray topic",
                )),
            };
        }
    }
    Err(Error::in_field(
        path,
        "ingest.mcap",
        "with a model, exobench records its φ̂ where the map reads phase.phase_estimate: map it \
         (as testbeds/wearable_walker.yaml maps /exo/phase `data[1]`)",
    ))
}
