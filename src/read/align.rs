//! Putting every channel on the trial's time base.
//!
//! Per channel: samples sorted by time (out-of-order ones counted),
//! duplicated timestamps dropped (the first kept, counted), the rate
//! estimated from the median step, jitter (standard deviation of the steps
//! over their median) and gaps (steps longer than `max_gap`) reported.
//!
//! The grid runs at the map's rate from the latest first sample to the
//! earliest last sample of all channels. A grid point gets each channel's
//! value by linear interpolation between the two samples around it — only if
//! they are at most `max_gap` apart; otherwise the point is invalid. Runs of
//! valid points are the output segments: data is never invented across a
//! gap, the trial is split there instead. Segments shorter than
//! `min_segment` seconds are dropped and reported.
//!
//! The grid is walked point by point only where it is valid: across a gap
//! it jumps to the first point after it, counting the points it skipped,
//! so a lone sample 10^9 s after the others costs one step, not 10^9 times
//! the rate. The rows kept are capped by the caller's budget
//! ([`crate::budget::ROWS_PER_SAMPLE`] cells per input sample).

/// Samples of one standardized channel: time (s from the first mapped
/// message) and value in standardized units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Times, s, in file order.
    pub t: Vec<f64>,
    /// Values.
    pub v: Vec<f64>,
}

/// What one channel's timestamps looked like.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelStats {
    /// Samples read.
    pub samples: usize,
    /// Samples whose time was not after the previous one (re-sorted).
    pub out_of_order: usize,
    /// Samples dropped for repeating a timestamp.
    pub duplicates: usize,
    /// Rate from the median step, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the steps over the median step.
    pub jitter: f64,
    /// Gaps longer than the limit: (start, end), s.
    pub gaps: Vec<(f64, f64)>,
}

/// Sorts and deduplicates a series in place and describes it.
pub fn prepare(s: &mut Series, max_gap: f64) -> ChannelStats {
    let n = s.t.len();
    let mut st = ChannelStats {
        samples: n,
        ..ChannelStats::default()
    };
    st.out_of_order = s.t.windows(2).filter(|w| w[1] < w[0]).count();
    if st.out_of_order > 0 {
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&a, &b| s.t[a].total_cmp(&s.t[b]));
        s.t = idx.iter().map(|&i| s.t[i]).collect();
        s.v = idx.iter().map(|&i| s.v[i]).collect();
    }
    // Duplicates dropped in place: no copy of a series that has none.
    let mut w = 0;
    for i in 0..n {
        if i > 0 && s.t[i] == s.t[w - 1] {
            st.duplicates += 1;
            continue;
        }
        s.t[w] = s.t[i];
        s.v[w] = s.v[i];
        w += 1;
    }
    s.t.truncate(w);
    s.v.truncate(w);
    let mut steps: Vec<f64> = s.t.windows(2).map(|w| w[1] - w[0]).collect();
    for (i, d) in steps.iter().enumerate() {
        if *d > max_gap {
            st.gaps.push((s.t[i], s.t[i + 1]));
        }
    }
    if !steps.is_empty() {
        let mean_all = steps.iter().sum::<f64>() / steps.len() as f64;
        // The median in linear time: a full sort was most of an ingest's time.
        let mid = steps.len() / 2;
        let med = *steps.select_nth_unstable_by(mid, f64::total_cmp).1;
        st.rate_hz = if med > 0.0 { 1.0 / med } else { 0.0 };
        let var = steps.iter().map(|d| (d - mean_all).powi(2)).sum::<f64>() / steps.len() as f64;
        st.jitter = if med > 0.0 { var.sqrt() / med } else { 0.0 };
    }
    st
}

/// [`prepare`] on every series, the series shared out over the cores.
pub fn prepare_all(series: &mut [Series], max_gap: f64) -> Vec<ChannelStats> {
    let threads = crate::work::cores();
    crate::work::map_ordered(series.iter_mut(), threads, |x| prepare(x, max_gap))
}

/// One stretch of valid grid points.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Grid times, s.
    pub time: Vec<f64>,
    /// Values per channel, in the order of the input series.
    pub values: Vec<Vec<f64>>,
}

/// The grid and what was left out of it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Aligned {
    /// Segments kept.
    pub segments: Vec<Segment>,
    /// Grid points left out because some channel had a gap there.
    pub invalid_points: usize,
    /// Segments dropped as shorter than the minimum: (start, end), s.
    pub dropped: Vec<(f64, f64)>,
}

/// The grid would hold more rows than the budget allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TooManyRows {
    /// The budget, rows.
    pub limit: usize,
    /// Grid time at which it was reached, s.
    pub at_s: f64,
}

