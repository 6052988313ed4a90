//! Plausibility of the virtual subjects: normal gait bands, alternation,
//! speed laws, insole phase quality.

use exobench::config::testbed::{Population, SimTestbed};
use exobench::phase::InsolePhase;
use exobench::sim::insoles::Insoles;
use exobench::sim::subject::cohort;
use exobench::sim::walker::Walker;
use std::path::PathBuf;

fn sim() -> (SimTestbed, exobench::config::testbed::Testbed) {
    SimTestbed::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker_sim.yaml"),
    )
    .unwrap()
}

const DT: f64 = 0.001;

struct Walk {
    angles: Vec<[f64; 6]>,
    contact: Vec<[bool; 2]>,
    left_phase: Vec<f64>,
    fsr: Vec<[f64; 8]>,
}

fn walk(subject: u32, v: f64, seconds: f64) -> Walk {
    walk_with(&sim().0.population, subject, v, seconds)
}

fn walk_with(pop: &Population, subject: u32, v: f64, seconds: f64) -> Walk {
    let (s, t) = sim();
    let subj = &cohort(pop, s.seed, subject, s.sensors.fsr_gain_sd)[subject as usize - 1];
    let mut w = Walker::new(subj, pop, 1);
    let mut ins = Insoles::new(subj.fsr_gain, s.sensors, t.insoles.max_force_n, 7);
    let mut out = Walk {
        angles: vec![],
        contact: vec![],
        left_phase: vec![],
        fsr: vec![],
    };
    for _ in 0..(seconds / DT) as usize {
        let h = w.step(DT, v);
        let mut a = [0.0; 6];
        for (k, x) in a.iter_mut().enumerate() {
            *x = h.q[k].to_degrees();
        }
        out.angles.push(a);
        out.contact.push(h.contact);
        out.left_phase.push(h.cycle_phase[0]);
        out.fsr.push(ins.step(&h, DT));
    }
    out
}

fn strikes(c: &[[bool; 2]], foot: usize) -> Vec<usize> {
    (1..c.len())
        .filter(|&i| c[i][foot] && !c[i - 1][foot])
        .collect()
}

#[test]
fn the_cohort_is_distinct_and_deterministic() {
    let (s, _) = sim();
    let a = cohort(&s.population, s.seed, 15, s.sensors.fsr_gain_sd);
    let b = cohort(&s.population, s.seed, 3, s.sensors.fsr_gain_sd);
    assert_eq!(
        a[..3],
        b[..],
        "a subject does not depend on the cohort size"
    );
    let mean = a.iter().map(|x| x.height_m).sum::<f64>() / 15.0;
    assert!((mean - 1.76).abs() < 0.03, "{mean}");
    for i in 0..15 {
        for j in 0..i {
            assert_ne!(a[i].height_m, a[j].height_m);
        }
        assert!(a[i].mass_kg > 45.0 && a[i].mass_kg < 110.0);
    }
}

#[test]
fn joint_angles_stay_in_normal_gait_bands() {
    let w = walk(1, 3.5 / 3.6, 20.0);
    let range = |k: usize| {
        let v: Vec<f64> = w.angles.iter().map(|a| a[k]).collect();
        (
            v.iter().cloned().fold(f64::MAX, f64::min),
            v.iter().cloned().fold(f64::MIN, f64::max),
        )
    };
    for side in [0, 3] {
        let (hmin, hmax) = range(side);
        let (kmin, kmax) = range(side + 1);
        let (amin, amax) = range(side + 2);
        assert!(
            hmin > -25.0 && hmin < 0.0 && hmax > 20.0 && hmax < 45.0,
            "hip {hmin}..{hmax}"
        );
        assert!(
            kmin > -5.0 && kmin < 12.0 && kmax > 45.0 && kmax < 75.0,
            "knee {kmin}..{kmax}"
        );
        assert!(
            amin > -30.0 && amin < -5.0 && amax > 3.0 && amax < 20.0,
            "ankle {amin}..{amax}"
        );
    }
}

#[test]
fn legs_alternate_and_double_support_shrinks_with_speed() {
    let mut last_ds = f64::MAX;
    let mut last_rate = 0.0;
    for kmh in [1.0, 2.0, 3.5, 5.0] {
        let w = walk(2, kmh / 3.6, 30.0);
        let (l, r) = (strikes(&w.contact, 0), strikes(&w.contact, 1));
        // Heel strikes alternate: exactly one right strike between two left ones.
        for p in l.windows(2) {
            let between = r.iter().filter(|&&i| i > p[0] && i < p[1]).count();
            assert_eq!(between, 1, "{kmh} km/h");
        }
        let ds = w.contact.iter().filter(|c| c[0] && c[1]).count() as f64 / w.contact.len() as f64;
        let rate = (l.len() - 1) as f64 / ((l[l.len() - 1] - l[0]) as f64 * DT);
        assert!(ds < last_ds, "double support {ds} at {kmh} km/h");
        assert!(rate > last_rate, "stride frequency {rate} at {kmh} km/h");
        if kmh == 1.0 {
            assert!(
                (0.30..0.45).contains(&ds),
                "total double support at 1 km/h: {ds}"
            );
        }
        if kmh == 5.0 {
            assert!(
                (0.15..0.28).contains(&ds),
                "total double support at 5 km/h: {ds}"
            );
        }
        last_ds = ds;
        last_rate = rate;
    }
}

