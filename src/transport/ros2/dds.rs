//! The DDS side of a ROS 2 graph, on `rustdds`: a participant in the
//! domain, and readers and writers of raw CDR messages on ROS 2's topics
//! (`/x` is DDS topic `rt/x`, type `pkg::msg::dds_::Name_`), with the QoS
//! ROS 2 nodes use.
//!
//! Messages stay bytes here (the 4-byte encapsulation header, then the
//! CDR body, as a recording stores them): they are decoded by the
//! definitions of [`crate::read::ros2types`], so a lab's own type needs no
//! generated code.

use std::path::Path;

use rustdds::no_key::{DataReader, DataWriter, DeserializerAdapter, SerializerAdapter};
use rustdds::policy::{Deadline, Durability, History, Reliability};
use rustdds::{
    DomainParticipant, QosPolicies, QosPolicyBuilder, RTPSEntity, RepresentationIdentifier,
    Timestamp, TopicKind,
};

use crate::error::{Error, Result};
use crate::read::ros2types::{dds_topic_name, dds_type_name};

/// A message as it came: the encapsulation header and the CDR body.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RawMessage(pub Vec<u8>);

/// Why a message could not be written: only little-endian CDR is sent
/// (reading keeps every byte, and never fails).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RawError(String);

/// The raw adapter: plain CDR in either byte order, kept as it came.
pub struct RawAdapter;

impl DeserializerAdapter<RawMessage> for RawAdapter {
    type Error = RawError;
    type Decoded = RawMessage;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }
    fn transform_decoded(decoded: RawMessage) -> RawMessage {
        decoded
    }
}

/// Decodes into [`RawMessage`]: the header put back in front of the body.
#[derive(Clone, Copy)]
pub struct RawDecoder;

impl<'de> rustdds::no_key::Decode<'de, RawMessage> for RawDecoder {
    type Error = RawError;
    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> std::result::Result<RawMessage, RawError> {
        let le = encoding == RepresentationIdentifier::CDR_LE;
        let mut v = Vec::with_capacity(input.len() + 4);
        v.extend_from_slice(&[0, u8::from(le), 0, 0]);
        v.extend_from_slice(input);
        Ok(RawMessage(v))
    }
}

impl rustdds::no_key::DefaultDecoder<RawMessage> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl SerializerAdapter<RawMessage> for RawAdapter {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    /// The body after its header; a message written here is always
    /// little-endian CDR ([`crate::record::cdr::Cdr`] writes it).
    fn to_bytes(value: &RawMessage) -> std::result::Result<rustdds::bytes::Bytes, RawError> {
        match value.0.get(..4) {
            Some([0, 1, _, _]) => Ok(rustdds::bytes::Bytes::copy_from_slice(&value.0[4..])),
            _ => Err(RawError("not little-endian CDR".into())),
        }
    }
}

/// A reader of one topic's raw messages.
pub type Reader = DataReader<RawMessage, RawAdapter>;
/// A writer of one topic's raw messages.
pub type Writer = DataWriter<RawMessage, RawAdapter>;

/// The QoS of a state topic's reader: best effort (it matches reliable
/// publishers, as `ros2_control`'s `/joint_states` is, and best-effort
/// sensor ones), volatile, the last `depth` samples kept: a flood
/// overwrites itself, it cannot fill memory.
pub fn state_qos(depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
        .build()
}

/// The QoS of a command writer: reliable (a `ros2_control` command
/// controller's subscription asks for it, and a best-effort writer would
/// not match), volatile, keep last 1: only the newest command matters.
/// It offers a deadline of `deadline_s` (the control period): a lab's
/// subscription that asks for one as long or longer matches, and is told
/// when a command is late.
pub fn command_qos(deadline_s: f64) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(0),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
        .deadline(Deadline(rustdds::Duration::from_frac_seconds(deadline_s)))
        .build()
}

