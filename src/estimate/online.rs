//! Online training beside the driver, as the reference retrains its MLP
//! while the subject walks.
//!
//! [`OnlineEstimator`] is the driver's phase source: each tick it labels
//! the frame with the insoles' φ, predicts φ̂ with its current network,
//! scores φ̂ against φ (last 5 s and cumulative), and hands the sample to a
//! trainer thread through a bounded queue (`try_send`: never blocks; a
//! full queue drops the sample and counts it). Every `period_s` of session
//! time it asks for a training cycle on the trainer's circular buffer of the
//! last `buffer_s` (the first once the buffer is full); if the previous cycle
//! is still running, that request is postponed by one period, as in the
//! reference. The trainer puts new weights into a slot; the tick takes them
//! with `try_lock` and swaps boxes, so it neither blocks nor allocates, and
//! the retired network goes back to the trainer for reuse.
//!
//! An estimator may only observe ([`OnlineEstimator::observing`]): it
//! trains and scores as above while the driver takes φ̂ from another
//! source, as the reference's session did ("the output of the neural
//! network is never used to modify the control assistance logic").
//!
//! Each sample carries the cuff force and the joint torque rate measured at
//! it, for the `transitions` objective (the reference's future work, see
//! [`Objective::Transitions`]).
//!
//! Modes: `sequential` (Matlab `trains` with `learngdm`: per-sample steps,
//! learning rate 0.01, momentum 0.9, one epoch per cycle by default),
//! `batch` (one momentum step on the whole buffer per epoch), and `lm` (the
//! reference's future work: everything seen so far, up to `history_s`, for
//! several Levenberg–Marquardt epochs).
//!
//! The swap lands when the trainer finishes, which depends on the machine:
//! φ̂ during a session is not bit-reproducible, its statistics are. For
//! simulated sessions `synchronous` trains inside the tick instead (no
//! thread), so the session is deterministic.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::protocol::{Objective, OnlineMode, OnlineParams};
use crate::device::SensorFrame;
use crate::estimate::lm::{train_lm, LmParams};
use crate::estimate::net::Net;
use crate::estimate::scale::MinMax;
use crate::estimate::train::TrainingSet;
use crate::estimate::{classify, INPUTS, THETA};
use crate::phase::InsolePhase;
use crate::tick::PhaseSource;
use crate::work::Cancel;

impl From<&crate::estimate::ScaledNet> for OnlineNet {
    /// A trained regression network (its training record left behind).
    fn from(s: &crate::estimate::ScaledNet) -> Self {
        OnlineNet {
            net: s.net.clone(),
            input: s.input.clone(),
            target: s.target.clone(),
        }
    }
}

/// A network with its scaling, as swapped between the threads.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineNet {
    /// The network on scaled values.
    pub net: Net,
    /// Input scaling (from the first full buffer).
    pub input: MinMax,
    /// Target scaling (φ ∈ [−1, 1] is already in range: identity unless φ
    /// never varied).
    pub target: MinMax,
}

impl OnlineNet {
    /// The network with its scaling folded in, for a device that runs the
    /// estimator itself.
    pub fn raw_net(&self) -> Option<Net> {
        crate::estimate::raw_net(&self.net, &self.input, &self.target)
    }

    /// φ̂ for angles in degrees, without allocating.
    pub fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        let mut xs = [0.0; INPUTS];
        for j in 0..INPUTS {
            xs[j] = self.input.apply(j, x[j]);
        }
        let mut out = [0.0];
        self.net.eval(&xs, &mut out);
        self.target.reverse(0, out[0])
    }
}

/// Accuracy and RMSE over a sliding window and since the start.
#[derive(Debug, Clone)]
pub struct RunningScores {
    window: VecDeque<(f64, bool, f64)>,
    window_s: f64,
    w_right: u64,
    w_se: f64,
    n: u64,
    right: u64,
    se: f64,
}

