//! A lab's topics read live, as a recording of them would be read: each
//! message decoded by its type's `ros2msg` definition and mapped by the
//! testbed's ingest map ([`LiveDecoder`], the same decoding and picking as
//! [`crate::read::mcap_source`]), then put on the testbed's grid as its
//! samples arrive ([`LiveGrid`], the same grid and interpolation as
//! [`crate::read::align::resample`]).
//!
//! So scoring a live session and scoring its recording afterwards read the
//! same values. Where they differ is stated: the live grid cannot re-sort
//! a sample that arrives after a later one of its channel (it is counted
//! and dropped; the recording's reading sorts it in), and a gap skips
//! grid points live where the recording's reading splits the trial in two.
//!
//! Memory is bounded by the time base, not by what arrives: each channel
//! holds at most [`LiveGrid::capacity`] samples, and a sample beyond it
//! pushes the oldest out (counted).

use std::collections::VecDeque;
use std::path::Path;

use crate::config::ingest_map::{Channel, IngestMap};
use crate::config::limits::Limits;
use crate::device::{SensorFrame, ACTUATED};
use crate::error::{Error, Result};
use crate::format::trial::FileKind;
use crate::names;
use crate::read::align::{between, grid_index};
use crate::read::mcap::ChannelDesc;
use crate::read::mcap_source::channel::{channel_state, ChannelState};
use crate::read::mcap_source::extract::{extract, Raw};
use crate::read::ros2types;

/// One topic a live session subscribes to.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveTopic {
    /// The ROS 2 topic (`/joint_states`).
    pub topic: String,
    /// Its type as `ros2 topic info` names it (`sensor_msgs/msg/JointState`).
    pub msg_type: String,
    /// The type's `ros2msg` definition.
    pub definition: String,
    /// Whether a session is complete without it.
    pub optional: bool,
}

