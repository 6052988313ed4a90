//! The one parallel work queue: items taken in turn by a fixed number of
//! worker threads, results in the items' order, one panic policy; the
//! flags by which a later item waits for an earlier one to end; and the
//! one way a caller cancels long work.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};

use crate::{Error, Result};

/// A caller's request that long work end early (a Python caller's
/// Ctrl-C), set from another thread. The work checks it between its
/// items (a run scored, a fold trained, a session simulated): the item
/// under way ends, no other starts, and the work returns
/// [`Error::Interrupted`]. Clones share the one flag; the default is a
/// flag nobody has set.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// Asks the work to end.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether the work was asked to end.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// [`Error::Interrupted`] naming `what` was under way, once cancelled.
    pub fn check(&self, what: impl FnOnce() -> String) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Interrupted(what()))
        } else {
            Ok(())
        }
    }
}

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
    map_taken(items, workers, &Cancel::default(), f).0
}

/// [`map_ordered`] until `cancel` is set: then the items under way end,
/// no other is taken, and the result is [`Error::Interrupted`] naming
/// `what` the items are.
pub fn map_ordered_until<I, R, F>(
    items: I,
    workers: usize,
    cancel: &Cancel,
    what: &str,
    f: F,
) -> Result<Vec<R>>
where
    I: IntoIterator,
    I::IntoIter: Send,
    I::Item: Send,
    R: Send,
    F: Fn(I::Item) -> R + Sync,
{
    let (done, left) = map_taken(items, workers, cancel, f);
    if left {
        Err(Error::Interrupted(format!("{what}: {} done", done.len())))
    } else {
        Ok(done)
    }
}

/// The cores this process may use: the workers a queue is given when
/// nothing says otherwise.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The queue itself: the results of the items taken, in order, and
/// whether `cancel` left some untaken.
fn map_taken<I, R, F>(items: I, workers: usize, cancel: &Cancel, f: F) -> (Vec<R>, bool)
where
    I: IntoIterator,
    I::IntoIter: Send,
    I::Item: Send,
    R: Send,
    F: Fn(I::Item) -> R + Sync,
{
    let left = AtomicBool::new(false);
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
                        if cancel.is_cancelled() {
                            left.store(true, Ordering::Relaxed);
                            break;
                        }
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
    (
        done.into_iter().map(|(_, r)| r).collect(),
        left.into_inner(),
    )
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
