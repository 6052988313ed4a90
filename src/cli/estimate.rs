//! `exobench cv` and `exobench train`: phase estimators on trials of joint
//! angles and gait events.

use std::path::PathBuf;

use clap::ValueEnum;

use super::Outcome;

/// Trials for the estimators: pairs of joint angles and gait events.
#[derive(clap::Args)]
pub struct TrialArgs {
    /// Joint angles CSV (EUROBENCH jointAngles); repeat, one per trial
    /// (for `cv`, one per subject), in the order of --events.
    #[arg(long, required = true)]
    pub angles: Vec<PathBuf>,
    /// Gait events YAML of the same trial; φ comes from them.
    #[arg(long, required = true)]
    pub events: Vec<PathBuf>,
    /// Columns of the six sagittal angles, `input=column` pairs, e.g.
    /// `l_hip=l_hip_x,l_knee=l_knee_x` (inputs: l_hip, l_knee, l_ankle,
    /// r_hip, r_knee, r_ankle; default the standardized `*_y` names).
    #[arg(long, default_value = "")]
    pub columns: String,
    /// Interpolate the angles onto this rate first, Hz.
    #[arg(long)]
    pub resample: Option<f64>,
}

impl TrialArgs {
    /// The column map, and each trial loaded with its angles file.
    fn load(
        &self,
    ) -> anyhow::Result<(
        exobench::estimate::data::ColumnMap,
        Vec<(PathBuf, exobench::estimate::data::Loaded)>,
    )> {
        use exobench::estimate::data;
        let map = data::ColumnMap::parse(&self.columns)?;
        let trials = data::load_pairs(&self.angles, &self.events, &map, self.resample)?;
        Ok((map, trials))
    }
}

/// Estimators on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum EstimatorArg {
    /// Linear regression.
    Linear,
    /// MLP regression 6-8-6-3-1 (Levenberg–Marquardt).
    Mlp,
    /// MLP classifier 6-8-6-3-3 on one-hot targets (Levenberg–Marquardt).
    MlpClass,
    /// The same classifier with softmax and cross-entropy (scaled conjugate gradient).
    MlpSoftmax,
}

impl From<EstimatorArg> for exobench::estimate::Kind {
    fn from(e: EstimatorArg) -> Self {
        use exobench::estimate::Kind;
        match e {
            EstimatorArg::Linear => Kind::Linear,
            EstimatorArg::Mlp => Kind::Mlp,
            EstimatorArg::MlpClass => Kind::MlpClass,
            EstimatorArg::MlpSoftmax => Kind::MlpSoftmax,
        }
    }
}

/// Cross-validate a phase estimator on one trial's joint angles and gait
/// events (any lab's EUROBENCH pair): K contiguous folds of equal duration.
#[derive(clap::Args)]
pub struct CvArgs {
    #[command(flatten)]
    pub trials: TrialArgs,
    /// Which estimator.
    #[arg(long, value_enum)]
    pub estimator: EstimatorArg,
    /// Folds.
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Seed of the network initialization.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `exobench cv`.
pub fn cv(args: CvArgs) -> anyhow::Result<Outcome> {
    let CvArgs {
        trials,
        estimator,
        folds,
        seed,
        json,
    } = args;
    use exobench::estimate::{cv, AnyParams};
    let estimator = exobench::estimate::Kind::from(estimator);
    let params = AnyParams::defaults(estimator, seed);
    let mut reports = Vec::new();
    for (a, loaded) in trials.load()?.1 {
        let r = cv::cross_validate(&params, &loaded.data, folds)?;
        if !json {
            print_cv(&r, &a, loaded.unlabelled, folds);
        }
        reports.push(r);
    }
    if reports.len() == 1 {
        if json {
            println!("{}", serde_json::to_string(&reports[0])?);
        }
    } else {
        let o = cv::OverSubjects::new(reports);
        if json {
            println!("{}", serde_json::to_string(&o)?);
        } else {
            println!(
                "over {} subjects: rmse {:.4} ± {:.4}, accuracy {:.2} ± {:.2} %",
                o.subjects.len(),
                o.mean.rmse,
                o.sd.rmse,
                100.0 * o.mean.accuracy,
                100.0 * o.sd.accuracy
            );
        }
    }
    Ok(Outcome::Ok)
}

/// Train a phase estimator on one or more trials (pairs of joint angles
/// and gait events) and write a model file (JSON) the driver can load.
#[derive(clap::Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub trials: TrialArgs,
    /// Which estimator.
    #[arg(long, value_enum)]
    pub estimator: EstimatorArg,
    /// Seed of the network initialization.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The model file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// `exobench train`.
pub fn train(args: TrainArgs) -> anyhow::Result<Outcome> {
    let TrainArgs {
        trials,
        estimator,
        seed,
        out,
    } = args;
    use exobench::estimate::{cv::Scores, data, file::ModelFile, AnyParams};
    let (map, loaded) = trials.load()?;
    let all = data::concat(loaded.into_iter().map(|(_, l)| l));
    let estimator = exobench::estimate::Kind::from(estimator);
    let params = AnyParams::defaults(estimator, seed);
    let start = std::time::Instant::now();
    let model = params.fit(&all)?;
    let s = Scores::of(&model, &all);
    ModelFile::of_training(params, model, &map, &trials.angles, &trials.events).write(&out)?;
    println!(
        "{} trained on {} samples in {:.2} s (training data: rmse {:.4}, accuracy {:.2} %): {}",
        estimator.name(),
        all.len(),
        start.elapsed().as_secs_f64(),
        s.rmse,
        100.0 * s.accuracy,
        out.display()
    );
    Ok(Outcome::Ok)
}

/// One cross-validation as a table.
fn print_cv(
    r: &exobench::estimate::cv::CvReport,
    angles: &std::path::Path,
    unlabelled: usize,
    folds: usize,
) {
    println!(
        "{}: {} on {} samples ({unlabelled} unlabelled left out), {folds} contiguous folds",
        angles.display(),
        r.estimator,
        r.samples
    );
    println!("fold  samples   rmse    accuracy  train s");
    for (i, f) in r.folds.iter().enumerate() {
        println!(
            "{:>4}  {:>7}  {:.4}  {:>7.2} %  {:.3}",
            i + 1,
            f.samples,
            f.rmse,
            100.0 * f.accuracy,
            f.train_seconds
        );
    }
    println!(
        "mean           {:.4}  {:>7.2} %  {:.3}",
        r.mean.rmse,
        100.0 * r.mean.accuracy,
        r.mean.train_seconds
    );
    println!(
        "confusion (rows true −1/0/+1, columns estimated): {:?}",
        r.confusion
    );
}