/// The topics of the testbed's ingest map, once each, with their types
/// and definitions. Errors name the entry's field: a topic without a
/// `type`, two entries of one topic with different types, a type neither
/// built in nor defined in `ingest.definitions`.
pub fn live_topics(map: &IngestMap, map_file: &Path) -> Result<Vec<LiveTopic>> {
    let mut out: Vec<LiveTopic> = Vec::new();
    for (i, t) in map.mcap.iter().enumerate() {
        let key = format!("ingest.mcap[{i}].type");
        let Some(ty) = &t.msg_type else {
            return Err(Error::in_field(
                map_file,
                &key,
                format!(
                    "a live ROS 2 session needs the type of `{}` (e.g. `sensor_msgs/msg/JointState`)",
                    t.topic
                ),
            ));
        };
        if ros2types::dds_type_name(ty).is_none() {
            return Err(Error::in_field(
                map_file,
                &key,
                format!("`{ty}` is not a ROS 2 type name (`package/msg/Name`)"),
            ));
        }
        if ros2types::dds_topic_name(&t.topic).is_none() {
            return Err(Error::in_field(
                map_file,
                format!("ingest.mcap[{i}].topic"),
                format!(
                    "`{}` is not an absolute ROS 2 topic name (`/name/of/topic`)",
                    t.topic
                ),
            ));
        }
        if let Some(prev) = out.iter_mut().find(|p| p.topic == t.topic) {
            if &prev.msg_type != ty {
                return Err(Error::in_field(
                    map_file,
                    &key,
                    format!(
                        "`{}` is `{}` in an earlier entry, `{ty}` here",
                        t.topic, prev.msg_type
                    ),
                ));
            }
            prev.optional &= t.optional;
            continue;
        }
        let definition = match (map.definitions.get(ty), ros2types::built_in(ty)) {
            (Some(d), _) => d.clone(),
            (None, Some(d)) => d.to_owned(),
            (None, None) => {
                return Err(Error::in_field(
                    map_file,
                    &key,
                    format!(
                        "`{ty}` is not built in ({}): give its definition in ingest.definitions",
                        ros2types::BUILT_IN
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ))
            }
        };
        out.push(LiveTopic {
            topic: t.topic.clone(),
            msg_type: ty.clone(),
            definition,
            optional: t.optional,
        });
    }
    Ok(out)
}

/// Decodes each topic's messages and maps them onto the standardized
/// channels, with their times (ns: the receive time, or `header.stamp`
/// where the map says `time: header`).
pub struct LiveDecoder {
    states: Vec<ChannelState>,
    channels: Vec<Channel>,
    raw: Vec<Raw>,
    json_buf: Vec<f64>,
    records: Vec<usize>,
    channels_topic: Vec<usize>,
}

impl LiveDecoder {
    /// The decoders of `topics` (as [`live_topics`] gives them), by the
    /// map's selectors. Errors name the map's file and the topic's field.
    pub fn new(topics: &[LiveTopic], map: &IngestMap, map_file: &Path) -> Result<Self> {
        let limits: Limits = map.limits;
        let mut channels = Vec::new();
        let mut states = Vec::new();
        let mut channels_topic = Vec::new();
        for (k, t) in topics.iter().enumerate() {
            let mut mapped = Vec::new();
            let mut names_field = "name".to_owned();
            for (i, e) in map.mcap.iter().enumerate() {
                if e.topic == t.topic {
                    mapped.extend(e.parsed(map_file, &format!("ingest.mcap[{i}]"))?);
                    if let Some(n) = &e.names {
                        names_field.clone_from(n);
                    }
                }
            }
            let desc = ChannelDesc {
                topic: &t.topic,
                msg_encoding: "cdr",
                schema_encoding: "ros2msg",
                schema_name: &t.msg_type,
                schema: Some(t.definition.as_bytes()),
            };
            states.push(channel_state(
                map_file,
                &desc,
                &mapped,
                &names_field,
                map.time,
                &limits,
                &mut channels,
            )?);
            channels_topic.resize(channels.len(), k);
        }
        Ok(LiveDecoder {
            raw: vec![Raw::default(); channels.len()],
            records: vec![0; states.len()],
            states,
            channels,
            json_buf: Vec::new(),
            channels_topic,
        })
    }

    /// The standardized channels, in the order of the grid's rows.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Decodes message `msg` (CDR with its 4-byte encapsulation header) of
    /// topic `topic` (an index of the topics given to [`LiveDecoder::new`]),
    /// received at `ns`, and hands its mapped values to `grid`. An error
    /// (wrong type, a field missing, a value not finite) names the topic,
    /// the message's number on it and the field; nothing of it reaches the
    /// grid.
    pub fn decode(
        &mut self,
        source: &Path,
        topic: usize,
        ns: u64,
        msg: &[u8],
        grid: &mut LiveGrid,
    ) -> Result<()> {
        let st = &mut self.states[topic];
        let record = self.records[topic];
        self.records[topic] += 1;
        let out = extract(
            source,
            st,
            record,
            ns,
            msg,
            &mut self.raw,
            &mut self.json_buf,
        );
        for t in &st.targets {
            let r = &mut self.raw[t.channel];
            for (n, v) in r.ns.iter().zip(&r.v) {
                grid.push(t.channel, *n, *v);
            }
            r.ns.clear();
            r.v.clear();
        }
        out
    }

    /// The index (in the topics given to [`LiveDecoder::new`]) of the
    /// topic that carries `channel`.
    pub fn topic_of(&self, channel: usize) -> usize {
        self.channels_topic[channel]
    }

    /// Whether each channel's topic is optional, in the grid's order.
    pub fn optional(&self, topics: &[LiveTopic]) -> Vec<bool> {
        self.channels_topic
            .iter()
            .map(|&t| topics[t].optional)
            .collect()
    }
}

/// Why a channel was left out of a live grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LeftOut {
    /// None of its samples came.
    Never,
    /// Its samples stopped; the last at this time, s from the grid's origin.
    StoppedAt(f64),
}

impl std::fmt::Display for LeftOut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LeftOut::Never => write!(f, "none of its messages came"),
            LeftOut::StoppedAt(t) => write!(f, "its messages stopped {t:.1} s in"),
        }
    }
}

