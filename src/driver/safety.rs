//! The host-side safety layer: one [`Safety`] wraps every [`Device`] the
//! driver runs (a transport to a real exoskeleton, the simulator, a
//! replay), so what it enforces does not depend on how the device is
//! reached. A person wears the device: nothing moves without an explicit
//! arm, and every stop reaches the device as its own emergency stop.
//!
//! - **Arming.** A session starts disarmed: every command goes out as
//!   zero torque, motors off. It arms only after a good frame, on the
//!   operator's request ([`Operator::arm`]: the terminal panel's key) or,
//!   where the operator asked for it when starting ([`Arming::AtStart`]:
//!   `drive --arm`, and the in-process simulator and replays, where
//!   nothing physical moves), at the first good frame.
//! - **A latched stop.** The operator's stop key, a signal (SIGINT,
//!   SIGTERM), the watchdog and a device fault each latch the stop: zero
//!   torque from then on, and the device's own emergency stop
//!   ([`Device::emergency_stop`]: a UDP device's latched stop, a drive's
//!   quick stop) sent once. Only an operator's [`Safety::reset`] leaves
//!   it, and the session is then disarmed.
//! - **Finite checks.** A frame with a value that is not finite is not
//!   taken (the watchdog counts on); a command with a torque that is not
//!   finite goes out as zero torque.
//! - **Clamps.** Torques within the testbed's torque limit, and their change
//!   per tick within its rate limit, whatever the controller asked.
//! - **A watchdog.** No good frame for the testbed's time: the stop. It
//!   counts from the session's first good frame: before it, the link is
//!   still starting (a handshake over a lossy network may take a few
//!   periods), and the session waits for it up to its own time
//!   ([`SafetyConfig::first_frame_s`]), then ends with an error naming the
//!   link. Nothing is armed before that frame, so nothing can move.
//! - **Events.** Every change of state and the start of every run of clamped,
//!   refused or bad ticks is kept, with its tick and time, in a log
//!   allocated once; the counts go into every tick's
//!   [`SafetyCounters`], so the recording has each event at its tick.
//!
//! Nothing here allocates or blocks after [`Safety::new`]: the operator's
//! requests are atomics read once per tick.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

use crate::device::{
    Command, Device, DeviceFault, Mode, SafetyCounters, SensorFrame, ACTUATED, STATUS_ESTOP,
    STATUS_FAULT, STATUS_WATCHDOG,
};
use crate::error::Result;

pub use super::events::{EventKind, SafetyCounts, SafetyEvent, StopCause};

/// How many events the log keeps; later ones are counted only.
pub const EVENT_CAPACITY: usize = 4096;

/// A command's torque is taken as clamped only past this, N.m: the
/// controller's own saturation at the same limits is not a clamp through
/// rounding.
const CLAMP_SLACK_NM: f64 = 1e-9;

/// What the safety layer enforces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Largest torque magnitude, N.m.
    pub torque_nm: f64,
    /// Largest change of torque, N.m/s.
    pub rate_nm_per_s: f64,
    /// No good frame for this long, s: the stop (counted from the first
    /// good frame).
    pub watchdog_s: f64,
    /// No first good frame for this long after the first read, s: the
    /// session ends with an error naming the link (infinite: it waits).
    pub first_frame_s: f64,
    /// When the session arms.
    pub arming: Arming,
    /// Some channels come from a replay, and the session is not on a
    /// bench: every arm is refused.
    pub bench_only: bool,
}

impl SafetyConfig {
    /// A testbed's limits and watchdog; arming by the operator.
    pub fn of(t: &crate::config::testbed::Testbed) -> SafetyConfig {
        SafetyConfig {
            torque_nm: t.actuation.torque_limit_nm,
            rate_nm_per_s: t.actuation.torque_rate_limit_nm_per_s,
            watchdog_s: f64::from(t.safety.watchdog_ms) / 1000.0,
            first_frame_s: f64::INFINITY,
            arming: Arming::Operator,
            bench_only: false,
        }
    }

