//! Phase estimators: the network's Jacobian, Levenberg–Marquardt, the
//! contract every estimator keeps, the threshold, cross-validation and
//! datasets from files.

use exobench::estimate::cv::{blocks, cross_validate, Scores};
use exobench::estimate::data::{load, ColumnMap};
use exobench::estimate::lm::{train_lm, LmParams};
use exobench::estimate::net::{Folded, Net};
use exobench::estimate::scale::MinMax;
use exobench::estimate::scg::{softmax, train_scg, ScgParams};
use exobench::estimate::train::{Stop, TrainingSet};
use exobench::estimate::{
    classify, AnyModel, AnyParams, Dataset, Division, Kind, PhaseModel, INPUTS, THETA,
};
use exobench::work::Cancel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::common::{tmp, write};

/// Gait-like data: a 1 Hz cycle, hip/knee/ankle curves per leg (the right
/// half a cycle later), noise; φ from a 60 % stance per foot.
fn gait(seconds: f64, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = (seconds * 100.0) as usize;
    let leg = |p: f64| {
        let w = std::f64::consts::TAU * p;
        [
            10.0 + 20.0 * w.cos(),
            5.0 + 30.0 * (w * 1.0 - 4.0).sin().max(0.0) + 8.0 * (2.2 * w).sin().powi(2),
            -5.0 + 10.0 * (w + 0.6).sin(),
        ]
    };
    let mut d = Dataset {
        rate_hz: 100.0,
        ..Dataset::default()
    };
    for i in 0..n {
        let p = (i as f64 / 100.0).fract();
        let (l, r) = (leg(p), leg((p + 0.5).fract()));
        let mut x = [l[0], l[1], l[2], r[0], r[1], r[2]];
        for v in &mut x {
            *v += rng.random_range(-1.0..1.0);
        }
        let left_down = p < 0.6;
        let right_down = !(0.1..0.5).contains(&p);
        d.x.push(x);
        d.y.push(match (left_down, right_down) {
            (true, false) => -1.0,
            (false, true) => 1.0,
            _ => 0.0,
        });
    }
    d
}

