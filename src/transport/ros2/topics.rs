//! A lab's state topics subscribed: every message taken from its reader,
//! timed, decoded and mapped by the testbed's ingest map, and put on the
//! testbed's grid ([`crate::read::live`]), with each topic's counts. Both
//! the watched session (`exobench live --ros2`) and the ROS 2 device
//! (`drive --device ros2`) read their topics through this.
//!
//! A message is timed by its DDS source timestamp (the publisher's clock
//! when it wrote it), else by when it was taken.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::config::ingest_map::{IngestMap, TimeSource};
use crate::device::{SensorFrame, ACTUATED};
use crate::error::{Error, Result};
use crate::read::live::{
    frame_of, FrameSlot, LeftOut, LiveChannelStats, LiveDecoder, LiveGrid, LiveTopic,
};
use crate::read::ros2types::ros2_type_name;
use crate::read::type_hash::type_hash;
use crate::transport::ros2::dds::{timestamp_ns, Graph, Reader};

/// One topic's counts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicReport {
    /// The topic.
    pub topic: String,
    /// Its type.
    pub msg_type: String,
    /// Messages taken.
    pub messages: u64,
    /// Messages that did not decode or map (another layout, a field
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
    /// Type hashes the lab's publishers announce that are not the hash of
    /// the definition the session decodes with
    /// ([`crate::read::type_hash`]): another definition under the type's
    /// name.
    pub other_hashes: Vec<String>,
    /// The hash of the definition the session decodes with.
    pub type_hash: Option<String>,
    /// Its mean rate over the session, Hz.
    pub rate_hz: f64,
    /// Publish-to-take latency, median and largest, s (same-host clocks).
    pub latency_s: (f64, f64),
}

/// One grid point as a tick sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridFrame {
    /// The sensor frame (velocities by backward differences).
    pub frame: SensorFrame,
    /// The lab's commanded torques (NaN where the map has none).
    pub command: [f64; ACTUATED],
    /// The lab's φ̂ (NaN where the map has none), clamped to [−1, 1].
    pub phase_hat: f64,
    /// The point's time, ns on the publishers' clock: what a message
    /// recorded for this point is stamped with, so that reading the
    /// recording puts it on this point.
    pub ns: u64,
}

/// What the subscriptions came to.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicsReport {
    /// Per topic.
    pub topics: Vec<TopicReport>,
    /// Per mapped channel (`type.column`).
    pub channels: Vec<(String, LiveChannelStats)>,
    /// Grid points given.
    pub points: u64,
    /// Grid points skipped (a gap on some channel).
    pub skipped: u64,
    /// The channels left out of the grid (`type.column`), their topic and
    /// why.
    pub left_out: Vec<(String, String, LeftOut)>,
    /// From a grid point's time to its row being given (the wait for
    /// every channel's next sample, and the way from the publishers), s:
    /// median, 99th percentile, largest; `None` where samples are timed by
    /// their header stamps, on the lab's clock.
    pub point_delay_s: Option<(f64, f64, f64)>,
}

/// Most messages one poll takes from one reader: a flood costs bounded
/// work per poll (the reader's bounded history keeps the newest).
const MAX_TAKE: usize = 4096;

