//! The EUROBENCH gait PIs from gait events: phase durations, cadence, stride time.
//!
//! Definitions (as the upstream EUROBENCH gait-phase PI computes them, so
//! results are comparable with its published outputs):
//! - gait cycle of a side: time between two consecutive heel strikes of that side;
//! - stance: heel strike to the next toe off of the same side, % of the cycle;
//!   swing = 100 − stance;
//! - double support 1 of side X: X heel strike to the other side's toe off
//!   that immediately follows it; double support 2 of X: the other side's heel
//!   strike to X's toe off that immediately follows it (both % of X's cycle);
//! - single support = stance − double support 1 − double support 2;
//! - cadence: mean of 60 / (time between consecutive heel strikes of either side), steps/min;
//! - stride time: the gait cycles of each side, s.
//!
//! Upstream pairs the k-th double-support interval with the k-th gait cycle
//! of the side ([`Pairing::Upstream`], the default). When the recording starts
//! so that the first cycle of a side has no double support of its own, that
//! pairing divides by a neighbouring cycle's duration. [`Pairing::Cycle`]
//! instead takes each interval in the cycle that contains it and averages over
//! the cycles that have all their events; it is the physically aligned
//! definition, and differs from upstream by a few tenths of a percent on the
//! upstream test data.

use crate::format::events::{EventKind, GaitEvent, GaitEvents, Side};
use crate::names::pi as pin;
use crate::pi::{Indicator, PiValue, Vector};

/// How phase intervals are matched to gait cycles (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pairing {
    /// k-th interval with k-th cycle, as the upstream EUROBENCH code.
    #[default]
    Upstream,
    /// Each interval with the cycle that contains it.
    Cycle,
}

/// The events seen so far, per side and kind, plus the double-support
/// intervals detected from consecutive events.
#[derive(Debug, Clone, Default)]
struct EventLog {
    events: GaitEvents,
    /// (start, end) of "X heel strike → other toe off" intervals, per side X.
    ds: [Vec<(f64, f64)>; 2],
    last: Option<GaitEvent>,
    /// Events pushed out of time order, ignored.
    out_of_order: usize,
}

fn idx(side: Side) -> usize {
    match side {
        Side::Left => 0,
        Side::Right => 1,
    }
}

impl EventLog {
    fn push(&mut self, e: &GaitEvent) {
        if !e.time.is_finite() || self.last.is_some_and(|l| e.time < l.time) {
            self.out_of_order += 1;
            return;
        }
        if let Some(l) = self.last {
            if l.kind == EventKind::HeelStrike && e.kind == EventKind::ToeOff && l.side != e.side {
                self.ds[idx(l.side)].push((l.time, e.time));
            }
        }
        let list = match (e.side, e.kind) {
            (Side::Left, EventKind::HeelStrike) => &mut self.events.l_heel_strike,
            (Side::Left, EventKind::ToeOff) => &mut self.events.l_toe_off,
            (Side::Right, EventKind::HeelStrike) => &mut self.events.r_heel_strike,
            (Side::Right, EventKind::ToeOff) => &mut self.events.r_toe_off,
        };
        list.push(e.time);
        self.last = Some(*e);
    }