fn random_net(sizes: &[usize], seed: u64) -> Net {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Net {
        sizes: sizes.to_vec(),
        w: (0..Net::count(sizes))
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    for sizes in [vec![6, 8, 6, 3, 1], vec![6, 8, 6, 3, 3], vec![2, 1]] {
        let net = random_net(&sizes, 7);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let x: Vec<f64> = (0..sizes[0]).map(|_| rng.random_range(-1.0..1.0)).collect();
        let n = net.neurons();
        let mut act = vec![0.0; n];
        let mut delta = vec![0.0; n];
        let mut grad = vec![0.0; net.w.len()];
        net.forward(&x, &mut act);
        for k in 0..net.outputs() {
            net.gradient(&act, k, &mut delta, &mut grad);
            for (i, &g) in grad.iter().enumerate() {
                let h = 1e-6;
                let mut a = net.clone();
                a.w[i] += h;
                let mut b = net.clone();
                b.w[i] -= h;
                let (mut oa, mut ob) = (vec![0.0; net.outputs()], vec![0.0; net.outputs()]);
                a.eval(&x, &mut oa);
                b.eval(&x, &mut ob);
                let fd = (oa[k] - ob[k]) / (2.0 * h);
                assert!(
                    (fd - g).abs() < 1e-7 * (1.0 + fd.abs()),
                    "{sizes:?} output {k} weight {i}: backprop {g} vs {fd}"
                );
            }
        }
        // A weighted sum of the outputs (what a cross-entropy loss needs).
        let dout: Vec<f64> = (0..net.outputs()).map(|k| 0.5 - k as f64).collect();
        net.gradient_of(&act, &dout, &mut delta, &mut grad);
        let mut one = vec![0.0; net.w.len()];
        for (i, &g) in grad.iter().enumerate() {
            let mut sum = 0.0;
            for (k, d) in dout.iter().enumerate() {
                net.gradient(&act, k, &mut delta, &mut one);
                sum += d * one[i];
            }
            assert!(
                (sum - g).abs() < 1e-12 * (1.0 + g.abs()),
                "{sizes:?} weight {i}"
            );
        }
    }
}

#[test]
fn the_reference_shapes_evaluate_as_the_general_forward_pass() {
    for sizes in [vec![6, 8, 6, 3, 1], vec![6, 8, 6, 3, 3], vec![6, 5, 2]] {
        let net = random_net(&sizes, 13);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut act = vec![0.0; net.neurons()];
        let k = net.outputs();
        for _ in 0..200 {
            let x: Vec<f64> = (0..6).map(|_| rng.random_range(-1.5..1.5)).collect();
            let mut out = vec![0.0; k];
            net.eval(&x, &mut out);
            net.forward(&x, &mut act);
            for j in 0..k {
                assert_eq!(
                    out[j].to_bits(),
                    act[act.len() - k + j].to_bits(),
                    "{sizes:?}"
                );
            }
        }
        // Batched, in lanes, with a remainder: every activation the same
        // bits as one row at a time, whatever the rows' order.
        // Row 3 saturates every tanh (the clamp at ±20), row 7 is NaN.
        let rows = 23;
        let mut x: Vec<f64> = (0..rows * 6).map(|_| rng.random_range(-1.5..1.5)).collect();
        for v in &mut x[3 * 6..4 * 6] {
            *v *= 400.0;
        }
        x[7 * 6] = f64::NAN;
        let order: Vec<usize> = (0..rows).rev().collect();
        let n = net.neurons();
        let mut batched = vec![0.0; rows * n];
        net.forward_rows(&x, &order, &mut batched);
        for (c, &r) in order.iter().enumerate() {
            net.forward(&x[r * 6..(r + 1) * 6], &mut act);
            // A NaN as a NaN (its payload aside), every other value as bits.
            let bits = |v: &f64| if v.is_nan() { u64::MAX } else { v.to_bits() };
            let one: Vec<u64> = act.iter().map(bits).collect();
            let many: Vec<u64> = batched[c * n..(c + 1) * n].iter().map(bits).collect();
            assert_eq!(one, many, "{sizes:?}, row {r}");
            if r == 7 {
                assert!(act[n - 1].is_nan(), "a NaN input gives a NaN output");
            }
        }
    }
}

#[test]
fn folding_the_scaling_into_the_layers_keeps_the_outputs() {
    // Raw angles in degrees, as the driver passes them; the maps as mapminmax
    // gives them for these ranges.
    let input = MinMax {
        xmin: vec![-20.0, -5.0, -30.0, -20.0, 0.0, -30.0],
        xmax: vec![40.0, 70.0, 20.0, 40.0, 0.0, 20.0], // feature 4 constant
    };
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for k in [1usize, 3] {
        let net = random_net(&[6, 8, 6, 3, k], 17);
        let target = MinMax {
            xmin: vec![-1.0, 0.0, -0.5][..k].to_vec(),
            xmax: vec![1.0, 1.0, 2.0][..k].to_vec(),
        };
        let (mut gi, mut oi) = ([0.0; 6], [0.0; 6]);
        for j in 0..6 {
            (gi[j], oi[j]) = input.forward_affine(j);
        }
        let (go, oo): (Vec<f64>, Vec<f64>) = (0..k).map(|j| target.reverse_affine(j)).unzip();
        for _ in 0..300 {
            let x: [f64; 6] = std::array::from_fn(|_| rng.random_range(-40.0..80.0));
            let xs: Vec<f64> = (0..6).map(|j| input.apply(j, x[j])).collect();
            let mut y = vec![0.0; k];
            net.eval(&xs, &mut y);
            let folded: Vec<f64> = if k == 1 {
                Folded::<1>::new(&net, &gi, &oi, &[go[0]], &[oo[0]])
                    .expect("reference shape")
                    .eval(&x)
                    .to_vec()
            } else {
                Folded::<3>::new(
                    &net,
                    &gi,
                    &oi,
                    &go[..].try_into().unwrap(),
                    &oo[..].try_into().unwrap(),
                )
                .expect("reference shape")
                .eval(&x)
                .to_vec()
            };
            for j in 0..k {
                let want = target.reverse(j, y[j]);
                assert!(
                    (folded[j] - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "output {j} of 6-8-6-3-{k}: folded {} against {want}",
                    folded[j]
                );
            }
        }
    }
    assert!(Folded::<1>::new(
        &random_net(&[6, 5, 1], 1),
        &[1.0; 6],
        &[0.0; 6],
        &[1.0],
        &[0.0]
    )
    .is_none());
}

#[test]
fn own_exp_and_tanh_match_the_library_functions() {
    use exobench::estimate::net::{exp, tansig};
    let (mut worst_exp, mut worst_tanh) = (0f64, 0f64);
    for i in -140_000..=140_000 {
        let x = i as f64 * 0.005 + 1e-4;
        worst_exp = worst_exp.max(((exp(x) - x.exp()) / x.exp()).abs());
        let z = x / 10.0;
        worst_tanh = worst_tanh.max((tansig(z) - z.tanh()).abs());
    }
    assert!(worst_exp < 1e-15, "exp: relative error {worst_exp:e}");
    assert!(worst_tanh < 1e-15, "tanh: absolute error {worst_tanh:e}");
    assert_eq!(tansig(0.0), 0.0);
    assert_eq!(tansig(1e3), 1.0);
    assert_eq!(tansig(-1e3), -1.0);
}

#[test]
fn scaled_conjugate_gradient_learns_a_teachers_classes() {
    let sizes = [6, 5, 3];
    let teacher = random_net(&[6, 5, 3], 21);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 1500;
    let x: Vec<f64> = (0..n * 6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let argmax = |o: &[f64]| (0..3).fold(0, |b, k| if o[k] > o[b] { k } else { b });
    let mut t = vec![0.0; n * 3];
    for i in 0..n {
        let mut o = [0.0; 3];
        teacher.eval(&x[i * 6..(i + 1) * 6], &mut o);
        t[i * 3 + argmax(&o)] = 1.0;
    }
    let train: Vec<usize> = (0..1200).collect();
    let val: Vec<usize> = (1200..n).collect();
    let d = TrainingSet {
        x: &x,
        t: &t,
        train: &train,
        val: &val,
    };
    let mut student = Net::nguyen_widrow(&sizes, &mut ChaCha8Rng::seed_from_u64(4));
    let mut again = student.clone();
    let (r, _) = train_scg(
        &mut student,
        &d,
        &ScgParams::default(),
        2,
        &Cancel::default(),
    );
    // Thread count does not change the bits.
    let (r1, _) = train_scg(&mut again, &d, &ScgParams::default(), 1, &Cancel::default());
    assert_eq!(r, r1);
    assert_eq!(student, again);
    let ce = r.train_ce.unwrap();
    assert!(ce < 0.25 && ce < (3f64).ln(), "{r:?}");
    assert!(r.epochs > 10 && r.val_ce.is_some(), "{r:?}");
    let mut agree = 0;
    for i in 1200..n {
        let mut o = [0.0; 3];
        student.eval(&x[i * 6..(i + 1) * 6], &mut o);
        agree += usize::from(t[i * 3 + argmax(&o)] == 1.0);
        softmax(&mut o);
        assert!((o.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    assert!(
        agree as f64 / 300.0 > 0.9,
        "{agree} of 300 held-out classes"
    );
}

#[test]
fn levenberg_marquardt_recovers_a_known_network() {
    let sizes = [6, 4, 1];
    let teacher = random_net(&sizes, 11);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 300;
    let x: Vec<f64> = (0..n * 6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut t = vec![0.0; n];
    for i in 0..n {
        let mut o = [0.0];
        teacher.eval(&x[i * 6..(i + 1) * 6], &mut o);
        t[i] = o[0];
    }
    let var = {
        let m = t.iter().sum::<f64>() / n as f64;
        t.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n as f64
    };
    let train: Vec<usize> = (0..n).collect();
    let d = TrainingSet {
        x: &x,
        t: &t,
        train: &train,
        val: &[],
    };
    let mut student = Net::nguyen_widrow(&sizes, &mut ChaCha8Rng::seed_from_u64(2));
    let (r, _) = train_lm(
        &mut student,
        &d,
        &LmParams::default(),
        1,
        &Cancel::default(),
    );
    assert!(
        r.train_mse < 1e-10 * var,
        "mse {} of variance {var} after {} epochs ({:?})",
        r.train_mse,
        r.epochs,
        r.stop
    );
    // And it generalizes: new inputs, same function.
    for _ in 0..50 {
        let xi: Vec<f64> = (0..6).map(|_| rng.random_range(-0.9..0.9)).collect();
        let (mut a, mut b) = ([0.0], [0.0]);
        teacher.eval(&xi, &mut a);
        student.eval(&xi, &mut b);
        assert!(
            (a[0] - b[0]).abs() < 1e-3 * var.sqrt(),
            "{} vs {}",
            a[0],
            b[0]
        );
    }
}

#[test]
fn validation_stop_restores_the_best_weights() {
    // Noise only: the validation error cannot improve for long.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = 400;
    let x: Vec<f64> = (0..n * 6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let t: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let train: Vec<usize> = (0..300).collect();
    let val: Vec<usize> = (300..400).collect();
    let d = TrainingSet {
        x: &x,
        t: &t,
        train: &train,
        val: &val,
    };
    let mut net = Net::nguyen_widrow(&[6, 8, 6, 3, 1], &mut ChaCha8Rng::seed_from_u64(4));
    let p = LmParams::default();
    let (r, _) = train_lm(&mut net, &d, &p, 1, &Cancel::default());
    assert_eq!(r.stop, Stop::Validation, "{r:?}");
    assert!(r.epochs < p.epochs);
    // The returned weights are the best seen on validation: at most the
    // error of the initial weights.
    let init = Net::nguyen_widrow(&[6, 8, 6, 3, 1], &mut ChaCha8Rng::seed_from_u64(4));
    let val_err = |net: &Net| {
        val.iter()
            .map(|&i| {
                let mut o = [0.0];
                net.eval(&x[i * 6..(i + 1) * 6], &mut o);
                (t[i] - o[0]).powi(2)
            })
            .sum::<f64>()
            / val.len() as f64
    };
    assert!(val_err(&net) <= val_err(&init) + 1e-12);
    assert!((val_err(&net) - r.val_mse.unwrap()).abs() < 1e-12);
}

#[test]
fn threshold_classification_at_its_boundaries() {
    assert_eq!(THETA, 0.1);
    let eps = 1e-12;
    assert_eq!(classify(THETA, THETA), 0);
    assert_eq!(classify(THETA + eps, THETA), 1);
    assert_eq!(classify(-THETA, THETA), 0);
    assert_eq!(classify(-THETA - eps, THETA), -1);
    assert_eq!(classify(0.0, THETA), 0);
    assert_eq!(classify(1.0, THETA), 1);
    assert_eq!(classify(-1.0, THETA), -1);
}

/// Every estimator: defaults build, parameters and models survive serde,
/// fitting is deterministic under a seed, predictions are finite and
/// better than chance on gait-like data.
#[test]
fn every_estimator_keeps_the_contract() {
    let train = gait(20.0, 1);
    let test = gait(10.0, 2);
    for kind in [Kind::Linear, Kind::Mlp, Kind::MlpClass, Kind::MlpSoftmax] {
        let p = AnyParams::defaults(kind, 3);
        assert_eq!(p.kind(), kind);
        let text = serde_json::to_string(&p).unwrap();
        let back: AnyParams = serde_json::from_str(&text).unwrap();
        assert_eq!(back, p, "{text}");
        // Missing keys take their defaults.
        let minimal = match kind {
            Kind::MlpSoftmax => r#"{"estimator": "mlp-class", "output": "softmax"}"#.to_string(),
            _ => format!("{{\"estimator\": \"{}\"}}", kind.name()),
        };
        let minimal: AnyParams = serde_json::from_str(&minimal).unwrap();
        assert_eq!(minimal.kind(), kind);

        let m1 = p.fit(&train).unwrap();
        let m2 = p.fit(&train).unwrap();
        assert_eq!(m1, m2, "{kind:?} is not deterministic");
        let json = serde_json::to_string(&m1).unwrap();
        let m3: AnyModel = serde_json::from_str(&json).unwrap();
        for x in &test.x {
            let a = m1.predict(x);
            assert!(a.is_finite() && (-3.0..=3.0).contains(&a), "{kind:?}: {a}");
            assert_eq!(a.to_bits(), m3.predict(x).to_bits(), "{kind:?} after serde");
            assert_eq!(m1.class(x), m3.class(x));
        }
        let s = Scores::of(&m1, &test);
        assert!(s.accuracy > 0.6, "{kind:?}: accuracy {}", s.accuracy);
        assert!(s.rmse < 0.8, "{kind:?}: rmse {}", s.rmse);
        assert_eq!(s.confusion.iter().flatten().sum::<u64>(), test.len() as u64);
    }
    // Different seeds, different networks.
    let a = AnyParams::defaults(Kind::Mlp, 1).fit(&train).unwrap();
    let b = AnyParams::defaults(Kind::Mlp, 2).fit(&train).unwrap();
    assert_ne!(a, b);
}

#[test]
fn networks_beat_the_linear_fit_on_gait_like_data() {
    let data = gait(30.0, 4);
    let r = |k| {
        cross_validate(&AnyParams::defaults(k, 1), &data, 5)
            .unwrap()
            .mean
    };
    let (lin, mlp, cls) = (r(Kind::Linear), r(Kind::Mlp), r(Kind::MlpClass));
    assert!(mlp.rmse < lin.rmse, "mlp {mlp:?} linear {lin:?}");
    assert!(
        cls.accuracy > lin.accuracy,
        "classifier {cls:?} linear {lin:?}"
    );
}

#[test]
fn predicting_does_not_allocate() {
    let train = gait(20.0, 1);
    for kind in [Kind::Linear, Kind::Mlp, Kind::MlpClass, Kind::MlpSoftmax] {
        let m = AnyParams::defaults(kind, 1).fit(&train).unwrap();
        let x = train.x[17];
        let before = super::counting::allocs();
        let mut s = 0.0;
        for _ in 0..100 {
            s += m.predict(&x) + f64::from(m.class(&x));
        }
        assert_eq!(super::counting::allocs(), before, "{kind:?}");
        assert!(s.is_finite());
    }
}

#[test]
fn folds_are_contiguous_equal_blocks_and_divisions_partition() {
    let b = blocks(103, 5);
    assert_eq!(b.len(), 5);
    assert_eq!(b[0].start, 0);
    assert_eq!(b[4].end, 103);
    for w in b.windows(2) {
        assert_eq!(w[0].end, w[1].start);
    }
    assert!(b.iter().all(|r| r.len() == 20 || r.len() == 21));

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for div in [
        Division::default(),
        Division::Random {
            train: 0.7,
            val: 0.15,
        },
    ] {
        let [tr, va, te] = div.split(2500, 100.0, &mut rng);
        let mut all: Vec<usize> = tr.iter().chain(&va).chain(&te).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..2500).collect::<Vec<_>>(), "{div:?}");
        let share = tr.len() as f64 / 2500.0;
        assert!((share - 0.7).abs() < 0.01, "{div:?}: {share}");
    }
    // Blocks: 10 s at 100 Hz, the first 700 samples of each train.
    let [tr, va, _] = Division::default().split(6000, 100.0, &mut rng);
    assert_eq!(&tr[..3], &[0, 1, 2]);
    assert_eq!(va[0], 700);
    assert!(tr.contains(&1000) && !tr.contains(&700));
    // A short trial (2.5 s) is cut into five blocks, not validated on its end alone.
    let [tr, va, te] = Division::default().split(250, 100.0, &mut rng);
    assert_eq!(va[0], 35);
    assert!(tr.contains(&50) && te.contains(&249) && va.contains(&235));
}

#[test]
fn cross_validation_reports_every_fold() {
    let data = gait(30.0, 6);
    let r = cross_validate(&AnyParams::defaults(Kind::Linear, 1), &data, 5).unwrap();
    assert_eq!(r.folds.len(), 5);
    assert_eq!(r.samples, 3000);
    assert_eq!(r.folds.iter().map(|f| f.samples).sum::<usize>(), 3000);
    let mean = r.folds.iter().map(|f| f.rmse).sum::<f64>() / 5.0;
    assert!((mean - r.mean.rmse).abs() < 1e-12);
    assert_eq!(r.confusion.iter().flatten().sum::<u64>(), 3000);
    assert!(cross_validate(&AnyParams::defaults(Kind::Linear, 1), &data, 1).is_err());
}

#[test]
fn a_cancelled_cross_validation_ends_with_the_fold_in_training() {
    use exobench::estimate::cv::cross_validate_until;
    let data = gait(30.0, 6);
    let params = AnyParams::defaults(Kind::Linear, 1);
    let cancel = Cancel::default();
    let ended = std::sync::Mutex::new(Vec::new());
    // Cancelled as fold 2 ends (as a Ctrl-C while it trains would be seen).
    let r = cross_validate_until(&params, &data, 5, &cancel, &|i| {
        ended.lock().unwrap().push(i);
        if i == 2 {
            cancel.cancel();
        }
    });
    assert_eq!(*ended.lock().unwrap(), [1, 2]);
    let e = r.unwrap_err();
    assert_eq!(e.kind(), exobench::error::ErrorKind::Interrupted);
    assert_eq!(
        e.to_string(),
        "interrupted: cross-validation before fold 3 of 5"
    );
    // Not cancelled, it is cross_validate's report, fold by fold.
    let ended = std::sync::Mutex::new(Vec::new());
    let (r, _) = cross_validate_until(&params, &data, 5, &Cancel::default(), &|i| {
        ended.lock().unwrap().push(i)
    })
    .unwrap();
    assert_eq!(*ended.lock().unwrap(), [1, 2, 3, 4, 5]);
    let untimed = |r: &exobench::estimate::cv::CvReport| {
        let f: Vec<_> = r
            .folds
            .iter()
            .map(|f| (f.rmse, f.accuracy, f.samples))
            .collect();
        (f, r.confusion)
    };
    assert_eq!(
        untimed(&r),
        untimed(&cross_validate(&params, &data, 5).unwrap())
    );
    // An iterative training cancelled gives no model, whichever trainer.
    let cancelled = Cancel::default();
    cancelled.cancel();
    for kind in [Kind::Mlp, Kind::MlpClass, Kind::MlpSoftmax] {
        let e = AnyParams::defaults(kind, 1)
            .fit_until(&data, &cancelled)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "interrupted: training, at epoch 1",
            "{kind:?}"
        );
    }
}

#[test]
fn datasets_take_labels_from_gait_events_and_name_bad_columns() {
    let dir = tmp();
    // 3 s at 100 Hz; left down 0.0–0.8 and 1.0–1.8, right down 0.5–1.3 and 1.5–2.3.
    let mut csv = String::from("time;a1;a2;a3;a4;a5;a6\n");
    for i in 0..300 {
        let t = i as f64 / 100.0;
        csv.push_str(&format!("{t};{};1;2;3;4;5\n", t * 10.0));
    }
    let angles = write(dir.path(), "jointAngles.csv", &csv);
    let events = write(
        dir.path(),
        "gaitEvents.yaml",
        "l_heel_strike: [0.0, 1.0]\nl_toe_off: [0.8, 1.8]\nr_heel_strike: [0.5, 1.5]\nr_toe_off: [1.3, 2.3]\n",
    );
    let map =
        ColumnMap::parse("l_hip=a1,l_knee=a2,l_ankle=a3,r_hip=a4,r_knee=a5,r_ankle=a6").unwrap();
    let l = load(&angles, &events, &map, None).unwrap();
    let phi_at = |t: f64| {
        l.data
            .x
            .iter()
            .position(|x| (x[0] - t * 10.0).abs() < 1e-9)
            .map(|i| l.data.y[i])
    };
    assert_eq!(phi_at(0.6), Some(0.0)); // both
    assert_eq!(phi_at(0.9), Some(1.0)); // right only
    assert_eq!(phi_at(1.1), Some(0.0));
    assert_eq!(phi_at(1.4), Some(-1.0)); // left only
    assert_eq!(phi_at(1.6), Some(0.0));
    // Before the right foot's first event, after the left's last: unknown, left out.
    assert_eq!(phi_at(0.2), None);
    assert!(l
        .data
        .x
        .iter()
        .all(|x| (5.0 - 1e-9..=18.0 + 1e-9).contains(&x[0])));
    assert!(l.unlabelled > 0);
    assert_eq!(l.data.len() + l.unlabelled, 300);
    // Resampled at 50 Hz: half the samples.
    let r = load(&angles, &events, &map, Some(50.0)).unwrap();
    assert_eq!(r.data.len() + r.unlabelled, 150);

    let e = load(&angles, &events, &ColumnMap::default(), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("jointAngles.csv") && e.contains("l_hip_y") && e.contains("a1"),
        "{e}"
    );
    let e = ColumnMap::parse("hip=a1").unwrap_err().to_string();
    assert!(e.contains("hip") && e.contains("l_hip"), "{e}");
    let _ = INPUTS;
}

/// A model must not depend on the machine's core count: the same seed gives
/// the same network whatever the number of training threads.
#[test]
fn training_gives_the_same_bits_on_any_number_of_threads() {
    use exobench::estimate::MlpParams;
    let data = gait(60.0, 3);
    let fit = |threads| {
        AnyParams::Mlp(MlpParams {
            threads,
            ..MlpParams::default()
        })
        .fit(&data)
        .unwrap()
    };
    let one = fit(1);
    assert_eq!(one, fit(2), "1 and 2 threads");
    assert_eq!(one, fit(3), "1 and 3 threads");
}
