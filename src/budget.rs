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
//!
//! A lab that legitimately needs more raises the key in its testbed, up to
//! the ceiling [`crate::config::limits::Limits::validate`] names.
//!
//! Work is counted, not timed: readers [`charge`] the steps they take (a
//! decoded element, a grid point, a header cell) to a per-thread counter
//! that [`ops`] reads, so the hostile-input suite asserts work per input
//! byte on any machine.

use std::cell::Cell;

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
