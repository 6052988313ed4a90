//! The mechanisms exobench has one of: the work queue and `mean ± sd`.

use std::sync::atomic::{AtomicUsize, Ordering};

use exobench::stats::MeanSd;
use exobench::work::{map_ordered, map_ordered_until, Cancel, Ended};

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
fn a_cancelled_queue_ends_the_items_under_way_and_starts_no_other() {
    for workers in [1, 2] {
        let cancel = Cancel::default();
        let ran = AtomicUsize::new(0);
        let r = map_ordered_until(0..100, workers, &cancel, "items", |i| {
            ran.fetch_add(1, Ordering::SeqCst);
            if i == 10 {
                cancel.cancel();
            }
            i
        });
        let e = r.unwrap_err();
        assert_eq!(e.kind(), exobench::error::ErrorKind::Interrupted);
        assert!(e.to_string().starts_with("interrupted: items: "), "{e}");
        let ran = ran.load(Ordering::SeqCst);
        if workers == 1 {
            // Items 0 to 10, and none after the one that cancelled.
            assert_eq!(ran, 11);
        } else {
            assert!(ran < 100, "{ran} items ran");
        }
    }
    // Never cancelled, it is map_ordered.
    let all = map_ordered_until(0..100, 2, &Cancel::default(), "items", |i| i * 2).unwrap();
    assert_eq!(all, map_ordered(0..100, 2, |i| i * 2));
}

#[test]
fn a_later_item_waits_for_an_earlier_one_and_learns_whether_it_failed() {
    // Item 0 is slow and succeeds, item 1 fails, item 2 panics; items 3, 4
    // and 5 wait for 0, 1 and 2. With two workers, 3 is taken while 0 runs.
    let ended = Ended::new(6);
    let finished_0 = AtomicUsize::new(0);
    let told = std::sync::Mutex::new(vec![None; 6]);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        map_ordered(0..6usize, 2, |i| {
            let guard = ended.guard(i);
            match i {
                0 => {
                    std::thread::sleep(std::time::Duration::from_millis(50));
                    finished_0.store(1, Ordering::SeqCst);
                    guard.succeeded();
                }
                1 => {}
                2 => panic!("item two"),
                _ => {
                    let ok = ended.wait(i - 3);
                    // Waited until it had ended: item 0's work is done.
                    let zero_done = finished_0.load(Ordering::SeqCst) == 1;
                    told.lock().unwrap()[i] = Some((ok, zero_done));
                    guard.succeeded();
                }
            }
        })
    }));
    // The panic is raised in the caller once the others have ended; item 5,
    // which waited on the item that panicked, was told it failed.
    assert_eq!(r.unwrap_err().downcast_ref::<&str>(), Some(&"item two"));
    let told = told.into_inner().unwrap();
    assert_eq!(told[3], Some((true, true)));
    assert_eq!(told[4].map(|t| t.0), Some(false));
    assert_eq!(told[5].map(|t| t.0), Some(false));
    assert!(ended.wait(0) && !ended.wait(1) && !ended.wait(2) && ended.wait(5));
}

#[test]
fn the_tick_queue_delivers_every_record_in_virtual_time_and_counts_drops_in_real_time() {
    use exobench::tick::{tick_queue, Backpressure, TickRecord};
    let record = |tick| TickRecord {
        tick,
        ..TickRecord::default()
    };
    // Virtual time: every record, in order, across whole batches and the
    // last part of one, with a queue far smaller than the records.
    let (mut tx, rx) = tick_queue(300, Backpressure::Block);
    let reader = std::thread::spawn(move || {
        let mut got = Vec::new();
        rx.for_each(|r| {
            got.push(r.tick);
            Ok::<(), ()>(())
        })
        .unwrap();
        got
    });
    for i in 0..1000 {
        tx.push(&record(i));
    }
    tx.close();
    assert_eq!(reader.join().unwrap(), (0..1000).collect::<Vec<_>>());
    assert_eq!(tx.dropped(), 0);
    // Real time: a reader that has not read yet leaves room for the
    // queue's 16 records; the tick never waits, and the rest are counted.
    let (mut tx, rx) = tick_queue(16, Backpressure::Drop);
    for i in 0..100 {
        tx.push(&record(i));
    }
    assert_eq!(tx.dropped(), 84);
    tx.close();
    let mut got = Vec::new();
    rx.for_each(|r| {
        got.push(r.tick);
        Ok::<(), ()>(())
    })
    .unwrap();
    assert_eq!(got, (0..16).collect::<Vec<_>>());
    // A reader gone: records are dropped, not queued for no one.
    let (mut tx, rx) = tick_queue(16, Backpressure::Block);
    drop(rx);
    for i in 0..600 {
        tx.push(&record(i));
    }
    tx.close();
    assert_eq!(tx.dropped(), 600);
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
