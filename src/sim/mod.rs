//! The simulated Wearable Walker with a virtual subject walking inside it.
//!
//! Read first: [`walker`] (the intended motion), then [`gait`] (normative
//! kinematics and speed laws with their sources), [`subject`] (the cohort),
//! [`insoles`] (FSR signals).

pub mod device;
pub mod gait;
pub mod insoles;
pub mod onboard;
pub mod subject;
pub mod walker;