/// The index of the first grid point `start + k / rate` at or after `x`
/// (0 before the start): computed, then corrected by at most a step each
/// way for rounding, so that it costs the same for any `x`.
pub fn grid_index(start: f64, rate: f64, x: f64) -> u64 {
    let g = |k: u64| start + k as f64 / rate;
    // Saturating far below u64::MAX, and a bounded correction: no input,
    // however far off, can make it step without end or overflow.
    let mut k = ((x - start) * rate)
        .ceil()
        .clamp(0.0, (u64::MAX / 4) as f64) as u64;
    for _ in 0..4 {
        if k > 0 && g(k - 1) >= x {
            k -= 1;
        } else if g(k) < x {
            k += 1;
        } else {
            break;
        }
    }
    k
}

/// The value at `t` on the line between samples `(t0, v0)` and `(t1, v1)`
/// (`t0 < t1`): the one interpolation of the grid, offline and live.
#[inline]
pub fn between(t: f64, (t0, v0): (f64, f64), (t1, v1): (f64, f64)) -> f64 {
    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
}

/// Resamples prepared series onto a common grid (see the module docs),
/// keeping at most `max_rows` rows.
pub fn resample(
    series: &[Series],
    rate: f64,
    max_gap: f64,
    min_segment: f64,
    max_rows: usize,
) -> Result<Aligned, TooManyRows> {
    let mut out = Aligned::default();
    if series.is_empty() || series.iter().any(|s| s.t.is_empty()) {
        return Ok(out);
    }
    let start = series.iter().map(|s| s.t[0]).fold(f64::MIN, f64::max);
    let end = series
        .iter()
        .map(|s| s.t[s.t.len() - 1])
        .fold(f64::MAX, f64::min);
    if end < start {
        return Ok(out);
    }
    // Saturating: a span beyond any count is walked by jumps all the same.
    let n = ((end - start) * rate + 1e-9)
        .floor()
        .min(u64::MAX as f64 / 2.0) as u64
        + 1;
    let mut cursor = vec![0usize; series.len()];
    let mut current: Option<Segment> = None;
    let mut row = vec![0.0; series.len()];
    let mut rows = 0usize;
    let flush = |seg: Option<Segment>, out: &mut Aligned| {
        if let Some(s) = seg {
            let dur = s.time.last().copied().unwrap_or(0.0) - s.time[0];
            if dur + 0.5 / rate >= min_segment {
                out.segments.push(s);
            } else {
                out.dropped.push((s.time[0], s.time[s.time.len() - 1]));
            }
        }
    };
    let mut k = 0u64;
    while k < n {
        crate::budget::charge(1);
        // Integer grid: t = start + k / rate, no accumulated rounding.
        let t = start + k as f64 / rate;
        let mut valid = true;
        // The end of the latest gap this point falls in: no point before it is valid.
        let mut gap_end = f64::MIN;
        for (c, s) in series.iter().enumerate() {
            let i = &mut cursor[c];
            // A few steps, then a search: a jump across a gap may pass many samples.
            let mut steps = 0;
            while *i + 1 < s.t.len() && s.t[*i + 1] <= t {
                if steps == 8 {
                    *i += s.t[*i + 1..].partition_point(|&x| x <= t);
                    break;
                }
                *i += 1;
                steps += 1;
            }
            let (t0, v0) = (s.t[*i], s.v[*i]);
            if t0 == t || *i + 1 >= s.t.len() {
                row[c] = v0;
                valid &= (t - t0).abs() <= 1e-9;
                continue;
            }
            let (t1, v1) = (s.t[*i + 1], s.v[*i + 1]);
            if t1 - t0 > max_gap || t < t0 {
                valid = false;
                if t1 - t0 > max_gap {
                    gap_end = gap_end.max(t1);
                }
                continue;
            }
            row[c] = between(t, (t0, v0), (t1, v1));
        }
        if valid {
            rows += 1;
            if rows > max_rows {
                return Err(TooManyRows {
                    limit: max_rows,
                    at_s: t,
                });
            }
            let seg = current.get_or_insert_with(|| Segment {
                time: Vec::new(),
                values: vec![Vec::new(); series.len()],
            });
            seg.time.push(t);
            for (c, v) in row.iter().enumerate() {
                seg.values[c].push(*v);
            }
            k += 1;
        } else {
            // Every point before the gap's end is invalid too: skip them, counted.
            let next = grid_index(start, rate, gap_end).clamp(k + 1, n);
            out.invalid_points += (next - k) as usize;
            flush(current.take(), &mut out);
            k = next;
        }
    }
    flush(current.take(), &mut out);
    Ok(out)
}
