//! The replay of a recorded session as a [`Device`]: the recorded sensor
//! frames go through another estimator or controller (or the same, to prove
//! that the loop is deterministic), and every command written is compared
//! with the one recorded at that tick.
//!
//! A standardized trial replays too ([`ReplayDevice::from_trial`]), with
//! its commands compared within a tolerance rather than bit for bit.
//!
//! The recording is one of exobench's own sessions ([`crate::record`]): one
//! message per topic per tick, `/joint_states` first. The frames come back
//! bit for bit, as CDR stores the f64 values themselves; the device time,
//! the frame's sequence number and whether the tick saw a new frame are in
//! `/exo/controller_state` (entries 5 to 8). A recording from before those
//! entries existed replays with the log time as device time and a tick
//! counted fresh when its frame differs from the previous one.
//!
//! Decoding uses the schema stored in the file (the ingestion's `ros2msg`
//! decoder), so a damaged file gives the same errors `exobench ingest` gives:
//! the file, the topic and field, the message number. The frames are decoded
//! before the replay starts, so that `read` neither allocates nor blocks:
//! about 450 bytes per tick, 270 MB for 10 minutes at 1 kHz.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::config::limits::Limits;
use crate::device::{Command, Device, Mode, SensorFrame, ACTUATED};
use crate::error::{Error, Place, Result};
use crate::names::{topic, CUFFS};
use crate::read::cdr::{Decoded, Plan};
use crate::read::mcap_source::schema_error;
use crate::read::ros2msg::Registry;

/// One recorded tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RecordedTick {
    /// The sensor frame the tick used.
    pub frame: SensorFrame,
    /// Whether the frame was new at that tick (else the driver reused the last one).
    pub fresh: bool,
    /// The commanded torques, N.m.
    pub command: [f64; ACTUATED],
    /// The command's mode, where the recording has it.
    pub mode: Option<Mode>,
    /// Host time of the tick, s.
    pub host_time: f64,
}

/// The first command that differs from the recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Difference {
    /// Tick number from 0.
    pub tick: u64,
    /// Actuated joint (0 l_hip, 1 l_knee, 2 r_hip, 3 r_knee); `None` for the mode.
    pub joint: Option<usize>,
    /// Recorded torque, N.m (for the mode: its [`Mode::code`]).
    pub recorded: f64,
    /// Replayed torque, N.m.
    pub replayed: f64,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.joint {
            Some(j) => write!(
                f,
                "tick {}: {} torque {} N.m recorded, {} replayed",
                self.tick,
                topic::JOINT_NAMES[[0, 1, 3, 4][j]],
                self.recorded,
                self.replayed
            ),
            None => write!(
                f,
                "tick {}: mode {} recorded, {} replayed",
                self.tick,
                mode_name(self.recorded),
                mode_name(self.replayed)
            ),
        }
    }
}

fn mode_name(v: f64) -> &'static str {
    match Mode::from_code(v as u8) {
        Mode::Torque => "torque",
        Mode::Onboard => "onboard",
        Mode::Off => "off",
    }
}

/// How the replayed commands compare with the recorded ones.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Comparison {
    /// Ticks whose command was compared.
    pub compared: u64,
    /// Ticks whose command differs (any joint, or the mode).
    pub differing: u64,
    /// The first difference.
    pub first: Option<Difference>,
    /// Largest absolute torque difference, N.m.
    pub max_abs_nm: f64,
    /// Sum of squared torque differences over compared joints and ticks.
    pub sum_sq_nm2: f64,
    /// Joint values compared.
    pub values: u64,
}

impl Comparison {
    /// Whether every compared command was identical, bit for bit.
    pub fn identical(&self) -> bool {
        self.differing == 0
    }

    /// Root mean square of the torque differences, N.m.
    pub fn rms_nm(&self) -> f64 {
        if self.values == 0 {
            return 0.0;
        }
        (self.sum_sq_nm2 / self.values as f64).sqrt()
    }

    fn compare(&mut self, tick: u64, recorded: &RecordedTick, cmd: &Command) {
        self.compared += 1;
        let mut first: Option<Difference> = None;
        for j in 0..ACTUATED {
            let (a, b) = (recorded.command[j], cmd.torque[j]);
            // A standardized trial without commanded torques has nothing to compare.
            if a.is_nan() {
                continue;
            }
            self.values += 1;
            self.sum_sq_nm2 += (a - b) * (a - b);
            if a.to_bits() != b.to_bits() {
                self.max_abs_nm = self.max_abs_nm.max((a - b).abs());
                first.get_or_insert(Difference {
                    tick,
                    joint: Some(j),
                    recorded: a,
                    replayed: b,
                });
            }
        }
        if let Some(m) = recorded.mode {
            if m != cmd.mode {
                let v = |m: Mode| f64::from(m.code());
                first.get_or_insert(Difference {
                    tick,
                    joint: None,
                    recorded: v(m),
                    replayed: v(cmd.mode),
                });
            }
        }
        if let Some(d) = first {
            self.differing += 1;
            self.first.get_or_insert(d);
        }
    }
}

