//! Live scoring: every trial indicator of `pi_definitions/`, fed tick by
//! tick while a session runs, with the same code batch scoring runs.
//!
//! [`LiveScorer`] is a [`Recorder`]: the tick hands it a `Copy` record
//! through a bounded queue (dropped and counted when full in real time, so
//! the tick never blocks), and a scoring thread turns each record into the
//! [`TrialSample`] batch scoring reads from standardized files, pushes it
//! into every indicator and, every `refresh_s` of session time, publishes a
//! [`LiveView`]: the indicators' values so far and the controller's state.
//! [`LiveScorer::finish`] gives the final values, the same as scoring the
//! recorded session's samples afterwards (tested).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::config::pi_definition::Definition;
use crate::device::Mode;
use crate::error::{Error, Result};
use crate::names::pi as pin;
use crate::pi::registry::{build, TrialIndicator};
use crate::pi::sample::TrialSample;
use crate::pi::{PiFile, PiValue};
use crate::tick::{tick_queue, Backpressure, Recorder, TickReceiver, TickRecord, TickSender};

/// The sample batch scoring would read for this tick: φ, φ̂, the commanded
/// torques and each cuff's force vector, at the frame's device time.
pub fn sample_of(r: &TickRecord) -> TrialSample {
    TrialSample {
        time: r.frame.time,
        phi: r.phase,
        phi_hat: r.phase_hat,
        torque_cmd: r.control.torque,
        cuff_force: std::array::from_fn(|c| {
            let w = r.frame.wrench[c];
            [w[0], w[1], w[2]]
        }),
    }
}

/// What a live view shows: the indicators so far and the last tick's state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LiveView {
    /// Session (device) time of the last tick scored, s.
    pub time: f64,
    /// Ticks scored.
    pub ticks: u64,
    /// Ticks the queue dropped (real time, the scorer behind).
    pub dropped: u64,
    /// Every trial indicator's value so far, by PI name.
    pub values: BTreeMap<String, PiValue>,
    /// φ and φ̂ of the last tick.
    pub phase: (f64, f64),
    /// The controller's LGF weight of the last tick.
    pub weight: f64,
    /// The last command's torques, N.m.
    pub torque: [f64; 4],
    /// Whether the motors were on (torque mode) at the last tick.
    pub torque_on: bool,
    /// Whether the session runs on a bench (`--bench`): nobody wears the
    /// device, and a replay may fill its channels.
    pub bench: bool,
}

/// The live headline: the scores a panel, the live view's
/// `/exo/live_scores` channel and a session's summary show, computed once
/// here for all three. A score not yet known (no step scored) is `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Headline {
    /// Session (device) time of the last tick scored, s.
    pub time: f64,
    /// Ticks scored.
    pub ticks: u64,
    /// Phase accuracy over the last window (5 s), %.
    pub window_accuracy: Option<f64>,
    /// Phase RMSE over the last window.
    pub window_rmse: Option<f64>,
    /// Phase accuracy since the start, %.
    pub cumulative_accuracy: Option<f64>,
    /// Phase RMSE since the start.
    pub cumulative_rmse: Option<f64>,
    /// Cuff force RMS, averaged over the cuffs, N.
    pub cuff_force_rms: Option<f64>,
    /// Peak torque rate at phase transitions, averaged over the joints, N.m/s.
    pub transition_peak_rate: Option<f64>,
    /// φ of the last tick scored.
    pub phase: f64,
    /// φ̂ of the last tick scored.
    pub phase_estimate: f64,
    /// The controller's LGF weight at that tick.
    pub lgf_weight: f64,
    /// Whether the motors were on (torque mode) at that tick.
    pub torque_on: bool,
    /// Ticks the scorer could not keep up with (real time).
    pub unscored: u64,
    /// Whether the session runs on a bench (`--bench`).
    pub bench: bool,
}

