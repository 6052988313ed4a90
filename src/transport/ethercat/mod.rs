//! The EtherCAT transport: exobench as the MainDevice of a bus of CiA 402
//! servo drives (CoE) in cyclic synchronous torque, through
//! [ethercrab](https://docs.rs/ethercrab). `--device ethercat:IFACE`.
//!
//! Read in this order:
//! - [`section`]: the testbed's `device.ethercat` section (which
//!   SubDevice each joint is, scaling, limits, other sensors), checked
//!   against the rest of the testbed;
//! - [`bus`]: the bus (ethercrab's MainDevice and its TX/RX loop) and the
//!   scan `exobench ethercat scan IFACE` prints;
//! - [`commission`]: the bus brought up as the section declares it, stage
//!   by stage, checked against what is there; each drive's maps
//!   (`pdo.rs`) and limits (`limits.rs`) written and read back;
//! - [`image`]: the bus brought up, as the session's process image;
//! - [`cia402`]: each drive's state machine;
//! - [`layout`]: what the process data holds, where each drive and sensor
//!   is in it, and how it is exchanged;
//! - [`device`]: the bus as a [`crate::device::Device`], one cycle per
//!   read, its working counter checked;
//! - [`objects`]: the standard objects' names.
//!
//! The raw socket needs root or `CAP_NET_RAW`, and EtherCAT has no
//! authentication: give the bus a network interface of its own.

pub mod bus;
pub mod cia402;
pub mod commission;
pub mod device;
pub mod esi;
pub mod image;
pub mod layout;
pub mod limit_spec;
pub mod limits;
pub mod objects;
mod pdo;
mod scaling;
pub mod section;

use crate::config::testbed::Testbed;
use crate::error::{Error, Result};
use crate::replay::ReplayDevice;
use crate::transport::{Endpoint, Opened, Transport};
use section::EthercatSection;

/// The EtherCAT transport.
#[derive(Debug, Clone, Copy)]
pub struct Ethercat;

impl Transport for Ethercat {
    fn scheme(&self) -> &'static str {
        "ethercat"
    }

    fn describe(&self) -> &'static str {
        "CiA 402 drives on an EtherCAT bus, in CST, ethercat:IFACE"
    }

    fn max_rate_hz(&self) -> u32 {
        5000
    }

    fn default_address(&self, testbed: &Testbed) -> Result<Option<String>> {
        Ok(testbed
            .device_section::<EthercatSection>(self.scheme())?
            .map(|s| s.interface))
    }

    fn open(&self, e: &Endpoint) -> Result<Opened> {
        let checked = EthercatSection::of(e.testbed)?;
        let interface = e.address.unwrap_or(&checked.section.interface).to_owned();
        let cycle = 1.0 / f64::from(e.testbed.rates.control_hz);
        // The replay is read before the bus is touched: a wrong path is an
        // error with nothing on the bus changed.
        let feed = match &checked.replay {
            Some(p) => {
                // A replay that cannot be read names the key that gave it.
                let r = ReplayDevice::open_any(p).map_err(|err| match err {
                    Error::Io { path, source } => Error::in_field(
                        &e.testbed.origin,
                        "device.ethercat.replay",
                        format!("{}: {source}", path.display()),
                    ),
                    other => other,
                })?;
                let period = r
                    .period()
                    .unwrap_or(1.0 / f64::from(e.testbed.rates.log_hz));
                let frames = r.ticks().iter().map(|t| t.frame).collect();
                device::Feed::new(frames, period, cycle)
            }
            None => None,
        };
        let (image, layout, notes) = commission::commission(&interface, &checked, e.testbed)?;
        let threads = image.threads();
        let device = device::EthercatDevice::new(image, layout, feed)?;
        Ok(Opened {
            device: Box::new(device),
            name: format!("ethercat:{interface}"),
            frame_sync: 0.0,
            // Process data flows from the bring-up on: a frame is due at
            // the first cycle.
            first_frame_s: crate::transport::FIRST_FRAME_S,
            threads,
            notes,
            replayed: checked.replayed(),
            holds_until_armed: true,
        })
    }
}
