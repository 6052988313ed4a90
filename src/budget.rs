//! Budgets: how much work and memory a reader may spend on one input.
//!
//! Submitted files are hostile until read. Every reader's work and memory
//! is bounded by its input's size times a stated factor, and where a small
//! input could ask for more (a schema whose types branch, a grid at 10 kHz
//! across sparse samples, many chunks in flight), a named budget below
//! stops it with an error naming the file, the place and the field.
//!
//! | budget | default | testbed key (`ingest.limits.…`) | bounds |
//! |---|---|---|---|
//! | [`SCHEMA_BYTES`] | 1 MiB | `schema_bytes` | a `ros2msg` schema's text |
//! | [`SCHEMA_DEPTH`] | 32 | `schema_depth` | nesting of message types |
//! | [`DECODER_NODES`] | 4096 | `decoder_nodes` | a channel's compiled decoder |
//! | [`ROWS_PER_SAMPLE`] | 16 | `rows_per_sample` | output cells per input sample |
//! | [`IN_FLIGHT_BYTES`] | 256 MiB | `in_flight_bytes` | chunks held by a parallel reading |
//! | [`RECORD_BYTES`] | 256 MiB | (none) | one MCAP record or decompressed chunk |
//! | [`FILE_BYTES`] | 1 GiB | (none) | a file read whole: a table, a C3D or YAML file |
//! | [`TABLE_COLUMNS`] | 4096 | (none) | a table's columns |
//!
//! A table read whole holds at most about 10 times its size in memory
//! while it is read, however wide (its cells' text, where each ends, its
//! numbers; `tests/suite/hostile_files.rs` holds the factor).
//!
//! A lab that legitimately needs more raises the key in its testbed, up to
//! the ceiling [`crate::config::limits::Limits::validate`] names.
//!
//! Work is counted, not timed: readers [`charge`] the steps they take (a
//! decoded element, a grid point, a header cell) to a per-thread counter
//! that [`ops`] reads, so the hostile-input suite asserts work per input
//! byte on any machine.

use std::cell::Cell;
use std::io::Read;
use std::path::Path;

use crate::error::{Error, Place, Result};

/// Largest `ros2msg` schema text, bytes.
pub const SCHEMA_BYTES: usize = 1 << 20;
/// Deepest nesting of message types in a schema (the root is depth 1).
pub const SCHEMA_DEPTH: usize = 32;
/// Most nodes in one channel's compiled decoder: the fields on the paths to
/// the wanted values and their siblings (the rest is skipped by type).
pub const DECODER_NODES: usize = 4096;
/// Most output cells (grid rows times channels) per input sample.
pub const ROWS_PER_SAMPLE: usize = 16;
/// Most bytes of chunks (compressed and decompressed) a parallel reading
/// holds in flight, whatever its worker count. One chunk larger than this
/// is still read, alone.
pub const IN_FLIGHT_BYTES: usize = 256 << 20;
/// Largest MCAP record (or decompressed chunk), bytes.
pub const RECORD_BYTES: usize = 256 << 20;
/// Largest file read whole (a table, a C3D file, a YAML file), bytes.
pub const FILE_BYTES: u64 = 1 << 30;
/// Most columns of a table: wide tables cost memory per column, not per
/// byte (an OpenSim `.mot` has a few hundred).
pub const TABLE_COLUMNS: usize = 4096;

/// A file's bytes, at most `max` of them: its size is checked before
/// anything is allocated (a sparse file claims gigabytes it does not
/// hold) and again while reading (it may grow). A FIFO, socket or device
/// is refused before it is opened, so nothing waits on one.
pub fn read_file(path: &Path, max: u64) -> Result<Vec<u8>> {
    read_bounded(path, max, true)
}

/// [`read_file`] of a lab's file: a symbolic link is refused, before and
/// when opening it (one put there since).
pub fn read_unlinked(path: &Path, max: u64) -> Result<Vec<u8>> {
    read_bounded(path, max, false)
}

fn read_bounded(path: &Path, max: u64, follow: bool) -> Result<Vec<u8>> {
    use std::os::unix::fs::OpenOptionsExt;
    let content = |m: String| Error::content(path, Place::File, "", m);
    let meta = if follow {
        std::fs::metadata(path)
    } else {
        std::fs::symlink_metadata(path)
    }
    .map_err(|e| Error::io(path, e))?;
    if meta.file_type().is_symlink() {
        return Err(content(
            "a symbolic link: not read (send the file itself)".into(),
        ));
    }
    if !meta.is_file() {
        return Err(content(
            "not a regular file (a folder, FIFO, socket or device): not read".into(),
        ));
    }
    let over = |n: u64| {
        content(format!(
            "{n} bytes or more: over the limit of {max} bytes for a file read whole"
        ))
    };
    if meta.len() > max {
        return Err(over(meta.len()));
    }
    // Non-blocking: a FIFO swapped in since is not waited on.
    let flags = libc::O_NONBLOCK | if follow { 0 } else { libc::O_NOFOLLOW };
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(flags)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max {
        return Err(over(bytes.len() as u64));
    }
    Ok(bytes)
}

thread_local! {
    static OPS: Cell<u64> = const { Cell::new(0) };
}

/// Counts `n` steps of work on this thread (see the module docs).
#[inline]
pub fn charge(n: u64) {
    OPS.with(|c| c.set(c.get().wrapping_add(n)));
}

/// Steps of work counted on this thread so far.
pub fn ops() -> u64 {
    OPS.with(Cell::get)
}
