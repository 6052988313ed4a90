//! Benchmarking protocols as data (`protocols/*.yaml`): the trials of a
//! session, the controllers they use, and how many subjects.
//!
//! Each trial becomes one condition; conditions are numbered from 1 in file
//! order (`cond_01` is the first trial).

pub mod calibration;
pub mod controller;
pub mod online;

pub use calibration::{Calibration, EstimatorKind, NonInferiority, Published};
pub use controller::{BlendLaw, ControllerKind, ControllerParams};
pub use online::{Objective, OnlineMode, OnlineParams, OnlineSession, OnlineStart};

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::defaults;
use crate::error::{Error, Result};
use crate::format::yaml::in_range;
use crate::format::yaml::parse_typed;

/// Treadmill or overground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Terrain {
    /// Constant-speed belt; speeds set by the protocol.
    Treadmill,
    /// Free-speed walking over a set distance, from standing to standing.
    Overground,
}

impl Terrain {
    /// Name as in condition files.
    pub fn name(self) -> &'static str {
        match self {
            Terrain::Treadmill => "treadmill",
            Terrain::Overground => "overground",
        }
    }
}

/// One trial.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trial {
    /// Identifier, e.g. `fsm_1kmh`.
    pub id: String,
    /// Key into the protocol's `controllers`, or `none`.
    pub controller: String,
    /// Treadmill or overground.
    pub terrain: Terrain,
    /// Treadmill speeds in order, km/h (treadmill only).
    #[serde(default)]
    pub speeds_kmh: Vec<f64>,
    /// Duration of each speed, s (treadmill only).
    #[serde(default)]
    pub segment_s: Option<f64>,
    /// Distance walked, m (overground only).
    #[serde(default)]
    pub distance_m: Option<f64>,
}

/// Free walking speed of the population, km/h.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreeSpeed {
    /// Mean, km/h.
    pub mean_kmh: f64,
    /// Standard deviation over subjects, km/h.
    pub sd_kmh: f64,
}

/// A protocol file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// Identifier (the file stem).
    pub id: String,
    /// Version.
    pub version: String,
    /// What it is.
    pub description: String,
    /// Subjects in the cohort.
    pub subjects: u32,
    /// Duration of a treadmill speed change, s.
    pub ramp_s: f64,
    /// Overground start-up and stopping time, s.
    pub start_stop_s: f64,
    /// Free overground speed.
    pub free_speed: FreeSpeed,
    /// Controller definitions by name.
    pub controllers: BTreeMap<String, ControllerParams>,
    /// The trials, in order.
    pub trials: Vec<Trial>,
    /// PI parameters that differ from the definitions' defaults, by PI id.
    #[serde(default)]
    pub pi_parameters: BTreeMap<String, BTreeMap<String, crate::config::pi_definition::Param>>,
    /// The online-training sessions, walked after the trials.
    #[serde(default)]
    pub online: Vec<OnlineSession>,
    /// The estimators calibrated, and the one in the loop.
    #[serde(default)]
    pub calibration: Calibration,
    /// What the protocol's reference published, for a reproduction to set
    /// beside its own figures.
    #[serde(default)]
    pub published: Option<Published>,
}

/// Whether a value stands twice in `v`.
fn repeats<T: PartialEq>(v: &[T]) -> bool {
    (1..v.len()).any(|i| v[..i].contains(&v[i]))
}

impl Protocol {
    /// Loads and validates a protocol: a file, or a built-in default
    /// ([`crate::defaults`]).
    pub fn load(path: &Path) -> Result<Self> {
        let c = defaults::read(path)?;
        let p: Protocol = parse_typed(&c.text, &c.origin)?;
        p.validate(&c.origin)?;
        Ok(p)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        // Both name output folders and files: the name grammar, or no path.
        for (field, v) in [("id", &self.id), ("version", &self.version)] {
            crate::names::grammar::word(v).map_err(|m| Error::in_field(path, field, m))?;
        }
        self.validate_estimators(path)?;
        self.validate_ranges(path)?;
        let c = &self.calibration;
        if c.also_in_the_loop.contains(&c.in_the_loop) || repeats(&c.also_in_the_loop) {
            return Err(Error::in_field(
                path,
                "calibration.also_in_the_loop",
                "name each estimator once, and not the one in_the_loop",
            ));
        }
        self.validate_online(path)?;
        self.validate_published(path)?;
        self.validate_trials(path)
    }