    /// With another wait for the first good frame, s.
    pub fn with_first_frame(self, seconds: f64) -> SafetyConfig {
        SafetyConfig {
            first_frame_s: seconds,
            ..self
        }
    }

    /// Armed at the first good frame.
    pub fn armed_at_start(self) -> SafetyConfig {
        SafetyConfig {
            arming: Arming::AtStart,
            ..self
        }
    }

    /// With another watchdog time, s (infinite: none).
    pub fn with_watchdog(self, seconds: f64) -> SafetyConfig {
        SafetyConfig {
            watchdog_s: seconds,
            ..self
        }
    }
}

/// When a session arms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arming {
    /// Only on the operator's request ([`Operator::arm`]).
    Operator,
    /// At the first good frame (the operator asked for it at the start).
    AtStart,
}

/// The layer's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Zero torque, motors off; arming allowed.
    Disarmed,
    /// Torque allowed, within the limits.
    Armed,
    /// A latched stop: zero torque until the operator resets.
    Stopped,
}

impl State {
    /// As recorded: 0 disarmed, 1 armed, 2 stopped.
    pub fn code(self) -> u32 {
        match self {
            State::Disarmed => 0,
            State::Armed => 1,
            State::Stopped => 2,
        }
    }
}

/// The operator's requests, from another thread (the terminal panel's
/// keys): read by the tick, never waited on.
#[derive(Debug, Default)]
pub struct Operator {
    arm: AtomicBool,
    stop: AtomicBool,
    /// The layer's state as of its last tick ([`State::code`]).
    state: AtomicU32,
    /// Armed, the joint whose drive is not yet enabled, plus one (0:
    /// none), as of the last tick.
    holding: AtomicU32,
}

impl Operator {
    /// The layer's state as of its last tick.
    pub fn state(&self) -> State {
        match self.state.load(Ordering::Relaxed) {
            1 => State::Armed,
            2 => State::Stopped,
            _ => State::Disarmed,
        }
    }

    /// The state and the keys that act on it, for a panel; armed with a
    /// drive not yet enabled, which one.
    pub fn state_line(&self) -> &'static str {
        const HOLDING: [&str; ACTUATED] = [
            "ARMED, the l_hip drive not yet enabled (s or space: stop)",
            "ARMED, the l_knee drive not yet enabled (s or space: stop)",
            "ARMED, the r_hip drive not yet enabled (s or space: stop)",
            "ARMED, the r_knee drive not yet enabled (s or space: stop)",
        ];
        match (self.state(), self.holding.load(Ordering::Relaxed) as usize) {
            (State::Disarmed, _) => "DISARMED (a: arm)",
            (State::Armed, h @ 1..=ACTUATED) => HOLDING[h - 1],
            (State::Armed, _) => "ARMED (s or space: stop)",
            (State::Stopped, _) => "STOPPED",
        }
    }

    /// Asks to arm at the next tick.
    pub fn arm(&self) {
        self.arm.store(true, Ordering::Relaxed);
    }

    /// Asks for the stop at the next tick.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// A device behind the host-side safety layer.
#[derive(Debug)]
pub struct Safety<D> {
    device: D,
    config: SafetyConfig,
    state: State,
    operator: Arc<Operator>,
    /// The torques last sent, for the rate clamp.
    applied: [f64; ACTUATED],
    /// Host time of the last good frame (or of the operator's reset).
    last_good: Option<f64>,
    /// Host time of the first read.
    first_read: Option<f64>,
    /// The link's name, for the error when no first frame comes.
    link: String,
    good_frames: u64,
    /// Runs under way (an event marks each run's start only).
    clamping: bool,
    refusing: bool,
    bad_run: bool,
    /// The device's fault last recorded as an event.
    reported: Option<DeviceFault>,
    counts: SafetyCounts,
    events: Vec<SafetyEvent>,
    events_dropped: u64,
    /// The operator's requests by tick, re-enacted ([`Safety::with_script`]),
    /// and the next one's place.
    script: Vec<(u64, Request)>,
    scripted: usize,
}

/// An operator's request at a given tick, for [`Safety::with_script`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// Arm.
    Arm,
    /// Stop.
    Stop,
}