/// The FSR phase is right most of the time, wrong sometimes, like real insoles.
#[test]
fn insole_phase_is_good_but_imperfect() {
    let (_, t) = sim();
    let w = walk(3, 2.0 / 3.6, 60.0);
    let mut det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let (mut agree, mut shortened) = (0, 0);
    for (i, f) in w.fsr.iter().enumerate() {
        let p = det.update(i as f64 * DT, f);
        let truth = InsolePhase::phase_of(w.contact[i], 0.0);
        if p.phase == truth {
            agree += 1;
        } else if truth == 0.0 {
            shortened += 1;
        }
    }
    let frac = agree as f64 / w.fsr.len() as f64;
    // Thresholds on four small discs (and a sensor that misses a stance)
    // see a foot land late and lift early: the insoles' double support is
    // shorter than the feet's (at 2 km/h 13 % of the samples against 28 %).
    assert!(
        frac > 0.78 && frac < 0.995,
        "FSR phase agrees with true contact {frac}"
    );
    let wrong = w.fsr.len() - agree;
    assert!(
        shortened as f64 > 0.8 * wrong as f64,
        "of {wrong} wrong samples only {shortened} are double support seen as single stance"
    );
    let peak = w
        .fsr
        .iter()
        .flat_map(|f| f.iter())
        .cloned()
        .fold(0.0, f64::max);
    assert!(peak > 100.0 && peak < 800.0, "{peak}");
}

/// Double supports as (start index, length in samples).
fn double_supports(c: &[[bool; 2]]) -> Vec<(usize, usize)> {
    let both: Vec<bool> = c.iter().map(|c| c[0] && c[1]).collect();
    let mut out = vec![];
    let mut start = None;
    for (i, &b) in both.iter().enumerate() {
        match (b, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - s));
                start = None;
            }
            _ => {}
        }
    }
    out
}

fn sd(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// The common contact lag moves each weight transfer against the angles as
/// a whole: the angles are untouched, the left strikes spread around the
/// gait clock by about the lag's sd, the double supports keep their length
/// and each contact is still one interval per stride.
#[test]
fn the_common_contact_lag_moves_weight_transfers_without_resizing_them() {
    let base = Population {
        contact_timing_sd_s: 0.0,
        contact_shift_sd_s: 0.0,
        ..sim().0.population
    };
    let lagged = Population {
        contact_shift_sd_s: 0.06,
        ..base
    };
    let v = 2.0 / 3.6;
    let (a, b) = (walk_with(&base, 1, v, 90.0), walk_with(&lagged, 1, v, 90.0));
    assert_eq!(a.angles, b.angles, "the lag must not change the kinematics");
    let offsets = |w: &Walk| -> Vec<f64> {
        strikes(&w.contact, 0)
            .into_iter()
            .map(|i| {
                let p = w.left_phase[i];
                if p > 0.5 {
                    p - 1.0
                } else {
                    p
                }
            })
            .collect()
    };
    let stride = {
        let l = strikes(&a.contact, 0);
        (l[l.len() - 1] - l[0]) as f64 * DT / (l.len() - 1) as f64
    };
    let (oa, ob) = (offsets(&a), offsets(&b));
    assert!(
        sd(&oa) * stride < 0.002,
        "no lag: strikes on the clock, sd {}",
        sd(&oa)
    );
    let spread = sd(&ob) * stride;
    assert!(
        (0.03..0.09).contains(&spread),
        "lag 0.06 s: strikes spread by {spread} s around the clock"
    );
    let len = |w: &Walk| -> Vec<f64> {
        double_supports(&w.contact)
            .into_iter()
            .skip(1)
            .map(|(_, n)| n as f64 * DT)
            .collect()
    };
    let (da, db) = (len(&a), len(&b));
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    assert!(
        (mean(&da) - mean(&db)).abs() < 0.01,
        "double support {} s without the lag, {} s with it",
        mean(&da),
        mean(&db)
    );
    assert!(
        sd(&db) < 0.5 * spread,
        "double support lengths vary by {} s",
        sd(&db)
    );
    let (l, r) = (strikes(&b.contact, 0), strikes(&b.contact, 1));
    for p in l.windows(2) {
        assert_eq!(r.iter().filter(|&&i| i > p[0] && i < p[1]).count(), 1);
    }
}
