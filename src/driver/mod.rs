//! The driver: the controller in the loop against a [`Device`], always
//! behind the host-side safety layer ([`Safety`]): a session is disarmed
//! until it arms, and the layer's watchdog, clamps and latched stop hold
//! whatever the transport.
//!
//! Each tick reads a sensor frame, derives the ground-truth phase φ from the
//! insoles, estimates φ̂, runs the controller, writes the command and hands a
//! [`TickRecord`] to a [`Recorder`] (both in [`crate::tick`]). The tick neither allocates nor blocks:
//! records are `Copy` values, and recorders must not block either (the MCAP
//! recorder hands them to a writer thread through a bounded queue).

pub mod events;
pub mod safety;

use std::sync::atomic::{AtomicBool, Ordering};

use crate::config::protocol::ControllerKind;
use crate::control::Controller;
use crate::device::{Clock, Command, Device, Mode, SafetyCounters, SensorFrame};
use crate::driver::safety::{Safety, StopCause};
use crate::error::Result;
use crate::phase::InsolePhase;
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
    /// Times the watchdog tripped (no good sensor frame within its time):
    /// the safety layer's stop.
    pub watchdog_trips: u64,
    /// Ticks in the safety layer's stop (zero torque, motors off).
    pub fault_ticks: u64,
    /// Ticks not armed: before the arm, and in the stop.
    pub unarmed_ticks: u64,
    /// Times the device reported a fault or a latched emergency stop (the
    /// safety layer's stop, as for the watchdog).
    pub device_faults: u64,
    /// Ticks whose safety counters changed (recorded as safety events).
    pub safety_events: u64,
    /// How late each tick started against its due time (scheduling).
    pub lateness: Latency,
    /// Each tick's work, frame read to command written, in wall time
    /// whatever the clock (estimator, controller, device I/O).
    pub compute: Latency,
    /// How far each tick's start was from one period after the last's
    /// (the period error, either way).
    pub period_error: Latency,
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
    device: Safety<D>,
    clock: C,
    phase_source: P,
    controller: Controller,
    truth_phase: InsolePhase,
    period: f64,
    next: f64,
    tick: u64,
    last: Option<SensorFrame>,
    stats: DriverStats,
    /// Wait up to this fraction of a period for a frame that is late.
    sync: f64,
    /// The device's own controller makes the torque (the commands say so).
    onboard: bool,
    /// The safety counters at the last tick.
    safety: SafetyCounters,
    /// When the last tick started, s.
    prev_start: Option<f64>,
}

impl<D: Device, C: Clock, P: PhaseSource> Driver<D, C, P> {
    /// A driver ticking every `period` seconds, the device behind its
    /// safety layer.
    pub fn new(
        device: Safety<D>,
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
            sync: 0.0,
            onboard: false,
            safety: SafetyCounters::default(),
            prev_start: None,
        }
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

    /// Whether the safety layer's stop is latched (the watchdog, a device
    /// fault, the operator or a signal) and not reset.
    pub fn faulted(&self) -> bool {
        self.device.state() == crate::driver::safety::State::Stopped
    }

    /// The operator leaves the stop and arms again: the watchdog counts
    /// from now, and torque resumes at the next good frame (ramping up
    /// from zero).
    pub fn reset_fault(&mut self) {
        self.device.reset(self.clock.now(), self.tick);
        self.device.operator().arm();
    }

