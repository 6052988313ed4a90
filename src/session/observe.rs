//! A lab's own ROS 2 session watched and scored live (`exobench live
//! --ros2`): exobench joins the domain, subscribes to the topics of the
//! testbed's ingest map, records every message as it came, puts the
//! samples on the testbed's grid as a recording of them would be read
//! ([`crate::read::live`]), and scores each grid point with the same live
//! indicators as `drive` (the panel, the live view, PI files at the end).
//!
//! It never publishes: the lab's controller drives the exoskeleton. φ is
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

use crate::config::pi_definition::embedded_definitions;
use crate::device::Mode;
use crate::driver::safety::Operator;
use crate::error::Result;
use crate::foxglove::FoxgloveStream;
use crate::ingest::Source;
use crate::names::meta;
use crate::phase::InsolePhase;
use crate::pi::live::{write_values, Headline, LiveScorer};
use crate::pi::PiValue;
use crate::read::live::{
    frame_of, live_topics, FrameSlot, LiveChannelStats, LiveDecoder, LiveGrid, LiveTopic,
};
use crate::record::raw::{RawRecorder, RawTopic};
use crate::session::panel::Panel;
use crate::tick::{Backpressure, ControlOutput, Recorder, TickRecord};
use crate::transport::ros2::dds::{timestamp_ns, Graph, Reader};

/// What to watch and where it goes.
#[derive(Debug, Clone)]
pub struct ObserveOptions {
    /// The lab's testbed: its ingest map names the topics and their types.
    pub testbed: PathBuf,
    /// The ROS 2 domain; `None`: `ROS_DOMAIN_ID`, else 0.
    pub domain: Option<u16>,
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
    /// Stop after this long with no message at all, s (`None`: never).
    pub idle_timeout: Option<f64>,
}

/// One topic's counts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicReport {
    /// The topic.
    pub topic: String,
    /// Its type.
    pub msg_type: String,
    /// Messages taken.
    pub messages: u64,
    /// Messages that did not decode or map (a wrong type, a field
    /// missing, a value not finite).
    pub bad: u64,
    /// The first bad message's error.
    pub first_error: Option<String>,
    /// Times it went silent for longer than the map's `max_gap_s` and then
    /// sent again (a publisher that stalled, or vanished and came back).
    pub stalls: u64,
    /// How long it had been silent when the last message of any topic
    /// came, s, when that is longer than the map's `max_gap_s` (its
    /// publisher gone); 0 else.
    pub silent_at_end_s: f64,
    /// Types other than the testbed's that the topic is published as
    /// (`ros2 topic info` names): DDS delivers none of their messages.
    pub other_types: Vec<String>,
    /// Its mean rate over the session, Hz.
    pub rate_hz: f64,
    /// Publish-to-take latency, median and largest, s (same-host clocks).
    pub latency_s: (f64, f64),
}