    /// The calibration's estimators, and its non-inferiority claim.
    fn validate_estimators(&self, path: &Path) -> Result<()> {
        let est = &self.calibration.estimators;
        if est.is_empty() || repeats(est) {
            return Err(Error::in_field(
                path,
                "calibration.estimators",
                "name each estimator once, at least one",
            ));
        }
        if let Some(n) = &self.calibration.non_inferiority {
            let key = "calibration.non_inferiority";
            for (k, e) in [("estimator", n.estimator), ("against", n.against)] {
                if !est.contains(&e) {
                    return Err(Error::in_field(
                        path,
                        format!("{key}.{k}"),
                        format!("`{}` is not among calibration.estimators", e.name()),
                    ));
                }
            }
            if n.rmse.is_none() && n.accuracy.is_none() {
                return Err(Error::in_field(
                    path,
                    key,
                    "give a margin: rmse, accuracy or both",
                ));
            }
            if let Some(m) = n.rmse {
                in_range(path, &format!("{key}.rmse"), m, 0.0, 2.0)?;
            }
            if let Some(m) = n.accuracy {
                in_range(path, &format!("{key}.accuracy"), m, 0.0, 100.0)?;
            }
        }
        Ok(())
    }

    /// The numbers with a sensible range: the cohort's, the timings, each
    /// controller's parameters.
    fn validate_ranges(&self, path: &Path) -> Result<()> {
        in_range(path, "subjects", f64::from(self.subjects), 1.0, 1000.0)?;
        in_range(path, "ramp_s", self.ramp_s, 0.0, 30.0)?;
        in_range(path, "start_stop_s", self.start_stop_s, 0.1, 30.0)?;
        in_range(
            path,
            "free_speed.mean_kmh",
            self.free_speed.mean_kmh,
            0.5,
            8.0,
        )?;
        in_range(path, "free_speed.sd_kmh", self.free_speed.sd_kmh, 0.0, 2.0)?;
        for (name, c) in &self.controllers {
            let key = format!("controllers.{name}");
            in_range(path, &format!("{key}.threshold"), c.threshold, 0.0, 1.0)?;
            in_range(
                path,
                &format!("{key}.time_constant_s"),
                c.time_constant_s,
                0.001,
                2.0,
            )?;
            in_range(path, &format!("{key}.width"), c.width, 0.01, 10.0)?;
            in_range(path, &format!("{key}.gain"), c.gain, 0.1, 100.0)?;
            in_range(
                path,
                &format!("{key}.accel_filter_hz"),
                c.accel_filter_hz,
                0.5,
                200.0,
            )?;
        }
        Ok(())
    }

