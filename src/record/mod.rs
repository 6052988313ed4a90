//! Session recording: every driver tick to an MCAP file of ROS 2 messages
//! (CDR encoding, `ros2msg` schemas), so the files open in the tools MCAP
//! users already have.
//!
//! | topic | type | content |
//! |---|---|---|
//! | `/joint_states` | `sensor_msgs/msg/JointState` | names l_hip … r_ankle; position rad, velocity rad/s, effort = measured torque N.m (0 on the passive ankles) |
//! | `/exo/torque_command` | `sensor_msgs/msg/JointState` | names l_hip l_knee r_hip r_knee; effort = commanded torque N.m |
//! | `/insole/left`, `/insole/right` | `std_msgs/msg/Float64MultiArray` | heel, met1, met5, toe, N |
//! | `/cuff/l_thigh` … `/cuff/r_shin` | `geometry_msgs/msg/WrenchStamped` | interaction force N (x perpendicular to the segment) and torque N.m |
//! | `/exo/phase` | `std_msgs/msg/Float64MultiArray` | [φ from the insoles, φ̂ from the estimator] |
//! | `/exo/controller_state` | `std_msgs/msg/Float64MultiArray` | [LGF weight, refused joints mask, saturated joints mask, device status, host time s, device time s, frame sequence number, mode (0 off, 1 torque, 2 onboard), 1 if the frame was new at this tick, how late the tick started s, the tick's work s] |
//! | `/exo/safety` | `std_msgs/msg/Float64MultiArray` | only at ticks where a count changes, for audit: [tick; the link, host side: frames rejected (not authentic, malformed), frames stale (replays, out of order); device side: frames rejected, frames stale, commands clamped, commands refused, watchdog trips; device status flags; host safety layer: commands clamped, commands not finite, frames not finite, stops, state (0 disarmed, 1 armed, 2 stopped)] |
//!
//! Log and publish times are the device time in ns; the state's exact
//! device time, sequence number and freshness let a replay
//! ([`crate::replay`]) give the driver the very frames it saw.
//!
//! Chunks are zstd compressed and small (256 KiB, or half a second of wall
//! time in a real-time session, [`Backpressure::Drop`], whichever comes
//! first), so a recording cut short
//! by a crash loses at most its last chunk: the file is written as
//! `<name>.partial` and renamed when finished, and a `.partial` left by a
//! crash reads up to the cut. [`McapRecorder::finish`] ends the file
//! cleanly; dropping the recorder (an error or a panic unwinding) finishes
//! it too.
//!
//! The driver's tick only hands a `Copy` record to a bounded queue; a writer
//! thread encodes and writes. In real time a full queue drops the record and
//! counts it; against the simulator ([`Backpressure::Block`]) the tick waits
//! instead, as virtual time can.

pub mod cdr;
pub mod raw;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crate::error::{Error, Result};
use crate::names::{topic, CUFFS};
use crate::tick::{tick_queue, Backpressure, Recorder, TickReceiver, TickRecord, TickSender};

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSummary {
    /// The file.
    pub path: PathBuf,
    /// Ticks written.
    pub ticks: u64,
    /// Messages written.
    pub messages: u64,
    /// Ticks dropped because the queue was full.
    pub dropped: u64,
}

/// Records driver ticks to an MCAP file.
pub struct McapRecorder {
    queue: TickSender,
    handle: Option<JoinHandle<Result<(u64, u64)>>>,
    partial: PathBuf,
    path: PathBuf,
}

pub(crate) fn partial_of(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".partial");
    path.with_file_name(name)
}

/// Topics of a session, one message each per tick.
pub const TOPICS: usize = 11;

/// One topic of a session recording (and of its live stream).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionTopic {
    /// The topic.
    pub topic: String,
    /// The ROS 2 type.
    pub schema_name: &'static str,
    /// Its `ros2msg` schema.
    pub schema: &'static str,
}

