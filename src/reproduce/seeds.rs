//! Robustness over seeds: the whole reproduction on several cohorts, each
//! check's verdict per seed, how many seeds it holds on and the
//! cross-validation table's spread across seeds; and the summary shipped
//! with the build (`src/guide/reproduction_seeds.json`, from
//! `exobench reproduce --seeds 6`), which a single-seed report reads to
//! mark a check that holds on only some seeds as seed-dependent.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use super::{reproduce, ReproduceOptions, Stage, Summary};
use crate::config::pi_definition::Definition;
use crate::error::{Error, Result};
use crate::estimate::Kind;
use crate::format::atomic::write_atomic;
use crate::stats::MeanSd;

/// What the runs on several seeds found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedsSummary {
    /// The build that ran them (`exobench --version`'s).
    pub build: String,
    /// The protocol, as provenance names it.
    pub protocol: String,
    /// The protocol's SHA-256.
    pub protocol_sha256: String,
    /// The simulated testbed, as provenance names it.
    pub testbed: String,
    /// The simulated testbed's SHA-256.
    pub testbed_sha256: String,
    /// Subjects per cohort.
    pub subjects: usize,
    /// Cross-validation folds.
    pub folds: usize,
    /// The seeds, in the order run.
    pub seeds: Vec<u64>,
    /// Each check's verdict per seed.
    pub checks: Vec<SeedCheck>,
    /// The cross-validation table's spread across seeds.
    pub cross_validation: Vec<SeedCv>,
}

/// One check over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedCheck {
    /// What the reference shows (the check's claim).
    pub claim: String,
    /// Whether it holds, one per seed, in the order of
    /// [`SeedsSummary::seeds`].
    pub holds: Vec<bool>,
}

impl SeedCheck {
    /// Seeds it holds on.
    pub fn holds_on(&self) -> usize {
        self.holds.iter().filter(|h| **h).count()
    }
}

/// One estimator's cross-validation over the seeds: each seed's mean over
/// subjects, then their mean, sd, least and largest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedCv {
    /// Estimator.
    pub estimator: Kind,
    /// RMSE.
    pub rmse: Spread,
    /// Accuracy (%).
    pub accuracy: Spread,
}

/// A value's spread over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spread {
    /// Mean over seeds.
    #[serde(with = "crate::format::number::json_f64")]
    pub mean: f64,
    /// Sample standard deviation over seeds (NaN for one seed).
    #[serde(with = "crate::format::number::json_f64")]
    pub sd: f64,
    /// Least.
    #[serde(with = "crate::format::number::json_f64")]
    pub min: f64,
    /// Largest.
    #[serde(with = "crate::format::number::json_f64")]
    pub max: f64,
}

impl Spread {
    fn of(v: &[f64]) -> Spread {
        let m = MeanSd::of(v);
        Spread {
            mean: m.mean,
            sd: m.sd,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// On how many seeds of a shipped summary a check holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SeedTally {
    /// Seeds it holds on.
    pub holds_on: usize,
    /// Seeds run.
    pub of: usize,
}

/// The summary shipped with this build, if it parses (a test holds it).
pub fn shipped() -> Option<&'static SeedsSummary> {
    static SHIPPED: OnceLock<Option<SeedsSummary>> = OnceLock::new();
    SHIPPED
        .get_or_init(|| serde_json::from_str(include_str!("../guide/reproduction_seeds.json")).ok())
        .as_ref()
}

impl SeedsSummary {
    /// Whether this summary is of the configuration `opts` runs: the
    /// same protocol and testbed texts, subjects and folds (the seed
    /// aside).
    pub fn applies_to(&self, opts: &ReproduceOptions, subjects: usize) -> bool {
        let same = |path: &std::path::Path, sha: &str| {
            crate::defaults::sha256_config(path).is_ok_and(|d| d == sha)
        };
        self.subjects == subjects
            && self.folds == opts.folds
            && same(&opts.protocol, &self.protocol_sha256)
            && same(&opts.testbed, &self.testbed_sha256)
    }

    /// The tally of the check whose claim is `claim`.
    pub fn tally(&self, claim: &str) -> Option<SeedTally> {
        self.checks
            .iter()
            .find(|c| c.claim == claim)
            .map(|c| SeedTally {
                holds_on: c.holds_on(),
                of: self.seeds.len(),
            })
    }