/// The domain of `ROS_DOMAIN_ID`, or `given` when set; 0 without either.
/// Errors name the variable: ROS 2 domains are 0..=232.
pub fn domain(given: Option<u16>) -> Result<u16> {
    let d = match given {
        Some(d) => d,
        None => match std::env::var("ROS_DOMAIN_ID") {
            Ok(s) if !s.trim().is_empty() => s.trim().parse().map_err(|_| {
                Error::Usage(format!("ROS_DOMAIN_ID `{s}` is not a domain id (0..232)"))
            })?,
            _ => 0,
        },
    };
    if d > 232 {
        return Err(Error::Usage(format!(
            "ROS 2 domain {d}: domain ids are 0..232"
        )));
    }
    Ok(d)
}

/// The addresses a participant's discovery and multicast keep to, from
/// `interface` (its IPv4 addresses) or ROS 2's own settings:
/// `ROS_AUTOMATIC_DISCOVERY_RANGE` (`LOCALHOST`: 127.0.0.1 only;
/// `SUBNET`, `SYSTEM_DEFAULT` or unset: every interface; `OFF`: refused,
/// since exobench finds its peers only by discovery) and Humble's
/// `ROS_LOCALHOST_ONLY=1`. `ROS_STATIC_PEERS` is not honoured (said when
/// set). `None`: every interface.
pub fn networks(interface: Option<&str>) -> Result<Option<Vec<std::net::IpAddr>>> {
    let var = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
    if let Some(peers) = var("ROS_STATIC_PEERS") {
        eprintln!(
            "ros2: ROS_STATIC_PEERS ({peers}) is not honoured: exobench finds its peers by \
             multicast discovery only"
        );
    }
    let range = var("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|r| r.trim().to_ascii_uppercase());
    let localhost =
        match range.as_deref() {
            Some("LOCALHOST") => true,
            Some("SUBNET" | "SYSTEM_DEFAULT") => false,
            Some("OFF") => return Err(Error::Usage(
                "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: exobench finds its peers only by discovery \
                 (ROS_STATIC_PEERS is not honoured); use LOCALHOST or SUBNET"
                    .into(),
            )),
            Some(other) => {
                return Err(Error::Usage(format!(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE `{other}`: give LOCALHOST, SUBNET, OFF or \
                 SYSTEM_DEFAULT"
                )))
            }
            None => var("ROS_LOCALHOST_ONLY").is_some_and(|v| v.trim() == "1"),
        };
    let loopback = std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST);
    match interface {
        Some(name) => {
            let addrs = interface_addresses(name)?;
            if localhost && !addrs.contains(&loopback) {
                return Err(Error::Usage(format!(
                    "the ROS 2 interface `{name}` is not loopback, and ROS 2's discovery range \
                     is LOCALHOST: give one or the other"
                )));
            }
            Ok(Some(addrs))
        }
        None if localhost => Ok(Some(vec![loopback])),
        None => Ok(None),
    }
}

/// The IPv4 addresses of network interface `name`; an error names it.
fn interface_addresses(name: &str) -> Result<Vec<std::net::IpAddr>> {
    let mut out = Vec::new();
    // SAFETY: getifaddrs hands back a list this function frees; each entry
    // is read only while it lives.
    unsafe {
        let mut list: *mut libc::ifaddrs = std::ptr::null_mut();
        if libc::getifaddrs(&mut list) != 0 {
            return Err(dds_error(
                "listing the network interfaces",
                std::io::Error::last_os_error(),
            ));
        }
        let mut p = list;
        while !p.is_null() {
            let a = &*p;
            let named = std::ffi::CStr::from_ptr(a.ifa_name).to_bytes() == name.as_bytes();
            if named && !a.ifa_addr.is_null() && i32::from((*a.ifa_addr).sa_family) == libc::AF_INET
            {
                let sin = &*(a.ifa_addr as *const libc::sockaddr_in);
                let ip = std::net::Ipv4Addr::from(u32::from_be(sin.sin_addr.s_addr));
                out.push(std::net::IpAddr::V4(ip));
            }
            p = a.ifa_next;
        }
        libc::freeifaddrs(list);
    }
    if out.is_empty() {
        return Err(Error::Usage(format!(
            "the ROS 2 interface `{name}`: no such network interface here, or it has no IPv4 address"
        )));
    }
    Ok(out)
}

