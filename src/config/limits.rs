//! The reading budgets a testbed may raise (`ingest.limits:`): the
//! configuration of [`crate::budget`], whose constants are the defaults.

use std::path::Path;

use serde::Deserialize;

use crate::budget::{DECODER_NODES, IN_FLIGHT_BYTES, ROWS_PER_SAMPLE, SCHEMA_BYTES, SCHEMA_DEPTH};
use crate::error::Result;

/// The budgets a testbed may raise (`ingest.limits:`); every key defaults to
/// its constant above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// See [`crate::budget::SCHEMA_BYTES`].
    pub schema_bytes: usize,
    /// See [`crate::budget::SCHEMA_DEPTH`].
    pub schema_depth: usize,
    /// See [`crate::budget::DECODER_NODES`].
    pub decoder_nodes: usize,
    /// See [`crate::budget::ROWS_PER_SAMPLE`].
    pub rows_per_sample: usize,
    /// See [`crate::budget::IN_FLIGHT_BYTES`].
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
