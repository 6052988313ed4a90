//! What a transport to a real device is: a module of its own that turns
//! the testbed's `device.SCHEME` section and `--device SCHEME[:ADDRESS]`
//! into a [`Device`]. [`crate::transport::registry`] lists them; the driver
//! and the session never name one.

pub mod ethercat;
pub mod guard;
pub mod registry;
pub mod ros2;
pub mod udp;
pub mod wire;

use std::path::Path;

use crate::config::testbed::Testbed;
use crate::device::Device;
use crate::error::Result;

/// How long a session waits for the first frame of a link that started
/// before it opened (a ROS 2 graph whose state came in, an EtherCAT bus in
/// OP), s.
pub const FIRST_FRAME_S: f64 = 2.0;

/// What a transport is given to open its device.
#[derive(Debug, Clone, Copy)]
pub struct Endpoint<'a> {
    /// The device testbed (its `device.SCHEME` section is the transport's).
    pub testbed: &'a Testbed,
    /// The address after `SCHEME:`, overriding the section's; `None`: the
    /// section's.
    pub address: Option<&'a str>,
    /// A credentials file given on the command line, overriding the
    /// section's (the UDP link's session key).
    pub secret: Option<&'a Path>,
    /// The network interface the transport's traffic keeps to, overriding
    /// the section's (ROS 2's DDS discovery and multicast).
    pub interface: Option<&'a str>,
    /// The node name a ROS 2 transport's participant gives the ROS tools,
    /// overriding the section's.
    pub node: Option<&'a str>,
}

/// What a session gives beside a device's address, each overriding the
/// device's section for the transports that have it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Given<'a> {
    /// A credentials file (the UDP link's session key).
    pub secret: Option<&'a Path>,
    /// The network interface (ROS 2's DDS).
    pub interface: Option<&'a str>,
    /// The ROS 2 node name.
    pub node: Option<&'a str>,
}

/// An open device, with what the session needs to know of its link.
pub struct Opened {
    /// The device.
    pub device: Box<dyn Device>,
    /// As recorded in the session's metadata: `SCHEME:ADDRESS`.
    pub name: String,
    /// The fraction of a period a tick waits for a late frame, for a link
    /// whose frames come on the device's own clock (0: none).
    pub frame_sync: f64,
    /// How long a session waits for the link's first good frame, s, before
    /// it ends with an error naming the link (the safety layer's watchdog
    /// counts only from that frame).
    pub first_frame_s: f64,
    /// The transport's threads on the tick's path (an EtherCAT TX/RX
    /// loop), which take the tick's real-time provisions.
    pub threads: Vec<std::os::unix::thread::RawPthread>,
    /// What opening it set up that the operator should know before arming
    /// (a drive's own limits, each opt-out), one line each: printed when
    /// the session starts and kept in its metadata.
    pub notes: Vec<String>,
    /// The channels a replay fills, if any (named): the session arms only
    /// on a bench then, with nobody wearing the device.
    pub replayed: Option<String>,
    /// Its frames' armed flag (`STATUS_ARMED`) says when it applies torque
    /// (an EtherCAT bus: every drive enabled in CST), and it applies none
    /// before ([`crate::device::Device::holding`]); kept in the metadata so
    /// that a replay holds where the session did.
    pub holds_until_armed: bool,
}

/// One way to reach a device.
pub trait Transport: Sync {
    /// The scheme of `--device SCHEME:ADDRESS` and of the testbed's section.
    fn scheme(&self) -> &'static str;
    /// One line for `--help` and errors.
    fn describe(&self) -> &'static str;
    /// The fastest control rate it runs, Hz.
    fn max_rate_hz(&self) -> u32 {
        1000
    }
    /// The address the testbed's section gives, if any.
    fn default_address(&self, testbed: &Testbed) -> Result<Option<String>>;
    /// Checks the testbed's section, reads it and opens the device.
    fn open(&self, endpoint: &Endpoint) -> Result<Opened>;
}
