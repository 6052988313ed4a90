//! The reproduction's figures (plotters: PNG and SVG).

use std::path::PathBuf;

use super::summary::{SubjectCv, TrialRow};
use crate::config::protocol::Protocol;
use crate::estimate::Kind;
use crate::pi::sample::TrialSample;
use crate::report::{draw, Chart, Series, Style};
use crate::simulate::cohort::id2;
use crate::simulate::session::{OnlinePoint, OnlineTrace};

/// Mean of `signal` around each entry of the truth into double stance
/// (± `half` s), on the samples' grid.
fn around_transitions(
    samples: &[TrialSample],
    signal: impl Fn(&TrialSample) -> f64,
    half: f64,
) -> Vec<(f64, f64)> {
    let rate = if samples.len() > 1 {
        (samples.len() - 1) as f64 / (samples[samples.len() - 1].time - samples[0].time)
    } else {
        100.0
    };
    let k = (half * rate).round() as usize;
    let mut sum = vec![0.0; 2 * k + 1];
    let mut n = 0usize;
    for i in 1..samples.len() {
        let entry = samples[i - 1].phi != 0.0 && samples[i].phi == 0.0;
        if entry && i >= k && i + k < samples.len() {
            for (j, v) in sum.iter_mut().enumerate() {
                *v += signal(&samples[i - k + j]);
            }
            n += 1;
        }
    }
    sum.iter()
        .enumerate()
        .map(|(j, v)| ((j as f64 - k as f64) / rate, v / n.max(1) as f64))
        .collect()
}

