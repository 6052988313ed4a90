//! ROS 2, without a ROS install: exobench as a node of a lab's graph, on
//! the pure-Rust DDS stack `rustdds` ([`dds`]). The topics and their types
//! come from the testbed's ingest map, the same one that reads the lab's
//! recordings, so a lab declares its topics once.

pub mod dds;
pub mod topics;
