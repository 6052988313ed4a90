//! The time base prepared while the recording is read, so that memory is
//! bounded by the chunks in flight and the output, not by the recording.
//!
//! Per channel, samples arrive in file order. Each is counted and checked
//! as [`align::prepare`](crate::read::align::prepare) does (duplicates
//! dropped, gaps listed, steps histogrammed for the median rate, running
//! moments for the jitter) and then only the samples the grid will need are
//! kept: the first and last, and the two around every grid point — which is
//! all [`align::resample`](crate::read::align::resample) ever reads, so it
//! gives the same rows as on the full series. The grid starts at the latest
//! first sample of all channels; until every channel has begun, samples are
//! held whole.
//!
//! A sample earlier than one before it (out of order, or earlier than the
//! recording's first mapped sample) cannot be placed once its neighbours are
//! gone: the preparation then reports that the recording needs the
//! in-memory path ([`StreamPrep::finish`] returns `None`), which sorts.
//!
//! Channels filled from one message (the targets of one topic mapping) share
//! their timestamps: once the grid has started, the lead channel of such a
//! group does the time bookkeeping and the others repeat its decisions with
//! their own values, and take its statistics at the end.
//!
//! The median step is exact while the steps take at most 4096 distinct
//! values (a logger's clock); beyond that (a jittery clock) the histogram
//! falls back to 0.1 µs bins, so the rate is exact to about 1e-4.

use std::collections::BTreeMap;

use crate::read::align::{grid_index, ChannelStats, Series};

/// Distinct step values kept exactly before binning.
const EXACT_STEPS: usize = 4096;
/// Bin of the step histogram after that, s.
const STEP_BIN_S: f64 = 1e-7;

#[derive(Debug, Default, Clone)]
struct Steps {
    /// Exact: key = f64 bits of the step (positive, so bit order is value order).
    exact: BTreeMap<u64, u64>,
    /// Binned: key = step / STEP_BIN_S rounded.
    binned: Option<BTreeMap<u64, u64>>,
    /// The histogram key repeating now and how often: a logger's clock
    /// repeats one step, and a map lookup per sample was the preparation's
    /// main cost.
    run: Option<(u64, u64)>,
    n: u64,
    mean: f64,
    m2: f64,
}

impl Steps {
    fn push(&mut self, d: f64) {
        self.n += 1;
        let delta = d - self.mean;
        self.mean += delta / self.n as f64;
        self.m2 += delta * (d - self.mean);
        // Runs are of equal histogram keys: exact bits, or bins once binned
        // (steps from rounded float times rarely repeat bit for bit).
        let key = match self.binned {
            Some(_) => (d / STEP_BIN_S).round() as u64,
            None => d.to_bits(),
        };
        match &mut self.run {
            Some((k, c)) if *k == key => *c += 1,
            _ => {
                self.flush();
                let key = match self.binned {
                    Some(_) => (d / STEP_BIN_S).round() as u64,
                    None => d.to_bits(),
                };
                self.run = Some((key, 1));
            }
        }
    }

    /// Moves the current run into the histogram.
    fn flush(&mut self) {
        let Some((key, count)) = self.run.take() else {
            return;
        };
        match &mut self.binned {
            Some(b) => *b.entry(key).or_default() += count,
            None => {
                *self.exact.entry(key).or_default() += count;
                if self.exact.len() > EXACT_STEPS {
                    let mut b = BTreeMap::new();
                    for (k, c) in std::mem::take(&mut self.exact) {
                        *b.entry((f64::from_bits(k) / STEP_BIN_S).round() as u64)
                            .or_default() += c;
                    }
                    self.binned = Some(b);
                }
            }
        }
    }

    /// The element at index n/2 of the sorted steps.
    fn median(&mut self) -> f64 {
        self.flush();
        let target = self.n / 2;
        let mut seen = 0;
        match &self.binned {
            None => {
                for (k, c) in &self.exact {
                    seen += c;
                    if seen > target {
                        return f64::from_bits(*k);
                    }
                }
            }
            Some(b) => {
                for (k, c) in b {
                    seen += c;
                    if seen > target {
                        return *k as f64 * STEP_BIN_S;
                    }
                }
            }
        }
        0.0
    }
}

#[derive(Debug, Default)]
struct Chan {
    /// Index of the first grid point at or after the latest sample (valid
    /// once the grid start is known).
    next_k: u64,
    kept: Series,
    /// The latest sample and whether it is in `kept`.
    last: Option<(f64, f64, bool)>,
    stats: ChannelStats,
    steps: Steps,
    /// The channel whose timestamps this one shares, if any.
    follows: Option<usize>,
}

