//! Gait-phase estimators: φ from the six sagittal joint angles.
//!
//! Read first: this file (the shared shape), then [`net`] (the network and
//! its Levenberg–Marquardt training), then [`cv`] (cross-validation).
//!
//! Every estimator has one shape: a serde `Params` with documented defaults
//! that implements [`Estimator`] (`params.fit(&data) -> Result<Model>`), and
//! a `Model` that implements [`PhaseModel`] (`predict(&x)`, φ̂ for one
//! sample of angles). The three of the reference:
//! - [`LinearParams`]: least squares of φ on the 6 angles plus a bias (faer QR);
//! - [`MlpParams`]: the 6-8-6-3-1 regression network, trained with LM;
//! - [`ClassifierParams`]: the same hidden layers with 3 outputs (left
//!   single, double, right single stance) on one-hot targets, trained with
//!   LM as the reference did, or (`output: softmax`, `--estimator
//!   mlp-softmax`) with softmax and cross-entropy by scaled conjugate
//!   gradient ([`scg`]), as Matlab's `patternnet`.
//!
//! A regression's φ̂ is classified by the threshold θ = 0.1 ([`classify`]);
//! the classifier's class is mapped back to φ ∈ {−1, 0, 1} for its RMSE.

pub mod cv;
pub mod data;
pub mod file;
pub mod lm;
pub mod net;
pub mod online;
pub mod scale;
pub mod scg;
pub mod train;

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

use crate::error::{Error, Result};
use lm::LmParams;
use net::Net;
use scale::MinMax;
use scg::ScgParams;
use train::{TrainReport, TrainingSet};

/// Joint angles per sample: l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle.
pub const INPUTS: usize = 6;

/// The reference's threshold θ between single and double stance.
pub const THETA: f64 = 0.1;

/// Samples to learn from or to test on.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    /// Joint angles, deg, in [`INPUTS`] order.
    pub x: Vec<[f64; INPUTS]>,
    /// Ground-truth φ ∈ {−1, 0, 1}.
    pub y: Vec<f64>,
    /// Sampling rate, Hz (for durations).
    pub rate_hz: f64,
}

impl Dataset {
    /// Samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// The samples at `idx`, in that order.
    pub fn select(&self, idx: &[usize]) -> Dataset {
        Dataset {
            x: idx.iter().map(|&i| self.x[i]).collect(),
            y: idx.iter().map(|&i| self.y[i]).collect(),
            rate_hz: self.rate_hz,
        }
    }

    /// A short digest of the samples (SHA-256 of their bytes), for model metadata.
    pub fn hash(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        for (x, y) in self.x.iter().zip(&self.y) {
            for v in x {
                h.update(v.to_le_bytes());
            }
            h.update(y.to_le_bytes());
        }
        h.finalize()
            .iter()
            .take(16)
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    fn check(&self, what: &str, min: usize) -> Result<()> {
        if self.len() < min || self.x.len() != self.y.len() {
            return Err(Error::Data(format!(
                "{what} needs at least {min} samples with angles and φ; got {} angles and {} labels",
                self.x.len(),
                self.y.len()
            )));
        }
        if let Some(i) = (0..self.len())
            .find(|&i| !self.y[i].is_finite() || self.x[i].iter().any(|v| !v.is_finite()))
        {
            return Err(Error::Data(format!(
                "{what}: sample {i} is not finite ({:?}, φ {})",
                self.x[i], self.y[i]
            )));
        }
        Ok(())
    }
}

/// Class of a regression output: +1 above θ, −1 below −θ, 0 between
/// (θ itself is double stance).
pub fn classify(phi: f64, theta: f64) -> i8 {
    if phi > theta {
        1
    } else if phi < -theta {
        -1
    } else {
        0
    }
}

/// A trained estimator.
pub trait PhaseModel: Send + Sync {
    /// φ̂ for one sample of angles (deg).
    fn predict(&self, x: &[f64; INPUTS]) -> f64;
    /// The stance class for one sample: −1, 0 or +1.
    fn class(&self, x: &[f64; INPUTS]) -> i8 {
        classify(self.predict(x), THETA)
    }
}

/// Parameters that can fit a model.
pub trait Estimator {
    /// What fitting produces.
    type Model: PhaseModel + Serialize + for<'de> Deserialize<'de> + Clone;
    /// Fits a model to `data`.
    fn fit(&self, data: &Dataset) -> Result<Self::Model>;
}

/// Linear regression settings (none needed: least squares has one answer).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinearParams {}

/// φ̂ = b + Σ wᵢ xᵢ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearModel {
    /// One weight per angle.
    pub w: [f64; INPUTS],
    /// Bias.
    pub b: f64,
}

