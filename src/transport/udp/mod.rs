//! The real device over UDP (the [`super::wire`] format, version 2): the
//! only code of the link that touches its sockets.
//!
//! Both sides authenticate every datagram with the session key, check the
//! session nonces and take sequence numbers strictly increasing within a
//! window ([`super::wire::SeqWindow`]). The host's socket is connected to the
//! device's address, so the kernel drops datagrams from anyone else before
//! they reach its buffer, and every read drains what is waiting (at most
//! [`MAX_DRAIN`] datagrams, so a flood cannot hold up the tick). Nothing
//! allocates after construction but a weight update.
//!
//! [`DeviceServer`] is the device side (`exobench device-sim`): every
//! command passes its [`super::guard::Guard`] before the simulated motors, whatever the
//! network said.
//!
//! - `link.rs`: what both sides keep of a session (nonces, numbers) and
//!   how they judge an authentic datagram's session fields;
//! - `host.rs`: the host's side, [`UdpDevice`], the
//!   [`crate::device::Device`] the driver runs, with its handshake;
//! - `server.rs`: the device's side, [`DeviceServer`].

mod host;
mod link;
mod server;

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::config::testbed::Testbed;
use crate::error::{Error, Result};
use crate::transport::wire::Key;
use crate::transport::{Endpoint, Opened, Transport};

pub use host::{LinkCounters, UdpDevice, HELLO_RETRY_READS, REBIND_READS};
pub use server::{DeviceServer, ServeCounters};

/// The testbed's `device.udp` section.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UdpSection {
    /// The device's address, `host:port`.
    pub address: String,
    /// The host's address, `host:port` (a loopback device is reached from
    /// loopback whatever this says).
    pub local: String,
    /// The session key's file (64 hex digits, readable by its owner only;
    /// `exobench keygen` makes one), shared by the host and the device. A
    /// relative path is taken from the working folder. The key itself is
    /// never in a testbed, a recording or a log.
    #[serde(default)]
    pub key_file: Option<PathBuf>,
    /// How long a session waits for the device's first frame, ms: the
    /// handshake retries until then, and the session then ends with an
    /// error naming the link.
    #[serde(default = "start_timeout_ms")]
    pub start_timeout_ms: u32,
}

fn start_timeout_ms() -> u32 {
    5000
}

impl UdpSection {
    /// The testbed's section, its addresses checked.
    pub fn of(testbed: &Testbed) -> Result<UdpSection> {
        let s: UdpSection = testbed.device_section(Udp.scheme())?.ok_or_else(|| {
            Error::in_field(&testbed.origin, "device.udp", "no section for the UDP link")
        })?;
        for (key, addr) in [
            ("device.udp.address", &s.address),
            ("device.udp.local", &s.local),
        ] {
            addr.parse::<SocketAddr>().map_err(|e| {
                Error::in_field(
                    &testbed.origin,
                    key,
                    format!("`{addr}` is not host:port ({e})"),
                )
            })?;
        }
        Ok(s)
    }

    /// The session key: `given` (a command line's), else the section's file.
    pub fn key(&self, given: Option<&std::path::Path>, testbed: &Testbed) -> Result<Key> {
        Key::resolve(given, self.key_file.as_deref(), &testbed.origin)
    }
}

/// The UDP transport: exobench's own authenticated wire format
/// ([`super::wire`]), as `exobench device-sim` serves it.
#[derive(Debug, Clone, Copy)]
pub struct Udp;

impl Transport for Udp {
    fn scheme(&self) -> &'static str {
        "udp"
    }

    fn describe(&self) -> &'static str {
        "exobench's authenticated UDP link, udp:HOST:PORT"
    }

    fn default_address(&self, testbed: &Testbed) -> Result<Option<String>> {
        Ok(testbed
            .device_section::<UdpSection>(self.scheme())?
            .map(|s| s.address))
    }

    fn open(&self, e: &Endpoint) -> Result<Opened> {
        let section = UdpSection::of(e.testbed)?;
        let address = e.address.unwrap_or(&section.address);
        let peer: SocketAddr = address.parse().map_err(|err| {
            Error::Usage(format!("--device udp:{address}: not host:port ({err})"))
        })?;
        let local: SocketAddr = if peer.ip().is_loopback() {
            SocketAddr::from(([127, 0, 0, 1], 0))
        } else {
            // Checked by `UdpSection::of`.
            section.local.parse().expect("checked")
        };
        let key = section.key(e.secret, e.testbed)?;
        Ok(Opened {
            device: Box::new(UdpDevice::connect(local, peer, key)?),
            name: format!("udp:{peer}"),
            frame_sync: 0.5,
            first_frame_s: f64::from(section.start_timeout_ms) / 1000.0,
            threads: Vec::new(),
            notes: Vec::new(),
            replayed: None,
            holds_until_armed: false,
        })
    }
}

/// Most datagrams one read takes: the rest waits for the next tick, so a
/// flood costs bounded work per tick.
pub const MAX_DRAIN: usize = 256;
