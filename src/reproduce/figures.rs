//! The reproduction's figures (plotters: PNG and SVG).

use super::summary::{Drawn, SubjectCv, TrialRow};
use crate::config::pi_definition::Direction;
use crate::config::protocol::Protocol;
use crate::estimate::Kind;
use crate::figure::{
    describe, draw, Category, Dot, DotGroup, Dots, Figure, Line, Lines, Mark, Plot,
};
use crate::names::condition::controller_label;
use crate::pi::sample::TrialSample;
use crate::simulate::cohort::id2;
use crate::simulate::session::{OnlinePoint, OnlineTrace};
use crate::stats::compare::t_interval;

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

/// A figure and the stem of its files.
type Stemmed = (Figure, &'static str);

/// A figure of lines over a continuous x.
fn lines(
    title: &str,
    subtitle: &str,
    x: &str,
    y: &str,
    series: Vec<Line>,
    marks: Vec<Mark>,
) -> Figure {
    Figure {
        title: title.into(),
        subtitle: subtitle.into(),
        x_label: x.into(),
        y_label: y.into(),
        better: None,
        plot: Plot::Lines(Lines { series, marks }),
    }
}

/// A line without markers.
fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Line {
    Line {
        name: name.into(),
        points,
        markers: false,
    }
}

/// Every figure of the report into `dir`, or why there are none.
pub(super) fn figures(
    dir: &std::path::Path,
    protocol: &Protocol,
    std_dir: &std::path::Path,
    first: &SubjectCv,
    trials: &[TrialRow],
    online: Option<&OnlineTrace>,
) -> std::result::Result<Vec<Drawn>, String> {
    crate::figure::font().map_err(str::to_owned)?;
    let mut charts = estimate_figures(first);
    charts.extend(transition_figures(protocol, std_dir));
    charts.extend(controller_figures(trials));
    if let Some(t) = online {
        charts.extend(online_figures(t));
    }
    let mut drawn = Vec::new();
    for (fig, stem) in &charts {
        drawn.push(Drawn {
            files: draw(fig, &dir.join(stem)).map_err(|e| e.to_string())?,
            title: fig.title.clone(),
            desc: describe(fig),
        });
    }
    Ok(drawn)
}

/// Subject 1's calibration: the estimates against the truth over a few
/// strides, and a close-up of one transition.
fn estimate_figures(first: &SubjectCv) -> Vec<Stemmed> {
    let mut figs = Vec::new();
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
    let mut series = vec![line("truth (insoles)", trace(&first.truth, a, b))];
    for &(name, est) in &named {
        series.push(line(format!("{name} (out of fold)"), trace(est, a, b)));
    }
    figs.push((
        lines(
            "Subject 1, calibration: estimates against the truth",
            "Four seconds from the middle of the calibration trial; each estimate from the \
             cross-validation fold that did not train on it.",
            "time (s)",
            "phase φ",
            series,
            Vec::new(),
        ),
        "estimates",
    ));
    // A close-up of the first double stance of that stretch.
    if let Some(i) = (a + 1..b).find(|&i| first.truth[i - 1] != 0.0 && first.truth[i] == 0.0) {
        let w = (0.3 * first.rate_hz) as usize;
        let (c0, c1) = (i.saturating_sub(w), (i + 2 * w).min(n));
        let mut close = vec![line("truth (insoles)", trace(&first.truth, c0, c1))];
        // The regressions: a classifier's estimate is a class, not a ramp.
        let regressions = named
            .iter()
            .filter(|(n, _)| [Kind::Linear.name(), Kind::Mlp.name()].contains(n));
        for &(name, est) in regressions {
            close.push(Line {
                name: name.into(),
                points: trace(est, c0, c1),
                markers: true,
            });
        }
        figs.push((
            lines(
                "Monotonicity close-up: one transition",
                "Subject 1's first entry into double stance of that stretch; a marker per sample.",
                "time (s)",
                "phase φ",
                close,
                Vec::new(),
            ),
            "monotonicity",
        ));
    }
    figs
}

/// Torque and cuff force around transitions, subject 1 at 3.5 km/h.
fn transition_figures(protocol: &Protocol, std_dir: &std::path::Path) -> Vec<Stemmed> {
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
        torque.push(line(
            controller_label(&t.controller),
            around_transitions(&samples, |s| s.torque_cmd[1], 0.3),
        ));
        force.push(line(
            controller_label(&t.controller),
            around_transitions(
                &samples,
                |s| s.cuff_force[1].iter().map(|v| v * v).sum::<f64>().sqrt(),
                0.3,
            ),
        ));
    }
    let sub = "Subject 1 at 3.5 km/h: the mean over every entry into double stance, \
               ±0.3 s around it, one line per controller.";
    vec![
        (
            lines(
                "Left knee torque command around transitions",
                sub,
                "time from the transition (s)",
                "torque (N.m)",
                torque,
                Vec::new(),
            ),
            "torque_transitions",
        ),
        (
            lines(
                "Left shin cuff force around transitions",
                sub,
                "time from the transition (s)",
                "|force| (N)",
                force,
                Vec::new(),
            ),
            "force_transitions",
        ),
    ]
}