impl Estimator for LinearParams {
    type Model = LinearModel;
    fn fit(&self, data: &Dataset) -> Result<LinearModel> {
        data.check("linear regression", INPUTS + 1)?;
        let n = data.len();
        let a = Mat::<f64>::from_fn(
            n,
            INPUTS + 1,
            |i, j| {
                if j < INPUTS {
                    data.x[i][j]
                } else {
                    1.0
                }
            },
        );
        let y = Mat::<f64>::from_fn(n, 1, |i, _| data.y[i]);
        let sol = a.col_piv_qr().solve_lstsq(&y);
        let mut w = [0.0; INPUTS];
        for (j, v) in w.iter_mut().enumerate() {
            *v = sol[(j, 0)];
        }
        Ok(LinearModel {
            w,
            b: sol[(INPUTS, 0)],
        })
    }
}

impl PhaseModel for LinearModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        self.b + self.w.iter().zip(x).map(|(w, x)| w * x).sum::<f64>()
    }
}

/// How the fitting data is divided into training, validation and (held
/// out, only reported) test samples, as Matlab's `divideParam`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Division {
    /// Matlab's `dividerand`: samples drawn at random in these proportions.
    Random {
        /// Training share (0.70).
        train: f64,
        /// Validation share (0.15); the rest is test.
        val: f64,
    },
    /// Contiguous blocks: the data is cut into blocks of `block_s` seconds,
    /// and each block's first share trains, the next validates, the last
    /// is test. The default for time series: at 100 Hz neighbouring samples
    /// are nearly equal, so a random split puts a near copy of every
    /// validation sample in the training set, the validation error follows
    /// the training error, and early stopping no longer guards against
    /// overfitting; blocks keep validation a few strides away from training.
    /// Data shorter than five blocks is cut into five.
    Blocks {
        /// Block length, s (10).
        block_s: f64,
        /// Training share (0.70).
        train: f64,
        /// Validation share (0.15); the rest is test.
        val: f64,
    },
}

impl Default for Division {
    fn default() -> Self {
        Division::Blocks {
            block_s: 10.0,
            train: 0.70,
            val: 0.15,
        }
    }
}

impl Division {
    /// Training, validation and test indices of `n` samples at `rate_hz`.
    pub fn split(&self, n: usize, rate_hz: f64, rng: &mut ChaCha8Rng) -> [Vec<usize>; 3] {
        let mut out = [Vec::new(), Vec::new(), Vec::new()];
        match *self {
            Division::Random { train, val } => {
                use rand::seq::SliceRandom;
                let mut idx: Vec<usize> = (0..n).collect();
                idx.shuffle(rng);
                let nt = (train * n as f64).round() as usize;
                let nv = (val * n as f64).round() as usize;
                out[0] = idx[..nt.min(n)].to_vec();
                out[1] = idx[nt.min(n)..(nt + nv).min(n)].to_vec();
                out[2] = idx[(nt + nv).min(n)..].to_vec();
                for o in &mut out {
                    o.sort_unstable();
                }
            }
            Division::Blocks {
                block_s,
                train,
                val,
            } => {
                // A trial shorter than five blocks gets five: one block
                // would validate on the trial's last stride alone.
                let block = ((block_s * rate_hz).round() as usize)
                    .min(n.div_ceil(5))
                    .max(1);
                let mut start = 0;
                while start < n {
                    let len = block.min(n - start);
                    let nt = (train * len as f64).round() as usize;
                    let nv = (val * len as f64).round() as usize;
                    for i in 0..len {
                        let k = if i < nt {
                            0
                        } else if i < nt + nv {
                            1
                        } else {
                            2
                        };
                        out[k].push(start + i);
                    }
                    start += len;
                }
            }
        }
        out
    }
}