/// A recorded session as a device.
#[derive(Debug, Clone)]
pub struct ReplayDevice {
    path: PathBuf,
    ticks: Vec<RecordedTick>,
    metadata: std::collections::BTreeMap<String, String>,
    next: usize,
    current: Option<usize>,
    comparison: Comparison,
}

/// Which topic a channel carries, for assembling ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Joints,
    Command,
    Insole(usize),
    Cuff(usize),
    State,
    Other,
}

struct ChannelPlan {
    role: Role,
    topic: String,
    plan: Option<Plan>,
}

fn role_of(t: &str) -> Role {
    match t {
        topic::JOINT_STATES => Role::Joints,
        topic::TORQUE_COMMAND => Role::Command,
        topic::INSOLE_LEFT => Role::Insole(0),
        topic::INSOLE_RIGHT => Role::Insole(1),
        topic::CONTROLLER_STATE => Role::State,
        _ => t
            .strip_prefix(topic::CUFF_PREFIX)
            .and_then(|c| CUFFS.iter().position(|n| *n == c))
            .map_or(Role::Other, Role::Cuff),
    }
}

impl Role {
    /// Every role but `Other`: one message each per tick.
    const ALL: u16 = 0x1FF;

    fn bit(self) -> u16 {
        match self {
            Role::Joints => 1,
            Role::Command => 2,
            Role::Insole(s) => 4 << s,
            Role::Cuff(c) => 16 << c,
            Role::State => 256,
            Role::Other => 0,
        }
    }

    fn topic_of_bit(bit: u32) -> String {
        match bit {
            0 => topic::JOINT_STATES.into(),
            1 => topic::TORQUE_COMMAND.into(),
            2 => topic::INSOLE_LEFT.into(),
            3 => topic::INSOLE_RIGHT.into(),
            4..=7 => format!("{}{}", topic::CUFF_PREFIX, CUFFS[bit as usize - 4]),
            _ => topic::CONTROLLER_STATE.into(),
        }
    }
}

const WRENCH_FIELDS: [&str; 6] = [
    "wrench.force.x",
    "wrench.force.y",
    "wrench.force.z",
    "wrench.torque.x",
    "wrench.torque.y",
    "wrench.torque.z",
];

/// How a channel of a session recording is replayed: its role, and the
/// decoding plan of the fields that role takes from its ros2msg schema.
fn channel_plan(
    path: &Path,
    c: &mcap::records::Channel,
    schemas: &HashMap<u16, (String, String, Vec<u8>)>,
) -> Result<ChannelPlan> {
    let role = role_of(&c.topic);
    let plan = match (role, schemas.get(&c.schema_id)) {
        (Role::Other, _) => None,
        (_, Some((name, enc, text))) if enc == "ros2msg" && c.message_encoding == "cdr" => {
            let text = std::str::from_utf8(text).map_err(|_| {
                Error::in_field(path, &c.topic, "the ros2msg schema is not UTF-8 text")
            })?;
            let mut wanted: Vec<&str> = match role {
                Role::Joints => vec!["position", "velocity", "effort"],
                Role::Command => vec!["effort"],
                Role::Insole(_) | Role::State => vec!["data"],
                Role::Cuff(_) => WRENCH_FIELDS.to_vec(),
                Role::Other => vec![],
            };
            wanted.sort_unstable();
            // A replayed file is as hostile as an ingested one: the same budgets.
            let limits = Limits::default();
            let plan = Registry::parse(name, text, &limits)
                .and_then(|reg| Plan::new(&reg, &wanted, &limits))
                .map_err(|e| schema_error(path, &c.topic, name, &e))?;
            for w in &wanted {
                if plan.num_slot(w).is_none() {
                    return Err(Error::in_field(
                        path,
                        format!("{}.{w}", c.topic),
                        format!("the message type `{name}` has no numeric field `{w}`"),
                    ));
                }
            }
            Some(plan)
        }
        _ => {
            return Err(Error::in_field(
                path,
                &c.topic,
                format!(
                    "a session replays from CDR with ros2msg schemas, not `{}`",
                    c.message_encoding
                ),
            ))
        }
    };
    Ok(ChannelPlan {
        role,
        topic: c.topic.clone(),
        plan,
    })
}