/// The session's topics, in the order [`encode_tick`] gives their messages.
pub fn session_topics() -> [SessionTopic; TOPICS] {
    let t = |topic: &str, schema_name, schema| SessionTopic {
        topic: topic.to_owned(),
        schema_name,
        schema,
    };
    let (js, ma, wr) = (
        ("sensor_msgs/msg/JointState", cdr::JOINT_STATE),
        ("std_msgs/msg/Float64MultiArray", cdr::MULTI_ARRAY),
        ("geometry_msgs/msg/WrenchStamped", cdr::WRENCH_STAMPED),
    );
    let cuff = |c: usize| t(&format!("{}{}", topic::CUFF_PREFIX, CUFFS[c]), wr.0, wr.1);
    [
        t(topic::JOINT_STATES, js.0, js.1),
        t(topic::TORQUE_COMMAND, js.0, js.1),
        t(topic::INSOLE_LEFT, ma.0, ma.1),
        t(topic::INSOLE_RIGHT, ma.0, ma.1),
        cuff(0),
        cuff(1),
        cuff(2),
        cuff(3),
        t(topic::PHASE, ma.0, ma.1),
        t(topic::CONTROLLER_STATE, ma.0, ma.1),
        t(topic::SAFETY, ma.0, ma.1),
    ]
}

/// Encodes one tick's messages, handing each to `put` with its topic's
/// index in [`session_topics`] and its time (the device time, ns).
pub fn encode_tick<E>(
    cdr: &mut cdr::Cdr,
    r: &TickRecord,
    mut put: impl FnMut(usize, u64, &[u8]) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    let f = &r.frame;
    let ns = (f.time.max(0.0) * 1e9).round() as u64;
    let t = &f.torque;
    let effort = [t[0], t[1], 0.0, t[2], t[3], 0.0];
    put(
        0,
        ns,
        cdr.joint_state(ns, &topic::JOINT_NAMES, &f.q, &f.qd, &effort),
    )?;
    let names = [
        topic::JOINT_NAMES[0],
        topic::JOINT_NAMES[1],
        topic::JOINT_NAMES[3],
        topic::JOINT_NAMES[4],
    ];
    put(
        1,
        ns,
        cdr.joint_state(ns, &names, &[], &[], &r.control.torque),
    )?;
    put(2, ns, cdr.multi_array(&f.fsr[..4]))?;
    put(3, ns, cdr.multi_array(&f.fsr[4..]))?;
    for c in 0..4 {
        put(4 + c, ns, cdr.wrench(ns, &f.wrench[c]))?;
    }
    put(8, ns, cdr.multi_array(&[r.phase, r.phase_hat]))?;
    let state = [
        r.control.weight,
        f64::from(r.control.refused),
        f64::from(r.control.saturated),
        f64::from(f.status),
        r.host_time,
        f.time,
        f.seq as f64,
        f64::from(r.mode.code()),
        f64::from(u8::from(r.fresh)),
        r.late,
        r.compute,
    ];
    put(9, ns, cdr.multi_array(&state))?;
    if r.safety_event {
        let c = &r.safety;
        let event = [
            r.tick as f64,
            c.host_rejected as f64,
            c.host_stale as f64,
            c.device_rejected as f64,
            c.device_stale as f64,
            c.device_clamped as f64,
            c.device_refused as f64,
            c.device_watchdog as f64,
            f64::from(c.status),
            c.host_clamped as f64,
            c.host_non_finite as f64,
            c.host_bad_frames as f64,
            c.host_stops as f64,
            f64::from(c.host_state),
            f64::from(c.drive_states),
            c.device_fault as f64,
        ];
        put(10, ns, cdr.multi_array(&event))?;
    }
    Ok(())
}

pub(crate) fn mcap_err(path: &Path, e: mcap::McapError) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

/// Adds a CDR channel per `(topic, ROS 2 type, ros2msg schema)`, each
/// type's schema once; the channels' ids, in order.
pub(crate) fn add_ros2_channels<'a>(
    w: &mut mcap::Writer<BufWriter<File>>,
    topics: impl Iterator<Item = (&'a str, &'a str, &'a str)>,
) -> mcap::McapResult<Vec<u16>> {
    let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
    let mut ids = Vec::new();
    for (topic, name, schema) in topics {
        let id = match schemas.get(name) {
            Some(&id) => id,
            None => {
                let id = w.add_schema(name, "ros2msg", schema.as_bytes())?;
                schemas.insert(name, id);
                id
            }
        };
        ids.push(w.add_channel(id, topic, "cdr", &BTreeMap::new())?);
    }
    Ok(ids)
}