    /// The safety layer (its state, counts and events; the operator's
    /// handle).
    pub fn safety(&self) -> &Safety<D> {
        &self.device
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

    /// Ends the driver, returning its device behind its safety layer.
    pub fn into_device(self) -> Safety<D> {
        self.device
    }

    /// Ends the driver, returning its phase source.
    pub fn into_phase_source(self) -> P {
        self.phase_source
    }

    /// One tick. Returns false once the device has finished.
    pub fn tick<R: Recorder>(&mut self, rec: &mut R) -> Result<bool> {
        if self.device.device().finished() {
            return Ok(false);
        }
        self.clock.wait_until(self.next);
        let mut now = self.clock.now();
        let mut fresh = self.device.read(now, self.tick)?;
        if fresh.is_none() && self.sync > 0.0 && self.last.is_some() {
            // Poll in twentieths of a period: a bounded wait, as the clock's own.
            let limit = self.next + self.sync * self.period;
            while fresh.is_none() && now < limit {
                self.clock.wait_until(now + self.period / 20.0);
                now = self.clock.now();
                fresh = self.device.read(now, self.tick)?;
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
        if let Some(p) = self.prev_start {
            self.stats.period_error.add((now - p - self.period).abs());
        }
        self.prev_start = Some(now);
        if let Some(w) = self.device.device().next_cycle_in() {
            // The device's clock sets the schedule: the next tick is due
            // when its next cycle is (the period is added at the end).
            self.next = self.clock.now() + w - self.period;
        }
        if late > self.period {
            self.stats.missed_deadlines += 1;
        }
        let frame = match fresh {
            Some(f) => f,
            None => {
                self.stats.no_frame += 1;
                match self.last {
                    Some(f) => f,
                    None => {
                        if self.faulted() {
                            let zero = Command {
                                seq: self.tick,
                                time: now,
                                ..Command::default()
                            };
                            self.device.write(&zero, self.period, now, self.tick)?;
                        }
                        self.next += self.period;
                        return Ok(!self.device.device().finished());
                    }
                }
            }
        };
        self.last = Some(frame);
        let safety = self.device.counters();
        let safety_event = safety != self.safety;
        if safety_event {
            self.stats.safety_events += 1;
            self.safety = safety;
        }
        let armed = self.device.armed();
        let phase = self.truth_phase.update(frame.time, &frame.fsr).phase;
        let phase_hat = self.phase_source.estimate(&frame);
        let mut control = self.controller.step(&frame, phase_hat, self.period);
        if !armed {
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
            mode: if !armed || self.controller.params().kind == ControllerKind::None {
                Mode::Off
            } else if self.onboard {
                Mode::Onboard
            } else {
                Mode::Torque
            },
        };
        let sent = self.device.write(&cmd, self.period, now, self.tick)?;
        // What reached the device: the layer may have clamped it.
        control.torque = sent.torque;
        let compute = started.elapsed().as_secs_f64();
        self.stats.compute.add(compute);
        rec.record(&TickRecord {
            tick: self.tick,
            host_time: now,
            frame,
            fresh: fresh.is_some(),
            mode: sent.mode,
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
        Ok(!self.device.device().finished())
    }

    /// Latches the safety layer's stop for `cause` (a signal, the
    /// operator): zero torque and the device's emergency stop.
    pub fn emergency_stop(&mut self, cause: StopCause) -> Result<()> {
        let now = self.clock.now();
        self.controller.zero_output();
        self.device.stop(now, self.tick, cause)
    }

    /// Ends a session safely: zero torque, motors off, the device disarmed,
    /// the controller's output reset (so that a later start ramps up from
    /// zero).
    pub fn safe_stop(&mut self) -> Result<()> {
        self.controller.zero_output();
        let now = self.clock.now();
        self.device.finish(now, self.tick)
    }

    /// A whole session: ticks until the device finishes, `max_ticks` have
    /// run or `stop` is set (Ctrl-C, SIGTERM: then the safety layer's stop
    /// first, which sends the device its emergency stop), then
    /// [`Driver::safe_stop`]. On an error the zero command goes out first
    /// and the error is returned; the caller then finishes its recording,
    /// so nothing before the error is lost.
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
        if let Err(e) = self.device.device_mut().start() {
            let _ = self.safe_stop();
            return Err(e);
        }
        // The schedule starts once the device's cycle has.
        self.next = self.clock.now();
        let mut n = 0u64;
        let end = loop {
            if stop.load(Ordering::Relaxed) {
                if let Err(e) = self.emergency_stop(StopCause::Signal) {
                    let _ = self.safe_stop();
                    return Err(e);
                }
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
        Ok(self.stats())
    }

    /// The counters so far, the safety layer's with them.
    pub fn stats(&self) -> DriverStats {
        let mut s = self.stats;
        let c = self.device.counts();
        s.watchdog_trips = c.watchdog;
        s.device_faults = c.device_faults;
        s.fault_ticks = c.stopped_ticks;
        s.unarmed_ticks = c.unarmed_ticks;
        s
    }

    /// The device.
    pub fn device(&self) -> &D {
        self.device.device()
    }

    /// The device, for what is not the tick's (a last drain when a session
    /// ends, pushing a network between ticks); commands go through the
    /// safety layer only.
    pub fn device_mut(&mut self) -> &mut D {
        self.device.device_mut()
    }
}