/// Puts one decoded message of channel `ch` (message number `n`) into its
/// tick.
fn fill(
    path: &Path,
    n: u64,
    ch: &ChannelPlan,
    plan: &Plan,
    buf: &Decoded,
    t: &mut RecordedTick,
    extended: &mut bool,
) -> Result<()> {
    let num = |f: &str| &buf.nums[plan.num_slot(f).unwrap_or(0)];
    let want = |v: &[f64], len: usize, f: &str| -> Result<()> {
        if v.len() < len {
            return Err(Error::content(
                path,
                Place::Record(n as usize),
                format!("{}.{f}", ch.topic),
                format!("{} values, a session has {len}", v.len()),
            ));
        }
        Ok(())
    };
    match ch.role {
        Role::Joints => {
            let (q, qd, e) = (num("position"), num("velocity"), num("effort"));
            want(q, 6, "position")?;
            want(qd, 6, "velocity")?;
            want(e, 6, "effort")?;
            t.frame.q.copy_from_slice(&q[..6]);
            t.frame.qd.copy_from_slice(&qd[..6]);
            t.frame.torque = [e[0], e[1], e[3], e[4]];
        }
        Role::Command => {
            let e = num("effort");
            want(e, ACTUATED, "effort")?;
            t.command.copy_from_slice(&e[..ACTUATED]);
        }
        Role::Insole(s) => {
            let d = num("data");
            want(d, 4, "data")?;
            t.frame.fsr[4 * s..4 * s + 4].copy_from_slice(&d[..4]);
        }
        Role::Cuff(c) => {
            for (k, f) in WRENCH_FIELDS.iter().enumerate() {
                let v = num(f);
                want(v, 1, f)?;
                t.frame.wrench[c][k] = v[0];
            }
        }
        Role::State => {
            let d = num("data");
            want(d, 5, "data")?;
            t.frame.status = d[3] as u32;
            t.host_time = d[4];
            if d.len() >= 9 {
                *extended = true;
                t.frame.time = d[5];
                t.frame.seq = d[6] as u64;
                t.mode = Some(Mode::from_code(d[7] as u8));
                t.fresh = d[8] == 1.0;
            }
        }
        Role::Other => {}
    }
    Ok(())
}