impl RunningScores {
    /// Scores over the last `window_s` seconds; `capacity` samples preallocated.
    pub fn new(window_s: f64, capacity: usize) -> Self {
        RunningScores {
            window: VecDeque::with_capacity(capacity),
            window_s,
            w_right: 0,
            w_se: 0.0,
            n: 0,
            right: 0,
            se: 0.0,
        }
    }

    /// One sample at time `t`: estimate and truth.
    pub fn push(&mut self, t: f64, est: f64, truth: f64) {
        let ok = classify(est, THETA) == classify(truth, THETA);
        let se = (est - truth) * (est - truth);
        self.n += 1;
        self.right += u64::from(ok);
        self.se += se;
        // Never grow past the preallocation: the oldest goes first.
        if self.window.len() == self.window.capacity() {
            self.pop();
        }
        self.window.push_back((t, ok, se));
        self.w_right += u64::from(ok);
        self.w_se += se;
        while self
            .window
            .front()
            .is_some_and(|f| f.0 <= t - self.window_s)
        {
            self.pop();
        }
    }

    fn pop(&mut self) {
        if let Some((_, ok, se)) = self.window.pop_front() {
            self.w_right -= u64::from(ok);
            self.w_se -= se;
        }
    }

    /// (accuracy, RMSE) over the window.
    pub fn windowed(&self) -> (f64, f64) {
        let n = self.window.len().max(1) as f64;
        (self.w_right as f64 / n, (self.w_se.max(0.0) / n).sqrt())
    }

    /// Samples scored since the start.
    pub fn scored(&self) -> u64 {
        self.n
    }

    /// (accuracy, RMSE) since the start.
    pub fn cumulative(&self) -> (f64, f64) {
        let n = self.n.max(1) as f64;
        (self.right as f64 / n, (self.se / n).sqrt())
    }
}

/// Counters shared with the trainer.
#[derive(Debug, Default)]
pub struct OnlineStats {
    /// Training cycles finished.
    pub cycles: AtomicU64,
    /// Requests postponed because a cycle was still running.
    pub postponed: AtomicU64,
    /// Networks swapped into the running estimator.
    pub swaps: AtomicU64,
    /// Samples dropped because the queue was full.
    pub dropped: AtomicU64,
    /// Microseconds spent training, in all.
    pub train_us: AtomicU64,
}

/// One sample for the trainer: the angles (degrees), the insoles' φ, and
/// what the user felt there: the summed cuff force magnitude (N) and the
/// summed magnitude of the joint torque rates (N.m/s), zero unless the
/// objective takes them.
#[derive(Debug, Clone, Copy)]
struct Kept {
    x: [f64; INPUTS],
    y: f64,
    force: f64,
    rate: f64,
}

enum Msg {
    Sample(Kept),
    Train,
}

/// The new network, and whether the tick has taken it yet.
type Slot = Mutex<(Option<Box<OnlineNet>>, bool)>;

/// The driver's phase source with a trainer thread beside it.
pub struct OnlineEstimator {
    current: Option<Box<OnlineNet>>,
    slot: Arc<Slot>,
    busy: Arc<AtomicBool>,
    /// A training request whose message found the channel full: the trainer
    /// takes it from here after its next sample, so no cycle is lost.
    requested: Arc<AtomicBool>,
    /// Samples sent and not yet taken by the trainer.
    pending: Arc<AtomicU64>,
    stats: Arc<OnlineStats>,
    tx: Option<SyncSender<Msg>>,
    thread: Option<JoinHandle<()>>,
    /// The trainer, when [`OnlineParams::synchronous`].
    inline: Option<Box<Trainer>>,
    insoles: InsolePhase,
    next_train: f64,
    period: f64,
    scores: RunningScores,
    /// Samples seen, and when the first came.
    seen: u64,
    t_first: Option<f64>,
    /// Whether the objective takes the cuff force and torque rate (else
    /// the tick does not compute them).
    feel: bool,
    /// The last frame's time and measured torques, for the torque rate.
    last_torque: Option<(f64, [f64; crate::device::ACTUATED])>,
    /// The driver's φ̂ when this estimator only observes.
    usual: Option<Box<dyn PhaseSource + Send>>,
}