/// What one channel's samples on the live grid came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LiveChannelStats {
    /// Samples taken.
    pub samples: u64,
    /// Samples earlier than one before them, dropped.
    pub out_of_order: u64,
    /// Samples repeating the last one's time, dropped.
    pub duplicates: u64,
    /// Samples pushed out by newer ones before the grid reached them (a
    /// flood, or another channel that stopped).
    pub overflow: u64,
}

/// The testbed's grid, filled as samples arrive: a point is given once
/// every channel has a sample at or after it, with each channel's value
/// interpolated between the two samples around it (at most `max_gap`
/// apart, else the point is skipped, counted). An optional channel that
/// has not begun by `max_gap` after the others is left out (its values
/// NaN), as a recording without its topic is read.
pub struct LiveGrid {
    rate: f64,
    max_gap: f64,
    cap: usize,
    t0: Option<u64>,
    start: Option<f64>,
    k: u64,
    first: Vec<Option<f64>>,
    first_ns: Vec<u64>,
    optional: Vec<bool>,
    absent: Vec<bool>,
    /// A channel that may be left out (`leavable`) none of whose samples
    /// came `absent_after` s into the others, or whose samples stopped
    /// that long, is left out; `None`: the grid waits for every channel
    /// that is not optional.
    absent_after: Option<f64>,
    leavable: Vec<bool>,
    left_out: Vec<Option<LeftOut>>,
    last: Vec<f64>,
    queues: Vec<VecDeque<(f64, f64)>>,
    stats: Vec<LiveChannelStats>,
    invalid_points: u64,
}

impl LiveGrid {
    /// A grid at `rate` Hz over channels of which `optional` says which
    /// may be absent, bridging at most `max_gap` s between two samples. An
    /// optional channel with no sample by `max_gap` after the latest other
    /// channel's first stays out of the grid (its values NaN), as a
    /// recording without its topic is read.
    pub fn new(optional: Vec<bool>, rate: f64, max_gap: f64) -> Self {
        let none = vec![false; optional.len()];
        Self::leaving_out(optional, rate, max_gap, none, None)
    }

    /// [`LiveGrid::new`], and a channel that `leavable` allows, none of
    /// whose samples has come `absent_after` s into the others' (or whose
    /// samples stopped that long behind the newest), is left out from then
    /// on, its values NaN ([`LiveGrid::left_out`]): a live session scores
    /// what arrives.
    pub fn leaving_out(
        optional: Vec<bool>,
        rate: f64,
        max_gap: f64,
        leavable: Vec<bool>,
        absent_after: Option<f64>,
    ) -> Self {
        let channels = optional.len();
        let cap = Self::capacity(rate, max_gap);
        LiveGrid {
            rate,
            max_gap,
            cap,
            t0: None,
            start: None,
            k: 0,
            first: vec![None; channels],
            first_ns: vec![0; channels],
            optional,
            absent: vec![false; channels],
            absent_after,
            leavable,
            left_out: vec![None; channels],
            last: vec![f64::NEG_INFINITY; channels],
            queues: (0..channels)
                .map(|_| VecDeque::with_capacity(cap))
                .collect(),
            stats: vec![LiveChannelStats::default(); channels],
            invalid_points: 0,
        }
    }

    /// Samples a channel holds at most: a second and the longest gap at
    /// 100 times the grid's rate, at least 1024.
    pub fn capacity(rate: f64, max_gap: f64) -> usize {
        (((1.0 + max_gap) * rate * 100.0).ceil() as usize).clamp(1024, 1 << 20)
    }

    /// The first sample's time, ns: the grid's times are seconds from it.
    pub fn origin_ns(&self) -> Option<u64> {
        self.t0
    }

    /// A sample of `channel` at `ns`.
    pub fn push(&mut self, channel: usize, ns: u64, v: f64) {
        let t0 = *self.t0.get_or_insert(ns);
        let t = (i128::from(ns) - i128::from(t0)) as f64 * 1e-9;
        let st = &mut self.stats[channel];
        st.samples += 1;
        if self.absent[channel] {
            return;
        }
        let last = self.last[channel];
        if t < last {
            st.out_of_order += 1;
            return;
        }
        if t == last {
            st.duplicates += 1;
            return;
        }
        self.last[channel] = t;
        if self.first[channel].is_none() {
            self.first[channel] = Some(t);
            self.first_ns[channel] = ns;
        }
        let q = &mut self.queues[channel];
        if q.len() == self.cap {
            q.pop_front();
            st.overflow += 1;
        }
        q.push_back((t, v));
    }

