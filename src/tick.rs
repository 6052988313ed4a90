//! The tick's types, at the bottom of every layer: what one driver tick saw
//! and did ([`TickRecord`], with the controller's [`ControlOutput`]), the
//! [`Recorder`] trait that every sink of ticks implements (the MCAP
//! recorder, the live view, live scoring), the [`PhaseSource`] trait every
//! estimator implements for the controller, and a network's plain
//! [`Weights`], which a phase source hands the device link; and how a tick
//! hands a record to a thread that may fall behind ([`Backpressure`],
//! [`hand_off`]) without blocking in real time. They import only
//! the device's frame and command types, so none of those sinks depends on
//! the driver, nor the controller on the estimators.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};

use crate::device::{Mode, SafetyCounters, SensorFrame, ACTUATED};

/// What one controller step produced.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Commanded torques, actuated joints, N.m.
    pub torque: [f64; ACTUATED],
    /// LGF weight used.
    pub weight: f64,
    /// Bit k set: joint k's command was refused (range).
    pub refused: u8,
    /// Bit k set: joint k was saturated (torque or rate).
    pub saturated: u8,
}

/// Everything one tick saw and did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickRecord {
    /// Tick number from 0.
    pub tick: u64,
    /// Host time at the tick, s.
    pub host_time: f64,
    /// The sensor frame.
    pub frame: SensorFrame,
    /// Whether the frame arrived at this tick (else it is the last one, reused).
    pub fresh: bool,
    /// The command's mode.
    pub mode: Mode,
    /// How late the tick started against its due time, s.
    pub late: f64,
    /// The tick's work, frame read to command written, s of wall time; 0 on
    /// a virtual clock, whose recordings are the same bytes every run.
    pub compute: f64,
    /// Ground-truth φ from the insoles.
    pub phase: f64,
    /// Estimated φ̂.
    pub phase_hat: f64,
    /// The controller's output (commanded torques, LGF weight, flags).
    pub control: ControlOutput,
    /// The link's safety counters and the device's status at this tick.
    pub safety: SafetyCounters,
    /// Whether `safety` changed at this tick (a safety event: recorded).
    pub safety_event: bool,
}

/// Receives every tick's record. Implementations must neither allocate nor
/// block in `record`.
pub trait Recorder {
    /// Records one tick.
    fn record(&mut self, r: &TickRecord);
}

/// Two recorders at once (a recording and live scoring).
impl<A: Recorder, B: Recorder> Recorder for (A, B) {
    fn record(&mut self, r: &TickRecord) {
        self.0.record(r);
        self.1.record(r);
    }
}

/// A recorder that may be absent (an optional live stream).
impl<R: Recorder> Recorder for Option<R> {
    fn record(&mut self, r: &TickRecord) {
        if let Some(x) = self {
            x.record(r);
        }
    }
}

/// What a full queue does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backpressure {
    /// Drop the record and count it (real time: the tick must not block).
    Drop,
    /// Wait for room (virtual time).
    Block,
}

/// Hands a record to a writer or scoring thread: in [`Backpressure::Drop`]
/// a full queue drops it (counted in `dropped`), in
/// [`Backpressure::Block`] the caller waits for room.
pub fn hand_off(
    tx: Option<&SyncSender<TickRecord>>,
    mode: Backpressure,
    r: &TickRecord,
    dropped: &AtomicU64,
) {
    let Some(tx) = tx else { return };
    let sent = match mode {
        Backpressure::Drop => match tx.try_send(*r) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => false,
        },
        Backpressure::Block => tx.send(*r).is_ok(),
    };
    if !sent {
        dropped.fetch_add(1, Ordering::Relaxed);
    }
}

/// A recorder into a preallocated buffer: records beyond its capacity are
/// counted, not stored, so recording never allocates.
#[derive(Debug, Default)]
pub struct BufferRecorder {
    /// The records kept.
    pub records: Vec<TickRecord>,
    /// Records dropped because the buffer was full.
    pub dropped: u64,
}

impl BufferRecorder {
    /// A buffer for `n` ticks.
    pub fn with_capacity(n: usize) -> Self {
        BufferRecorder {
            records: Vec::with_capacity(n),
            dropped: 0,
        }
    }
}

impl Recorder for BufferRecorder {
    fn record(&mut self, r: &TickRecord) {
        if self.records.len() < self.records.capacity() {
            self.records.push(*r);
        } else {
            self.dropped += 1;
        }
    }
}

/// A network's weights as they cross layers: its layer sizes and its
/// weights in the order the estimator stores them (per layer, per neuron,
/// bias first).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Weights {
    /// Layer sizes, inputs first.
    pub sizes: Vec<usize>,
    /// The weights.
    pub w: Vec<f64>,
}

/// Anything that estimates φ̂ from a sensor frame.
pub trait PhaseSource {
    /// φ̂ for this frame, in [−1, 1].
    fn estimate(&mut self, frame: &SensorFrame) -> f64;
    /// The estimator's network as a plain one on raw values, with a version
    /// that changes when the network does, for a device that runs the
    /// estimator itself; `None` when the estimate is not a network.
    /// Allocates: call it between ticks, not in one.
    fn network(&self) -> Option<(u64, Weights)> {
        None
    }
}

impl<P: PhaseSource + ?Sized> PhaseSource for Box<P> {
    fn estimate(&mut self, frame: &SensorFrame) -> f64 {
        (**self).estimate(frame)
    }
    fn network(&self) -> Option<(u64, Weights)> {
        (**self).network()
    }
}
