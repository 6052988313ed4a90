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
//! Decoding uses the schema stored in the file, through the MCAP reader
//! ingestion uses, so a damaged file gives the same errors `exobench
//! ingest` gives: the file, the topic and field, the message number. The frames are decoded
//! before the replay starts, so that `read` neither allocates nor blocks:
//! about 450 bytes per tick, 270 MB for 10 minutes at 1 kHz.
//!
//! One file per job: [`compare`] the comparison, `session` the reading of
//! a recording, `trial` the reading of a standardized trial.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::device::{Command, Device, Mode, SensorFrame, ACTUATED};
use crate::driver::safety::{Request, State};
use crate::error::{Error, Result};
use crate::names::CUFFS;

pub mod compare;
mod session;
mod trial;

pub use compare::{Comparison, Difference};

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

/// A recorded session as a device.
#[derive(Debug, Clone)]
pub struct ReplayDevice {
    path: PathBuf,
    ticks: Vec<RecordedTick>,
    metadata: std::collections::BTreeMap<String, String>,
    next: usize,
    current: Option<usize>,
    comparison: Comparison,
    /// The safety layer's state from each tick it changed at.
    states: Vec<(u64, u32)>,
    /// The device's faults, from the tick each was first recorded at.
    faults: Vec<(u64, u64)>,
    /// The recorded device applied torque only once its frames said armed
    /// (its metadata's `holds_until_armed`); until then the session sent
    /// zero, and so does its replay.
    holds_until_armed: bool,
}

impl ReplayDevice {
    /// Reads a session recording (`.mcap`, or a `.partial` left by a crash,
    /// which replays up to its cut).
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        // A `.partial` is read in salvage mode: up to the cut, without a summary.
        let salvage = path.extension().is_some_and(|e| e == "partial");
        Self::read_from(path, file, salvage)
    }

    /// Reads a session recording from any input (a file, or a recording in
    /// memory as `&[u8]`), named `name` in errors; `salvage` replays a
    /// recording cut short up to its cut.
    pub fn read_from(name: &Path, input: impl Read, salvage: bool) -> Result<Self> {
        let r = session::read(name, input, salvage)?;
        let mut d = Self::new(name, r.ticks, r.metadata, r.states);
        d.faults = r.faults;
        Ok(d)
    }

    fn new(
        path: &Path,
        ticks: Vec<RecordedTick>,
        metadata: std::collections::BTreeMap<String, String>,
        states: Vec<(u64, u32)>,
    ) -> Self {
        // The recorded device held torque back until its frames said armed.
        let holds_until_armed = metadata
            .get(crate::names::meta::HOLDS_UNTIL_ARMED)
            .is_some_and(|v| v == "true");
        ReplayDevice {
            path: path.to_path_buf(),
            ticks,
            metadata,
            next: 0,
            current: None,
            comparison: Comparison::default(),
            states,
            faults: Vec::new(),
            holds_until_armed,
        }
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
        Ok(Self::new(
            prefix,
            trial::ticks(prefix)?,
            Default::default(),
            Vec::new(),
        ))
    }

    /// What the recorded session's operator asked, by tick, as its safety
    /// layer's state changed (armed: an arm; stopped: a stop, which the
    /// replay may reach by itself, the same); `None` for a recording
    /// without the layer's state (older, or a standardized trial), which
    /// replays armed from its first frame.
    pub fn operator_script(&self) -> Option<Vec<(u64, Request)>> {
        if self.states.is_empty() {
            return None;
        }
        let mut prev = State::Disarmed.code();
        let mut out = Vec::new();
        for &(tick, s) in &self.states {
            if s != prev {
                if s == State::Armed.code() {
                    out.push((tick, Request::Arm));
                } else if s == State::Stopped.code() {
                    out.push((tick, Request::Stop));
                }
            }
            prev = s;
        }
        Some(out)
    }

    /// The faults the recorded device reported, each with the tick it was
    /// first recorded at ([`crate::device::DeviceFault::code`]).
    pub fn device_faults(&self) -> &[(u64, u64)] {
        &self.faults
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

    fn holding(&self) -> Option<crate::device::Holding> {
        let t = &self.ticks[self.current?];
        (self.holds_until_armed && t.frame.status & crate::device::STATUS_ARMED == 0).then_some(
            crate::device::Holding {
                joint: None,
                state: "as recorded",
                mode: 0,
            },
        )
    }
}