/// The subscribed topics.
pub struct Topics {
    topics: Vec<LiveTopic>,
    readers: Vec<Reader>,
    decoder: LiveDecoder,
    grid: LiveGrid,
    slots: Vec<Option<FrameSlot>>,
    row: Vec<f64>,
    prev: Option<(f64, [f64; 6])>,
    points: u64,
    reports: Vec<TopicReport>,
    latencies: Vec<Vec<f64>>,
    first_last_ns: Vec<(u64, u64)>,
    last_seen: Vec<Option<Instant>>,
    stalled: Vec<bool>,
    looked: Instant,
    max_gap: Duration,
    source: PathBuf,
    /// Each point's delay, s (a window of the latest); `None`: not timed
    /// on this host's clock.
    point_delays: Option<Vec<f64>>,
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl Topics {
    /// Subscribes to `topics` in `graph`, mapped by `map` (of `map_file`)
    /// onto a grid at `rate_hz`. With `absent_after`, a cuff or torque
    /// channel that has not come that long into the others', or has
    /// stopped that long, is left out of the grid
    /// ([`LiveGrid::leaving_out`]); without, the grid waits for every topic
    /// that is not optional.
    pub fn subscribe(
        graph: &Graph,
        topics: Vec<LiveTopic>,
        map: &IngestMap,
        map_file: &Path,
        rate_hz: f64,
        absent_after: Option<f64>,
    ) -> Result<Topics> {
        let decoder = LiveDecoder::new(&topics, map, map_file)?;
        let slots: Vec<Option<FrameSlot>> = decoder.channels().iter().map(FrameSlot::of).collect();
        let leavable = decoder
            .channels()
            .iter()
            .map(|c| c.kind.can_be_left_out())
            .collect();
        let grid = LiveGrid::leaving_out(
            decoder.optional(&topics),
            rate_hz,
            map.max_gap_s,
            leavable,
            absent_after,
        );
        // A reader keeps a second of its topic at 10 times the grid's rate:
        // more than a poll ever waits, and bounded whatever a publisher sends.
        let depth = ((rate_hz * 10.0) as i32).clamp(64, 100_000);
        let readers = topics
            .iter()
            .map(|t| graph.reader(&t.topic, &t.msg_type, depth))
            .collect::<Result<Vec<_>>>()?;
        let n = topics.len();
        Ok(Topics {
            reports: topics
                .iter()
                .map(|t| TopicReport {
                    topic: t.topic.clone(),
                    msg_type: t.msg_type.clone(),
                    type_hash: type_hash(&t.msg_type, &t.definition).ok(),
                    ..TopicReport::default()
                })
                .collect(),
            row: vec![0.0; decoder.channels().len()],
            topics,
            readers,
            decoder,
            grid,
            slots,
            prev: None,
            points: 0,
            latencies: vec![Vec::new(); n],
            first_last_ns: vec![(0, 0); n],
            last_seen: vec![None; n],
            stalled: vec![false; n],
            looked: Instant::now(),
            max_gap: Duration::from_secs_f64(map.max_gap_s.max(1e-3)),
            source: PathBuf::from(format!("ros2 domain {}", graph.domain())),
            point_delays: (map.time == TimeSource::LogTime).then(Vec::new),
        })
    }

    /// The topics, in the order `seen` numbers them.
    pub fn topics(&self) -> &[LiveTopic] {
        &self.topics
    }

    /// Takes what has arrived, handing each message to `seen` (its topic's
    /// index, its time and its publish time in ns, its bytes) before it is
    /// decoded; whether anything came. `seen`'s error ends the poll.
    pub fn poll(
        &mut self,
        mut seen: impl FnMut(usize, u64, u64, &[u8]) -> Result<()>,
    ) -> Result<bool> {
        let mut took = false;
        for k in 0..self.readers.len() {
            for _ in 0..MAX_TAKE {
                let s = match self.readers[k].take_next_sample() {
                    Ok(Some(s)) => s,
                    Ok(None) => break,
                    Err(e) => {
                        let rep = &mut self.reports[k];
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
                    let l = &mut self.latencies[k];
                    l.push(taken.saturating_sub(p) as f64 * 1e-9);
                    // A window of the latest, so that a long session stays bounded.
                    if l.len() > 100_000 {
                        l.drain(..50_000);
                    }
                }
                let msg = s.into_value();
                seen(k, ns, sent.unwrap_or(ns), &msg.0)?;
                let rep = &mut self.reports[k];
                rep.messages += 1;
                let fl = &mut self.first_last_ns[k];
                if rep.messages == 1 {
                    fl.0 = ns;
                }
                fl.1 = ns;
                self.last_seen[k] = Some(Instant::now());
                // Silent past the gap and back: a stall.
                if self.stalled[k] {
                    rep.stalls += 1;
                }
                self.stalled[k] = false;
                if let Err(e) = self
                    .decoder
                    .decode(&self.source, k, ns, &msg.0, &mut self.grid)
                {
                    rep.bad += 1;
                    rep.first_error.get_or_insert_with(|| e.to_string());
                }
            }
        }
        let now = Instant::now();
        for (seen, stalled) in self.last_seen.iter().zip(&mut self.stalled) {
            if seen.is_some_and(|s| now.duration_since(s) > self.max_gap) {
                *stalled = true;
            }
        }
        Ok(took)
    }

    /// The next grid point, once every channel has reached it.
    pub fn next_frame(&mut self) -> Option<GridFrame> {
        let t = self.grid.next_row(&mut self.row)?;
        let ns = self.grid.point_ns(self.grid.points() - 1).unwrap_or(0);
        let (mut frame, command, phase_hat) = frame_of(&self.slots, &self.row, self.points, t);
        // Velocities by backward differences: the topics may not carry them.
        if let Some((t0, q0)) = self.prev {
            let dt = t - t0;
            if dt > 0.0 {
                for ((v, q), q0) in frame.qd.iter_mut().zip(&frame.q).zip(&q0) {
                    *v = (q - q0) / dt;
                }
            }
        }
        self.prev = Some((t, frame.q));
        self.points += 1;
        if let (Some(d), Some(origin)) = (&mut self.point_delays, self.grid.origin_ns()) {
            let at = origin as f64 * 1e-9 + t;
            d.push(now_ns() as f64 * 1e-9 - at);
            if d.len() > 100_000 {
                d.drain(..50_000);
            }
        }
        Some(GridFrame {
            frame,
            command,
            phase_hat: phase_hat.clamp(-1.0, 1.0),
            ns,
        })
    }

    /// The time of the newest message of any topic.
    pub fn last_message(&self) -> Option<Instant> {
        self.last_seen.iter().flatten().max().copied()
    }

    /// Notes the types other than its own each topic is published as, by
    /// discovery's view, at most once a second unless `now` (a publisher of
    /// another type is gone from that view once it leaves).
    pub fn look_for_other_types(&mut self, graph: &Graph, now: bool) {
        if !now && self.looked.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.looked = Instant::now();
        for (rep, t) in self.reports.iter_mut().zip(&self.topics) {
            for (d, hash) in graph.publishers(&t.topic) {
                let n = ros2_type_name(&d);
                if n != t.msg_type {
                    if !rep.other_types.contains(&n) {
                        rep.other_types.push(n);
                    }
                } else if let (Some(h), Some(ours)) = (hash, &rep.type_hash) {
                    if &h != ours && !rep.other_hashes.contains(&h) {
                        rep.other_hashes.push(h);
                    }
                }
            }
        }
    }

    /// Messages taken and bad ones over all topics, grid points given and
    /// skipped: cheap, for a running count.
    pub fn totals(&self) -> [u64; 4] {
        [
            self.reports.iter().map(|r| r.messages).sum(),
            self.reports.iter().map(|r| r.bad).sum(),
            self.points,
            self.grid.invalid_points(),
        ]
    }

    /// The counts, with each topic's rate and latency.
    pub fn report(&self) -> TopicsReport {
        let mut topics = self.reports.clone();
        let ended = self.last_message();
        for (k, rep) in topics.iter_mut().enumerate() {
            let (a, b) = self.first_last_ns[k];
            if rep.messages > 1 && b > a {
                rep.rate_hz = (rep.messages - 1) as f64 / ((b - a) as f64 * 1e-9);
            }
            let mut l = self.latencies[k].clone();
            if !l.is_empty() {
                l.sort_by(f64::total_cmp);
                rep.latency_s = (l[l.len() / 2], l[l.len() - 1]);
            }
            // Silent before the others ended: its publisher went away.
            // (At the end of a session every topic falls silent.)
            if let (Some(seen), Some(end)) = (self.last_seen[k], ended) {
                let silent = end.duration_since(seen);
                if silent > self.max_gap {
                    rep.silent_at_end_s = silent.as_secs_f64();
                }
            }
        }
        TopicsReport {
            topics,
            channels: self
                .decoder
                .channels()
                .iter()
                .zip(self.grid.stats())
                .map(|(c, s)| (format!("{}.{}", c.kind.type_name(), c.column), *s))
                .collect(),
            points: self.points,
            skipped: self.grid.invalid_points(),
            left_out: self
                .grid
                .left_out()
                .iter()
                .enumerate()
                .filter_map(|(c, why)| {
                    let ch = &self.decoder.channels()[c];
                    let topic = &self.topics[self.decoder.topic_of(c)].topic;
                    why.map(|w| {
                        (
                            format!("{}.{}", ch.kind.type_name(), ch.column),
                            topic.clone(),
                            w,
                        )
                    })
                })
                .collect(),
            point_delay_s: self
                .point_delays
                .as_ref()
                .filter(|d| !d.is_empty())
                .map(|d| {
                    let mut d = d.clone();
                    d.sort_by(f64::total_cmp);
                    let q = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize];
                    (q(0.5), q(0.99), d[d.len() - 1])
                }),
        }
    }
}

/// The topics a device reads its frames from: the map's, but for those
/// whose every channel is a command or φ̂ (the command topic is the
/// host's own; φ̂ is its estimator's). Errors name the map: no topic left.
pub fn state_topics(
    topics: Vec<LiveTopic>,
    map: &IngestMap,
    map_file: &Path,
) -> Result<Vec<LiveTopic>> {
    let mut out = Vec::new();
    for t in topics {
        let mut state = false;
        for (i, e) in map.mcap.iter().enumerate() {
            if e.topic != t.topic {
                continue;
            }
            for c in e.parsed(map_file, &format!("ingest.mcap[{i}]"))? {
                state |= !matches!(
                    FrameSlot::of(&c),
                    Some(FrameSlot::Command(_) | FrameSlot::PhaseEstimate) | None
                );
            }
        }
        if state {
            out.push(t);
        }
    }
    if out.is_empty() {
        return Err(Error::in_field(
            map_file,
            "ingest.mcap",
            "no topic maps a sensor channel (angles, insoles, torques, cuffs)",
        ));
    }
    Ok(out)
}
