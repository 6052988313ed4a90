//! Reading one of exobench's own session recordings into ticks: one
//! message per topic per tick, `/joint_states` first, decoded by the
//! schemas the file stores through the one MCAP reader
//! ([`crate::read::mcap`]'s visitor), so a damaged file gives the errors
//! `exobench ingest` gives.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::Path;

use super::RecordedTick;
use crate::config::limits::Limits;
use crate::device::{Mode, SensorFrame, ACTUATED};
use crate::error::{Error, Place, Result};
use crate::names::{topic, CUFFS};
use crate::read::cdr::{Decoded, Plan};
use crate::read::mcap::{
    decode_error, mcap_error, ros2_plan, visit, Catalog, ChannelDesc, Fed, Visitor,
};

/// Which topic a channel carries, for assembling ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Joints,
    Command,
    Insole(usize),
    Cuff(usize),
    State,
    /// The safety layer's counts and state, at the ticks they change.
    Safety,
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
        topic::SAFETY => Role::Safety,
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
            Role::Safety | Role::Other => 0,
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
fn channel_plan(path: &Path, desc: &ChannelDesc<'_>) -> Result<ChannelPlan> {
    let role = role_of(desc.topic);
    let plan = match role {
        Role::Other => None,
        _ if desc.is_ros2() => {
            let mut wanted: Vec<&str> = match role {
                Role::Joints => vec!["position", "velocity", "effort"],
                Role::Command => vec!["effort"],
                Role::Insole(_) | Role::State | Role::Safety => vec!["data"],
                Role::Cuff(_) => WRENCH_FIELDS.to_vec(),
                Role::Other => vec![],
            };
            wanted.sort_unstable();
            // A replayed file is as hostile as an ingested one: the same budgets.
            Some(ros2_plan(path, desc, &wanted, &wanted, &Limits::default())?)
        }
        _ => {
            return Err(Error::in_field(
                path,
                desc.topic,
                format!(
                    "a session replays from CDR with ros2msg schemas, not `{}`",
                    desc.msg_encoding
                ),
            ))
        }
    };
    Ok(ChannelPlan {
        role,
        topic: desc.topic.to_owned(),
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
        Role::Safety | Role::Other => {}
    }
    Ok(())
}

/// What a session recording has given so far.
struct SessionReading<'a> {
    path: &'a Path,
    catalog: Catalog,
    plans: HashMap<u16, ChannelPlan>,
    ticks: Vec<RecordedTick>,
    /// Which of a tick's nine messages have come, per tick.
    parts: Vec<u16>,
    metadata: BTreeMap<String, String>,
    buf: Decoded,
    /// Whether the controller state has the device time, sequence, mode
    /// and freshness (entries 5 to 8).
    extended: bool,
    message: u64,
    /// The safety layer's state (0 disarmed, 1 armed, 2 stopped) from each
    /// tick it changed at, where the recording has it.
    states: Vec<(u64, u32)>,
    /// The device's faults ([`crate::device::DeviceFault::code`]), each
    /// from the tick it was first recorded at.
    faults: Vec<(u64, u64)>,
}

impl Visitor for SessionReading<'_> {
    fn catalog(&mut self) -> &mut Catalog {
        &mut self.catalog
    }

    // A session topic on a second channel is refused, as ingest does.
    fn channel(&mut self, id: u16) -> Result<()> {
        let Some(desc) = self.catalog.desc(id) else {
            return Ok(());
        };
        if role_of(desc.topic) != Role::Other {
            self.catalog.claim(self.path, id)?;
        }
        let Some(desc) = self.catalog.desc(id) else {
            return Ok(());
        };
        let plan = channel_plan(self.path, &desc)?;
        self.plans.insert(id, plan);
        Ok(())
    }

    fn metadata(&mut self, m: BTreeMap<String, String>) {
        self.metadata.extend(m);
    }

    fn message(&mut self, channel: u16, log_time: u64, data: &[u8]) -> Result<()> {
        let (path, n) = (self.path, self.message);
        self.message += 1;
        let Some(ch) = self.plans.get(&channel) else {
            return Err(Error::content(
                path,
                Place::Record(n as usize),
                "",
                format!("message on unknown channel {channel}"),
            ));
        };
        let Some(plan) = &ch.plan else {
            return Ok(());
        };
        plan.decode(data, &mut self.buf)
            .map_err(|e| decode_error(path, n as usize, &ch.topic, &e))?;
        if ch.role == Role::Safety {
            // [tick, 12 counts and flags, the layer's state]; older
            // recordings have no state.
            let d = &self.buf.nums[plan.num_slot("data").unwrap_or(0)];
            if let (Some(&tick), Some(&state)) = (d.first(), d.get(SAFETY_STATE)) {
                self.states.push((tick as u64, state as u32));
            }
            if let (Some(&tick), Some(&fault)) = (d.first(), d.get(SAFETY_DEVICE_FAULT)) {
                let fault = fault as u64;
                if fault != 0 && self.faults.last().is_none_or(|f| f.1 != fault) {
                    self.faults.push((tick as u64, fault));
                }
            }
            return Ok(());
        }
        if ch.role == Role::Joints {
            let mut t = RecordedTick::default();
            t.frame.time = log_time as f64 * 1e-9;
            t.frame.seq = self.ticks.len() as u64;
            self.ticks.push(t);
            self.parts.push(0);
        }
        if let Some(p) = self.parts.last_mut() {
            *p |= ch.role.bit();
        }
        let Some(t) = self.ticks.last_mut() else {
            return Err(Error::content(
                path,
                Place::Record(n as usize),
                &ch.topic,
                format!("before the first {} message", topic::JOINT_STATES),
            ));
        };
        fill(path, n, ch, plan, &self.buf, t, &mut self.extended)
    }
}

/// A session recording's ticks and metadata, read from `input` (named
/// `path` in errors). With `salvage`, a recording cut short (a `.partial`
/// left by a crash) gives its ticks up to the cut.
pub(super) fn read(path: &Path, input: impl Read, salvage: bool) -> Result<Recorded> {
    let mut r = SessionReading {
        path,
        catalog: Catalog::default(),
        plans: HashMap::new(),
        ticks: Vec::new(),
        parts: Vec::new(),
        metadata: BTreeMap::new(),
        buf: Decoded::default(),
        extended: false,
        message: 0,
        states: Vec::new(),
        faults: Vec::new(),
    };
    if let Fed::Broken(e, fed) = visit(path, input, &mut r)? {
        if !salvage {
            return Err(mcap_error(path, fed, &e));
        }
    }
    let SessionReading {
        mut ticks,
        mut parts,
        metadata,
        extended,
        states,
        faults,
        ..
    } = r;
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
            format!("tick {i} has no message on this topic: not an exobench session recording?"),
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
    Ok(Recorded {
        ticks,
        metadata,
        states,
        faults,
    })
}

/// What a session recording holds for its replay.
pub(super) struct Recorded {
    pub ticks: Vec<RecordedTick>,
    pub metadata: BTreeMap<String, String>,
    /// The safety layer's state from each tick it changed at.
    pub states: Vec<(u64, u32)>,
    /// The device's faults, each from the tick it was first recorded at.
    pub faults: Vec<(u64, u64)>,
}

/// Where the safety layer's state is in a `/exo/safety` message.
const SAFETY_STATE: usize = 13;
/// Where the device's fault is in it ([`crate::device::DeviceFault::code`]).
const SAFETY_DEVICE_FAULT: usize = 15;
