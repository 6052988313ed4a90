//! The EtherCAT transport: exobench as the MainDevice of a bus of CiA 402
//! servo drives (CoE), through [ethercrab](https://docs.rs/ethercrab).
//!
//! - [`bus`]: the bus (ethercrab's MainDevice and its TX/RX loop) and the
//!   scan `exobench ethercat scan IFACE` prints: each SubDevice's
//!   position, address, identity, name, state and PDO map.
//! - [`objects`]: the standard objects' names.
//!
//! The raw socket needs root or `CAP_NET_RAW`, and EtherCAT has no
//! authentication: give the bus a network interface of its own.

pub mod bus;
pub mod objects;
