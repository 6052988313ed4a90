//! ROS 2, without a ROS install: exobench as a node of a lab's graph, on
//! the pure-Rust DDS stack `rustdds` ([`dds`]). The topics and their types
//! come from the testbed's ingest map, the same one that reads the lab's
//! recordings, so a lab declares its topics once ([`topics`]). Driving
//! the lab's exoskeleton through its command topic is the [`Ros2`]
//! transport ([`device`]; the message types in [`command`], the process
//! that zeroes the command should the session die in [`guardian`]); the
//! ROS tools see either session as a node ([`node`]). It is configured by
//! the testbed's `device.ros2`:
//!
//! ```yaml
//! device:
//!   ros2:
//!     domain: 0                 # else ROS_DOMAIN_ID, else 0; `--device ros2:DOMAIN` overrides
//!     interface: eth1           # optional: the network DDS keeps to
//!     node: /lab/exobench       # optional: the node the ROS tools see (default exobench)
//!     command:
//!       topic: /effort_controller/commands
//!       type: std_msgs/msg/Float64MultiArray   # or sensor_msgs/msg/JointState, control_msgs/msg/JointCommand
//!       joints: [l_hip, l_knee, r_hip, r_knee]   # the controller's joints, in its order
//! ```

pub mod command;
pub mod dds;
pub mod device;
pub mod guardian;
pub mod node;
pub mod topics;

use serde::Deserialize;

use crate::config::testbed::Testbed;
use crate::error::{Error, Result};
use crate::names::ACTUATED_JOINTS;
use crate::read::live::live_topics;
use crate::read::ros2types::dds_topic_name;
use crate::transport::{Endpoint, Opened, Transport};

/// How long a session waits for the lab's first state before its first tick.
pub const START_WAIT: std::time::Duration = std::time::Duration::from_secs(20);

/// The command message type the transport publishes by default.
pub const COMMAND_TYPE: &str = "std_msgs/msg/Float64MultiArray";

/// The testbed's `device.ros2` section.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Section {
    /// The ROS 2 domain; `None`: `ROS_DOMAIN_ID`, else 0.
    #[serde(default)]
    pub domain: Option<u16>,
    /// The network interface DDS discovery and multicast keep to (`eth1`);
    /// `None`: as ROS 2's discovery settings say ([`dds::networks`]).
    #[serde(default)]
    pub interface: Option<String>,
    /// The ROS 2 node exobench is to the ROS tools (`exobench`,
    /// `/lab/exobench`); `None`: [`node::DEFAULT_NODE`].
    #[serde(default)]
    pub node: Option<String>,
    /// Where the torques go.
    pub command: CommandSection,
}

/// The command topic.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandSection {
    /// The topic (`/effort_controller/commands`).
    pub topic: String,
    /// Its type: one of [`command::TYPES`] (default
    /// `std_msgs/msg/Float64MultiArray`).
    #[serde(rename = "type", default = "command_type")]
    pub msg_type: String,
    /// The actuated joints in the order of the message's `data`.
    pub joints: Vec<String>,
}

fn command_type() -> String {
    COMMAND_TYPE.to_owned()
}

impl Ros2Section {
    /// The testbed's section, checked; errors name the field.
    pub fn of(testbed: &Testbed) -> Result<(Ros2Section, device::JointOrder)> {
        let s: Ros2Section = testbed.device_section("ros2")?.ok_or_else(|| {
            Error::in_field(&testbed.origin, "device.ros2", "no section for ROS 2")
        })?;
        let at = |f: &str| format!("device.ros2.command.{f}");
        if dds_topic_name(&s.command.topic).is_none() {
            return Err(Error::in_field(
                &testbed.origin,
                at("topic"),
                format!("`{}` is not an absolute ROS 2 topic name", s.command.topic),
            ));
        }
        if command::CommandType::of(&s.command.msg_type).is_none() {
            return Err(Error::in_field(
                &testbed.origin,
                at("type"),
                format!(
                    "`{}`: commands go out as one of {}",
                    s.command.msg_type,
                    command::TYPES.join(", ")
                ),
            ));
        }
        let mut order = [usize::MAX; 4];
        for (i, name) in s.command.joints.iter().enumerate() {
            let Some(j) = ACTUATED_JOINTS.iter().position(|a| a == name) else {
                return Err(Error::in_field(
                    &testbed.origin,
                    at(&format!("joints[{i}]")),
                    format!(
                        "`{name}` is not an actuated joint ({})",
                        ACTUATED_JOINTS.join(", ")
                    ),
                ));
            };
            if order[j] != usize::MAX {
                return Err(Error::in_field(
                    &testbed.origin,
                    at(&format!("joints[{i}]")),
                    format!("`{name}` is named twice"),
                ));
            }
            order[j] = i;
        }
        if let Some(j) = order.iter().position(|o| *o == usize::MAX) {
            return Err(Error::in_field(
                &testbed.origin,
                at("joints"),
                format!(
                    "`{}` is missing: name each actuated joint once",
                    ACTUATED_JOINTS[j]
                ),
            ));
        }
        Ok((s, order))
    }
}