/// What a watched session came to.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserveReport {
    /// The domain joined.
    pub domain: u16,
    /// The recording.
    pub recording: PathBuf,
    /// Grid points scored.
    pub ticks: u64,
    /// Grid points skipped (a gap on some channel).
    pub skipped: u64,
    /// Per topic.
    pub topics: Vec<TopicReport>,
    /// Per mapped channel (`type.column`): out of order, duplicated,
    /// pushed out.
    pub channels: Vec<(String, LiveChannelStats)>,
    /// The scores at the end, by PI name.
    pub scores: BTreeMap<String, PiValue>,
    /// Their headline.
    pub headline: Headline,
    /// Where the PI files went.
    pub scores_dir: PathBuf,
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Watches the lab's session until `stop`, the duration or the idle
/// timeout; `ready` is called once the subscriptions exist.
pub fn observe(
    opts: &ObserveOptions,
    stop: &AtomicBool,
    ready: &dyn Fn(u16),
) -> Result<ObserveReport> {
    let src = Source::load(&opts.testbed)?;
    let topics = live_topics(&src.map, &src.path)?;
    let mut decoder = LiveDecoder::new(&topics, &src.map, &src.path)?;
    let slots: Vec<Option<FrameSlot>> = decoder.channels().iter().map(FrameSlot::of).collect();
    let mut grid = LiveGrid::new(decoder.optional(&topics), src.rate_hz, src.map.max_gap_s);
    let domain = crate::transport::ros2::dds::domain(opts.domain)?;
    let graph = Graph::join(domain)?;
    // A reader keeps a second of its topic at 10 times the grid's rate:
    // more than a poll ever waits, and bounded whatever a publisher sends.
    let depth = ((src.rate_hz * 10.0) as i32).clamp(64, 100_000);
    let mut readers: Vec<Reader> = topics
        .iter()
        .map(|t| graph.reader(&t.topic, &t.msg_type, depth))
        .collect::<Result<_>>()?;
    let mut md = BTreeMap::new();
    md.insert(meta::DEVICE.into(), format!("ros2:domain {domain}"));
    md.insert(meta::TESTBED.into(), src.name.clone());
    md.insert(meta::PERIOD.into(), (1.0 / src.rate_hz).to_string());
    let raw_topics: Vec<RawTopic> = topics
        .iter()
        .map(|t| RawTopic {
            topic: t.topic.clone(),
            msg_type: t.msg_type.clone(),
            definition: t.definition.clone(),
        })
        .collect();
    let mut rec = RawRecorder::create(&opts.record, md, &raw_topics)?;
    let mut scorer = LiveScorer::start(&embedded_definitions()?, 0.5, Backpressure::Drop)?;
    let panel = opts
        .panel
        .then(|| Panel::start(scorer.view_handle(), Arc::new(Operator::default())));
    let mut stream = match opts.foxglove {
        Some(a) => Some(FoxgloveStream::start(
            a,
            opts.foxglove_access.clone(),
            src.rate_hz,
            Some(scorer.view_handle()),
        )?),
        None => None,
    };
    if let Some(s) = &stream {
        eprintln!("foxglove: ws://{}", s.addr());
    }
    ready(domain);

    let mut reports: Vec<TopicReport> = topics
        .iter()
        .map(|t| TopicReport {
            topic: t.topic.clone(),
            msg_type: t.msg_type.clone(),
            ..TopicReport::default()
        })
        .collect();
    let mut latencies: Vec<Vec<f64>> = vec![Vec::new(); topics.len()];
    let mut last_seen: Vec<Option<Instant>> = vec![None; topics.len()];
    let mut stalled = vec![false; topics.len()];
    let mut first_msg: Option<Instant> = None;
    let mut first_last_ns: Vec<(u64, u64)> = vec![(0, 0); topics.len()];
    let mut idle_since = Instant::now();
    let mut looked = Instant::now();
    let mut row = vec![0.0; decoder.channels().len()];
    let mut phase = InsolePhase::new(src.contact.0, src.contact.1);
    let mut prev: Option<(f64, [f64; 6])> = None;
    let mut ticks = 0u64;
    let max_gap = Duration::from_secs_f64(src.map.max_gap_s.max(1e-3));
    let source_name = PathBuf::from(format!("ros2 domain {domain}"));
    let mut outcome: Result<()> = Ok(());
    'watch: while !stop.load(Ordering::Relaxed) {
        let mut took = false;
        for (k, r) in readers.iter_mut().enumerate() {
            loop {
                let s = match r.take_next_sample() {
                    Ok(Some(s)) => s,
                    Ok(None) => break,
                    Err(e) => {
                        let rep = &mut reports[k];
                        rep.bad += 1;
                        rep.first_error
                            .get_or_insert_with(|| format!("{}: {e}", rep.topic));
                        break;
                    }
                };
                took = true;
                let taken = now_ns();
                let sent = s.sample_info().source_timestamp().map(timestamp_ns);
                let ns = sent.unwrap_or(taken);
                if let Some(p) = sent {
                    latencies[k].push(taken.saturating_sub(p) as f64 * 1e-9);
                    if latencies[k].len() > 100_000 {
                        latencies[k].drain(..50_000);
                    }
                }
                let msg = s.into_value();
                if let Err(e) = rec.write(k, ns, sent.unwrap_or(ns), &msg.0) {
                    outcome = Err(e);
                    break 'watch;
                }
                let rep = &mut reports[k];
                rep.messages += 1;
                let fl = &mut first_last_ns[k];
                if rep.messages == 1 {
                    fl.0 = ns;
                }
                fl.1 = ns;
                let now = Instant::now();
                last_seen[k] = Some(now);
                // Silent past the gap and back: a stall (a publisher that
                // vanished and came back, or one that stopped for a while).
                if stalled[k] {
                    rep.stalls += 1;
                }
                stalled[k] = false;
                first_msg.get_or_insert(now);
                if let Err(e) = decoder.decode(&source_name, k, ns, &msg.0, &mut grid) {
                    rep.bad += 1;
                    rep.first_error.get_or_insert_with(|| e.to_string());
                }
            }
        }
        while let Some(t) = grid.next_row(&mut row) {
            let (mut frame, cmd, phase_hat) = frame_of(&slots, &row, ticks, t);
            // Velocities by backward differences: the topics may not carry them.
            if let Some((t0, q0)) = prev {
                let dt = t - t0;
                if dt > 0.0 {
                    for ((v, q), q0) in frame.qd.iter_mut().zip(&frame.q).zip(&q0) {
                        *v = (q - q0) / dt;
                    }
                }
            }
            prev = Some((t, frame.q));
            let phi = phase.update(t, &frame.fsr).phase;
            let r = TickRecord {
                tick: ticks,
                host_time: t,
                frame,
                fresh: true,
                mode: Mode::Off,
                phase: phi,
                phase_hat: phase_hat.clamp(-1.0, 1.0),
                control: ControlOutput {
                    torque: cmd,
                    ..ControlOutput::default()
                },
                ..TickRecord::default()
            };
            scorer.record(&r);
            stream.record(&r);
            ticks += 1;
        }
        let now = Instant::now();
        for k in 0..topics.len() {
            if let Some(seen) = last_seen[k] {
                if now.duration_since(seen) > max_gap {
                    stalled[k] = true;
                }
            }
        }
        if took {
            idle_since = now;
        }
        // Discovery's view of who publishes what, once a second: a
        // publisher of another type is gone from it once it leaves.
        if now.duration_since(looked) >= Duration::from_secs(1) {
            look_for_other_types(&graph, &topics, &mut reports);
            looked = now;
        }
        if let (Some(d), Some(f)) = (opts.duration, first_msg) {
            if now.duration_since(f).as_secs_f64() >= d {
                break;
            }
        }
        if let Some(idle) = opts.idle_timeout {
            if now.duration_since(idle_since).as_secs_f64() >= idle {
                break;
            }
        }
        if !took {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    look_for_other_types(&graph, &topics, &mut reports);
    drop(readers);
    // Silent before the others ended: its publisher went away. (At the
    // end of a session every topic falls silent.)
    let ended = last_seen.iter().flatten().max().copied();
    for (k, rep) in reports.iter_mut().enumerate() {
        if let (Some(seen), Some(end)) = (last_seen[k], ended) {
            let silent = end.duration_since(seen);
            if silent > max_gap {
                rep.silent_at_end_s = silent.as_secs_f64();
            }
        }
    }
    if let Some(s) = stream.take() {
        s.stop();
    }
    let recording = rec.finish();
    let unscored = scorer.dropped();
    let scores = scorer.finish();
    if let Some(p) = panel {
        p.stop();
    }
    outcome?;
    let recording = recording?;
    for (k, rep) in reports.iter_mut().enumerate() {
        let (a, b) = first_last_ns[k];
        if rep.messages > 1 && b > a {
            rep.rate_hz = (rep.messages - 1) as f64 / ((b - a) as f64 * 1e-9);
        }
        let l = &mut latencies[k];
        if !l.is_empty() {
            l.sort_by(f64::total_cmp);
            rep.latency_s = (l[l.len() / 2], l[l.len() - 1]);
        }
    }
    let scores_dir = opts.scores.clone().unwrap_or_else(|| beside(&recording));
    write_values(&scores_dir, &scores)?;
    let channels = decoder
        .channels()
        .iter()
        .zip(grid.stats())
        .map(|(c, s)| (format!("{}.{}", c.kind.type_name(), c.column), *s))
        .collect();
    Ok(ObserveReport {
        domain,
        recording,
        ticks,
        skipped: grid.invalid_points(),
        topics: reports,
        channels,
        headline: Headline {
            unscored,
            ..Headline::of(&scores)
        },
        scores,
        scores_dir,
    })
}

/// Adds to each topic's report the types other than its own that
/// discovery shows it published as.
fn look_for_other_types(graph: &Graph, topics: &[LiveTopic], reports: &mut [TopicReport]) {
    for (rep, t) in reports.iter_mut().zip(topics) {
        for d in graph.publisher_types(&t.topic) {
            let n = crate::read::ros2types::ros2_type_name(&d);
            if n != t.msg_type && !rep.other_types.contains(&n) {
                rep.other_types.push(n);
            }
        }
    }
}

/// `<stem>_pi/` beside the recording.
fn beside(recording: &Path) -> PathBuf {
    let stem = recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    recording.with_file_name(format!("{stem}_pi"))
}