/// The controllers per trial: each one's mean over subjects, with the 95 %
/// t interval of that mean.
fn controller_figures(trials: &[TrialRow]) -> Vec<Stemmed> {
    let places = ["1 km/h, treadmill", "3.5 km/h, treadmill", "overground"];
    let controllers = ["fsm", "sfsm", "blend"];
    let per = |f: fn(&TrialRow) -> &crate::stats::MeanSd| -> (Vec<DotGroup>, usize) {
        let mut n = 0;
        let groups = controllers
            .iter()
            .map(|c| DotGroup {
                name: controller_label(c).to_owned(),
                points: trials
                    .iter()
                    .filter(|t| t.controller == *c)
                    .map(|t| {
                        let m = f(t);
                        n = n.max(m.n);
                        Some(Dot {
                            value: m.mean,
                            interval: t_interval(m).map(|i| (i.low, i.high)),
                        })
                    })
                    .collect(),
            })
            .collect();
        (groups, n)
    };
    let categories: Vec<Category> = places
        .iter()
        .map(|p| Category {
            label: (*p).to_owned(),
            id: String::new(),
        })
        .collect();
    let figure = |title: &str, what: &str, y: &str, groups: (Vec<DotGroup>, usize)| Figure {
        title: format!(
            "{title}: each controller's mean over {} subjects, 95 % interval",
            groups.1
        ),
        subtitle: format!(
            "Each subject's value is {what}, with the linear regression in the loop. Whiskers: \
             the 95 % t interval of the mean. The values are in the closed-loop table."
        ),
        x_label: "trial".into(),
        y_label: y.into(),
        better: Some(Direction::Lower),
        plot: Plot::Dots(Dots {
            categories: categories.clone(),
            groups: groups.0,
        }),
    };
    vec![
        (
            figure(
                "Transition peak torque rate per trial",
                "the mean over the 4 actuated joints",
                "transition peak rate (N.m/s)",
                per(|t| &t.peak_rate),
            ),
            "controllers_torque_rate",
        ),
        (
            figure(
                "Cuff interaction force per trial",
                "the RMS force, the mean over the 4 cuffs",
                "interaction force RMS (N)",
                per(|t| &t.force_rms),
            ),
            "controllers_force",
        ),
    ]
}

/// The online session of subject 1: accuracy and RMSE over time.
fn online_figures(t: &OnlineTrace) -> Vec<Stemmed> {
    let pts = |f: fn(&OnlinePoint) -> f64| -> Vec<(f64, f64)> {
        // Before the first network there is nothing to score.
        t.points
            .iter()
            .filter(|p| p.scored)
            .map(|p| (p.time, f(p)))
            .collect()
    };
    let start = t.points.iter().find(|p| p.assisted).map_or(0.0, |p| p.time);
    let marks = || {
        vec![Mark {
            x: start,
            label: "assistance starts".into(),
        }]
    };
    let sub = "Subject 1's online session: the estimate of the network trained so far, \
               scored over the last 5 s and since the first network.";
    vec![
        (
            Figure {
                better: Some(Direction::Higher),
                ..lines(
                    "Online training: accuracy over the session",
                    sub,
                    "session time (s)",
                    "accuracy (%)",
                    vec![
                        line("last 5 s", pts(|p| 100.0 * p.windowed_accuracy)),
                        line("cumulative", pts(|p| 100.0 * p.cumulative_accuracy)),
                    ],
                    marks(),
                )
            },
            "online_accuracy",
        ),
        (
            Figure {
                better: Some(Direction::Lower),
                ..lines(
                    "Online training: RMSE over the session",
                    sub,
                    "session time (s)",
                    "RMSE",
                    vec![
                        line("last 5 s", pts(|p| p.windowed_rmse)),
                        line("cumulative", pts(|p| p.cumulative_rmse)),
                    ],
                    marks(),
                )
            },
            "online_rmse",
        ),
    ]
}