impl OnlineEstimator {
    /// Starts the trainer. `rate_hz` is the tick rate (for buffer sizes);
    /// `contact` the insoles' (on, off) thresholds, N; `initial` a network
    /// to start from (e.g. trained on the calibration trial), used at once
    /// and trained further, else one is made from the first full buffer.
    pub fn start(
        p: &OnlineParams,
        rate_hz: f64,
        contact: (f64, f64),
        initial: Option<OnlineNet>,
    ) -> Self {
        let cap = ((p.buffer_s * rate_hz).ceil() as usize).max(1);
        let slot: Arc<Slot> = Arc::new(Mutex::new((None, false)));
        let busy = Arc::new(AtomicBool::new(false));
        let requested = Arc::new(AtomicBool::new(false));
        let pending = Arc::new(AtomicU64::new(0));
        let stats = Arc::new(OnlineStats::default());
        let trainer = Trainer {
            p: p.clone(),
            buffer: VecDeque::with_capacity(cap),
            cap,
            rate_hz,
            history: VecDeque::new(),
            history_cap: ((p.history_s * rate_hz).ceil() as usize).max(cap),
            net: initial.clone(),
            velocity: Vec::new(),
            slot: slot.clone(),
            busy: busy.clone(),
            requested: requested.clone(),
            pending: pending.clone(),
            stats: stats.clone(),
        };
        // Synchronous: trained in the tick, no thread and no channel.
        let (thread, inline, tx) = if p.synchronous {
            (None, Some(Box::new(trainer)), None)
        } else {
            let (tx, rx) = sync_channel(cap.max(1024));
            let thread = std::thread::Builder::new()
                .name("exobench-online-trainer".into())
                .spawn(move || trainer.run(rx))
                .ok();
            (thread, None, Some(tx))
        };
        OnlineEstimator {
            current: initial.map(Box::new),
            slot,
            busy,
            requested,
            pending,
            stats,
            tx,
            thread,
            inline,
            insoles: InsolePhase::new(contact.0, contact.1),
            next_train: p.buffer_s.max(p.period_s),
            period: p.period_s,
            scores: RunningScores::new(p.window_s, ((p.window_s * rate_hz).ceil() as usize) + 1),
            seen: 0,
            t_first: None,
            feel: matches!(p.objective, Objective::Transitions { .. }),
            last_torque: None,
            usual: None,
        }
    }

    /// The summed cuff force magnitude (N) and joint torque rates (N.m/s)
    /// at `frame`.
    fn felt(&mut self, frame: &SensorFrame) -> (f64, f64) {
        let force = frame
            .wrench
            .iter()
            .map(|w| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt())
            .sum();
        let rate = match self.last_torque {
            Some((t, tau)) if frame.time > t => {
                let dt = frame.time - t;
                tau.iter()
                    .zip(&frame.torque)
                    .map(|(a, b)| (b - a).abs() / dt)
                    .sum()
            }
            _ => 0.0,
        };
        self.last_torque = Some((frame.time, frame.torque));
        (force, rate)
    }

    /// This estimator trains and scores as before, but the driver's φ̂
    /// comes from `usual`: the network only observes.
    pub fn observing(mut self, usual: Box<dyn PhaseSource + Send>) -> Self {
        self.usual = Some(usual);
        self
    }

    /// The counters.
    pub fn stats(&self) -> &OnlineStats {
        &self.stats
    }

    /// The scores so far.
    pub fn scores(&self) -> &RunningScores {
        &self.scores
    }

    /// The running network, if any.
    pub fn network(&self) -> Option<&OnlineNet> {
        self.current.as_deref()
    }

    /// Whether a trained network is running.
    pub fn trained(&self) -> bool {
        self.current.is_some()
    }

