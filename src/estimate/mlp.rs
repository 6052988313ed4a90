//! The MLP regression of the reference (6-8-6-3-1, tanh hidden layers,
//! trained with Levenberg–Marquardt as Matlab's `trainlm`), its data
//! division, what its training recorded, and the scaled network both MLPs
//! predict with, with its folded fast path.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::work::Cancel;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::lm::LmParams;
use super::net::Net;
use super::scale::MinMax;
use super::scg::ScgParams;
use super::train::{self, TrainReport, TrainingSet};
use super::{lm, net, scale, scg, Dataset, Estimator, PhaseModel, INPUTS};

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
    pub(super) fn outputs(&self, x: &[f64; INPUTS], out: &mut [f64; 8]) -> usize {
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
    pub(super) fn train(
        p: &MlpParams,
        data: &Dataset,
        targets: &[f64],
        outputs: usize,
        softmax: Option<&ScgParams>,
        cancel: &Cancel,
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
            None => lm::train_lm(&mut net, &d, &p.lm, p.threads, cancel),
            Some(scg) => {
                let threads = train::threads_or_cores(p.threads);
                scg::train_scg(&mut net, &d, scg, threads, cancel)
            }
        };
        if report.stop == train::Stop::Cancelled {
            return Err(Error::Interrupted(format!(
                "training, at epoch {}",
                report.epochs + 1
            )));
        }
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
        self.fit_timed_until(data, &Cancel::default())
    }

    fn fit_timed_until(
        &self,
        data: &Dataset,
        cancel: &Cancel,
    ) -> Result<(MlpModel, train::Timing)> {
        data.check("MLP regression", 20)?;
        ScaledNet::train(self, data, &data.y, 1, None, cancel).map(|(n, t)| (MlpModel(n), t))
    }
}

impl Estimator for MlpParams {
    type Model = MlpModel;
    fn fit_until(&self, data: &Dataset, cancel: &Cancel) -> Result<MlpModel> {
        self.fit_timed_until(data, cancel).map(|(m, _)| m)
    }
}

impl PhaseModel for MlpModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        let mut out = [0.0; 8];
        self.0.outputs(x, &mut out);
        out[0]
    }
}
