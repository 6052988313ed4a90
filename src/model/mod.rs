//! Models of the device: the exoskeleton's rigid-body dynamics.
//!
//! Read first: [`exo`].

pub mod exo;

pub use exo::{ExoModel, Grounded, JointVec, LinkParams};
