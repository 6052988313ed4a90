//! The driver: the controller in the loop against a [`Device`].
//!
//! Each tick reads a sensor frame, derives the ground-truth phase φ from the
//! insoles, estimates φ̂, runs the controller, writes the command and hands a
//! [`TickRecord`] to a [`Recorder`] (both in [`crate::tick`]). The tick neither allocates nor blocks:
//! records are `Copy` values, and recorders must not block either (the MCAP
//! recorder hands them to a writer thread through a bounded queue).

pub mod live;

use std::sync::atomic::{AtomicBool, Ordering};

use crate::control::Controller;
use crate::device::guard::STATUS_ESTOP;
use crate::device::{Clock, Command, Device, Mode, SafetyCounters, SensorFrame, STATUS_FAULT};
use crate::error::Result;
use crate::phase::InsolePhase;
use crate::protocol::ControllerKind;
use crate::tick::{PhaseSource, Recorder, TickRecord};

/// A histogram of durations in fixed logarithmic buckets (4 per octave of
/// nanoseconds, so a quantile is known within 19 %), filled without
/// allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Latency {
    counts: [u64; Latency::BUCKETS],
    max: f64,
    n: u64,
}

impl Default for Latency {
    fn default() -> Self {
        Latency {
            counts: [0; Latency::BUCKETS],
            max: 0.0,
            n: 0,
        }
    }
}

impl Latency {
    const BUCKETS: usize = 4 * 40;

    /// Adds one duration, s (negative counts as 0).
    pub fn add(&mut self, seconds: f64) {
        let ns = (seconds * 1e9).max(1.0);
        let b = ((ns.log2() * 4.0) as usize).min(Self::BUCKETS - 1);
        self.counts[b] += 1;
        self.max = self.max.max(seconds);
        self.n += 1;
    }

    /// Durations added.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The largest duration, s.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The `q` quantile (0..1), s: the upper edge of its bucket, so never below
    /// the true quantile; 0 when empty.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let want = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= want {
                return (2f64.powf((b + 1) as f64 / 4.0) * 1e-9).min(self.max);
            }
        }
        self.max
    }
}

/// Counters of a driver run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriverStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks without a new sensor frame.
    pub no_frame: u64,
    /// Ticks that started later than their deadline (one period after their due time).
    pub missed_deadlines: u64,
    /// Ticks whose command was saturated or refused on some joint.
    pub limited: u64,
    /// Times the watchdog tripped (no new sensor frame within its time).
    pub watchdog_trips: u64,
    /// Ticks in the fault state (zero torque, motors off).
    pub fault_ticks: u64,
    /// Times the device reported a fault or a latched emergency stop (the
    /// driver then holds zero torque, as for the watchdog).
    pub device_faults: u64,
    /// Ticks whose safety counters changed (recorded as safety events).
    pub safety_events: u64,
    /// How late each tick started against its due time (scheduling).
    pub lateness: Latency,
    /// Each tick's work, frame read to command written, in wall time
    /// whatever the clock (estimator, controller, device I/O).
    pub compute: Latency,
}

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEnd {
    /// The device had no more frames (a replay or a simulated trial ended).
    DeviceFinished,
    /// The session's tick count was reached.
    Ticks,
    /// The stop flag was set (Ctrl-C, SIGTERM).
    Stopped,
}

/// The control loop.
pub struct Driver<D, C, P> {
    device: D,
    clock: C,
    phase_source: P,
    controller: Controller,
    truth_phase: InsolePhase,
    period: f64,
    next: f64,
    tick: u64,
    last: Option<SensorFrame>,
    stats: DriverStats,
    /// No new frame for longer than this, s → fault.
    watchdog: f64,
    /// Host time of the last new frame (or of the start).
    last_fresh: f64,
    fault: bool,
    /// Wait up to this fraction of a period for a frame that is late.
    sync: f64,
    /// The device's own controller makes the torque (the commands say so).
    onboard: bool,
    /// The safety counters at the last tick.
    safety: SafetyCounters,
}

