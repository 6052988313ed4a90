//! Performance indicators and their EUROBENCH files.
//!
//! Read first: [`Indicator`] (the one shape every PI has), then [`gait`]
//! (the EUROBENCH gait PIs), [`sample`] (a trial's time steps) and the
//! trial PIs [`phase`], [`torque`], [`force`]; [`registry`] builds them
//! from the definitions of `pi_definitions/`
//! ([`crate::config::pi_definition`]); [`file`](mod@file) writes PI YAML.
//!
//! Every indicator is a push-driven state machine: samples are pushed in
//! time order, and [`Indicator::finish`] gives the value for what has been
//! pushed so far. Batch scoring pushes a whole file; live scoring pushes as
//! samples arrive and may call `finish` at any time. Both run the same code.

pub mod aggregate;
pub mod engine;
pub mod file;
pub mod force;
pub mod gait;
pub mod live;
pub mod phase;
pub mod registry;
pub mod sample;
mod sums;
pub mod torque;
mod window;

pub use file::{Matrix, PiFile, PiValue, Vector};

/// A performance indicator as a push-driven state machine.
pub trait Indicator {
    /// What one push carries (a sample row, a gait event, ...).
    type Sample;
    /// The EUROBENCH PI name, e.g. `pi_cadence`.
    fn name(&self) -> &'static str;
    /// Feeds one sample; samples come in time order.
    fn push(&mut self, sample: &Self::Sample);
    /// The value over everything pushed so far.
    fn finish(&self) -> PiValue;
}

/// Runs an indicator over a batch of samples.
pub fn score<I: Indicator>(mut pi: I, samples: &[I::Sample]) -> PiValue {
    for s in samples {
        pi.push(s);
    }
    pi.finish()
}
