//! The one parallel work queue: items taken in turn by a fixed number of
//! worker threads, results in the items' order, one panic policy.

use std::sync::Mutex;

/// Runs `f` on every item, with up to `workers` threads taking the next
/// item as they finish one (so a slow item does not hold up a share of the
/// others), and returns the results in the items' order.
///
/// A panic in `f` ends no other item: the other workers finish the queue,
/// then the first panic is raised again in the caller, as if `f` had run
/// there. Errors are values: a `Result` per item leaves the caller to
/// decide what one failure means.
pub fn map_ordered<I, R, F>(items: I, workers: usize, f: F) -> Vec<R>
where
    I: IntoIterator,
    I::IntoIter: Send,
    I::Item: Send,
    R: Send,
    F: Fn(I::Item) -> R + Sync,
{
    let items = items.into_iter();
    // No more threads than items, where their number is known.
    let workers = items
        .size_hint()
        .1
        .map_or(workers, |n| workers.min(n))
        .max(1);
    let queue = Mutex::new(items.enumerate());
    let mut done: Vec<(usize, R)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        // The lock is held only to take an item, never while
                        // one runs, so a panic cannot poison it.
                        let next = queue.lock().unwrap_or_else(|e| e.into_inner()).next();
                        let Some((i, item)) = next else { break };
                        mine.push((i, f(item)));
                    }
                    mine
                })
            })
            .collect();
        let mut all = Vec::new();
        let mut panic = None;
        for h in handles {
            match h.join() {
                Ok(v) => all.extend(v),
                Err(p) => {
                    panic.get_or_insert(p);
                }
            }
        }
        if let Some(p) = panic {
            std::panic::resume_unwind(p);
        }
        all
    });
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}