    fn cycles(&self, side: Side) -> Vec<(f64, f64)> {
        let hs = self.events.list(side, EventKind::HeelStrike);
        hs.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Per-cycle phase fractions of one side: stance, ds1, ds2, single support.
#[derive(Debug, Default)]
struct SidePhases {
    stance: Vec<f64>,
    ds1: Vec<f64>,
    ds2: Vec<f64>,
    single: Vec<f64>,
}

fn upstream_phases(log: &EventLog, side: Side) -> SidePhases {
    let cycles = log.cycles(side);
    let t_gc: Vec<f64> = cycles.iter().map(|(a, b)| b - a).collect();
    let hs = log.events.list(side, EventKind::HeelStrike);
    let to = log.events.list(side, EventKind::ToeOff);
    // Toe offs before the first heel strike belong to no cycle.
    let skip = match (hs.first(), to.first()) {
        (Some(h), Some(t)) if t < h => 1,
        _ => 0,
    };
    let to = &to[skip.min(to.len())..];
    let n = to.len().min(hs.len()).min(t_gc.len());
    let stance: Vec<f64> = (0..n).map(|i| (to[i] - hs[i]) / t_gc[i]).collect();
    let own: Vec<f64> = log.ds[idx(side)].iter().map(|(a, b)| b - a).collect();
    let other: Vec<f64> = log.ds[idx(side.other())]
        .iter()
        .map(|(a, b)| b - a)
        .collect();
    let ds1: Vec<f64> = own.iter().zip(&t_gc).map(|(d, t)| d / t).collect();
    let ds2: Vec<f64> = other.iter().zip(&t_gc).map(|(d, t)| d / t).collect();
    let single = stance
        .iter()
        .zip(&ds1)
        .zip(&ds2)
        .map(|((s, a), b)| s - a - b)
        .collect();
    SidePhases {
        stance,
        ds1,
        ds2,
        single,
    }
}

fn cycle_phases(log: &EventLog, side: Side) -> SidePhases {
    let mut p = SidePhases::default();
    let to = log.events.list(side, EventKind::ToeOff);
    let inside = |iv: &[(f64, f64)], a: f64, b: f64| {
        iv.iter()
            .find(|(s, _)| *s >= a && *s < b)
            .map(|(s, e)| e - s)
    };
    for (a, b) in log.cycles(side) {
        let t = b - a;
        let Some(&toe) = to.iter().find(|&&x| x > a && x < b) else {
            continue;
        };
        let stance = (toe - a) / t;
        p.stance.push(stance);
        let d1 = inside(&log.ds[idx(side)], a, b).map(|d| d / t);
        let d2 = inside(&log.ds[idx(side.other())], a, b).map(|d| d / t);
        if let Some(d) = d1 {
            p.ds1.push(d);
        }
        if let Some(d) = d2 {
            p.ds2.push(d);
        }
        if let (Some(x), Some(y)) = (d1, d2) {
            p.single.push(stance - x - y);
        }
    }
    p
}

/// `pi_gait_phase_duration`: % of the gait cycle in each phase, per side.
#[derive(Debug, Clone, Default)]
pub struct GaitPhaseDuration {
    log: EventLog,
    pairing: Pairing,
}

impl GaitPhaseDuration {
    /// A new indicator with the given pairing.
    pub fn new(pairing: Pairing) -> Self {
        GaitPhaseDuration {
            log: EventLog::default(),
            pairing,
        }
    }

    /// Events ignored because they came out of time order.
    pub fn out_of_order(&self) -> usize {
        self.log.out_of_order
    }
}

impl Indicator for GaitPhaseDuration {
    type Sample = GaitEvent;
    fn name(&self) -> &'static str {
        pin::GAIT_PHASE_DURATION
    }
    fn push(&mut self, e: &GaitEvent) {
        self.log.push(e);
    }
    fn finish(&self) -> PiValue {
        let mut value = Vec::with_capacity(10);
        let mut tail = Vec::with_capacity(6);
        for side in [Side::Left, Side::Right] {
            let p = match self.pairing {
                Pairing::Upstream => upstream_phases(&self.log, side),
                Pairing::Cycle => cycle_phases(&self.log, side),
            };
            let stance = mean(&p.stance) * 100.0;
            value.push(stance);
            value.push(100.0 - stance);
            tail.push(mean(&p.ds1) * 100.0);
            tail.push(mean(&p.ds2) * 100.0);
            tail.push(mean(&p.single) * 100.0);
        }
        value.extend(tail);
        PiValue::Vector(Vector {
            label: pin::GAIT_PHASE_LABELS
                .iter()
                .map(|s| s.to_string())
                .collect(),
            value,
        })
    }
}

/// `pi_cadence`: steps per minute.
#[derive(Debug, Clone, Default)]
pub struct Cadence {
    last_strike: Option<f64>,
    sum: f64,
    steps: usize,
    /// Heel strikes of both feet at the same instant (no step between them).
    simultaneous: usize,
}

impl Cadence {
    /// Heel strikes that coincided with the previous one and so make no step.
    pub fn simultaneous(&self) -> usize {
        self.simultaneous
    }
}

impl Indicator for Cadence {
    type Sample = GaitEvent;
    fn name(&self) -> &'static str {
        pin::CADENCE
    }
    fn push(&mut self, e: &GaitEvent) {
        if e.kind != EventKind::HeelStrike || !e.time.is_finite() {
            return;
        }
        if let Some(l) = self.last_strike {
            let dt = e.time - l;
            if dt <= 0.0 {
                self.simultaneous += 1;
                return;
            }
            self.sum += 60.0 / dt;
            self.steps += 1;
        }
        self.last_strike = Some(e.time);
    }
    fn finish(&self) -> PiValue {
        PiValue::Scalar(if self.steps == 0 {
            f64::NAN
        } else {
            self.sum / self.steps as f64
        })
    }
}

/// `pi_stride_time`: every stride (gait cycle) of each side, s.
#[derive(Debug, Clone, Default)]
pub struct StrideTime {
    last: [Option<f64>; 2],
    strides: [Vec<f64>; 2],
}

impl Indicator for StrideTime {
    type Sample = GaitEvent;
    fn name(&self) -> &'static str {
        pin::STRIDE_TIME
    }
    fn push(&mut self, e: &GaitEvent) {
        if e.kind != EventKind::HeelStrike || !e.time.is_finite() {
            return;
        }
        let i = idx(e.side);
        if let Some(l) = self.last[i] {
            if e.time <= l {
                return;
            }
            self.strides[i].push(e.time - l);
        }
        self.last[i] = Some(e.time);
    }
    fn finish(&self) -> PiValue {
        PiValue::VectorOfVector {
            label: pin::STRIDE_TIME_LABELS
                .iter()
                .map(|s| s.to_string())
                .collect(),
            value: self
                .strides
                .iter()
                .map(|v| Vector {
                    label: Vec::new(),
                    value: v.clone(),
                })
                .collect(),
        }
    }
}

/// Computes a gait PI by name over a run's events.
pub fn gait_pi(name: &str, events: &GaitEvents, pairing: Pairing) -> Option<PiValue> {
    let ev = events.sorted();
    Some(match name {
        pin::GAIT_PHASE_DURATION => crate::pi::score(GaitPhaseDuration::new(pairing), &ev),
        pin::CADENCE => crate::pi::score(Cadence::default(), &ev),
        pin::STRIDE_TIME => crate::pi::score(StrideTime::default(), &ev),
        _ => return None,
    })
}