/// The GUIDs of a graph's readers, then of its writers.
type Entities = (Vec<[u8; 16]>, Vec<[u8; 16]>);

/// A participant in a ROS 2 domain.
pub struct Graph {
    participant: DomainParticipant,
    domain: u16,
    /// The GUIDs of the readers and of the writers made so far: what
    /// [`Graph::announce`] lists.
    entities: std::sync::Mutex<Entities>,
    /// The `ros_discovery_info` writer, kept while the graph lives: its
    /// sample stays for every node that joins later.
    announcer: std::sync::Mutex<Option<Writer>>,
}

/// The QoS of `ros_discovery_info`'s writer, as rmw's: reliable,
/// transient local, keep last 1 (a node joining later gets the newest).
fn discovery_qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
        .build()
}

fn dds_error(what: &str, e: impl std::fmt::Display) -> Error {
    Error::io(
        Path::new("ros2"),
        std::io::Error::other(format!("{what}: {e}")),
    )
}

impl Graph {
    /// Joins `domain`, its traffic on `interface` when given, else as ROS
    /// 2's discovery settings say ([`networks`]).
    pub fn join(domain: u16, interface: Option<&str>) -> Result<Graph> {
        let mut b = rustdds::DomainParticipantBuilder::new(domain);
        if let Some(addrs) = networks(interface)? {
            b = b.with_only_networks(addrs);
        }
        let participant = b
            .build()
            .map_err(|e| dds_error(&format!("joining ROS 2 domain {domain}"), e))?;
        Ok(Graph {
            participant,
            domain,
            entities: Default::default(),
            announcer: Default::default(),
        })
    }

    /// Publishes `ros_discovery_info`: this participant as ROS 2 node
    /// `node`, with the readers and writers made so far
    /// ([`super::node`]). Call it once they all exist.
    pub fn announce(&self, node: &super::node::NodeName) -> Result<()> {
        use super::node::{entities_info, gid_width, DISCOVERY_TOPIC, DISCOVERY_TYPE};
        let qos = discovery_qos();
        let ty = dds_type_name(DISCOVERY_TYPE).unwrap_or_default();
        let t = self
            .participant
            .create_topic(DISCOVERY_TOPIC.into(), ty, &qos, TopicKind::NoKey)
            .map_err(|e| dds_error("topic ros_discovery_info", e))?;
        let writer = self
            .participant
            .create_publisher(&qos)
            .and_then(|p| p.create_datawriter_no_key::<RawMessage, RawAdapter>(&t, Some(qos)))
            .map_err(|e| dds_error("writing ros_discovery_info", e))?;
        let msg = {
            let (readers, writers) = &*self.entities.lock().unwrap_or_else(|e| e.into_inner());
            let me = self.participant.guid().to_bytes();
            entities_info(me, node, readers, writers, gid_width())
        };
        writer
            .write(RawMessage(msg), None)
            .map_err(|e| dds_error("publishing ros_discovery_info", e))?;
        *self.announcer.lock().unwrap_or_else(|e| e.into_inner()) = Some(writer);
        Ok(())
    }

    fn keep(&self, guid: rustdds::GUID, writer: bool) {
        let mut e = self.entities.lock().unwrap_or_else(|e| e.into_inner());
        let list = if writer { &mut e.1 } else { &mut e.0 };
        list.push(guid.to_bytes());
    }

    /// The domain joined.
    pub fn domain(&self) -> u16 {
        self.domain
    }