impl ReplayDevice {
    /// Reads a session recording (`.mcap`, or a `.partial` left by a crash,
    /// which replays up to its cut).
    pub fn open(path: &Path) -> Result<Self> {
        // Salvage mode: read the chunks up to the cut, without a summary.
        let salvage = path.extension().is_some_and(|e| e == "partial");
        let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
        let mut plans: HashMap<u16, ChannelPlan> = HashMap::new();
        let mut ticks: Vec<RecordedTick> = Vec::new();
        // Which of a tick's nine messages have come, per tick.
        let mut parts: Vec<u16> = Vec::new();
        let mut metadata = std::collections::BTreeMap::new();
        let mut buf = Decoded::default();
        let mut extended = false;
        let mut message = 0u64;
        use crate::read::mcap_source::{feed, mcap_error, Fed, Item};
        use mcap::records::Record;
        let end = feed(path, false, |item, _| {
            let Item::Record(rec) = item else {
                return Ok(true);
            };
            match rec {
                Record::Schema { header, data } => {
                    schemas.insert(
                        header.id,
                        (header.name.clone(), header.encoding.clone(), data.to_vec()),
                    );
                }
                // A channel repeated (in every chunk) is compiled once; a
                // session topic on a second channel is refused, as ingest does.
                Record::Channel(c) if !plans.contains_key(&c.id) => {
                    let role = role_of(&c.topic);
                    if role != Role::Other && plans.values().any(|p| p.role == role) {
                        return Err(Error::in_field(
                            path,
                            &c.topic,
                            "the topic is on two channels: which one to replay is ambiguous",
                        ));
                    }
                    plans.insert(c.id, channel_plan(path, &c, &schemas)?);
                }
                Record::Metadata(m) => metadata.extend(m.metadata.clone()),
                Record::Message { header, data } => {
                    let n = message;
                    message += 1;
                    let Some(ch) = plans.get(&header.channel_id) else {
                        return Err(Error::content(
                            path,
                            Place::Record(n as usize),
                            "",
                            format!("message on unknown channel {}", header.channel_id),
                        ));
                    };
                    let Some(plan) = &ch.plan else {
                        return Ok(true);
                    };
                    plan.decode(&data, &mut buf).map_err(|e| {
                        Error::content(
                            path,
                            Place::Record(n as usize),
                            format!("{}.{}", ch.topic, e.field),
                            format!("at byte {}: {}", e.offset, e.message),
                        )
                    })?;
                    if ch.role == Role::Joints {
                        let mut t = RecordedTick::default();
                        t.frame.time = header.log_time as f64 * 1e-9;
                        t.frame.seq = ticks.len() as u64;
                        ticks.push(t);
                        parts.push(0);
                    }
                    if let Some(p) = parts.last_mut() {
                        *p |= ch.role.bit();
                    }
                    let Some(t) = ticks.last_mut() else {
                        return Err(Error::content(
                            path,
                            Place::Record(n as usize),
                            &ch.topic,
                            format!("before the first {} message", topic::JOINT_STATES),
                        ));
                    };
                    fill(path, n, ch, plan, &buf, t, &mut extended)?;
                }
                _ => {}
            }
            Ok(true)
        })?;
        if let Fed::Broken(e, fed) = end {
            if !salvage {
                return Err(mcap_error(path, fed, &e));
            }
        }
        // A cut can fall inside a tick: its messages are not all there.
        if salvage && parts.last().is_some_and(|p| *p != Role::ALL) {
            ticks.pop();
            parts.pop();
        }
        if let Some(i) = parts.iter().position(|p| *p != Role::ALL) {
            let missing = Role::ALL & !parts[i];
            return Err(Error::content(
                path,
                Place::File,
                Role::topic_of_bit(missing.trailing_zeros()),
                format!(
                    "tick {i} has no message on this topic: not an exobench session recording?"
                ),
            ));
        }
        if !extended {
            // An older recording: a tick is fresh when its frame changed.
            let mut prev: Option<SensorFrame> = None;
            for t in &mut ticks {
                let same = prev.is_some_and(|p| {
                    SensorFrame {
                        seq: t.frame.seq,
                        ..p
                    } == t.frame
                });
                t.fresh = !same;
                prev = Some(t.frame);
            }
        }
        if ticks.is_empty() {
            return Err(Error::in_field(
                path,
                topic::JOINT_STATES,
                "no ticks recorded: the file has no joint states",
            ));
        }
        Ok(ReplayDevice {
            path: path.to_path_buf(),
            ticks,
            metadata,
            next: 0,
            current: None,
            comparison: Comparison::default(),
        })
    }