impl<D: Device> Safety<D> {
    /// `device` behind the layer, disarmed.
    pub fn new(device: D, config: SafetyConfig) -> Safety<D> {
        Safety {
            device,
            config,
            state: State::Disarmed,
            operator: Arc::new(Operator::default()),
            applied: [0.0; ACTUATED],
            last_good: None,
            first_read: None,
            link: String::from("device"),
            good_frames: 0,
            clamping: false,
            refusing: false,
            bad_run: false,
            reported: None,
            counts: SafetyCounts::default(),
            events: Vec::with_capacity(EVENT_CAPACITY),
            events_dropped: 0,
            script: Vec::new(),
            scripted: 0,
        }
    }

    /// With the link's name (`udp:HOST:PORT`), which the error names when
    /// no first frame comes.
    pub fn with_link(mut self, name: &str) -> Safety<D> {
        self.link = name.to_owned();
        self
    }

    /// With the operator's requests given by tick (sorted), each acted on
    /// at its tick as a key pressed just before it: a replay re-enacts its
    /// recording's operator, so the replayed session arms and stops where
    /// the recorded one did.
    pub fn with_script(mut self, script: Vec<(u64, Request)>) -> Safety<D> {
        self.script = script;
        self.scripted = 0;
        self
    }

    /// What the script asks at `tick`: (stop, arm); requests of earlier
    /// ticks (none, as every tick reads) are passed over.
    fn script_at(&mut self, tick: u64) -> (bool, bool) {
        let (mut stop, mut arm) = (false, false);
        while let Some(&(t, r)) = self.script.get(self.scripted) {
            if t > tick {
                break;
            }
            self.scripted += 1;
            if t == tick {
                match r {
                    Request::Stop => stop = true,
                    Request::Arm => arm = true,
                }
            }
        }
        (stop, arm)
    }

    /// The handle through which the operator arms and stops.
    pub fn operator(&self) -> Arc<Operator> {
        self.operator.clone()
    }

