//! The command messages the ROS 2 transport publishes, one encoder for
//! the session and its guardian. A lab's controller takes one of:
//!
//! | `device.ros2.command.type` | what it carries |
//! |---|---|
//! | `std_msgs/msg/Float64MultiArray` (default) | the torques in the controller's joint order; the layout's one dimension is labelled with that order (`r_hip,r_knee,l_hip,l_knee`). A forward command controller's (`JointGroupEffortController`). No stamp. |
//! | `sensor_msgs/msg/JointState` | `header.stamp`, `name` (the joints), `effort` (the torques); `position` and `velocity` empty. |
//! | `control_msgs/msg/JointCommand` | `header.stamp`, `joint_names`, `interface_name: effort`, `values` (the torques). |
//!
//! The stamp is the tick's time on the wall clock: the session's clock
//! anchored to the wall clock at the first command, so stamps are as far
//! apart as the ticks, and a controller can tell a stale command by
//! comparing the stamp with its own time.

#[cfg(test)]
use crate::read::ros2types::JOINT_COMMAND;
use crate::record::cdr::Cdr;

/// The command types, by the name `ros2 topic info` gives.
pub const TYPES: [&str; 3] = [
    "std_msgs/msg/Float64MultiArray",
    "sensor_msgs/msg/JointState",
    "control_msgs/msg/JointCommand",
];

/// The `interface_name` of a torque command, as ros2_control names it.
const EFFORT: &str = "effort";

/// Which message a command goes out as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandType {
    /// `std_msgs/msg/Float64MultiArray`.
    MultiArray,
    /// `sensor_msgs/msg/JointState`.
    JointState,
    /// `control_msgs/msg/JointCommand`.
    JointCommand,
}

impl CommandType {
    /// The type named `name`; `None`: not one the transport publishes.
    pub fn of(name: &str) -> Option<CommandType> {
        Some(match name {
            "std_msgs/msg/Float64MultiArray" => CommandType::MultiArray,
            "sensor_msgs/msg/JointState" => CommandType::JointState,
            "control_msgs/msg/JointCommand" => CommandType::JointCommand,
            _ => return None,
        })
    }
}

/// Encodes commands for joints `names` (in the controller's order).
#[derive(Debug)]
pub struct CommandEncoder {
    kind: CommandType,
    names: Vec<String>,
    label: String,
    cdr: Cdr,
}

impl CommandEncoder {
    /// An encoder of `kind` for `names`.
    pub fn new(kind: CommandType, names: &[String]) -> CommandEncoder {
        CommandEncoder {
            kind,
            names: names.to_vec(),
            label: names.join(","),
            cdr: Cdr::default(),
        }
    }

    /// The message (with its encapsulation header) of `values`, one per
    /// name, stamped `ns` (ns since the epoch) where the type has a stamp.
    pub fn encode(&mut self, ns: u64, values: &[f64]) -> &[u8] {
        let names = &self.names;
        match self.kind {
            CommandType::MultiArray => self.cdr.multi_array_labelled(&self.label, values),
            CommandType::JointState => self.cdr.joint_state(ns, names, &[], &[], values),
            CommandType::JointCommand => {
                self.cdr
                    .begin()
                    .header(ns, "")
                    .strings(names)
                    .string(EFFORT)
                    .f64s(values);
                self.cdr.bytes()
            }
        }
    }
}

/// Wall-clock time for the session's clock: anchored at the first
/// command, so stamps keep the ticks' spacing.
#[derive(Debug, Default, Clone, Copy)]
pub struct Stamper {
    offset_ns: Option<i128>,
}

impl Stamper {
    /// The stamp of a command sent at session time `t` s.
    pub fn stamp(&mut self, t: f64) -> u64 {
        let tick_ns = (t * 1e9) as i128;
        let offset = *self.offset_ns.get_or_insert_with(|| {
            let wall = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as i128);
            wall - tick_ns
        });
        (tick_ns + offset).max(0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::limits::Limits;
    use crate::read::cdr::{Decoded, Plan};
    use crate::read::ros2msg::Registry;

    /// Each type decodes, by its definition, to what was encoded.
    #[test]
    fn each_command_type_decodes_by_its_definition() {
        let names: Vec<String> = ["r_hip", "r_knee"].iter().map(|s| s.to_string()).collect();
        let limits = Limits::default();
        for (ty, def, field) in [
            (
                "sensor_msgs/msg/JointState",
                crate::record::cdr::JOINT_STATE,
                "effort",
            ),
            ("control_msgs/msg/JointCommand", JOINT_COMMAND, "values"),
        ] {
            let mut enc = CommandEncoder::new(CommandType::of(ty).unwrap(), &names);
            let bytes = enc.encode(1_700_000_000_250_000_000, &[1.5, -2.0]).to_vec();
            let reg = Registry::parse(ty, def, &limits).unwrap();
            let plan = Plan::new(&reg, &[field, "header.stamp.sec"], &limits).unwrap();
            let mut got = Decoded::default();
            plan.decode(&bytes, &mut got).unwrap();
            assert_eq!(
                got.nums,
                vec![vec![1.5, -2.0], vec![1_700_000_000.0]],
                "{ty}"
            );
        }
    }

    #[test]
    fn stamps_keep_the_ticks_spacing() {
        let mut s = Stamper::default();
        let a = s.stamp(10.0);
        let b = s.stamp(10.004);
        assert_eq!(b - a, 4_000_000);
    }
}
