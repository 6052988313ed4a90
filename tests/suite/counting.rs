//! The counting allocator of the test binary: every allocation is counted on
//! the thread that makes it, so a test measures what the code it calls
//! allocates while other tests run beside it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

#[global_allocator]
static ALLOC: Counting = Counting;

thread_local! {
    /// Allocation calls (a reallocation is one).
    static CALLS: Cell<u64> = const { Cell::new(0) };
    /// Bytes allocated in all (grows only).
    static TOTAL: Cell<u64> = const { Cell::new(0) };
    /// Bytes allocated and not yet freed by this thread.
    static LIVE: Cell<i64> = const { Cell::new(0) };
    /// The most `LIVE` has been since the last reset.
    static PEAK: Cell<i64> = const { Cell::new(0) };
}

fn called() {
    let _ = CALLS.try_with(|c| c.set(c.get() + 1));
}

fn grew(n: usize) {
    let _ = TOTAL.try_with(|t| t.set(t.get() + n as u64));
    let _ = LIVE.try_with(|l| {
        let v = l.get() + n as i64;
        l.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

fn shrank(n: usize) {
    let _ = LIVE.try_with(|l| l.set(l.get() - n as i64));
}

// SAFETY: every call is passed on to the system allocator unchanged; the
// counters are plain thread-locals without destructors.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        called();
        grew(layout.size());
        // SAFETY: the caller's layout, as given.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        called();
        grew(layout.size());
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        shrank(layout.size());
        // SAFETY: `ptr` was allocated by `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        called();
        if new_size > layout.size() {
            grew(new_size - layout.size());
        } else {
            shrank(layout.size() - new_size);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocation calls made by this thread so far (the driver's tick and the
/// estimators' steps make none).
pub fn allocs() -> u64 {
    CALLS.with(Cell::get)
}

/// What a closure cost on this thread.
#[derive(Debug, Clone, Copy)]
pub struct Cost {
    /// Steps of work counted by the library (`exobench::budget::ops`).
    pub ops: u64,
    /// Bytes allocated in all.
    pub allocated: u64,
    /// The most bytes held at once above what was held before.
    pub peak: u64,
}

/// Runs `f` and counts its work and allocations on this thread.
pub fn measure<T>(f: impl FnOnce() -> T) -> (T, Cost) {
    let ops0 = exobench::budget::ops();
    let total0 = TOTAL.with(Cell::get);
    let live0 = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(live0));
    let out = f();
    let cost = Cost {
        ops: exobench::budget::ops() - ops0,
        allocated: TOTAL.with(Cell::get) - total0,
        peak: (PEAK.with(Cell::get) - live0).max(0) as u64,
    };
    (out, cost)
}

#[test]
fn the_counter_counts() {
    let (v, c) = measure(|| vec![0u8; 1 << 20]);
    assert!(c.allocated >= 1 << 20 && c.peak >= 1 << 20, "{c:?}");
    drop(v);
    let (_, c) = measure(|| ());
    assert_eq!((c.allocated, c.ops), (0, 0));
}
