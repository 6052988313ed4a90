//! Every transport, by scheme: `--device SCHEME[:ADDRESS]` and the
//! testbed's `device.SCHEME` section turned into an open device. Adding a
//! transport is its module, one line in [`TRANSPORTS`], and its tests.

use crate::config::testbed::Testbed;
use crate::error::{Error, Result};
use crate::transport::{Endpoint, Given, Opened, Transport};

/// Every transport, by scheme.
pub static TRANSPORTS: &[&dyn Transport] = &[
    &crate::transport::udp::Udp,
    &crate::transport::ethercat::Ethercat,
    &crate::transport::ros2::Ros2,
];

/// The transport of `scheme`, or a usage error listing those there are.
pub fn by_scheme(scheme: &str) -> Result<&'static dyn Transport> {
    TRANSPORTS
        .iter()
        .copied()
        .find(|t| t.scheme() == scheme)
        .ok_or_else(|| {
            Error::Usage(format!(
                "no transport `{scheme}`: give one of {}",
                schemes().join(", ")
            ))
        })
}

/// The schemes, with what each is (for `--help`).
pub fn schemes() -> Vec<String> {
    TRANSPORTS
        .iter()
        .map(|t| format!("{} ({})", t.scheme(), t.describe()))
        .collect()
}

/// Opens `spec` (`SCHEME` or `SCHEME:ADDRESS`); `None`: the testbed's only
/// device section, at its address. What is `given` overrides the
/// section's, for the transports that have it.
pub fn open(spec: Option<&str>, testbed: &Testbed, given: Given) -> Result<Opened> {
    let (scheme, address) = match spec {
        Some(s) => match s.split_once(':') {
            Some((scheme, a)) => (scheme.to_owned(), Some(a)),
            None => (s.to_owned(), None),
        },
        None => {
            let mut known = testbed
                .device
                .keys()
                .filter(|k| TRANSPORTS.iter().any(|t| t.scheme() == k.as_str()));
            match (known.next(), known.next()) {
                (Some(k), None) => (k.clone(), None),
                (None, _) => {
                    return Err(Error::in_field(
                        &testbed.origin,
                        "device",
                        format!(
                            "no transport's section: give --device, or a section for one of {}",
                            schemes().join(", ")
                        ),
                    ))
                }
                (Some(_), Some(_)) => {
                    return Err(Error::Usage(format!(
                        "the testbed {} has sections for several transports: give --device SCHEME",
                        testbed.origin.display()
                    )))
                }
            }
        }
    };
    let t = by_scheme(&scheme)?;
    if testbed.rates.control_hz > t.max_rate_hz() {
        return Err(Error::in_field(
            &testbed.origin,
            "rates.control_hz",
            format!(
                "{} Hz: the {scheme} transport runs at most {} Hz",
                testbed.rates.control_hz,
                t.max_rate_hz()
            ),
        ));
    }
    t.open(&Endpoint {
        testbed,
        address,
        secret: given.secret,
        interface: given.interface,
        node: given.node,
    })
}