/// What fitting a network recorded, kept in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Digest of the fitting data ([`Dataset::hash`]).
    pub data_hash: String,
    /// Samples fitted (training + validation + test).
    pub samples: usize,
    /// Seed of the initialization and division.
    pub seed: u64,
    /// The LM run.
    pub report: TrainReport,
    /// Mean squared error on the held-out test share (scaled targets).
    pub test_mse: Option<f64>,
}

/// MLP regression settings; defaults are the reference's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpParams {
    /// Hidden layer sizes (8, 6, 3).
    pub hidden: Vec<usize>,
    /// Levenberg–Marquardt settings (Matlab's `trainlm` defaults).
    pub lm: LmParams,
    /// Training / validation / test division (contiguous blocks).
    pub division: Division,
    /// Seed of the Nguyen–Widrow initialization and of a random division (1).
    pub seed: u64,
    /// Threads for JᵀJ (0: all cores).
    pub threads: usize,
}

impl Default for MlpParams {
    fn default() -> Self {
        MlpParams {
            hidden: vec![8, 6, 3],
            lm: LmParams::default(),
            division: Division::default(),
            seed: 1,
            threads: 0,
        }
    }
}

/// A network with its input and target scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaledNet {
    /// The network, on scaled inputs and targets.
    pub net: Net,
    /// Input scaling (mapminmax).
    pub input: MinMax,
    /// Target scaling (mapminmax).
    pub target: MinMax,
    /// How it was trained.
    pub training: Training,
    /// The prediction path, derived from the fields above on first use.
    #[serde(skip)]
    fast: FastPath,
}

/// The reference shapes with their scaling folded in ([`net::Folded`]),
/// built on the first prediction (inline, so without allocating): the
/// per-sample path then has no divisions and no scaling loops. A cache of
/// the other fields, so it takes no part in comparisons.
#[derive(Debug, Clone, Default)]
struct FastPath(OnceLock<Fast>);

// Inline rather than boxed: a box would allocate in the driver's first tick.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Fast {
    One(net::Folded<1>),
    Three(net::Folded<3>),
    General,
}

impl PartialEq for FastPath {
    fn eq(&self, _: &FastPath) -> bool {
        true
    }
}

impl ScaledNet {
    /// The network with its scaling, as trained or read from a file.
    pub fn new(net: Net, input: MinMax, target: MinMax, training: Training) -> ScaledNet {
        ScaledNet {
            net,
            input,
            target,
            training,
            fast: FastPath::default(),
        }
    }

    fn fold<const K: usize>(&self) -> Option<net::Folded<K>> {
        if self.input.xmin.len() != INPUTS || self.target.xmin.len() != K {
            return None;
        }
        let (mut gi, mut oi) = ([0.0; INPUTS], [0.0; INPUTS]);
        for j in 0..INPUTS {
            (gi[j], oi[j]) = self.input.forward_affine(j);
        }
        let (mut go, mut oo) = ([0.0; K], [0.0; K]);
        for k in 0..K {
            (go[k], oo[k]) = self.target.reverse_affine(k);
        }
        net::Folded::new(&self.net, &gi, &oi, &go, &oo)
    }

    fn fast(&self) -> &Fast {
        self.fast.0.get_or_init(|| {
            if let Some(f) = self.fold::<1>() {
                Fast::One(f)
            } else if let Some(f) = self.fold::<3>() {
                Fast::Three(f)
            } else {
                Fast::General
            }
        })
    }