/// What a sample did: taken as the latest, and which of it and the one
/// before it were kept (the decision followers of a channel repeat).
const TAKEN: u8 = 1;
const KEEP_PREV: u8 = 2;
const KEEP_CUR: u8 = 4;

/// Streaming preparation of every mapped channel (see the module docs).
#[derive(Debug)]
pub struct StreamPrep {
    rate: f64,
    max_gap: f64,
    t0: Option<u64>,
    start: Option<f64>,
    chans: Vec<Chan>,
    failed: bool,
    /// The lead's decisions for the block being pushed (reused).
    actions: Vec<u8>,
}

impl StreamPrep {
    /// `channels` series on a grid at `rate` Hz, gaps beyond `max_gap` s.
    pub fn new(channels: usize, rate: f64, max_gap: f64) -> Self {
        StreamPrep {
            rate,
            max_gap,
            t0: None,
            start: None,
            chans: (0..channels).map(|_| Chan::default()).collect(),
            failed: false,
            actions: Vec::new(),
        }
    }

    /// Adds channels declared later in the file. Once the grid start is
    /// fixed a new channel could move it, and what was thinned for the old
    /// grid would not fit the new one: the in-memory path then takes over.
    pub fn grow(&mut self, channels: usize) {
        if channels > self.chans.len() && self.start.is_some() {
            self.failed = true;
        }
        while self.chans.len() < channels {
            self.chans.push(Chan::default());
        }
    }

    /// Channels `lead + 1 .. lead + n` always get the timestamps of `lead`
    /// (targets of one message).
    pub fn group(&mut self, lead: usize, n: usize) {
        self.grow(lead + n);
        for c in lead + 1..lead + n {
            self.chans[c].follows = Some(lead);
        }
    }

    /// Pushes a block of samples per channel (`cols[c]` = times and values
    /// of channel `c`, in order).
    ///
    /// A follower whose times differ from its lead's (never for the targets
    /// of one message, which are stored all or none) sends the recording to
    /// the in-memory path, which does not depend on the grouping.
    pub fn push_columns(&mut self, cols: &[(&[u64], &[f64])]) {
        let differs = |c: usize, l: usize| cols.get(l).is_none_or(|lc| lc.0 != cols[c].0);
        if self.start.is_none() {
            // Until the grid starts, samples are held whole and thinned
            // later, per channel: no decisions to share yet.
            for (c, (ns, v)) in cols.iter().enumerate() {
                if self.chans[c].follows.is_some_and(|l| differs(c, l)) {
                    self.failed = true;
                }
                for (&n, &x) in ns.iter().zip(v.iter()) {
                    self.push(c, n, x);
                }
            }
            return;
        }
        let mut actions = std::mem::take(&mut self.actions);
        let mut lead = usize::MAX;
        for (c, &(ns, v)) in cols.iter().enumerate() {
            if self.failed {
                break;
            }
            match self.chans[c].follows {
                Some(l) if l == lead && !differs(c, l) => {
                    for ((&n, &x), &a) in ns.iter().zip(v).zip(&actions) {
                        self.repeat(c, a, n, x);
                    }
                }
                Some(_) => self.failed = true,
                None => {
                    actions.clear();
                    actions.extend(ns.iter().zip(v).map(|(&n, &x)| self.step(c, n, x)));
                    lead = c;
                }
            }
        }
        self.actions = actions;
    }

    /// A follower repeats its lead's decision `a` for a sample at `ns`.
    fn repeat(&mut self, c: usize, a: u8, ns: u64, v: f64) {
        if a & TAKEN == 0 {
            return;
        }
        let t = (ns - self.t0.unwrap_or(ns)) as f64 * 1e-9;
        let ch = &mut self.chans[c];
        if let Some((lt, lv, _)) = ch.last {
            if a & KEEP_PREV != 0 {
                ch.kept.t.push(lt);
                ch.kept.v.push(lv);
            }
        }
        if a & KEEP_CUR != 0 {
            ch.kept.t.push(t);
            ch.kept.v.push(v);
        }
        ch.last = Some((t, v, a & KEEP_CUR != 0));
    }

    /// Whether the recording needs the in-memory path after all.
    pub fn failed(&self) -> bool {
        self.failed
    }

    /// Is there a grid point in [a, b)?
    fn grid_point_in(&self, a: f64, b: f64) -> bool {
        let Some(start) = self.start else {
            return true;
        };
        if b <= start {
            return false;
        }
        // The grid as resample() computes it: start + k / rate.
        let k = grid_index(start, self.rate, a);
        start + k as f64 / self.rate < b
    }

    /// One sample of channel `c` at absolute time `ns`.
    pub fn push(&mut self, c: usize, ns: u64, v: f64) {
        self.step(c, ns, v);
    }