    fn topic(&self, topic: &str, msg_type: &str, qos: &QosPolicies) -> Result<rustdds::Topic> {
        let (Some(name), Some(ty)) = (dds_topic_name(topic), dds_type_name(msg_type)) else {
            return Err(Error::Usage(format!(
                "`{topic}` of `{msg_type}` is not a ROS 2 topic and type"
            )));
        };
        self.participant
            .create_topic(name, ty, qos, TopicKind::NoKey)
            .map_err(|e| dds_error(&format!("topic {topic}"), e))
    }

    /// The publishers discovered on ROS 2 topic `topic` (ours included):
    /// each one's DDS type name, and the type hash its USER_DATA
    /// announces (`typehash=RIHS01_…;`, as an rmw since Iron sends it).
    pub fn publishers(&self, topic: &str) -> Vec<(String, Option<String>)> {
        let Some(name) = dds_topic_name(topic) else {
            return Vec::new();
        };
        self.participant
            .discovered_writers()
            .into_iter()
            .filter(|w| w.publication_topic_data.topic_name == name)
            .map(|w| {
                (
                    w.publication_topic_data.type_name,
                    typehash_of(&w.user_data),
                )
            })
            .collect()
    }

    /// A reader of `topic` of type `msg_type`, keeping its last `depth` messages.
    pub fn reader(&self, topic: &str, msg_type: &str, depth: i32) -> Result<Reader> {
        let qos = state_qos(depth);
        let t = self.topic(topic, msg_type, &qos)?;
        let sub = self
            .participant
            .create_subscriber(&qos)
            .map_err(|e| dds_error(&format!("subscribing to {topic}"), e))?;
        let r = sub
            .create_datareader_no_key::<RawMessage, RawAdapter>(&t, Some(qos))
            .map_err(|e| dds_error(&format!("reading {topic}"), e))?;
        self.keep(r.guid(), false);
        Ok(r)
    }

    /// A command writer of `topic` of type `msg_type`, offering a deadline
    /// of `deadline_s` ([`command_qos`]).
    pub fn command_writer(&self, topic: &str, msg_type: &str, deadline_s: f64) -> Result<Writer> {
        let qos = command_qos(deadline_s);
        let t = self.topic(topic, msg_type, &qos)?;
        let publisher = self
            .participant
            .create_publisher(&qos)
            .map_err(|e| dds_error(&format!("publishing {topic}"), e))?;
        let w = publisher
            .create_datawriter_no_key::<RawMessage, RawAdapter>(&t, Some(qos))
            .map_err(|e| dds_error(&format!("writing {topic}"), e))?;
        self.keep(w.guid(), true);
        Ok(w)
    }
}

/// The `typehash=` entry of an endpoint's USER_DATA (rmw_dds_common's
/// `key=value;` list), whatever precedes it (the parameter's length, other
/// keys).
pub fn typehash_of(user_data: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(user_data);
    let at = text.find("typehash=")? + "typehash=".len();
    let value = text[at..].split(';').next()?.trim_end_matches('\0');
    (!value.is_empty()).then(|| value.to_owned())
}

/// A DDS timestamp in ns since the epoch.
pub fn timestamp_ns(t: Timestamp) -> u64 {
    let ticks = t.to_ticks();
    let (sec, frac) = (ticks >> 32, ticks & 0xffff_ffff);
    sec * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

#[cfg(test)]
mod tests {
    use super::typehash_of;

    #[test]
    fn the_type_hash_is_read_from_user_data_as_rmw_writes_it() {
        let h = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
        let mut ud = vec![0x50, 0, 0, 0];
        ud.extend_from_slice(format!("typehash={h};").as_bytes());
        assert_eq!(typehash_of(&ud).as_deref(), Some(h));
        let other = format!("enclave=/;typehash={h};");
        assert_eq!(typehash_of(other.as_bytes()).as_deref(), Some(h));
        assert_eq!(typehash_of(b""), None);
        assert_eq!(typehash_of(b"typehash=;"), None);
    }
}
