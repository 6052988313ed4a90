//! Simulated sessions, the stage that runs the simulator through the
//! driver: one trial ([`session`]: the simulated device, the controller in
//! the loop, every tick recorded) and a whole cohort's protocol
//! ([`cohort`]: `exobench simulate`).

pub mod cohort;
pub mod session;