impl Headline {
    /// The scores' part of the headline from indicator values.
    pub fn of(values: &BTreeMap<String, PiValue>) -> Headline {
        let finite = |x: f64| Some(x).filter(|v| v.is_finite());
        let p = match values.get(pin::PHASE_OVER_TIME) {
            Some(PiValue::Matrix(m)) => m.value.last().map(|r| [r[1], r[2], r[3], r[4]]),
            _ => None,
        };
        let p = |i: usize| p.and_then(|p| finite(p[i]));
        Headline {
            window_accuracy: p(0),
            window_rmse: p(1),
            cumulative_accuracy: p(2),
            cumulative_rmse: p(3),
            cuff_force_rms: column_mean(values, pin::INTERACTION_FORCE, pin::FORCE_RMS),
            transition_peak_rate: column_mean(
                values,
                pin::TRANSITION_TORQUE_JERK,
                pin::TRANSITION_PEAK_RATE,
            ),
            ..Headline::default()
        }
    }

    /// The JSON schema of [`Headline`]'s serialization, derived from it (so
    /// it cannot drift from the struct): each field's type from a value
    /// with every score known, nullable where a value with none gives null.
    pub fn json_schema() -> serde_json::Value {
        let known = Headline {
            window_accuracy: Some(0.5),
            window_rmse: Some(0.5),
            cumulative_accuracy: Some(0.5),
            cumulative_rmse: Some(0.5),
            cuff_force_rms: Some(0.5),
            transition_peak_rate: Some(0.5),
            ..Headline::default()
        };
        let (known, none) = (
            serde_json::to_value(known).unwrap_or_default(),
            serde_json::to_value(Headline::default()).unwrap_or_default(),
        );
        let mut properties = serde_json::Map::new();
        for (k, v) in known.as_object().into_iter().flatten() {
            let t = match v {
                serde_json::Value::Bool(_) => "boolean",
                serde_json::Value::Number(n) if n.is_u64() => "integer",
                _ => "number",
            };
            let ty = if none.get(k).is_some_and(|x| x.is_null()) {
                serde_json::json!([t, "null"])
            } else {
                serde_json::json!(t)
            };
            properties.insert(k.clone(), serde_json::json!({ "type": ty }));
        }
        serde_json::json!({ "type": "object", "properties": properties })
    }

    /// One line for a terminal.
    pub fn line(&self) -> String {
        let opt = |x: Option<f64>, d: usize| x.map_or("–".to_owned(), |v| format!("{v:.d$}"));
        format!(
            "{}t {:7.1} s  φ {:+.0} φ̂ {:+.2}  acc 5 s {} % all {} %  rmse {}/{}  \
             cuff rms {} N  transition peak {} N.m/s  LGF {:.2}  {}{}",
            if self.bench { "BENCH  " } else { "" },
            self.time,
            self.phase,
            self.phase_estimate,
            opt(self.window_accuracy, 1),
            opt(self.cumulative_accuracy, 1),
            opt(self.window_rmse, 3),
            opt(self.cumulative_rmse, 3),
            opt(self.cuff_force_rms, 1),
            opt(self.transition_peak_rate, 0),
            self.lgf_weight,
            if self.torque_on { "torque" } else { "off" },
            if self.unscored > 0 {
                format!("  ({} ticks not scored)", self.unscored)
            } else {
                String::new()
            }
        )
    }
}

/// One column of a per-joint or per-cuff matrix PI, averaged over its
/// finite rows.
fn column_mean(values: &BTreeMap<String, PiValue>, pi: &str, column: &str) -> Option<f64> {
    match values.get(pi)? {
        PiValue::Matrix(m) => {
            let c = m.col_label.iter().position(|l| l == column)?;
            let v: Vec<f64> = m
                .value
                .iter()
                .filter_map(|r| r.get(c).copied())
                .filter(|x| x.is_finite())
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        }
        _ => None,
    }
}

impl LiveView {
    /// The headline as of the last refresh.
    pub fn headline(&self) -> Headline {
        Headline {
            time: self.time,
            ticks: self.ticks,
            phase: self.phase.0,
            phase_estimate: self.phase.1,
            lgf_weight: self.weight,
            torque_on: self.torque_on,
            unscored: self.dropped,
            bench: self.bench,
            ..Headline::of(&self.values)
        }
    }
}