    /// Whether a training cycle is running, or samples wait for the trainer
    /// (for pacing a virtual session: it then trains on every sample, as
    /// real time would, however busy the machine is).
    pub fn is_training(&self) -> bool {
        self.busy.load(Ordering::Acquire) || self.pending.load(Ordering::Acquire) > 0
    }

    /// Stops the trainer and waits for it.
    pub fn stop(&mut self) {
        self.tx = None;
        self.inline = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for OnlineEstimator {
    fn drop(&mut self) {
        self.stop();
    }
}

impl PhaseSource for OnlineEstimator {
    fn estimate(&mut self, frame: &SensorFrame) -> f64 {
        let truth = self.insoles.update(frame.time, &frame.fsr).phase;
        let x: [f64; INPUTS] = std::array::from_fn(|j| frame.q[j].to_degrees());
        // New weights? Take them without waiting.
        if let Ok(mut g) = self.slot.try_lock() {
            if g.1 {
                if let Some(new) = g.0.as_mut() {
                    match &mut self.current {
                        Some(cur) => std::mem::swap(cur, new),
                        None => self.current = g.0.take(),
                    }
                    g.1 = false;
                    self.stats.swaps.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        // Before the first network: the insoles' phase, as the controllers' fallback.
        let est = match &self.current {
            Some(n) => n.predict(&x).clamp(-1.5, 1.5),
            None => truth,
        };
        if self.current.is_some() {
            self.scores.push(frame.time, est, truth);
        }
        let (force, rate) = if self.feel {
            self.felt(frame)
        } else {
            (0.0, 0.0)
        };
        let kept = Kept {
            x,
            y: truth,
            force,
            rate,
        };
        if let Some(t) = &mut self.inline {
            t.keep(kept);
            self.seen += 1;
            let t0 = *self.t_first.get_or_insert(frame.time);
            if frame.time - t0 >= self.next_train {
                self.next_train += self.period;
                self.busy.store(true, Ordering::Release);
                t.train();
            }
        } else if let Some(tx) = &self.tx {
            // Counted before the send, so the trainer never takes one first.
            self.pending.fetch_add(1, Ordering::AcqRel);
            if let Err(e) = tx.try_send(Msg::Sample(kept)) {
                self.pending.fetch_sub(1, Ordering::AcqRel);
                if matches!(e, TrySendError::Full(_)) {
                    self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            self.seen += 1;
            let t0 = *self.t_first.get_or_insert(frame.time);
            if frame.time - t0 >= self.next_train {
                self.next_train += self.period;
                if self.busy.swap(true, Ordering::AcqRel) {
                    // Still training: this cycle waits one period.
                    self.stats.postponed.fetch_add(1, Ordering::Relaxed);
                } else if tx.try_send(Msg::Train).is_err() {
                    // The channel is full, so the trainer has samples to
                    // read: it sees the flag after the next one.
                    self.requested.store(true, Ordering::Release);
                }
            }
        }
        match &mut self.usual {
            Some(u) => u.estimate(frame),
            None => est,
        }
    }

    fn network(&self) -> Option<(u64, crate::tick::Weights)> {
        if let Some(u) = &self.usual {
            return u.network();
        }
        let net = self.current.as_ref()?.raw_net()?;
        Some((self.stats.swaps.load(Ordering::Relaxed) + 1, net.into()))
    }
}

struct Trainer {
    p: OnlineParams,
    buffer: VecDeque<Kept>,
    cap: usize,
    /// Samples per second (the tick rate).
    rate_hz: f64,
    history: VecDeque<Kept>,
    history_cap: usize,
    net: Option<OnlineNet>,
    velocity: Vec<f64>,
    slot: Arc<Slot>,
    busy: Arc<AtomicBool>,
    requested: Arc<AtomicBool>,
    pending: Arc<AtomicU64>,
    stats: Arc<OnlineStats>,
}

impl Trainer {
    fn run(mut self, rx: Receiver<Msg>) {
        while let Ok(m) = rx.recv() {
            match m {
                Msg::Sample(k) => {
                    self.keep(k);
                    self.pending.fetch_sub(1, Ordering::AcqRel);
                    if self.requested.swap(false, Ordering::AcqRel) {
                        self.train();
                    }
                }
                Msg::Train => self.train(),
            }
        }
    }

    /// A sample into the circular buffer (and the LM mode's history).
    fn keep(&mut self, k: Kept) {
        if self.buffer.len() == self.cap {
            self.buffer.pop_front();
        }
        self.buffer.push_back(k);
        if matches!(self.p.mode, OnlineMode::Lm { .. }) {
            if self.history.len() == self.history_cap {
                self.history.pop_front();
            }
            self.history.push_back(k);
        }
    }

    /// One training cycle, published, and the estimator told it is done.
    fn train(&mut self) {
        let t0 = std::time::Instant::now();
        self.cycle();
        self.stats
            .train_us
            .fetch_add(t0.elapsed().as_micros() as u64, Ordering::Relaxed);
        self.stats.cycles.fetch_add(1, Ordering::Relaxed);
        self.publish();
        self.busy.store(false, Ordering::Release);
    }

    fn cycle(&mut self) {
        if self.buffer.is_empty() {
            return;
        }
        let net = self.net.get_or_insert_with(|| {
            let input = MinMax::fit(INPUTS, self.buffer.iter().map(|s| &s.x[..]));
            let target = MinMax {
                xmin: vec![-1.0],
                xmax: vec![1.0],
            };
            let mut sizes = vec![INPUTS];
            sizes.extend(&self.p.hidden);
            sizes.push(1);
            let mut rng = ChaCha8Rng::seed_from_u64(self.p.seed);
            OnlineNet {
                net: Net::nguyen_widrow(&sizes, &mut rng),
                input,
                target,
            }
        });
        let scaled = |s: &Kept| -> ([f64; INPUTS], f64) {
            (
                std::array::from_fn(|j| net.input.apply(j, s.x[j])),
                net.target.apply(0, s.y),
            )
        };
        match self.p.mode {
            OnlineMode::Lm { epochs } => {
                let rows: Vec<([f64; INPUTS], f64)> = self.history.iter().map(scaled).collect();
                let x: Vec<f64> = rows.iter().flat_map(|r| r.0).collect();
                let t: Vec<f64> = rows.iter().map(|r| r.1).collect();
                let train: Vec<usize> = (0..rows.len()).collect();
                let d = TrainingSet {
                    x: &x,
                    t: &t,
                    train: &train,
                    val: &[],
                };
                let lm = LmParams {
                    epochs,
                    ..LmParams::default()
                };
                train_lm(&mut net.net, &d, &lm, 1, &Cancel::default());
            }
            OnlineMode::Sequential | OnlineMode::Batch => {
                let rows: Vec<([f64; INPUTS], f64)> = self.buffer.iter().map(scaled).collect();
                let weights = match self.p.objective {
                    Objective::Phase => Vec::new(),
                    Objective::Transitions { weight, window_s } => {
                        transition_weights(&self.buffer, weight, window_s * self.rate_hz)
                    }
                };
                let np = net.net.w.len();
                if self.velocity.len() != np {
                    self.velocity = vec![0.0; np];
                }
                let n = net.net.neurons();
                let mut act = vec![0.0; n];
                let mut delta = vec![0.0; n];
                let mut grad = vec![0.0; np];
                let mut acc = vec![0.0; np];
                let mut step = vec![0.0; np];
                let (mut act_prev, mut grad_prev) = (vec![0.0; n], vec![0.0; np]);
                let (lr, mc) = (self.p.lr, self.p.mc);
                for _ in 0..self.p.epochs.max(1) {
                    acc.fill(0.0);
                    for (i, (x, y)) in rows.iter().enumerate() {
                        net.net.forward(x, &mut act);
                        let e = y - act[n - 1];
                        net.net.gradient(&act, 0, &mut delta, &mut grad);
                        // The descent direction of e² as Matlab's `mse` gives it
                        // (its backprop is −2e: gW = 2e·∂y/∂W), and of
                        // w·(y_i − y_{i−1})² where the transition term weighs.
                        for (s, g) in step.iter_mut().zip(&grad) {
                            *s = 2.0 * e * g;
                        }
                        let w = weights.get(i).copied().unwrap_or(0.0);
                        if w > 0.0 && i > 0 {
                            // The previous sample through the weights as they are now.
                            net.net.forward(&rows[i - 1].0, &mut act_prev);
                            net.net.gradient(&act_prev, 0, &mut delta, &mut grad_prev);
                            let d = act[n - 1] - act_prev[n - 1];
                            for ((s, g), gp) in step.iter_mut().zip(&grad).zip(&grad_prev) {
                                *s -= 2.0 * w * d * (g - gp);
                            }
                        }
                        if self.p.mode == OnlineMode::Sequential {
                            // learngdm: dW = mc·dW_prev + (1 − mc)·lr·gW.
                            for ((v, w), s) in
                                self.velocity.iter_mut().zip(&mut net.net.w).zip(&step)
                            {
                                *v = mc * *v + (1.0 - mc) * lr * s;
                                *w += *v;
                            }
                        } else {
                            for (a, s) in acc.iter_mut().zip(&step) {
                                *a += s;
                            }
                        }
                    }
                    if self.p.mode == OnlineMode::Batch {
                        let m = rows.len().max(1) as f64;
                        for ((v, w), a) in self.velocity.iter_mut().zip(&mut net.net.w).zip(&acc) {
                            *v = mc * *v + (1.0 - mc) * lr * a / m;
                            *w += *v;
                        }
                    }
                }
            }
        }
    }

    /// Puts the network where the tick can take it, reusing the box the
    /// tick handed back.
    fn publish(&mut self) {
        let Some(net) = &self.net else { return };
        if let Ok(mut g) = self.slot.lock() {
            match g.0.as_mut() {
                Some(b) => (**b).clone_from(net),
                None => g.0 = Some(Box::new(net.clone())),
            }
            g.1 = true;
        }
    }
}

/// The transition term's weight at each sample of `buffer`: zero farther
/// than `window` samples from a change of the insoles' φ, else `weight`
/// times the mean of the cuff force and the torque rate there, each
/// relative to its mean over the buffer (so that neither unit dominates:
/// a transition sample of average force and rate weighs `weight`).
fn transition_weights(buffer: &VecDeque<Kept>, weight: f64, window: f64) -> Vec<f64> {
    let n = buffer.len();
    let mean = |f: fn(&Kept) -> f64| buffer.iter().map(f).sum::<f64>() / n.max(1) as f64;
    let (mf, mr) = (mean(|k| k.force), mean(|k| k.rate));
    let rel = |v: f64, m: f64| if m > 0.0 { v / m } else { 0.0 };
    // Distance in samples to the nearest change of φ, from both sides.
    let mut dist = vec![f64::INFINITY; n];
    let mut last = f64::NEG_INFINITY;
    for i in 0..n {
        if i > 0 && buffer[i].y != buffer[i - 1].y {
            last = i as f64;
        }
        dist[i] = i as f64 - last;
    }
    let mut next = f64::INFINITY;
    for i in (0..n).rev() {
        if i + 1 < n && buffer[i + 1].y != buffer[i].y {
            next = (i + 1) as f64;
        }
        dist[i] = dist[i].min(next - i as f64);
    }
    buffer
        .iter()
        .zip(&dist)
        .map(|(k, d)| {
            if *d <= window {
                weight * 0.5 * (rel(k.force, mf) + rel(k.rate, mr))
            } else {
                0.0
            }
        })
        .collect()
}