    /// A recording (`.mcap`, `.mcap.partial`) or a standardized trial
    /// (its prefix `…/subject_XX_cond_YY_run_ZZ`, or one of its files).
    pub fn open_any(path: &Path) -> Result<Self> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.ends_with(".mcap") || name.ends_with(".mcap.partial") {
            return Self::open(path);
        }
        // `…_run_01_jointAngles.csv` → `…_run_01`; wrench files carry their cuff.
        let prefix = match name.strip_suffix(".csv") {
            Some(stem) => {
                let head = CUFFS
                    .iter()
                    .find_map(|c| stem.strip_suffix(&format!("_wrench_{c}")))
                    .or_else(|| stem.rsplit_once('_').map(|(h, _)| h))
                    .unwrap_or(stem);
                path.with_file_name(head)
            }
            None => path.to_path_buf(),
        };
        Self::from_trial(&prefix)
    }

    /// A standardized trial as a device: its frames on the trial's grid
    /// (angles from `jointAngles.csv`, deg → rad; velocities by central
    /// differences, as the files hold none; FSRs from `insoles.csv`;
    /// measured and commanded torques from `jointTorques.csv` and cuff
    /// wrenches from `wrench_<cuff>.csv` where present). Every tick is a
    /// new frame. The commands are compared with the `_cmd` columns; the
    /// comparison cannot be bit for bit (the files are interpolated onto
    /// the grid and rounded), see [`Comparison::rms_nm`].
    pub fn from_trial(prefix: &Path) -> Result<Self> {
        use crate::format::trial::{read_standard, FileKind};
        use crate::format::Tolerance;
        use crate::names;
        let file = |kind: &FileKind| {
            PathBuf::from(format!("{}_{}.csv", prefix.display(), kind.type_name()))
        };
        let tol = Tolerance::default();
        let angles_path = file(&FileKind::JointAngles);
        let angles = read_standard(&angles_path, FileKind::JointAngles, tol)?;
        let time = angles.table.time.clone();
        let n = time.len();
        let mut ticks: Vec<RecordedTick> = (0..n)
            .map(|i| RecordedTick {
                frame: SensorFrame {
                    seq: i as u64,
                    time: time[i],
                    ..SensorFrame::default()
                },
                fresh: true,
                command: [f64::NAN; ACTUATED],
                mode: None,
                host_time: time[i] - time[0],
            })
            .collect();
        for (j, c) in names::JOINT_ANGLE_COLUMNS.iter().enumerate() {
            let v = angles.table.column(c).unwrap_or_default();
            for (t, x) in ticks.iter_mut().zip(v) {
                t.frame.q[j] = x.to_radians();
            }
        }
        for i in 0..n {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = time[b] - time[a];
            for j in 0..6 {
                ticks[i].frame.qd[j] = if dt > 0.0 {
                    (ticks[b].frame.q[j] - ticks[a].frame.q[j]) / dt
                } else {
                    0.0
                };
            }
        }
        let aligned = |kind: FileKind| -> Result<Option<crate::format::trial::StandardFile>> {
            let p = file(&kind);
            if !p.exists() {
                return Ok(None);
            }
            let f = read_standard(&p, kind, tol)?;
            crate::format::table::same_time(&p, &time, &f.table.time)?;
            Ok(Some(f))
        };
        let insoles_path = file(&FileKind::Insoles);
        let insoles = aligned(FileKind::Insoles)?.ok_or_else(|| {
            Error::in_field(
                &insoles_path,
                "",
                "a replay needs the insoles (the driver's φ comes from them)",
            )
        })?;
        for (k, c) in names::INSOLE_COLUMNS.iter().enumerate() {
            let v = insoles.table.column(c).unwrap_or_default();
            for (t, x) in ticks.iter_mut().zip(v) {
                t.frame.fsr[k] = *x;
            }
        }
        if let Some(f) = aligned(FileKind::JointTorques)? {
            for (k, c) in names::JOINT_TORQUE_COLUMNS.iter().enumerate() {
                if let Some(v) = f.table.column(c) {
                    for (t, x) in ticks.iter_mut().zip(v) {
                        if k < ACTUATED {
                            t.frame.torque[k] = *x;
                        } else {
                            t.command[k - ACTUATED] = *x;
                        }
                    }
                }
            }
        }
        for (c, cuff) in CUFFS.iter().enumerate() {
            if let Some(f) = aligned(FileKind::Wrench((*cuff).to_owned()))? {
                for (k, col) in names::WRENCH_COLUMNS.iter().enumerate() {
                    if let Some(v) = f.table.column(col) {
                        for (t, x) in ticks.iter_mut().zip(v) {
                            t.frame.wrench[c][k] = *x;
                        }
                    }
                }
            }
        }
        if ticks.is_empty() {
            return Err(Error::in_field(
                &angles_path,
                names::TIME,
                "no rows to replay",
            ));
        }
        Ok(ReplayDevice {
            path: prefix.to_path_buf(),
            ticks,
            metadata: Default::default(),
            next: 0,
            current: None,
            comparison: Comparison::default(),
        })
    }

    /// The recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The recorded ticks.
    pub fn ticks(&self) -> &[RecordedTick] {
        &self.ticks
    }

    /// The recording's metadata (controller, testbed, subject, …).
    pub fn metadata(&self) -> &std::collections::BTreeMap<String, String> {
        &self.metadata
    }

    /// The control period the recording was made at, s: the median step of
    /// its host times (a real-time session's ticks jitter).
    pub fn period(&self) -> Option<f64> {
        let mut d: Vec<f64> = self
            .ticks
            .windows(2)
            .map(|w| w[1].host_time - w[0].host_time)
            .filter(|d| *d > 0.0)
            .collect();
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        Some(d[d.len() / 2])
    }

    /// How the commands written so far compare with the recorded ones.
    pub fn comparison(&self) -> Comparison {
        self.comparison
    }
}

impl Device for ReplayDevice {
    fn read(&mut self) -> Result<Option<SensorFrame>> {
        let Some(t) = self.ticks.get(self.next) else {
            self.current = None;
            return Ok(None);
        };
        self.current = Some(self.next);
        self.next += 1;
        Ok(t.fresh.then_some(t.frame))
    }

    fn write(&mut self, cmd: &Command) -> Result<()> {
        // Each recorded tick is compared once, with the first command its tick wrote.
        if let Some(i) = self.current.take() {
            self.comparison.compare(i as u64, &self.ticks[i], cmd);
        }
        Ok(())
    }

    fn finished(&self) -> bool {
        self.next >= self.ticks.len()
    }
}