    /// The online sessions: ids, durations, training, controller, start.
    fn validate_online(&self, path: &Path) -> Result<()> {
        let ids: Vec<&str> = self.online.iter().map(|o| o.id.as_str()).collect();
        for (i, o) in self.online.iter().enumerate() {
            let key = format!("online[{i}]");
            crate::names::grammar::word(&o.id)
                .map_err(|m| Error::in_field(path, format!("{key}.id"), m))?;
            if ids[..i].contains(&o.id.as_str()) {
                return Err(Error::in_field(
                    path,
                    format!("{key}.id"),
                    format!("`{}` names two sessions", o.id),
                ));
            }
            in_range(path, &format!("{key}.speed_kmh"), o.speed_kmh, 0.3, 8.0)?;
            in_range(
                path,
                &format!("{key}.unassisted_s"),
                o.unassisted_s,
                0.0,
                7200.0,
            )?;
            in_range(
                path,
                &format!("{key}.assisted_s"),
                o.assisted_s,
                0.0,
                7200.0,
            )?;
            let t = &o.training;
            in_range(
                path,
                &format!("{key}.training.period_s"),
                t.period_s,
                0.1,
                3600.0,
            )?;
            in_range(
                path,
                &format!("{key}.training.buffer_s"),
                t.buffer_s,
                0.1,
                3600.0,
            )?;
            if let Objective::Transitions { weight, window_s } = t.objective {
                let k = format!("{key}.training.objective");
                in_range(path, &format!("{k}.weight"), weight, 0.0, 1000.0)?;
                in_range(path, &format!("{k}.window_s"), window_s, 0.01, 2.0)?;
                if matches!(t.mode, OnlineMode::Lm { .. }) {
                    return Err(Error::in_field(
                        path,
                        k,
                        "the transitions objective takes the sequential or batch mode",
                    ));
                }
            }
            if !self.controllers.contains_key(&o.controller) {
                return Err(Error::in_field(
                    path,
                    format!("{key}.controller"),
                    format!(
                        "`{}` is not one of the protocol's controllers",
                        o.controller
                    ),
                ));
            }
            let c = &self.calibration;
            if o.start == OnlineStart::Calibration
                && c.in_the_loop != EstimatorKind::Mlp
                && !c.also_in_the_loop.contains(&EstimatorKind::Mlp)
            {
                return Err(Error::in_field(
                    path,
                    format!("{key}.start"),
                    "starting from the calibration needs `mlp` in calibration.in_the_loop or \
                     also_in_the_loop",
                ));
            }
            if let Some(a) = &o.against {
                if a == &o.id || !ids.contains(&a.as_str()) {
                    return Err(Error::in_field(
                        path,
                        format!("{key}.against"),
                        format!("`{a}` is not another of the protocol's online sessions"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The published numbers name the protocol's own trials and sessions.
    fn validate_published(&self, path: &Path) -> Result<()> {
        let ids: Vec<&str> = self.online.iter().map(|o| o.id.as_str()).collect();
        if let Some(p) = &self.published {
            if let Some(cl) = &p.closed_loop {
                for id in cl.trials.keys() {
                    if !self.trials.iter().any(|t| &t.id == id) {
                        return Err(Error::in_field(
                            path,
                            format!("published.closed_loop.trials.{id}"),
                            "not one of the protocol's trials",
                        ));
                    }
                }
            }
            if let Some(on) = &p.online {
                if !ids.contains(&on.session.as_str()) {
                    return Err(Error::in_field(
                        path,
                        "published.online.session",
                        format!(
                            "`{}` is not one of the protocol's online sessions",
                            on.session
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The trials: their controllers, speeds, segments and distances.
    fn validate_trials(&self, path: &Path) -> Result<()> {
        if self.trials.is_empty() {
            return Err(Error::in_field(path, "trials", "no trials"));
        }
        for (i, t) in self.trials.iter().enumerate() {
            let key = format!("trials[{i}]");
            if t.controller != "none" && !self.controllers.contains_key(&t.controller) {
                return Err(Error::in_field(
                    path,
                    format!("{key}.controller"),
                    format!(
                        "`{}` is not `none` nor one of the protocol's controllers",
                        t.controller
                    ),
                ));
            }
            match t.terrain {
                Terrain::Treadmill => {
                    if t.speeds_kmh.is_empty() {
                        return Err(Error::in_field(
                            path,
                            format!("{key}.speeds_kmh"),
                            "a treadmill trial needs speeds",
                        ));
                    }
                    for (k, v) in t.speeds_kmh.iter().enumerate() {
                        in_range(path, &format!("{key}.speeds_kmh[{k}]"), *v, 0.3, 8.0)?;
                    }
                    let seg = t.segment_s.ok_or_else(|| {
                        Error::in_field(path, format!("{key}.segment_s"), "missing")
                    })?;
                    in_range(path, &format!("{key}.segment_s"), seg, 1.0, 3600.0)?;
                }
                Terrain::Overground => {
                    let d = t.distance_m.ok_or_else(|| {
                        Error::in_field(path, format!("{key}.distance_m"), "missing")
                    })?;
                    in_range(path, &format!("{key}.distance_m"), d, 1.0, 1000.0)?;
                }
            }
        }
        Ok(())
    }

    /// The controller parameters of a trial.
    pub fn controller_of(&self, trial: &Trial) -> ControllerParams {
        self.controllers
            .get(&trial.controller)
            .copied()
            .unwrap_or_else(|| ControllerParams::of(ControllerKind::None))
    }
}

/// A speed profile: belt or walking speed over time.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    /// (start time, speed) knots, m/s; speed moves from one knot's to the
    /// next over `ramp` seconds before the next knot's start.
    knots: Vec<(f64, f64)>,
    ramp: f64,
    duration: f64,
}

/// 3x² − 2x³ on [0, 1], clamped: a ramp with zero slope at both ends.
pub fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl SpeedProfile {
    /// Treadmill: each speed for `segment` seconds; the change to the next
    /// speed takes `ramp` seconds at the start of its segment. The first
    /// segment starts at speed.
    pub fn treadmill(speeds_kmh: &[f64], segment: f64, ramp: f64) -> Self {
        let knots = speeds_kmh
            .iter()
            .enumerate()
            .map(|(i, v)| (i as f64 * segment, v / 3.6))
            .collect();
        SpeedProfile {
            knots,
            ramp,
            duration: segment * speeds_kmh.len() as f64,
        }
    }

    /// Overground: from standing up to `speed_kmh` in `start_stop` seconds,
    /// steady, and down to standing in `start_stop` seconds, covering `distance` m.
    pub fn overground(distance: f64, speed_kmh: f64, start_stop: f64) -> Self {
        let v = speed_kmh / 3.6;
        // Smoothstep ramps cover half their duration at full speed each.
        let steady = (distance - v * start_stop) / v;
        let steady = steady.max(0.0);
        SpeedProfile {
            knots: vec![(0.0, 0.0), (0.0, v), (start_stop + steady, 0.0)],
            ramp: start_stop,
            duration: 2.0 * start_stop + steady,
        }
    }

    /// Speed at time `t`, m/s.
    pub fn speed(&self, t: f64) -> f64 {
        let i = self.knots.iter().rposition(|k| k.0 <= t).unwrap_or(0);
        let (t0, v0) = self.knots[i];
        let prev = if i == 0 { v0 } else { self.knots[i - 1].1 };
        if self.ramp <= 0.0 || i == 0 {
            return if t < t0 { prev } else { v0 };
        }
        prev + (v0 - prev) * smoothstep((t - t0) / self.ramp)
    }

    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }
}