    /// The next grid point whose row is known, s from the origin, with
    /// each channel's value in `row`; `None`: not yet.
    pub fn next_row(&mut self, row: &mut [f64]) -> Option<f64> {
        if self.start.is_none() {
            // Waited long enough for a channel that never came?
            let earliest = self.first.iter().flatten().fold(f64::MAX, |a, &b| a.min(b));
            let newest = self.last.iter().fold(f64::MIN, |a, &b| a.max(b));
            let given_up = self.absent_after.is_some_and(|w| newest - earliest >= w);
            let waiting = |c: usize| {
                self.first[c].is_none() && !self.optional[c] && !(given_up && self.leavable[c])
            };
            if (0..self.first.len()).any(waiting) {
                return None;
            }
            // An optional channel not begun yet is absent only once every
            // channel that has begun is `max_gap` past the latest first
            // sample: deciding at the first moment the others have begun
            // would make it hinge on which topic the poll took first.
            let latest = self.first.iter().flatten().fold(f64::MIN, |a, &b| a.max(b));
            let undecided = self.first.iter().any(Option::is_none);
            let past = |c: usize| self.first[c].is_none() || self.last[c] > latest + self.max_gap;
            if undecided && !(0..self.first.len()).all(past) {
                return None;
            }
            for (c, a) in self.absent.iter_mut().enumerate() {
                *a = self.first[c].is_none();
                if *a && !self.optional[c] {
                    self.left_out[c] = Some(LeftOut::Never);
                }
            }
            self.start = Some(self.first.iter().flatten().fold(f64::MIN, |a, &b| a.max(b)));
        }
        let start = self.start?;
        self.leave_out_stopped();
        loop {
            let g = start + self.k as f64 / self.rate;
            let behind = |c: usize| !self.absent[c] && self.last[c] < g;
            if (0..self.last.len()).any(behind) {
                return None;
            }
            let mut valid = true;
            let mut gap_end = f64::MIN;
            for (c, q) in self.queues.iter_mut().enumerate() {
                if self.absent[c] {
                    row[c] = f64::NAN;
                    q.clear();
                    continue;
                }
                while q.len() >= 2 && q[1].0 <= g {
                    q.pop_front();
                }
                let (t0, v0) = q[0];
                if t0 == g {
                    row[c] = v0;
                    continue;
                }
                if t0 > g || q.len() < 2 {
                    valid = false;
                    continue;
                }
                let (t1, v1) = q[1];
                if t1 - t0 > self.max_gap {
                    valid = false;
                    gap_end = gap_end.max(t1);
                    continue;
                }
                row[c] = between(g, (t0, v0), (t1, v1));
            }
            if valid {
                self.k += 1;
                return Some(g);
            }
            let next = grid_index(start, self.rate, gap_end).max(self.k + 1);
            self.invalid_points += next - self.k;
            self.k = next;
        }
    }

    /// Grid point `k`'s time in ns, on the samples' clock: the latest first
    /// sample's time plus `k` periods, rounded to the ns (exact at any
    /// rate that divides 1 GHz). `None` before the grid has started.
    pub fn point_ns(&self, k: u64) -> Option<u64> {
        self.start?;
        let lead = (0..self.first.len())
            .filter(|&c| !self.absent[c])
            .max_by(|&a, &b| {
                self.first[a]
                    .unwrap_or(f64::MIN)
                    .total_cmp(&self.first[b].unwrap_or(f64::MIN))
            })?;
        let step = (k as f64 * 1e9 / self.rate).round() as u64;
        Some(self.first_ns[lead] + step)
    }