    /// The summary as Markdown: the checks by seed, then the
    /// cross-validation table's spread.
    pub fn markdown(&self) -> String {
        let mut r = format!(
            "# exobench reproduction over {} seeds\n\n{} virtual subjects per seed, protocol `{}`, testbed `{}`, \
             {}-fold contiguous cross-validation; built by exobench {}.\n\n## The reference's findings, seed by seed\n\n",
            self.seeds.len(),
            self.subjects,
            self.protocol,
            self.testbed,
            self.folds,
            self.build
        );
        r.push_str("| finding |");
        for s in &self.seeds {
            r.push_str(&format!(" {s} |"));
        }
        r.push_str(" holds on |\n|---|");
        r.push_str(&"---|".repeat(self.seeds.len() + 1));
        r.push('\n');
        for c in &self.checks {
            r.push_str(&format!("| {} |", c.claim.replace('|', "\\|")));
            for h in &c.holds {
                r.push_str(if *h { " ✓ |" } else { " ✗ |" });
            }
            r.push_str(&format!(" {} of {} |\n", c.holds_on(), self.seeds.len()));
        }
        r.push_str(
            "\n## Cross-validation across seeds\n\nEach seed's mean over subjects, then the mean ± sd of those over seeds \
             and their range.\n\n| estimator | RMSE | range | accuracy (%) | range |\n|---|---|---|---|---|\n",
        );
        for e in &self.cross_validation {
            r.push_str(&format!(
                "| {} | {:.3} ± {:.3} | {:.3} to {:.3} | {:.2} ± {:.2} | {:.2} to {:.2} |\n",
                e.estimator.name(),
                e.rmse.mean,
                e.rmse.sd,
                e.rmse.min,
                e.rmse.max,
                e.accuracy.mean,
                e.accuracy.sd,
                e.accuracy.min,
                e.accuracy.max
            ));
        }
        r
    }
}

/// The seeds `--seeds n` runs: the given (or testbed's) seed, then the
/// `n - 1` after it.
pub fn seeds_from(first: u64, n: usize) -> Vec<u64> {
    (0..n as u64).map(|i| first.wrapping_add(i)).collect()
}

/// Gathers the summaries of one reproduction per seed (in `seeds`' order).
fn gather(opts: &ReproduceOptions, seeds: &[u64], runs: &[Summary]) -> Result<SeedsSummary> {
    let mut checks: Vec<SeedCheck> = Vec::new();
    for (i, s) in runs.iter().enumerate() {
        for c in &s.checks {
            let at = match checks.iter().position(|k| k.claim == c.claim) {
                Some(at) => at,
                None => {
                    checks.push(SeedCheck {
                        claim: c.claim.clone(),
                        holds: vec![false; i],
                    });
                    checks.len() - 1
                }
            };
            checks[at].holds.push(c.holds);
        }
        // A check this seed did not make counts as not holding.
        for k in checks.iter_mut() {
            k.holds.resize(i + 1, false);
        }
    }
    let mut by_kind: BTreeMap<Kind, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    let mut order: Vec<Kind> = Vec::new();
    for s in runs {
        for e in &s.estimators {
            if !order.contains(&e.estimator) {
                order.push(e.estimator);
            }
            let v = by_kind.entry(e.estimator).or_default();
            v.0.push(e.rmse.mean);
            v.1.push(e.accuracy.mean);
        }
    }
    Ok(SeedsSummary {
        build: crate::version::BUILD.to_owned(),
        protocol: crate::defaults::origin(&opts.protocol),
        protocol_sha256: crate::defaults::sha256_config(&opts.protocol)?,
        testbed: crate::defaults::origin(&opts.testbed),
        testbed_sha256: crate::defaults::sha256_config(&opts.testbed)?,
        subjects: runs.first().map_or(0, |s| s.subjects),
        folds: opts.folds,
        seeds: seeds.to_vec(),
        checks,
        cross_validation: order
            .iter()
            .map(|k| SeedCv {
                estimator: *k,
                rmse: Spread::of(&by_kind[k].0),
                accuracy: Spread::of(&by_kind[k].1),
            })
            .collect(),
    })
}

/// Runs the whole reproduction once per seed of `seeds`, each into
/// `opts.out/seed_<seed>`, and writes `seeds.json` and `seeds.md` into
/// `opts.out`. Each seed's recordings and standardized files (1.5 GB for
/// the protocol's 15 subjects) are removed once it is scored; its report,
/// summary, models, scores and figures stay. `progress(seed, stage, done,
/// total)`.
pub fn reproduce_seeds(
    opts: &ReproduceOptions,
    defs: &BTreeMap<String, Definition>,
    seeds: &[u64],
    progress: &(dyn Fn(u64, Stage, usize, usize) + Sync),
) -> Result<(SeedsSummary, Vec<Summary>)> {
    if seeds.is_empty() {
        return Err(Error::Usage(
            "a run over seeds needs at least 1 seed".into(),
        ));
    }
    let mut runs = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let one = ReproduceOptions {
            out: opts.out.join(format!("seed_{seed}")),
            seed: Some(seed),
            ..opts.clone()
        };
        let s = reproduce(&one, defs, &|stage, done, total| {
            progress(seed, stage, done, total)
        })?;
        for bulk in ["raw", "standardized"] {
            let dir = one.out.join(bulk);
            match std::fs::remove_dir_all(&dir) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(&dir, e)),
            }
        }
        runs.push(s);
    }
    let summary = gather(opts, seeds, &runs)?;
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Data(format!("cannot encode the seeds summary: {e}")))?;
    write_atomic(&opts.out.join("seeds.json"), format!("{json}\n").as_bytes())?;
    write_atomic(&opts.out.join("seeds.md"), summary.markdown().as_bytes())?;
    Ok((summary, runs))
}