/// The ROS 2 transport: `--device ros2[:DOMAIN]`.
pub struct Ros2;

impl Transport for Ros2 {
    fn scheme(&self) -> &'static str {
        "ros2"
    }

    fn describe(&self) -> &'static str {
        "a lab's ROS 2 exoskeleton through its topics, ros2:DOMAIN"
    }

    fn default_address(&self, testbed: &Testbed) -> Result<Option<String>> {
        Ok(testbed
            .device_section::<Ros2Section>(self.scheme())?
            .and_then(|s| s.domain.map(|d| d.to_string())))
    }

    fn open(&self, e: &Endpoint) -> Result<Opened> {
        let tb = e.testbed;
        let (section, order) = Ros2Section::of(tb)?;
        let given = match e.address {
            Some(a) => Some(a.parse::<u16>().map_err(|_| {
                Error::Usage(format!("--device ros2:{a}: not a ROS 2 domain id (0..232)"))
            })?),
            None => section.domain,
        };
        let domain = dds::domain(given)?;
        let map = tb.ingest.as_ref().ok_or_else(|| {
            Error::in_field(
                &tb.origin,
                "ingest",
                "the ROS 2 device reads its state topics from the ingest map: add one",
            )
        })?;
        let all = live_topics(map, &tb.origin)?;
        let state = topics::state_topics(all, map, &tb.origin)?;
        if state.iter().any(|t| t.topic == section.command.topic) {
            return Err(Error::in_field(
                &tb.origin,
                "device.ros2.command.topic",
                format!(
                    "`{}` is also a state topic of the ingest map",
                    section.command.topic
                ),
            ));
        }
        let rate = map.rate_hz.unwrap_or(f64::from(tb.rates.log_hz));
        let interface = e.interface.or(section.interface.as_deref());
        let graph = dds::Graph::join(domain, interface)?;
        // A device's frames need every mapped topic: none is left out.
        let subs = topics::Topics::subscribe(&graph, state, map, &tb.origin, rate, None)?;
        let period = 1.0 / f64::from(tb.rates.control_hz);
        let (topic, msg_type) = (&section.command.topic, &section.command.msg_type);
        let writer = graph.command_writer(topic, msg_type, period)?;
        let node = node::NodeName::parse(
            e.node
                .or(section.node.as_deref())
                .unwrap_or(node::DEFAULT_NODE),
        )?;
        graph.announce(&node)?;
        // Started before the first command: from then on, whatever ends
        // this process, the last command is zero.
        let guardian = guardian::Guardian::spawn(&guardian::Watch {
            domain,
            interface: interface.map(str::to_owned),
            node: node.with_suffix("_guardian"),
            topic: topic.clone(),
            msg_type: msg_type.clone(),
            deadline_s: period,
            joints: section.command.joints.clone(),
        })?;
        let kind = command::CommandType::of(msg_type).unwrap_or(command::CommandType::MultiArray);
        let out = device::Commander {
            writer,
            encoder: command::CommandEncoder::new(kind, &section.command.joints),
            order,
        };
        let dev = device::Ros2Device::start(graph, subs, out, START_WAIT, Some(guardian))?;
        let thread = dev.thread();
        Ok(Opened {
            device: Box::new(dev),
            name: format!("ros2:{domain}"),
            frame_sync: 0.5,
            // The lab's first state came during `start`: frames follow.
            first_frame_s: crate::transport::FIRST_FRAME_S,
            threads: vec![thread],
            notes: Vec::new(),
            replayed: None,
            holds_until_armed: false,
        })
    }
}
