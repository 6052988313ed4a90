//! K-fold cross-validation in contiguous blocks of equal duration, as the
//! reference evaluates its estimators: fold k tests on the k-th block and
//! trains on the others; per-fold RMSE (φ̂ against φ), accuracy (class of
//! φ̂ against φ) and a confusion matrix, then the mean over folds.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::estimate::{classify, AnyParams, Dataset, PhaseModel};
use crate::work::Cancel;

/// Scores of one test set.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Root mean square of φ̂ − φ.
    #[serde(with = "crate::format::number::json_f64")]
    pub rmse: f64,
    /// Share of samples whose class is right, 0..1.
    #[serde(with = "crate::format::number::json_f64")]
    pub accuracy: f64,
    /// Samples tested.
    pub samples: usize,
    /// Counts by [true class][estimated class], classes −1, 0, +1 in that order.
    pub confusion: [[u64; 3]; 3],
}

impl Scores {
    /// Scores `model` on `data`.
    pub fn of(model: &dyn PhaseModel, data: &Dataset) -> Scores {
        let mut s = Scores {
            samples: data.len(),
            ..Scores::default()
        };
        let mut se = 0.0;
        let mut right = 0usize;
        for (x, y) in data.x.iter().zip(&data.y) {
            let p = model.predict(x);
            se += (p - y) * (p - y);
            let (c, t) = (model.class(x), classify(*y, crate::estimate::THETA));
            right += usize::from(c == t);
            s.confusion[(t + 1) as usize][(c + 1) as usize] += 1;
        }
        let n = data.len().max(1) as f64;
        s.rmse = (se / n).sqrt();
        s.accuracy = right as f64 / n;
        s
    }
}

/// One fold's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fold {
    /// RMSE on the fold's test block.
    #[serde(with = "crate::format::number::json_f64")]
    pub rmse: f64,
    /// Accuracy on the test block, 0..1.
    #[serde(with = "crate::format::number::json_f64")]
    pub accuracy: f64,
    /// Seconds spent fitting.
    #[serde(with = "crate::format::number::json_f64")]
    pub train_seconds: f64,
    /// Test samples.
    pub samples: usize,
    /// Confusion matrix of the test block.
    pub confusion: [[u64; 3]; 3],
}

/// Means over folds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mean {
    /// Mean RMSE.
    #[serde(with = "crate::format::number::json_f64")]
    pub rmse: f64,
    /// Mean accuracy, 0..1.
    #[serde(with = "crate::format::number::json_f64")]
    pub accuracy: f64,
    /// Mean fitting time, s.
    #[serde(with = "crate::format::number::json_f64")]
    pub train_seconds: f64,
}

/// A cross-validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CvReport {
    /// Estimator name.
    pub estimator: String,
    /// Samples in all.
    pub samples: usize,
    /// Per fold.
    pub folds: Vec<Fold>,
    /// Means over folds.
    pub mean: Mean,
    /// Confusion matrix summed over folds.
    pub confusion: [[u64; 3]; 3],
}

/// The test blocks: `k` contiguous blocks of (nearly) equal length.
pub fn blocks(n: usize, k: usize) -> Vec<std::ops::Range<usize>> {
    (0..k).map(|i| i * n / k..(i + 1) * n / k).collect()
}

/// Cross-validates `params` on `data` in `k` contiguous folds.
pub fn cross_validate(params: &AnyParams, data: &Dataset, k: usize) -> Result<CvReport> {
    cross_validate_predicting(params, data, k).map(|(r, _)| r)
}

/// [`cross_validate`], also returning every sample's out-of-fold φ̂ (the
/// prediction of the model that did not train on it), for indicators over
/// the estimate's course such as monotonicity.
pub fn cross_validate_predicting(
    params: &AnyParams,
    data: &Dataset,
    k: usize,
) -> Result<(CvReport, Vec<f64>)> {
    cross_validate_until(params, data, k, &Cancel::default(), &|_| {})
}

/// [`cross_validate_predicting`] until `cancel` is set: it is checked
/// before each fold and each epoch of a fold's training, so a cancelled
/// cross-validation ends within an epoch, with [`Error::Interrupted`].
/// `fold_done(i)` is called as fold `i` (1-based) ends.
pub fn cross_validate_until(
    params: &AnyParams,
    data: &Dataset,
    k: usize,
    cancel: &Cancel,
    fold_done: &dyn Fn(usize),
) -> Result<(CvReport, Vec<f64>)> {
    if k < 2 || data.len() < 2 * k {
        return Err(Error::Usage(format!(
            "{k} folds of {} samples: give at least 2 folds and 2 samples per fold",
            data.len()
        )));
    }
    let mut folds = Vec::with_capacity(k);
    let mut confusion = [[0u64; 3]; 3];
    let mut oof = vec![f64::NAN; data.len()];
    for (at, r) in blocks(data.len(), k).into_iter().enumerate() {
        cancel.check(|| format!("cross-validation before fold {} of {k}", at + 1))?;
        let train: Vec<usize> = (0..data.len()).filter(|i| !r.contains(i)).collect();
        let test: Vec<usize> = r.collect();
        let t0 = std::time::Instant::now();
        let model = params.fit_until(&data.select(&train), cancel)?;
        let train_seconds = t0.elapsed().as_secs_f64();
        for &i in &test {
            oof[i] = model.predict(&data.x[i]);
        }
        let s = Scores::of(&model, &data.select(&test));
        for (a, b) in confusion.iter_mut().zip(&s.confusion) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        folds.push(Fold {
            rmse: s.rmse,
            accuracy: s.accuracy,
            train_seconds,
            samples: s.samples,
            confusion: s.confusion,
        });
        fold_done(at + 1);
    }
    let m = |f: fn(&Fold) -> f64| folds.iter().map(f).sum::<f64>() / folds.len() as f64;
    let mean = Mean {
        rmse: m(|f| f.rmse),
        accuracy: m(|f| f.accuracy),
        train_seconds: m(|f| f.train_seconds),
    };
    let report = CvReport {
        estimator: params.kind().name().to_owned(),
        samples: data.len(),
        folds,
        mean,
        confusion,
    };
    Ok((report, oof))
}

/// Cross-validations of several subjects summarized as the reference does:
/// each subject's mean over folds, then the mean and standard deviation
/// (n − 1) of those over subjects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverSubjects {
    /// Estimator name.
    pub estimator: String,
    /// Per subject.
    pub subjects: Vec<CvReport>,
    /// Mean over subjects of the per-subject means.
    pub mean: Mean,
    /// Their sample standard deviation ([`crate::stats::MeanSd`]: NaN for
    /// one subject).
    pub sd: Mean,
}

impl OverSubjects {
    /// Summarizes per-subject reports of one estimator.
    pub fn new(subjects: Vec<CvReport>) -> OverSubjects {
        let stat = |f: fn(&Mean) -> f64| {
            let v: Vec<f64> = subjects.iter().map(|s| f(&s.mean)).collect();
            let m = crate::stats::MeanSd::of(&v);
            (m.mean, m.sd)
        };
        let (r, a, t) = (
            stat(|m| m.rmse),
            stat(|m| m.accuracy),
            stat(|m| m.train_seconds),
        );
        OverSubjects {
            estimator: subjects
                .first()
                .map(|s| s.estimator.clone())
                .unwrap_or_default(),
            subjects,
            mean: Mean {
                rmse: r.0,
                accuracy: a.0,
                train_seconds: t.0,
            },
            sd: Mean {
                rmse: r.1,
                accuracy: a.1,
                train_seconds: t.1,
            },
        }
    }
}