/// Live scoring beside the driver.
pub struct LiveScorer {
    queue: TickSender,
    view: Arc<Mutex<LiveView>>,
    handle: Option<JoinHandle<BTreeMap<String, PiValue>>>,
}

impl LiveScorer {
    /// Starts scoring with every trial indicator of `definitions` (with
    /// their default parameters), publishing a view every `refresh_s` of
    /// session time.
    pub fn start(
        definitions: &BTreeMap<String, Definition>,
        refresh_s: f64,
        mode: Backpressure,
    ) -> Result<Self> {
        let mut pis: Vec<TrialIndicator> = Vec::new();
        for d in definitions.values() {
            if let Some(pi) = build(d, &BTreeMap::new(), &d.path)? {
                pis.push(pi);
            }
        }
        let (queue, rx) = tick_queue(8192, mode);
        let dropped = queue.dropped_handle();
        let view = Arc::new(Mutex::new(LiveView::default()));
        let (v, d) = (view.clone(), dropped.clone());
        let handle = std::thread::Builder::new()
            .name("exobench-live-scoring".into())
            .spawn(move || score_loop(pis, rx, v, d, refresh_s))
            .map_err(|e| Error::Usage(format!("cannot start the live scoring thread: {e}")))?;
        Ok(LiveScorer {
            queue,
            view,
            handle: Some(handle),
        })
    }

    /// The latest view (cheap: a lock and a clone, for a panel's refresh).
    pub fn view(&self) -> LiveView {
        self.view.lock().map(|v| v.clone()).unwrap_or_default()
    }

    /// A handle on the view for another thread (a terminal panel, a live
    /// stream).
    pub fn view_handle(&self) -> Arc<Mutex<LiveView>> {
        self.view.clone()
    }

    /// Scores what is queued and returns every indicator's final value.
    pub fn finish(mut self) -> BTreeMap<String, PiValue> {
        self.queue.close();
        self.handle
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default()
    }

    /// Ticks dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.queue.dropped()
    }
}

impl Recorder for LiveScorer {
    fn record(&mut self, r: &TickRecord) {
        self.queue.push(r);
    }
}

fn score_loop(
    mut pis: Vec<TrialIndicator>,
    rx: TickReceiver,
    view: Arc<Mutex<LiveView>>,
    dropped: Arc<AtomicU64>,
    refresh_s: f64,
) -> BTreeMap<String, PiValue> {
    let values = |pis: &[TrialIndicator]| -> BTreeMap<String, PiValue> {
        pis.iter()
            .map(|p| (p.name().to_owned(), p.finish()))
            .collect()
    };
    let mut ticks = 0u64;
    let mut next = f64::NEG_INFINITY;
    let mut last: Option<TickRecord> = None;
    let publish = |pis: &[TrialIndicator], r: &TickRecord, ticks: u64| {
        let v = LiveView {
            time: r.frame.time,
            ticks,
            dropped: dropped.load(Ordering::Relaxed),
            values: values(pis),
            phase: (r.phase, r.phase_hat),
            weight: r.control.weight,
            torque: r.control.torque,
            torque_on: r.mode != Mode::Off,
            bench: false,
        };
        if let Ok(mut g) = view.lock() {
            // The session's own word, set once at its start.
            *g = LiveView {
                bench: g.bench,
                ..v
            };
        }
    };
    let _ = rx.for_each(|r| -> std::result::Result<(), ()> {
        let s = sample_of(r);
        for p in pis.iter_mut() {
            p.push(&s);
        }
        ticks += 1;
        if next == f64::NEG_INFINITY {
            next = r.frame.time + refresh_s;
        }
        if r.frame.time >= next {
            publish(&pis, r, ticks);
            next += refresh_s;
        }
        last = Some(*r);
        Ok(())
    });
    if let Some(r) = &last {
        publish(&pis, r, ticks);
    }
    values(&pis)
}

/// Writes each value as a EUROBENCH PI file `<dir>/<pi name>.yaml`.
pub fn write_values(dir: &Path, values: &BTreeMap<String, PiValue>) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    for (name, v) in values {
        PiFile::new(v.clone()).write(&dir.join(format!("{name}.yaml")))?;
    }
    Ok(())
}