    /// With the operator's handle given (a panel made before the device).
    pub fn with_operator(mut self, operator: Arc<Operator>) -> Safety<D> {
        self.operator = operator;
        self
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Whether torque is allowed.
    pub fn armed(&self) -> bool {
        self.state == State::Armed
    }

    /// The counts so far.
    pub fn counts(&self) -> SafetyCounts {
        self.counts
    }

    /// The events kept, oldest first.
    pub fn events(&self) -> &[SafetyEvent] {
        &self.events
    }

    /// Events past [`EVENT_CAPACITY`], counted only.
    pub fn events_dropped(&self) -> u64 {
        self.events_dropped
    }

    /// The configuration.
    pub fn config(&self) -> SafetyConfig {
        self.config
    }

    /// The device.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The device, for what is not the tick's (its own counters, a last
    /// drain at a session's end).
    pub fn device_mut(&mut self) -> &mut D {
        &mut self.device
    }

    /// The device, the layer gone.
    pub fn into_inner(self) -> D {
        self.device
    }

    /// The device's counters with the layer's own and its state: what a
    /// tick records.
    pub fn counters(&self) -> SafetyCounters {
        SafetyCounters {
            host_clamped: self.counts.clamped,
            host_non_finite: self.counts.non_finite,
            host_bad_frames: self.counts.bad_frames,
            host_stops: self.counts.stops,
            host_state: self.state.code(),
            ..self.device.safety()
        }
    }

    fn event(&mut self, tick: u64, time: f64, kind: EventKind) {
        if self.events.len() < self.events.capacity() {
            self.events.push(SafetyEvent { tick, time, kind });
        } else {
            self.events_dropped += 1;
        }
    }

    /// The next frame, if a good one came, at host time `now`; the
    /// operator's requests, the watchdog and the device's fault flags are
    /// judged here.
    pub fn read(&mut self, now: f64, tick: u64) -> Result<Option<SensorFrame>> {
        let first = *self.first_read.get_or_insert(now);
        let (stop_scripted, arm_scripted) = self.script_at(tick);
        if self.operator.stop.swap(false, Ordering::Relaxed) || stop_scripted {
            self.stop(now, tick, StopCause::Operator)?;
        }
        let frame = match self.device.read()? {
            Some(f) if finite(&f) => {
                self.bad_run = false;
                Some(f)
            }
            Some(_) => {
                self.counts.bad_frames += 1;
                if !self.bad_run {
                    self.bad_run = true;
                    self.event(tick, now, EventKind::BadFrame);
                }
                None
            }
            None => None,
        };
        if let Some(fault) = self.device.fault() {
            if self.reported != Some(fault) {
                self.reported = Some(fault);
                self.event(tick, now, EventKind::Device(fault));
            }
            let status = frame.map_or(STATUS_FAULT, |f| f.status | STATUS_FAULT);
            self.stop(now, tick, StopCause::DeviceFault(status))?;
        }
        match frame {
            Some(f) => {
                self.last_good = Some(now);
                self.good_frames += 1;
                let fault = f.status & (STATUS_FAULT | STATUS_ESTOP | STATUS_WATCHDOG);
                if fault != 0 {
                    self.stop(now, tick, StopCause::DeviceFault(f.status))?;
                }
            }
            None => match self.last_good {
                Some(t) if now - t > self.config.watchdog_s => {
                    self.stop(now, tick, StopCause::Watchdog)?;
                }
                None if now - first > self.config.first_frame_s => {
                    return Err(self.no_first_frame(now - first));
                }
                _ => {}
            },
        }
        let asked = self.operator.arm.swap(false, Ordering::Relaxed) || arm_scripted;
        let at_start = self.config.arming == Arming::AtStart && self.counts.armed == 0;
        if asked || (at_start && self.good_frames > 0 && self.state == State::Disarmed) {
            if self.config.bench_only {
                self.counts.arm_refused += 1;
                self.event(tick, now, EventKind::ArmRefusedReplay);
            } else if self.state == State::Disarmed && self.good_frames > 0 {
                self.state = State::Armed;
                self.counts.armed += 1;
                self.applied = [0.0; ACTUATED];
                self.event(tick, now, EventKind::Armed);
                self.device.arm()?;
            } else if self.state != State::Armed {
                self.counts.arm_refused += 1;
                self.event(tick, now, EventKind::ArmRefused);
            }
        }
        self.operator
            .state
            .store(self.state.code(), Ordering::Relaxed);
        Ok(frame)
    }

    /// The error of a link that gave no good frame in `waited` seconds.
    fn no_first_frame(&self, waited: f64) -> crate::error::Error {
        crate::error::Error::Link {
            endpoint: self.link.clone(),
            source: std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!(
                    "no good sensor frame in {waited:.1} s since the session started \
                     (is the device on, at that address, with the same key?)"
                ),
            ),
        }
    }

    /// Latches the stop (once): zero torque, and the device's own
    /// emergency stop.
    pub fn stop(&mut self, now: f64, tick: u64, cause: StopCause) -> Result<()> {
        if self.state == State::Stopped {
            return Ok(());
        }
        self.state = State::Stopped;
        self.applied = [0.0; ACTUATED];
        self.counts.stops += 1;
        match cause {
            StopCause::Watchdog => self.counts.watchdog += 1,
            StopCause::DeviceFault(_) => self.counts.device_faults += 1,
            StopCause::Operator | StopCause::Signal => {}
        }
        self.event(tick, now, EventKind::Stopped(cause));
        self.device.emergency_stop()
    }

    /// The operator leaves a stop: disarmed, the watchdog counting from
    /// now. The device's own latch (if it has one) is the device's.
    pub fn reset(&mut self, now: f64, tick: u64) {
        if self.state == State::Stopped {
            self.state = State::Disarmed;
            self.last_good = Some(now);
            self.reported = None;
            self.device.reset();
            self.event(tick, now, EventKind::Reset);
        }
    }

