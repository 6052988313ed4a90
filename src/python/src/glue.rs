//! How a call crosses into the library and back: the GIL released,
//! Ctrl-C watched for, the library's error raised as a Python exception,
//! progress told.

use std::time::Duration;

use exobench::error::{Error, Place};
use exobench::work::Cancel;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    _native,
    ExobenchError,
    PyException,
    "An error of exobench's library: `args` are (message, file, place, field)."
);

/// The library's error as a Python exception: (message, file, place, field).
pub(crate) fn py_err(e: Error) -> PyErr {
    let (file, field) = match &e {
        Error::Io { path, .. } => (Some(path.display().to_string()), None),
        Error::Content { path, field, .. } | Error::Limit { path, field, .. } => (
            Some(path.display().to_string()),
            (!field.is_empty()).then(|| field.clone()),
        ),
        _ => (None, None),
    };
    let place = match e.place() {
        Some(Place::Line(l)) | Some(Place::LineColumn(l, _)) => Some(format!("line {l}")),
        Some(Place::Record(r)) => Some(format!("record {r}")),
        Some(Place::Byte(b)) => Some(format!("byte {b}")),
        _ => None,
    };
    ExobenchError::new_err((e.to_string(), file, place, field))
}

/// Runs `f` without the GIL, raising its error.
pub(crate) fn free<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> exobench::Result<T> + Send,
) -> PyResult<T> {
    py.detach(f).map_err(py_err)
}

/// How often a long call's watching thread looks for a signal: Python's
/// own handlers run only on that thread, and only when it asks.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Runs `f` without the GIL on a thread of its own, while this thread
/// runs Python's signal handlers every [`SIGNAL_POLL`]. When one raises
/// (Ctrl-C's `KeyboardInterrupt`), the work is cancelled: it ends at its
/// next check (a run scored, a fold trained, a session simulated), and
/// that exception is raised once it has ended, so no thread is left
/// writing behind the caller's back.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&Cancel) -> exobench::Result<T> + Send,
) -> PyResult<T> {
    let cancel = Cancel::default();
    let (done, signal) = py.detach(|| {
        std::thread::scope(|s| {
            let me = std::thread::current();
            let cancel = &cancel;
            let work = s.spawn(move || {
                let r = f(cancel);
                me.unpark();
                r
            });
            let mut signal = None;
            while !work.is_finished() {
                std::thread::park_timeout(SIGNAL_POLL);
                if signal.is_none() && !work.is_finished() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        cancel.cancel();
                        signal = Some(e);
                    }
                }
            }
            (work.join(), signal)
        })
    });
    let done = done.unwrap_or_else(|p| std::panic::resume_unwind(p));
    match signal {
        Some(e) => Err(e),
        None => done.map_err(py_err),
    }
}

/// Calls a progress callback, if any, with `(done, total)`, holding the
/// GIL for the call only. A callback's own error is its business, not the
/// work's.
pub(crate) fn tell(progress: &Option<Py<PyAny>>, done: usize, total: usize) {
    if let Some(cb) = progress {
        Python::attach(|py| {
            let _ = cb.call1(py, (done, total));
        });
    }
}