    /// Outputs in target units for one sample, without allocating (up to 8
    /// outputs) once the first call has built the fast path.
    fn outputs(&self, x: &[f64; INPUTS], out: &mut [f64; 8]) -> usize {
        match self.fast() {
            Fast::One(f) => {
                out[..1].copy_from_slice(&f.eval(x));
                return 1;
            }
            Fast::Three(f) => {
                out[..3].copy_from_slice(&f.eval(x));
                return 3;
            }
            Fast::General => {}
        }
        let mut xs = [0.0; INPUTS];
        for j in 0..INPUTS {
            xs[j] = self.input.apply(j, x[j]);
        }
        let k = self.net.outputs().min(8);
        self.net.eval(&xs, out);
        for (j, o) in out.iter_mut().enumerate().take(k) {
            *o = self.target.reverse(j, *o);
        }
        k
    }

    /// Trains on `targets` (`outputs` per sample): LM on scaled targets, or
    /// with `softmax` SCG on cross-entropy (one-hot targets, unscaled).
    fn train(
        p: &MlpParams,
        data: &Dataset,
        targets: &[f64],
        outputs: usize,
        softmax: Option<&ScgParams>,
    ) -> Result<(ScaledNet, train::Timing)> {
        if p.hidden.is_empty() || p.hidden.contains(&0) || p.hidden.len() > 12 {
            return Err(Error::Usage(format!(
                "hidden layers {:?}: give 1 to 12 layers of at least one neuron",
                p.hidden
            )));
        }
        let n = data.len();
        let mut sizes = vec![INPUTS];
        sizes.extend(&p.hidden);
        sizes.push(outputs);
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let [tr, va, te] = p.division.split(n, data.rate_hz, &mut rng);
        // Fewer equations than weights: LM would only interpolate.
        if tr.len() * outputs < Net::count(&sizes) {
            return Err(Error::Data(format!(
                "{} training samples for {} weights: too few",
                tr.len(),
                Net::count(&sizes)
            )));
        }
        let input = MinMax::fit(INPUTS, tr.iter().map(|&i| &data.x[i][..]));
        let target = if softmax.is_some() {
            MinMax::identity(outputs)
        } else {
            MinMax::fit(
                outputs,
                tr.iter().map(|&i| &targets[i * outputs..(i + 1) * outputs]),
            )
        };
        let xs: Vec<f64> = data
            .x
            .iter()
            .flat_map(|x| (0..INPUTS).map(|j| input.apply(j, x[j])))
            .collect();
        let ts: Vec<f64> = targets
            .chunks(outputs)
            .flat_map(|t| (0..outputs).map(|j| target.apply(j, t[j])))
            .collect();
        let mut net = Net::nguyen_widrow(&sizes, &mut rng);
        let d = TrainingSet {
            x: &xs,
            t: &ts,
            train: &tr,
            val: &va,
        };
        let (report, timing) = match softmax {
            None => lm::train_lm(&mut net, &d, &p.lm, p.threads),
            Some(scg) => scg::train_scg(&mut net, &d, scg, train::threads_or_cores(p.threads)),
        };
        let test_mse = if te.is_empty() {
            None
        } else {
            let mut act = vec![0.0; net.neurons()];
            let nn = net.neurons();
            let mut s = 0.0;
            for &r in &te {
                net.forward(&xs[r * INPUTS..(r + 1) * INPUTS], &mut act);
                let out = &mut act[nn - outputs..];
                if softmax.is_some() {
                    scg::softmax(out);
                }
                for k in 0..outputs {
                    let e = ts[r * outputs + k] - out[k];
                    s += e * e;
                }
            }
            Some(s / (te.len() * outputs) as f64)
        };
        Ok((
            ScaledNet::new(
                net,
                input,
                target,
                Training {
                    data_hash: data.hash(),
                    samples: n,
                    seed: p.seed,
                    report,
                    test_mse,
                },
            ),
            timing,
        ))
    }
}

/// The trained regression network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpModel(pub ScaledNet);

