//! The node the ROS tools see. A DDS participant is a ROS 2 node to
//! `ros2 node list` and `ros2 node info` only once it publishes
//! `ros_discovery_info` (`rmw_dds_common/msg/ParticipantEntitiesInfo`):
//! its GID, and for each node its namespace, its name and the GIDs of
//! its readers and writers. Every rmw does so; exobench's graph does too,
//! once its endpoints exist ([`super::dds::Graph::announce`]).
//!
//! A GID is the endpoint's 16-octet DDS GUID. Up to Humble `Gid` held 24
//! octets (the GUID, then zeros); since Iron it holds 16. `ROS_DISTRO`
//! (set by every ROS 2 setup script) picks: `humble` or older, 24;
//! anything else or unset, 16.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::record::cdr::Cdr;

/// The DDS topic ROS 2 shares its nodes on (no `rt/` prefix: it is not a
/// ROS topic).
pub const DISCOVERY_TOPIC: &str = "ros_discovery_info";
/// Its ROS 2 type.
pub const DISCOVERY_TYPE: &str = "rmw_dds_common/msg/ParticipantEntitiesInfo";
/// The node name when none is given.
pub const DEFAULT_NODE: &str = "exobench";

/// A node's namespace and name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NodeName {
    /// `/`, or `/lab/exo`.
    pub namespace: String,
    /// `exobench`.
    pub name: String,
}

impl NodeName {
    /// `exobench` (in `/`) or `/lab/exobench` (in `/lab`): each token
    /// letters, digits and `_`, not starting with a digit, as ROS 2's
    /// names are.
    pub fn parse(s: &str) -> Result<NodeName> {
        let bad = |why: &str| Error::Usage(format!("the ROS 2 node name `{s}`: {why}"));
        let (namespace, name) = match s.rsplit_once('/') {
            None => ("/".to_owned(), s),
            Some(("", name)) => ("/".to_owned(), name),
            Some((ns, name)) if ns.starts_with('/') => (ns.to_owned(), name),
            Some(_) => return Err(bad("a namespace starts with `/`")),
        };
        let token = |t: &str| {
            !t.is_empty()
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !t.starts_with(|c: char| c.is_ascii_digit())
        };
        if !token(name) {
            return Err(bad(
                "a name is letters, digits and `_`, not starting with a digit",
            ));
        }
        if namespace != "/" && !namespace[1..].split('/').all(token) {
            return Err(bad("each namespace token is letters, digits and `_`"));
        }
        Ok(NodeName {
            namespace,
            name: name.to_owned(),
        })
    }

    /// The node's full name, as `ros2 node list` prints it.
    pub fn full(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.name)
        } else {
            format!("{}/{}", self.namespace, self.name)
        }
    }

    /// A node beside this one, in its namespace: `exobench_guardian`.
    pub fn with_suffix(&self, suffix: &str) -> NodeName {
        NodeName {
            namespace: self.namespace.clone(),
            name: format!("{}{suffix}", self.name),
        }
    }
}

/// The GID width `ROS_DISTRO` asks for: 24 octets up to Humble, else 16.
pub fn gid_width() -> usize {
    let distro = std::env::var("ROS_DISTRO").unwrap_or_default();
    let old = [
        "ardent", "bouncy", "crystal", "dashing", "eloquent", "foxy", "galactic", "humble",
    ];
    if old.contains(&distro.trim().to_ascii_lowercase().as_str()) {
        24
    } else {
        16
    }
}

/// A `ParticipantEntitiesInfo` message (with its encapsulation header):
/// the participant's GID and one node with its readers and writers, each
/// GID `width` octets.
pub fn entities_info(
    participant: [u8; 16],
    node: &NodeName,
    readers: &[[u8; 16]],
    writers: &[[u8; 16]],
    width: usize,
) -> Vec<u8> {
    let mut cdr = Cdr::default();
    let pad = [0u8; 8];
    let gid = |cdr: &mut Cdr, g: &[u8; 16]| {
        cdr.octets(g)
            .octets(&pad[..width.saturating_sub(16).min(8)]);
    };
    cdr.begin();
    gid(&mut cdr, &participant);
    cdr.u32(1);
    cdr.string(&node.namespace).string(&node.name);
    for list in [readers, writers] {
        cdr.u32(list.len() as u32);
        for g in list {
            gid(&mut cdr, g);
        }
    }
    cdr.bytes().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_names_are_ros_2_names() {
        let n = NodeName::parse("exobench").unwrap();
        assert_eq!(
            (n.namespace.as_str(), n.full().as_str()),
            ("/", "/exobench")
        );
        let n = NodeName::parse("/lab/exo_1").unwrap();
        assert_eq!((n.namespace.as_str(), n.name.as_str()), ("/lab", "exo_1"));
        for bad in ["", "1exo", "ex-o", "lab/exo", "/la b/exo", "/exo/"] {
            assert!(NodeName::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_message_lays_out_as_its_definition() {
        let node = NodeName::parse("/lab/exo").unwrap();
        let m = entities_info([7; 16], &node, &[[1; 16]], &[[2; 16], [3; 16]], 16);
        // Header, GID, 1 node, "/lab\0" (len 5), pad to 4, "exo\0", then
        // 1 reader and 2 writers of 16 octets each.
        assert_eq!(&m[..4], &[0, 1, 0, 0]);
        assert_eq!(&m[4..20], &[7; 16]);
        assert_eq!(
            m.len(),
            4 + 16 + 4 + (4 + 5) + 3 + (4 + 4) + 4 + 16 + 4 + 32
        );
        let wide = entities_info([7; 16], &node, &[], &[], 24);
        assert_eq!(&wide[20..28], &[0; 8]);
    }
}