impl<D: Device, C: Clock, P: PhaseSource> Driver<D, C, P> {
    /// A driver ticking every `period` seconds.
    pub fn new(
        device: D,
        clock: C,
        phase_source: P,
        controller: Controller,
        truth_phase: InsolePhase,
        period: f64,
    ) -> Self {
        let next = clock.now();
        Driver {
            device,
            clock,
            phase_source,
            controller,
            truth_phase,
            period,
            next,
            tick: 0,
            last: None,
            stats: DriverStats::default(),
            watchdog: f64::INFINITY,
            last_fresh: next,
            fault: false,
            sync: 0.0,
            onboard: false,
            safety: SafetyCounters::default(),
        }
    }

    /// With a watchdog: no new sensor frame for `seconds` → zero torque,
    /// motors off, and a fault state that only [`Driver::reset_fault`] ends.
    pub fn with_watchdog(mut self, seconds: f64) -> Self {
        self.watchdog = seconds;
        self
    }

    /// Ticks in step with the device's frames: when a tick finds no new
    /// frame it waits for one, up to `fraction` of a period, and the next
    /// ticks are due a period after a frame came. Two free-running clocks
    /// of the same rate otherwise sample the frames in pairs or not at all.
    pub fn with_frame_sync(mut self, fraction: f64) -> Self {
        self.sync = fraction.clamp(0.0, 0.9);
        self
    }

    /// Commands ask the device to use its own controller and estimator
    /// ([`Mode::Onboard`]); the host's own control output is still computed
    /// and recorded, for comparison.
    pub fn with_onboard(mut self, onboard: bool) -> Self {
        self.onboard = onboard;
        self
    }

    /// Whether the watchdog has tripped and not been reset.
    pub fn faulted(&self) -> bool {
        self.fault
    }

    /// Leaves the fault state (an operator's explicit reset); the watchdog
    /// counts again from now.
    pub fn reset_fault(&mut self) {
        self.fault = false;
        self.last_fresh = self.clock.now();
    }

    /// The phase source.
    pub fn phase_source(&self) -> &P {
        &self.phase_source
    }

    /// Replaces the controller between ticks (a session that changes
    /// controller midway, as the online-training session does).
    pub fn set_controller(&mut self, controller: Controller) {
        self.controller = controller;
    }

    /// Ends the driver, returning its device.
    pub fn into_device(self) -> D {
        self.device
    }

    /// Ends the driver, returning its phase source.
    pub fn into_phase_source(self) -> P {
        self.phase_source
    }

    /// One tick. Returns false once the device has finished.
    pub fn tick<R: Recorder>(&mut self, rec: &mut R) -> Result<bool> {
        if self.device.finished() {
            return Ok(false);
        }
        self.clock.wait_until(self.next);
        let mut now = self.clock.now();
        let mut fresh = self.device.read()?;
        if fresh.is_none() && self.sync > 0.0 && self.last.is_some() {
            // Poll in twentieths of a period: a bounded wait, as the clock's own.
            let limit = self.next + self.sync * self.period;
            while fresh.is_none() && now < limit {
                self.clock.wait_until(now + self.period / 20.0);
                now = self.clock.now();
                fresh = self.device.read()?;
            }
            if fresh.is_some() {
                // The frames come later than the ticks were due: follow them,
                // a twentieth of a period early so the next read finds its frame.
                self.next = now - self.period / 20.0;
            }
        }
        let started = std::time::Instant::now();
        let late = now - self.next;
        self.stats.lateness.add(late);
        if late > self.period {
            self.stats.missed_deadlines += 1;
        }
        if fresh.is_some() {
            self.last_fresh = now;
        } else if now - self.last_fresh > self.watchdog && !self.fault {
            self.fault = true;
            self.stats.watchdog_trips += 1;
        }
        if self.fault {
            self.stats.fault_ticks += 1;
        }
        let frame = match fresh {
            Some(f) => f,
            None => {
                self.stats.no_frame += 1;
                match self.last {
                    Some(f) => f,
                    None => {
                        if self.fault {
                            self.device.write(&Command {
                                seq: self.tick,
                                time: now,
                                ..Command::default()
                            })?;
                        }
                        self.next += self.period;
                        return Ok(!self.device.finished());
                    }
                }
            }
        };
        self.last = Some(frame);
        // A device that says it is faulted, or whose emergency stop is
        // latched, gets zero torque, as a silent one does.
        if fresh.is_some() && frame.status & (STATUS_FAULT | STATUS_ESTOP) != 0 && !self.fault {
            self.fault = true;
            self.stats.device_faults += 1;
        }
        let safety = self.device.safety();
        let safety_event = safety != self.safety;
        if safety_event {
            self.stats.safety_events += 1;
            self.safety = safety;
        }
        let phase = self.truth_phase.update(frame.time, &frame.fsr).phase;
        let phase_hat = self.phase_source.estimate(&frame);
        let mut control = self.controller.step(&frame, phase_hat, self.period);
        if self.fault {
            control.torque = [0.0; crate::device::ACTUATED];
            self.controller.zero_output();
        }
        if control.saturated != 0 || control.refused != 0 {
            self.stats.limited += 1;
        }
        let cmd = Command {
            seq: self.tick,
            time: now,
            torque: control.torque,
            mode: if self.fault || self.controller.params().kind == ControllerKind::None {
                Mode::Off
            } else if self.onboard {
                Mode::Onboard
            } else {
                Mode::Torque
            },
        };
        self.device.write(&cmd)?;
        let compute = started.elapsed().as_secs_f64();
        self.stats.compute.add(compute);
        rec.record(&TickRecord {
            tick: self.tick,
            host_time: now,
            frame,
            fresh: fresh.is_some(),
            mode: cmd.mode,
            late,
            compute: if self.clock.is_virtual() {
                0.0
            } else {
                compute
            },
            phase,
            phase_hat,
            control,
            safety,
            safety_event,
        });
        self.tick += 1;
        self.stats.ticks += 1;
        self.next += self.period;
        Ok(!self.device.finished())
    }

