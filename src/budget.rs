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
//! the ceiling [`Limits::validate`] names.
//!
//! Work is counted, not timed: readers [`charge`] the steps they take (a
//! decoded element, a grid point, a header cell) to a per-thread counter
//! that [`ops`] reads, so the hostile-input suite asserts work per input
//! byte on any machine.

use std::cell::Cell;
use std::path::Path;

use serde::Deserialize;

use crate::error::Result;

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

/// The budgets a testbed may raise (`ingest.limits:`); every key defaults to
/// its constant above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// See [`SCHEMA_BYTES`].
    pub schema_bytes: usize,
    /// See [`SCHEMA_DEPTH`].
    pub schema_depth: usize,
    /// See [`DECODER_NODES`].
    pub decoder_nodes: usize,
    /// See [`ROWS_PER_SAMPLE`].
    pub rows_per_sample: usize,
    /// See [`IN_FLIGHT_BYTES`].
    pub in_flight_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            schema_bytes: SCHEMA_BYTES,
            schema_depth: SCHEMA_DEPTH,
            decoder_nodes: DECODER_NODES,
            rows_per_sample: ROWS_PER_SAMPLE,
            in_flight_bytes: IN_FLIGHT_BYTES,
        }
    }
}

impl Limits {
    /// Every key between 1 and its ceiling (64 times the default; the
    /// schema depth at most 256, as the decoder recurses once per level).
    pub fn validate(&self, path: &Path) -> Result<()> {
        let keys = [
            ("schema_bytes", self.schema_bytes, 64 * SCHEMA_BYTES),
            ("schema_depth", self.schema_depth, 256),
            ("decoder_nodes", self.decoder_nodes, 64 * DECODER_NODES),
            (
                "rows_per_sample",
                self.rows_per_sample,
                64 * ROWS_PER_SAMPLE,
            ),
            (
                "in_flight_bytes",
                self.in_flight_bytes,
                64 * IN_FLIGHT_BYTES,
            ),
        ];
        for (key, v, ceiling) in keys {
            crate::format::yaml::in_range(
                path,
                &format!("ingest.limits.{key}"),
                v as f64,
                1.0,
                ceiling as f64,
            )?;
        }
        Ok(())
    }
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