/// `net` on scaled values as a plain network on raw ones: angles in degrees
/// in, φ out (see [`net::Net::with_affine`]).
pub fn raw_net(net: &net::Net, input: &scale::MinMax, target: &scale::MinMax) -> Option<net::Net> {
    let (ni, no) = (input.xmin.len(), target.xmin.len());
    let (gi, oi): (Vec<f64>, Vec<f64>) = (0..ni).map(|j| input.forward_affine(j)).unzip();
    let (go, oo): (Vec<f64>, Vec<f64>) = (0..no).map(|k| target.reverse_affine(k)).unzip();
    net.with_affine(&gi, &oi, &go, &oo)
}

impl MlpModel {
    /// The network with its scaling folded in, for a device that runs the
    /// estimator itself.
    pub fn raw_net(&self) -> Option<net::Net> {
        raw_net(&self.0.net, &self.0.input, &self.0.target)
    }
}

impl MlpParams {
    /// [`Estimator::fit`], with where the time went.
    pub fn fit_timed(&self, data: &Dataset) -> Result<(MlpModel, train::Timing)> {
        data.check("MLP regression", 20)?;
        ScaledNet::train(self, data, &data.y, 1, None).map(|(n, t)| (MlpModel(n), t))
    }
}

impl Estimator for MlpParams {
    type Model = MlpModel;
    fn fit(&self, data: &Dataset) -> Result<MlpModel> {
        self.fit_timed(data).map(|(m, _)| m)
    }
}

impl PhaseModel for MlpModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        let mut out = [0.0; 8];
        self.0.outputs(x, &mut out);
        out[0]
    }
}

/// How the classifier's outputs are trained.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClassOutput {
    /// Linear outputs fitted to one-hot targets (scaled to [−1, 1]) by LM:
    /// the reference's classifier, the default.
    #[default]
    OneHotLm,
    /// Softmax outputs and cross-entropy, by scaled conjugate gradient:
    /// Matlab `patternnet`'s choice.
    Softmax,
}

/// MLP classifier settings: the regression's, with 3 outputs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClassifierParams {
    /// Network, division and LM settings (3 outputs are added to `hidden`).
    pub mlp: MlpParams,
    /// One-hot targets by LM (default) or softmax with cross-entropy.
    pub output: ClassOutput,
    /// Scaled conjugate gradient settings, for `output: softmax`
    /// (Matlab's `trainscg` defaults).
    pub scg: ScgParams,
}

/// The trained classifier: outputs scored per class (left single, double,
/// right single stance); the largest wins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassifierModel(pub ScaledNet);

/// φ of each class index.
const CLASS_PHI: [f64; 3] = [-1.0, 0.0, 1.0];

impl Estimator for ClassifierParams {
    type Model = ClassifierModel;
    fn fit(&self, data: &Dataset) -> Result<ClassifierModel> {
        data.check("MLP classifier", 20)?;
        let mut t = vec![0.0; data.len() * 3];
        for (i, y) in data.y.iter().enumerate() {
            let c = (classify(*y, THETA) + 1) as usize;
            t[i * 3 + c] = 1.0;
        }
        for c in 0..3 {
            if !(0..data.len()).any(|i| t[i * 3 + c] == 1.0) {
                return Err(Error::Data(format!(
                    "MLP classifier: no sample of class φ = {} in the data",
                    CLASS_PHI[c]
                )));
            }
        }
        let softmax = (self.output == ClassOutput::Softmax).then_some(&self.scg);
        ScaledNet::train(&self.mlp, data, &t, 3, softmax).map(|(n, _)| ClassifierModel(n))
    }
}

impl PhaseModel for ClassifierModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        CLASS_PHI[(self.class(x) + 1) as usize]
    }
    fn class(&self, x: &[f64; INPUTS]) -> i8 {
        let mut out = [0.0; 8];
        self.0.outputs(x, &mut out);
        let mut best = 0;
        for c in 1..3 {
            if out[c] > out[best] {
                best = c;
            }
        }
        best as i8 - 1
    }
}

/// The estimators by name (protocol data: [`crate::config::protocol::EstimatorKind`]).
pub use crate::config::protocol::EstimatorKind as Kind;