    /// Ends a session safely: zero torque, motors off, the device disarmed,
    /// the controller's output reset (so that a later start ramps up from
    /// zero).
    pub fn safe_stop(&mut self) -> Result<()> {
        self.controller.zero_output();
        let now = self.clock.now();
        self.device.write(&Command {
            seq: self.tick,
            time: now,
            ..Command::default()
        })?;
        self.device.disarm()
    }

    /// A whole session: ticks until the device finishes, `max_ticks` have
    /// run or `stop` is set (Ctrl-C), then [`Driver::safe_stop`]. On an
    /// error the zero command goes out first and the error is returned; the
    /// caller then finishes its recording, so nothing before the error is
    /// lost.
    pub fn run_session<R: Recorder>(
        &mut self,
        rec: &mut R,
        max_ticks: Option<u64>,
        stop: &AtomicBool,
    ) -> Result<SessionEnd> {
        self.run_session_with(rec, max_ticks, stop, |_| Ok(()))
    }

    /// [`Driver::run_session`] calling `between` after every tick (outside
    /// it: e.g. pushing new network weights to the device).
    pub fn run_session_with<R: Recorder>(
        &mut self,
        rec: &mut R,
        max_ticks: Option<u64>,
        stop: &AtomicBool,
        mut between: impl FnMut(&mut Self) -> Result<()>,
    ) -> Result<SessionEnd> {
        let mut n = 0u64;
        let end = loop {
            if stop.load(Ordering::Relaxed) {
                break SessionEnd::Stopped;
            }
            if max_ticks.is_some_and(|m| n >= m) {
                break SessionEnd::Ticks;
            }
            match self.tick(rec).and_then(|more| between(self).map(|()| more)) {
                Ok(true) => n += 1,
                Ok(false) => break SessionEnd::DeviceFinished,
                Err(e) => {
                    // Zero torque before anything else; the tick's error is what matters.
                    let _ = self.safe_stop();
                    return Err(e);
                }
            }
        };
        self.safe_stop()?;
        Ok(end)
    }

    /// Ticks until the device finishes; returns the counters.
    pub fn run<R: Recorder>(&mut self, rec: &mut R) -> Result<DriverStats> {
        while self.tick(rec)? {}
        Ok(self.stats)
    }

    /// The counters so far.
    pub fn stats(&self) -> DriverStats {
        self.stats
    }

    /// The device.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The device, to send it a last command outside the tick (zero torque
    /// when a session ends).
    pub fn device_mut(&mut self) -> &mut D {
        &mut self.device
    }
}
