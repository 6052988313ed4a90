//! The one parallel work queue: items taken in turn by a fixed number of
//! worker threads, results in the items' order, one panic policy; and the
//! flags by which a later item waits for an earlier one to end.

use std::sync::{Condvar, Mutex};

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

/// One flag per item of a [`map_ordered`] queue, set when the item ends,
/// which a later item can wait on (scoring a subject waits for its
/// trials). Wait only on items before you in the queue: those have been
/// taken by a worker, so they end.
#[derive(Debug)]
pub struct Ended {
    state: Mutex<Vec<Option<bool>>>,
    changed: Condvar,
}

impl Ended {
    /// Flags for `n` items, none ended.
    pub fn new(n: usize) -> Self {
        Ended {
            state: Mutex::new(vec![None; n]),
            changed: Condvar::new(),
        }
    }

    /// A guard that flags item `i` ended when it is dropped: as failed,
    /// unless [`EndGuard::succeeded`] was called (so a panic or an early
    /// return never leaves a waiter waiting).
    pub fn guard(&self, i: usize) -> EndGuard<'_> {
        EndGuard {
            ended: self,
            i,
            ok: false,
        }
    }

    /// Waits until item `i` ends; whether it succeeded.
    pub fn wait(&self, i: usize) -> bool {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(ok) = s[i] {
                return ok;
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// See [`Ended::guard`].
#[derive(Debug)]
pub struct EndGuard<'a> {
    ended: &'a Ended,
    i: usize,
    ok: bool,
}

impl EndGuard<'_> {
    /// Flags the item as having succeeded.
    pub fn succeeded(mut self) {
        self.ok = true;
    }
}

impl Drop for EndGuard<'_> {
    fn drop(&mut self) {
        let mut s = self.ended.state.lock().unwrap_or_else(|e| e.into_inner());
        s[self.i] = Some(self.ok);
        self.ended.changed.notify_all();
    }
}