    /// A channel whose samples stopped `absent_after` s behind the newest
    /// of the others: left out from here on.
    fn leave_out_stopped(&mut self) {
        let Some(w) = self.absent_after else { return };
        let newest = (0..self.last.len())
            .filter(|&c| !self.absent[c])
            .map(|c| self.last[c])
            .fold(f64::MIN, f64::max);
        for c in 0..self.last.len() {
            if self.leavable[c] && !self.absent[c] && newest - self.last[c] > w {
                self.absent[c] = true;
                self.left_out[c] = Some(LeftOut::StoppedAt(self.last[c]));
                self.queues[c].clear();
            }
        }
    }

    /// Each channel left out of the grid, and why (none where the grid
    /// waits for every channel).
    pub fn left_out(&self) -> &[Option<LeftOut>] {
        &self.left_out
    }

    /// Grid points given so far.
    pub fn points(&self) -> u64 {
        self.k
    }

    /// Each channel's counts.
    pub fn stats(&self) -> &[LiveChannelStats] {
        &self.stats
    }

    /// Grid points skipped: a channel had a gap, or no sample near them.
    pub fn invalid_points(&self) -> u64 {
        self.invalid_points
    }
}

/// Where a standardized channel goes in a sensor frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameSlot {
    /// A joint angle (deg → rad), `names::JOINT_ANGLE_COLUMNS` order.
    Angle(usize),
    /// An FSR, `names::INSOLE_COLUMNS` order.
    Fsr(usize),
    /// A measured torque of an actuated joint.
    Torque(usize),
    /// A commanded torque of an actuated joint (the lab's controller's).
    Command(usize),
    /// A cuff's wrench component.
    Wrench(usize, usize),
    /// The lab's own φ̂.
    PhaseEstimate,
}

impl FrameSlot {
    /// The slot of a standardized channel; `None`: the frame has none
    /// (a channel only the standardized files keep).
    pub fn of(c: &Channel) -> Option<FrameSlot> {
        let at = |cols: &[&str]| cols.iter().position(|x| *x == c.column);
        match &c.kind {
            FileKind::JointAngles => at(&names::JOINT_ANGLE_COLUMNS).map(FrameSlot::Angle),
            FileKind::Insoles => at(&names::INSOLE_COLUMNS).map(FrameSlot::Fsr),
            FileKind::JointTorques => at(&names::JOINT_TORQUE_COLUMNS).map(|k| {
                if k < ACTUATED {
                    FrameSlot::Torque(k)
                } else {
                    FrameSlot::Command(k - ACTUATED)
                }
            }),
            FileKind::Wrench(cuff) => {
                let c_ix = names::CUFFS.iter().position(|x| x == cuff)?;
                at(&names::WRENCH_COLUMNS).map(|k| FrameSlot::Wrench(c_ix, k))
            }
            FileKind::Phase => {
                (c.column == names::PHASE_ESTIMATE).then_some(FrameSlot::PhaseEstimate)
            }
        }
    }
}

/// One grid row as a tick sees it: the sensor frame, the lab's commanded
/// torques and its φ̂. What is not mapped is NaN where scoring reads it
/// (the commands, φ̂, the cuffs' wrenches), as in the standardized files a
/// recording becomes, and zero elsewhere.
pub fn frame_of(
    slots: &[Option<FrameSlot>],
    row: &[f64],
    seq: u64,
    time: f64,
) -> (SensorFrame, [f64; ACTUATED], f64) {
    let mut f = SensorFrame {
        seq,
        time,
        wrench: [[f64::NAN; 6]; 4],
        ..SensorFrame::default()
    };
    let mut cmd = [f64::NAN; ACTUATED];
    let mut phase_hat = f64::NAN;
    for (s, v) in slots.iter().zip(row) {
        match s {
            Some(FrameSlot::Angle(j)) => f.q[*j] = v.to_radians(),
            Some(FrameSlot::Fsr(k)) => f.fsr[*k] = *v,
            Some(FrameSlot::Torque(k)) => f.torque[*k] = *v,
            Some(FrameSlot::Command(k)) => cmd[*k] = *v,
            Some(FrameSlot::Wrench(c, k)) => f.wrench[*c][*k] = *v,
            Some(FrameSlot::PhaseEstimate) => phase_hat = *v,
            None => {}
        }
    }
    (f, cmd, phase_hat)
}