    /// [`push`](Self::push), returning what the sample did.
    fn step(&mut self, c: usize, ns: u64, v: f64) -> u8 {
        if self.failed {
            return 0;
        }
        let t0 = *self.t0.get_or_insert(ns);
        if ns < t0 {
            self.failed = true;
            return 0;
        }
        let t = (ns - t0) as f64 * 1e-9;
        let max_gap = self.max_gap;
        let ch = &mut self.chans[c];
        ch.stats.samples += 1;
        let Some((lt, lv, lkept)) = ch.last else {
            ch.kept.t.push(t);
            ch.kept.v.push(v);
            ch.last = Some((t, v, true));
            if self.start.is_none() && self.chans.iter().all(|c| c.last.is_some()) {
                self.begin_grid();
            }
            return TAKEN | KEEP_CUR;
        };
        if t < lt {
            self.failed = true;
            return 0;
        }
        if t == lt {
            ch.stats.duplicates += 1;
            return 0;
        }
        let d = t - lt;
        if d > max_gap {
            ch.stats.gaps.push((lt, t));
        }
        ch.steps.push(d);
        let needed = match self.start {
            None => true,
            Some(start) => {
                // The grid point after the previous sample, advanced past this one.
                let g = |k: u64| start + k as f64 / self.rate;
                let rate = self.rate;
                let ch = &mut self.chans[c];
                let hit = g(ch.next_k) < t && g(ch.next_k) >= lt;
                // Computed, not stepped: a far-off sample costs one step.
                if g(ch.next_k) < t {
                    ch.next_k = grid_index(start, rate, t);
                }
                hit
            }
        };
        let ch = &mut self.chans[c];
        if needed && !lkept {
            ch.kept.t.push(lt);
            ch.kept.v.push(lv);
        }
        if needed {
            ch.kept.t.push(t);
            ch.kept.v.push(v);
        }
        ch.last = Some((t, v, needed));
        match (needed, lkept) {
            (false, _) => TAKEN,
            (true, true) => TAKEN | KEEP_CUR,
            (true, false) => TAKEN | KEEP_PREV | KEEP_CUR,
        }
    }

    /// Every channel has begun: the grid start is known; thin what was held.
    fn begin_grid(&mut self) {
        let start = self
            .chans
            .iter()
            .filter_map(|c| c.kept.t.first().copied())
            .fold(f64::MIN, f64::max);
        self.start = Some(start);
        for c in 0..self.chans.len() {
            let held = std::mem::take(&mut self.chans[c].kept);
            let n = held.t.len();
            let mut keep = vec![false; n];
            if n > 0 {
                keep[0] = true;
                keep[n - 1] = true;
            }
            for i in 1..n {
                if self.grid_point_in(held.t[i - 1], held.t[i]) {
                    keep[i - 1] = true;
                    keep[i] = true;
                }
            }
            let ch = &mut self.chans[c];
            for (i, _) in keep.iter().enumerate().filter(|(_, k)| **k) {
                ch.kept.t.push(held.t[i]);
                ch.kept.v.push(held.v[i]);
            }
            if let Some(l) = &mut ch.last {
                l.2 = n > 0 && keep[n - 1];
            }
            // The first grid point at or after the latest sample.
            if let Some(&lt) = held.t.last() {
                self.chans[c].next_k = grid_index(start, self.rate, lt);
            }
        }
    }

    /// The thinned series, their statistics and the time origin (ns), or
    /// `None` when the recording needs the in-memory path.
    pub fn finish(mut self) -> Option<(Vec<Series>, Vec<ChannelStats>, Option<u64>)> {
        if self.failed {
            return None;
        }
        let mut series = Vec::with_capacity(self.chans.len());
        let mut stats: Vec<ChannelStats> = Vec::with_capacity(self.chans.len());
        for ch in &mut self.chans {
            if let Some(l) = ch.follows {
                // Its lead's timestamps, so its lead's statistics.
                if let Some((t, v, false)) = ch.last {
                    ch.kept.t.push(t);
                    ch.kept.v.push(v);
                }
                stats.push(stats[l].clone());
                series.push(std::mem::take(&mut ch.kept));
                continue;
            }
            if let Some((t, v, false)) = ch.last {
                ch.kept.t.push(t);
                ch.kept.v.push(v);
            }
            let mut st = std::mem::take(&mut ch.stats);
            if ch.steps.n > 0 {
                let med = ch.steps.median();
                st.rate_hz = if med > 0.0 { 1.0 / med } else { 0.0 };
                let var = ch.steps.m2 / ch.steps.n as f64;
                st.jitter = if med > 0.0 { var.sqrt() / med } else { 0.0 };
            }
            stats.push(st);
            series.push(std::mem::take(&mut ch.kept));
        }
        Some((series, stats, self.t0))
    }
}