/// Any estimator's parameters, for files and the command line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "estimator", rename_all = "kebab-case")]
pub enum AnyParams {
    /// Linear regression.
    Linear(LinearParams),
    /// MLP regression.
    Mlp(MlpParams),
    /// MLP classifier.
    MlpClass(ClassifierParams),
}

impl AnyParams {
    /// The defaults of `kind`, with `seed` where it applies.
    pub fn defaults(kind: Kind, seed: u64) -> AnyParams {
        match kind {
            Kind::Linear => AnyParams::Linear(LinearParams::default()),
            Kind::Mlp => AnyParams::Mlp(MlpParams {
                seed,
                ..MlpParams::default()
            }),
            Kind::MlpClass | Kind::MlpSoftmax => AnyParams::MlpClass(ClassifierParams {
                mlp: MlpParams {
                    seed,
                    ..MlpParams::default()
                },
                output: if kind == Kind::MlpSoftmax {
                    ClassOutput::Softmax
                } else {
                    ClassOutput::OneHotLm
                },
                scg: ScgParams::default(),
            }),
        }
    }

    /// The same with `threads` training threads (0: all cores; the model
    /// does not depend on it).
    pub fn with_threads(mut self, threads: usize) -> AnyParams {
        match &mut self {
            AnyParams::Linear(_) => {}
            AnyParams::Mlp(p) => p.threads = threads,
            AnyParams::MlpClass(p) => p.mlp.threads = threads,
        }
        self
    }

    /// Which estimator.
    pub fn kind(&self) -> Kind {
        match self {
            AnyParams::Linear(_) => Kind::Linear,
            AnyParams::Mlp(_) => Kind::Mlp,
            AnyParams::MlpClass(p) => match p.output {
                ClassOutput::OneHotLm => Kind::MlpClass,
                ClassOutput::Softmax => Kind::MlpSoftmax,
            },
        }
    }

    /// Fits the estimator.
    pub fn fit(&self, data: &Dataset) -> Result<AnyModel> {
        Ok(match self {
            AnyParams::Linear(p) => AnyModel::Linear(p.fit(data)?),
            AnyParams::Mlp(p) => AnyModel::Mlp(p.fit(data)?),
            AnyParams::MlpClass(p) => AnyModel::MlpClass(p.fit(data)?),
        })
    }
}

/// Any trained model, as stored in a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "estimator", rename_all = "kebab-case")]
pub enum AnyModel {
    /// Linear regression.
    Linear(LinearModel),
    /// MLP regression.
    Mlp(MlpModel),
    /// MLP classifier.
    MlpClass(ClassifierModel),
}

impl PhaseModel for AnyModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        match self {
            AnyModel::Linear(m) => m.predict(x),
            AnyModel::Mlp(m) => m.predict(x),
            AnyModel::MlpClass(m) => m.predict(x),
        }
    }
    fn class(&self, x: &[f64; INPUTS]) -> i8 {
        match self {
            AnyModel::Linear(m) => m.class(x),
            AnyModel::Mlp(m) => m.class(x),
            AnyModel::MlpClass(m) => m.class(x),
        }
    }
}

/// φ̂ for the driver from a trained model (e.g. read from a model file):
/// the frame's angles in degrees through [`PhaseModel::predict`], limited
/// to [−1, 1]. Allocation-free: the models predict on the stack.
#[derive(Debug, Clone)]
pub struct ModelPhaseSource(pub AnyModel);

impl crate::tick::PhaseSource for ModelPhaseSource {
    fn estimate(&mut self, frame: &crate::device::SensorFrame) -> f64 {
        let x: [f64; INPUTS] = std::array::from_fn(|j| frame.q[j].to_degrees());
        self.0.predict(&x).clamp(-1.0, 1.0)
    }
    fn network(&self) -> Option<(u64, crate::tick::Weights)> {
        match &self.0 {
            AnyModel::Mlp(m) => m.raw_net().map(|n| (1, n.into())),
            _ => None,
        }
    }
}