    /// Sends `cmd` as the layer allows it, `dt` seconds after the last
    /// command, and returns what was sent: zero torque with the motors
    /// off unless armed; a torque that is not finite, zero; every torque
    /// within the limits.
    pub fn write(&mut self, cmd: &Command, dt: f64, now: f64, tick: u64) -> Result<Command> {
        // Counted here, once per tick: a tick may read more than once (a
        // link whose frames come late), but commands once.
        match self.state {
            State::Armed => {}
            State::Disarmed => self.counts.unarmed_ticks += 1,
            State::Stopped => {
                self.counts.unarmed_ticks += 1;
                self.counts.stopped_ticks += 1;
            }
        }
        let off = Command {
            mode: Mode::Off,
            torque: [0.0; ACTUATED],
            ..*cmd
        };
        self.operator.holding.store(0, Ordering::Relaxed);
        let out = if self.state != State::Armed || cmd.mode == Mode::Off {
            self.applied = [0.0; ACTUATED];
            self.refusing = false;
            self.clamping = false;
            off
        } else if let Some(h) = self.device.holding() {
            // Its drives not all enabled yet: what goes out, and what the
            // ramp starts from once they are, is zero.
            self.counts.unarmed_ticks += 1;
            self.counts.holding_ticks += 1;
            self.counts.last_holding = Some(h);
            self.operator
                .holding
                .store(h.joint.map_or(0, |j| u32::from(j) + 1), Ordering::Relaxed);
            self.applied = [0.0; ACTUATED];
            self.clamping = false;
            Command {
                torque: [0.0; ACTUATED],
                ..*cmd
            }
        } else if cmd.mode == Mode::Onboard {
            // The device's own controller makes the torque; its own guard
            // clamps it. The host's torques are not applied.
            self.applied = [0.0; ACTUATED];
            *cmd
        } else {
            self.limit(cmd, dt, now, tick)
        };
        self.device.write(&out)?;
        Ok(out)
    }

    fn limit(&mut self, cmd: &Command, dt: f64, now: f64, tick: u64) -> Command {
        let mut bad = 0u8;
        for (k, t) in cmd.torque.iter().enumerate() {
            if !t.is_finite() {
                bad |= 1 << k;
            }
        }
        if bad != 0 {
            self.counts.non_finite += 1;
            self.clamping = false;
            if !self.refusing {
                self.refusing = true;
                self.event(tick, now, EventKind::NonFinite(bad));
            }
            self.applied = [0.0; ACTUATED];
            return Command {
                torque: [0.0; ACTUATED],
                ..*cmd
            };
        }
        self.refusing = false;
        let limit = self.config.torque_nm;
        let step = self.config.rate_nm_per_s * dt.max(0.0);
        let mut out = *cmd;
        let mut clamped = 0u8;
        for (k, (t, prev)) in out.torque.iter_mut().zip(&self.applied).enumerate() {
            let v = t.clamp(-limit, limit).clamp(prev - step, prev + step);
            if (v - *t).abs() > CLAMP_SLACK_NM {
                clamped |= 1 << k;
                *t = v;
            }
        }
        if clamped != 0 {
            self.counts.clamped += 1;
            if !self.clamping {
                self.clamping = true;
                self.event(tick, now, EventKind::Clamped(clamped));
            }
        } else {
            self.clamping = false;
        }
        self.applied = out.torque;
        out
    }

    /// A session's ordinary end: zero torque, motors off, the device
    /// disarmed (a stop stays latched).
    pub fn finish(&mut self, now: f64, tick: u64) -> Result<()> {
        self.applied = [0.0; ACTUATED];
        self.device.write(&Command {
            seq: tick,
            time: now,
            ..Command::default()
        })?;
        if self.state == State::Armed {
            self.state = State::Disarmed;
            self.event(tick, now, EventKind::Disarmed);
        }
        self.device.disarm()
    }
}

/// Whether every value a controller reads is finite.
fn finite(f: &SensorFrame) -> bool {
    f.time.is_finite()
        && f.q.iter().all(|x| x.is_finite())
        && f.qd.iter().all(|x| x.is_finite())
        && f.fsr.iter().all(|x| x.is_finite())
        && f.wrench.iter().flatten().all(|x| x.is_finite())
        && f.torque.iter().all(|x| x.is_finite())
}