/// A chart and the stem of its files.
type Figure = (Chart, &'static str);

/// Every figure of the report into `dir`, or why there are none.
pub(super) fn figures(
    dir: &std::path::Path,
    protocol: &Protocol,
    std_dir: &std::path::Path,
    first: &SubjectCv,
    trials: &[TrialRow],
    online: Option<&OnlineTrace>,
) -> std::result::Result<Vec<PathBuf>, String> {
    crate::report::font().map_err(str::to_owned)?;
    let mut charts = estimate_figures(first);
    charts.extend(transition_figures(protocol, std_dir));
    charts.extend(controller_figures(trials));
    if let Some(t) = online {
        charts.extend(online_figures(t));
    }
    let mut files = Vec::new();
    for (c, stem) in &charts {
        files.extend(draw(c, &dir.join(stem)).map_err(|e| e.to_string())?);
    }
    Ok(files)
}

/// Subject 1's calibration: the estimates against the truth over a few
/// strides, and a close-up of one transition.
fn estimate_figures(first: &SubjectCv) -> Vec<Figure> {
    let mut charts = Vec::new();
    // Each estimate with its estimator's name, in the protocol's order.
    let named: Vec<(&str, &Vec<f64>)> = first
        .per_estimator
        .iter()
        .map(|e| e.0.name())
        .zip(&first.estimates)
        .collect();
    // Estimates over a few strides from the middle of the calibration.
    let n = first.truth.len();
    let (a, b) = (n / 2, (n / 2 + (4.0 * first.rate_hz) as usize).min(n));
    let trace = |v: &[f64], from: usize, to: usize| -> Vec<(f64, f64)> {
        (from..to)
            .map(|i| (i as f64 / first.rate_hz, v[i]))
            .collect()
    };
    let mut series = vec![Series {
        name: "truth (insoles)".into(),
        points: trace(&first.truth, a, b),
        style: Style::Line,
    }];
    for &(name, est) in &named {
        series.push(Series {
            name: format!("{name} (out of fold)"),
            points: trace(est, a, b),
            style: Style::Line,
        });
    }
    charts.push((
        Chart {
            title: "Subject 1, calibration: estimates against the truth".into(),
            x_label: "time (s)".into(),
            y_label: "phase φ".into(),
            x_categories: Vec::new(),
            series: series.clone(),
        },
        "estimates",
    ));
    // A close-up of the first double stance of that stretch.
    if let Some(i) = (a + 1..b).find(|&i| first.truth[i - 1] != 0.0 && first.truth[i] == 0.0) {
        let w = (0.3 * first.rate_hz) as usize;
        let (c0, c1) = (i.saturating_sub(w), (i + 2 * w).min(n));
        let mut close = vec![Series {
            name: "truth (insoles)".into(),
            points: trace(&first.truth, c0, c1),
            style: Style::Line,
        }];
        // The regressions: a classifier's estimate is a class, not a ramp.
        let regressions = named
            .iter()
            .filter(|(n, _)| [Kind::Linear.name(), Kind::Mlp.name()].contains(n));
        for &(name, est) in regressions {
            close.push(Series {
                name: name.into(),
                points: trace(est, c0, c1),
                style: Style::LineAndMarkers,
            });
        }
        charts.push((
            Chart {
                title: "Monotonicity close-up: one transition".into(),
                x_label: "time (s)".into(),
                y_label: "phase φ".into(),
                x_categories: Vec::new(),
                series: close,
            },
            "monotonicity",
        ));
    }
    charts
}

/// Torque and cuff force around transitions, subject 1 at 3.5 km/h.
fn transition_figures(protocol: &Protocol, std_dir: &std::path::Path) -> Vec<Figure> {
    let mut charts = Vec::new();
    let mut torque = Vec::new();
    let mut force = Vec::new();
    for (i, t) in protocol.trials.iter().enumerate() {
        if t.speeds_kmh != [3.5] || t.controller == "none" {
            continue;
        }
        let prefix = std_dir.join(format!("subject_01_cond_{}_run_01", id2(i as u32 + 1)));
        let Ok(samples) = crate::pi::sample::read_trial(&prefix) else {
            continue;
        };
        torque.push(Series {
            name: t.controller.clone(),
            points: around_transitions(&samples, |s| s.torque_cmd[1], 0.3),
            style: Style::Line,
        });
        force.push(Series {
            name: t.controller.clone(),
            points: around_transitions(
                &samples,
                |s| s.cuff_force[1].iter().map(|v| v * v).sum::<f64>().sqrt(),
                0.3,
            ),
            style: Style::Line,
        });
    }
    charts.push((
        Chart {
            title: "Left knee torque command around entries into double stance (3.5 km/h)".into(),
            x_label: "time from the transition (s)".into(),
            y_label: "torque (N.m)".into(),
            x_categories: Vec::new(),
            series: torque,
        },
        "torque_transitions",
    ));
    charts.push((
        Chart {
            title: "Left shin cuff force around entries into double stance (3.5 km/h)".into(),
            x_label: "time from the transition (s)".into(),
            y_label: "|force| (N)".into(),
            x_categories: Vec::new(),
            series: force,
        },
        "force_transitions",
    ));
    charts
}

/// The controllers across subjects, by trial.
fn controller_figures(trials: &[TrialRow]) -> Vec<Figure> {
    let mut charts = Vec::new();
    // Controllers across subjects: x = the trial's place (1 km/h, 3.5 km/h, overground).
    let places = || {
        ["1 km/h", "3.5 km/h", "overground"]
            .map(String::from)
            .to_vec()
    };
    let per = |f: fn(&TrialRow) -> f64| -> Vec<Series> {
        ["fsm", "sfsm", "blend"]
            .iter()
            .map(|c| Series {
                name: (*c).to_owned(),
                points: trials
                    .iter()
                    .filter(|t| t.controller == *c)
                    .enumerate()
                    .map(|(k, t)| (k as f64, f(t)))
                    .collect(),
                style: Style::LineAndMarkers,
            })
            .collect()
    };
    charts.push((
        Chart {
            title: "Transition peak torque rate, mean over subjects".into(),
            x_label: "trial".into(),
            y_label: "N.m/s".into(),
            x_categories: places(),
            series: per(|t| t.peak_rate.mean),
        },
        "controllers_torque_rate",
    ));
    charts.push((
        Chart {
            title: "Cuff interaction force RMS, mean over subjects".into(),
            x_label: "trial".into(),
            y_label: "N".into(),
            x_categories: places(),
            series: per(|t| t.force_rms.mean),
        },
        "controllers_force",
    ));
    charts
}

/// The online session of subject 1: accuracy and RMSE over time.
fn online_figures(t: &OnlineTrace) -> Vec<Figure> {
    let mut charts = Vec::new();
    let pts = |f: fn(&OnlinePoint) -> f64| -> Vec<(f64, f64)> {
        // Before the first network there is nothing to score.
        t.points
            .iter()
            .filter(|p| p.scored)
            .map(|p| (p.time, f(p)))
            .collect()
    };
    let start = t.points.iter().find(|p| p.assisted).map_or(0.0, |p| p.time);
    let series = |a: fn(&OnlinePoint) -> f64, b: fn(&OnlinePoint) -> f64, top: f64| {
        vec![
            Series {
                name: "last 5 s".into(),
                points: pts(a),
                style: Style::Line,
            },
            Series {
                name: "cumulative".into(),
                points: pts(b),
                style: Style::Line,
            },
            Series {
                name: "assistance starts".into(),
                points: vec![(start, 0.0), (start, top)],
                style: Style::Line,
            },
        ]
    };
    charts.push((
        Chart {
            title: "Online training, subject 1: accuracy".into(),
            x_label: "session time (s)".into(),
            y_label: "accuracy (%)".into(),
            x_categories: Vec::new(),
            series: series(
                |p| 100.0 * p.windowed_accuracy,
                |p| 100.0 * p.cumulative_accuracy,
                100.0,
            ),
        },
        "online_accuracy",
    ));
    charts.push((
        Chart {
            title: "Online training, subject 1: RMSE".into(),
            x_label: "session time (s)".into(),
            y_label: "RMSE".into(),
            x_categories: Vec::new(),
            series: series(|p| p.windowed_rmse, |p| p.cumulative_rmse, 1.0),
        },
        "online_rmse",
    ));
    charts
}
