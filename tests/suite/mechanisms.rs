//! The mechanisms exobench has one of: the work queue and `mean ± sd`.

use std::sync::atomic::{AtomicUsize, Ordering};

use exobench::stats::MeanSd;
use exobench::work::map_ordered;

#[test]
fn the_work_queue_keeps_the_items_order_whatever_finishes_first() {
    let items: Vec<u64> = (0..50).collect();
    for workers in [1, 2, 3, 64] {
        // Early items are the slow ones, so they finish last.
        let out = map_ordered(&items, workers, |&i| {
            std::thread::sleep(std::time::Duration::from_micros(50 * (50 - i)));
            i * i
        });
        assert_eq!(
            out,
            items.iter().map(|i| i * i).collect::<Vec<_>>(),
            "{workers}"
        );
    }
    // Mutable items, in place.
    let mut v = vec![1, 2, 3];
    let lens = map_ordered(v.iter_mut(), 2, |x| {
        *x *= 10;
        *x
    });
    assert_eq!((v, lens), (vec![10, 20, 30], vec![10, 20, 30]));
    assert!(map_ordered(Vec::<u8>::new(), 4, |x| x).is_empty());
}

#[test]
fn a_panicking_item_ends_no_other_and_is_raised_in_the_caller() {
    let ran = AtomicUsize::new(0);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        map_ordered(0..20, 3, |i| {
            ran.fetch_add(1, Ordering::Relaxed);
            if i == 4 {
                panic!("item four");
            }
            i
        })
    }));
    let msg = r.unwrap_err();
    assert_eq!(msg.downcast_ref::<&str>(), Some(&"item four"));
    assert_eq!(ran.load(Ordering::Relaxed), 20, "every other item ran");
}

#[test]
fn mean_sd_is_decided_once_for_one_value_and_for_nan() {
    let m = MeanSd::of(&[2.0, 4.0, 9.0]);
    assert_eq!((m.mean, m.n), (5.0, 3));
    assert!((m.sd - 13f64.sqrt()).abs() < 1e-12);
    // One value: no spread to report.
    let one = MeanSd::of(&[7.0]);
    assert_eq!((one.mean, one.n), (7.0, 1));
    assert!(one.sd.is_nan());
    // NaN among the values: undefined; of_finite leaves it out and counts.
    let nan = MeanSd::of(&[1.0, f64::NAN, 3.0]);
    assert!(nan.mean.is_nan() && nan.sd.is_nan() && nan.n == 3);
    let fin = MeanSd::of_finite(&[1.0, f64::NAN, 3.0, f64::INFINITY]);
    assert_eq!((fin.mean, fin.n), (2.0, 2));
    assert!((fin.sd - 2f64.sqrt()).abs() < 1e-12);
    // Cross-validation over one subject uses the same rule.
    use exobench::estimate::cv::{CvReport, Mean, OverSubjects};
    let r = CvReport {
        estimator: "linear".into(),
        samples: 10,
        folds: vec![],
        mean: Mean {
            rmse: 0.5,
            accuracy: 0.8,
            train_seconds: 0.1,
        },
        confusion: [[0; 3]; 3],
    };
    let o = OverSubjects::new(vec![r.clone()]);
    assert_eq!(o.mean.rmse, 0.5);
    assert!(o.sd.rmse.is_nan());
    let two = OverSubjects::new(vec![r.clone(), r]);
    assert_eq!(two.sd.rmse, 0.0);
}
