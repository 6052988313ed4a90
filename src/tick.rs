//! The tick's types, at the bottom of every layer: what one driver tick saw
//! and did ([`TickRecord`], with the controller's [`ControlOutput`]), the
//! [`Recorder`] trait that every sink of ticks implements (the MCAP
//! recorder, the live view, live scoring), the [`PhaseSource`] trait every
//! estimator implements for the controller, and a network's plain
//! [`Weights`], which a phase source hands the device link; and how a tick
//! hands a record to a thread that may fall behind ([`Backpressure`],
//! [`tick_queue`]) without blocking in real time. They import only
//! the device's frame and command types, so none of those sinks depends on
//! the driver, nor the controller on the estimators.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;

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

/// Records per batch in virtual time. A writer slower than the simulator
/// keeps the queue full, and a queue of single records then wakes the tick
/// once per record: batches make that once per this many.
const VIRTUAL_BATCH: usize = 256;

/// Opens a queue of about `records` tick records from a tick to a writer or
/// scoring thread: in [`Backpressure::Drop`] a full queue drops the record
/// (counted), in [`Backpressure::Block`] the tick waits for room.
///
/// Records travel in batches drawn from a pool made here, so a push never
/// allocates: one record each in real time, where a reader must see every
/// tick as it comes, and 256 in virtual time.
pub fn tick_queue(records: usize, mode: Backpressure) -> (TickSender, TickReceiver) {
    let batch = match mode {
        Backpressure::Drop => 1,
        Backpressure::Block => VIRTUAL_BATCH,
    };
    // Room for `records` in flight beside the batch being filled; as many
    // places in each channel as there are batches, so neither is ever
    // full and only the pool's being empty means the reader is behind.
    let n = records.div_ceil(batch).max(1) + 1;
    let (full_tx, full_rx) = sync_channel(n);
    let (free_tx, free_rx) = sync_channel(n);
    for _ in 1..n {
        let _ = free_tx.send(Vec::with_capacity(batch));
    }
    let sender = TickSender {
        tx: Some(full_tx),
        free: free_rx,
        batch: Vec::with_capacity(batch),
        size: batch,
        mode,
        dropped: Arc::new(AtomicU64::new(0)),
    };
    let receiver = TickReceiver {
        rx: full_rx,
        free: free_tx,
    };
    (sender, receiver)
}

/// The tick's end of a [`tick_queue`].
#[derive(Debug)]
pub struct TickSender {
    tx: Option<SyncSender<Vec<TickRecord>>>,
    free: Receiver<Vec<TickRecord>>,
    batch: Vec<TickRecord>,
    size: usize,
    mode: Backpressure,
    dropped: Arc<AtomicU64>,
}

impl TickSender {
    /// Queues a record (see [`tick_queue`]); neither allocates nor, in
    /// [`Backpressure::Drop`], blocks.
    pub fn push(&mut self, r: &TickRecord) {
        if self.tx.is_none() {
            return;
        }
        self.batch.push(*r);
        if self.batch.len() < self.size {
            return;
        }
        let next = match self.mode {
            Backpressure::Drop => self.free.try_recv().ok(),
            Backpressure::Block => self.free.recv().ok(),
        };
        match next {
            Some(next) => {
                let full = std::mem::replace(&mut self.batch, next);
                self.send(full);
            }
            None => self.drop_batch(),
        }
    }

    /// Sends what is batched and closes the queue: the reader ends once it
    /// has read everything.
    pub fn close(&mut self) {
        if !self.batch.is_empty() {
            let last = std::mem::take(&mut self.batch);
            self.send(last);
        }
        self.tx = None;
    }

    /// Records dropped so far: the queue was full, or its reader gone.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// A handle on the count of records dropped, for another thread.
    pub fn dropped_handle(&self) -> Arc<AtomicU64> {
        self.dropped.clone()
    }

    fn send(&mut self, full: Vec<TickRecord>) {
        let Some(tx) = &self.tx else { return };
        // Never full (see `tick_queue`): only a reader gone fails.
        if let Err(TrySendError::Full(b) | TrySendError::Disconnected(b)) = tx.try_send(full) {
            self.batch = b;
            self.drop_batch();
        }
    }

    fn drop_batch(&mut self) {
        self.dropped
            .fetch_add(self.batch.len() as u64, Ordering::Relaxed);
        self.batch.clear();
    }
}

/// The reading end of a [`tick_queue`], for the writer or scoring thread.
#[derive(Debug)]
pub struct TickReceiver {
    rx: Receiver<Vec<TickRecord>>,
    free: SyncSender<Vec<TickRecord>>,
}

impl TickReceiver {
    /// Calls `f` on every record in order, until the sender closes or `f`
    /// fails; its error.
    pub fn for_each<E>(self, mut f: impl FnMut(&TickRecord) -> Result<(), E>) -> Result<(), E> {
        for mut batch in self.rx.iter() {
            for r in &batch {
                f(r)?;
            }
            batch.clear();
            // Back to the pool; the pool has room for every batch.
            let _ = self.free.try_send(batch);
        }
        Ok(())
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