/// A session recording's MCAP writer on `path`'s temporary name (its
/// folder made), the file-level `metadata` written: zstd chunks of
/// 256 KiB at level 1, the `ros2` profile. Both recorders start here.
pub(crate) fn open_session_file(
    path: &Path,
    metadata: BTreeMap<String, String>,
) -> Result<(PathBuf, mcap::Writer<BufWriter<File>>)> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let partial = partial_of(path);
    let file = File::create(&partial).map_err(|e| Error::io(&partial, e))?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(256 * 1024))
        .compression_level(1)
        .compression_threads(0)
        .profile("ros2")
        .library(concat!("exobench ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(|e| mcap_err(&partial, e))?;
    w.write_metadata(&mcap::records::Metadata {
        name: "exobench_session".into(),
        metadata,
    })
    .map_err(|e| mcap_err(&partial, e))?;
    Ok((partial, w))
}

impl McapRecorder {
    /// Starts a recording at `path` with file-level `metadata` (subject, condition, …).
    pub fn create(
        path: &Path,
        metadata: BTreeMap<String, String>,
        mode: Backpressure,
    ) -> Result<Self> {
        let (partial, mut w) = open_session_file(path, metadata)?;
        let channels = Self::channels(&mut w).map_err(|e| mcap_err(&partial, e))?;
        let (queue, rx) = tick_queue(4096, mode);
        let p = partial.clone();
        let handle = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_loop(w, channels, rx, &p, mode == Backpressure::Drop))
            .map_err(|e| Error::io(path, e))?;
        Ok(McapRecorder {
            queue,
            handle: Some(handle),
            partial,
            path: path.to_path_buf(),
        })
    }

    fn channels(w: &mut mcap::Writer<BufWriter<File>>) -> mcap::McapResult<[u16; TOPICS]> {
        let topics = session_topics();
        let ids = add_ros2_channels(
            w,
            topics
                .iter()
                .map(|t| (t.topic.as_str(), t.schema_name, t.schema)),
        )?;
        Ok(std::array::from_fn(|i| ids[i]))
    }

    /// Ends the recording: drains the queue, finishes the MCAP file and
    /// moves it to its final name.
    pub fn finish(mut self) -> Result<RecordingSummary> {
        self.close()
    }

    fn close(&mut self) -> Result<RecordingSummary> {
        self.queue.close();
        let (ticks, messages) = match self.handle.take() {
            Some(h) => h.join().map_err(|_| {
                Error::io(
                    &self.partial,
                    std::io::Error::other("the MCAP writer thread panicked"),
                )
            })??,
            None => (0, 0),
        };
        std::fs::rename(&self.partial, &self.path).map_err(|e| Error::io(&self.path, e))?;
        Ok(RecordingSummary {
            path: self.path.clone(),
            ticks,
            messages,
            dropped: self.queue.dropped(),
        })
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if self.handle.is_some() {
            // An error or a panic left the recorder unfinished: finish the file anyway.
            let _ = self.close();
        }
    }
}

impl Recorder for McapRecorder {
    fn record(&mut self, r: &TickRecord) {
        self.queue.push(r);
    }
}

fn write_loop(
    mut w: mcap::Writer<BufWriter<File>>,
    ch: [u16; TOPICS],
    rx: TickReceiver,
    path: &Path,
    live: bool,
) -> Result<(u64, u64)> {
    let mut cdr = cdr::Cdr::default();
    let (mut ticks, mut messages) = (0u64, 0u64);
    let mut seq = 0u32;
    let mut flushed = std::time::Instant::now();
    rx.for_each(|r| -> Result<()> {
        // A live session writes slowly: end the chunk twice a second, so that
        // a driver killed outright loses half a second, not a whole chunk.
        // (Not in virtual time, whose files must be the same bytes every run.)
        if live && flushed.elapsed().as_secs_f64() >= 0.5 {
            w.flush().map_err(|e| mcap_err(path, e))?;
            flushed = std::time::Instant::now();
        }
        encode_tick(&mut cdr, r, |i, ns, data| {
            seq = seq.wrapping_add(1);
            messages += 1;
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch[i],
                    sequence: seq,
                    log_time: ns,
                    publish_time: ns,
                },
                data,
            )
        })
        .map_err(|e| mcap_err(path, e))?;
        ticks += 1;
        Ok(())
    })?;
    w.finish().map_err(|e| mcap_err(path, e))?;
    // Surface write errors the buffered writer would swallow when dropped.
    std::io::Write::flush(&mut w.into_inner()).map_err(|e| Error::io(path, e))?;
    Ok((ticks, messages))
}
