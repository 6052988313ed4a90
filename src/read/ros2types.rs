//! The ROS 2 message types exobench knows without being told: their
//! `ros2msg` definitions (the main type, then each dependency after a line
//! of `=` and `MSG: pkg/Name`, as an MCAP file stores them), and the DDS
//! names ROS 2 gives them on the wire.
//!
//! A live ROS 2 session has no recording to read a schema from: DDS carries
//! the type's name, not its definition. These are the types of the
//! Wearable Walker's topics and of `ros2_control`'s common interfaces; a
//! lab's own type is defined in its testbed (`ingest.definitions`).

use crate::record::cdr::{JOINT_STATE, MULTI_ARRAY, WRENCH_STAMPED};

/// `std_msgs/msg/Float64`.
const FLOAT64: &str = "float64 data";
/// `std_msgs/msg/Float32`.
const FLOAT32: &str = "float32 data";
/// `std_msgs/msg/Float32MultiArray`.
const FLOAT32_MULTI_ARRAY: &str = "std_msgs/MultiArrayLayout layout\nfloat32[] data\n================================================================================\nMSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n================================================================================\nMSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride";
/// `geometry_msgs/msg/Wrench`.
const WRENCH: &str = "Vector3 force\nVector3 torque\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z";

/// `rmw_dds_common/msg/ParticipantEntitiesInfo`, as Iron and later define
/// it (a 16-octet Gid): what `ros_discovery_info` carries.
pub const PARTICIPANT_ENTITIES_INFO: &str = "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq\n================================================================================\nMSG: rmw_dds_common/Gid\nuint8[16] data\n================================================================================\nMSG: rmw_dds_common/NodeEntitiesInfo\nstring<=256 node_namespace\nstring<=256 node_name\nGid[] reader_gid_seq\nGid[] writer_gid_seq";
/// `control_msgs/msg/JointCommand`, as control_msgs defines it (merged in
/// 2026): a stamped command of one interface for named joints.
pub const JOINT_COMMAND: &str = "std_msgs/Header header\nstring[] joint_names\nstring interface_name\nfloat64[] values\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec";
/// `std_msgs/msg/String`.
const STRING: &str = "string data";

/// The built-in types, by the name `ros2 topic info` gives.
pub const BUILT_IN: &[(&str, &str)] = &[
    ("sensor_msgs/msg/JointState", JOINT_STATE),
    ("std_msgs/msg/Float64MultiArray", MULTI_ARRAY),
    ("std_msgs/msg/Float32MultiArray", FLOAT32_MULTI_ARRAY),
    ("std_msgs/msg/Float64", FLOAT64),
    ("std_msgs/msg/Float32", FLOAT32),
    ("geometry_msgs/msg/WrenchStamped", WRENCH_STAMPED),
    ("geometry_msgs/msg/Wrench", WRENCH),
    ("std_msgs/msg/String", STRING),
    ("control_msgs/msg/JointCommand", JOINT_COMMAND),
    (
        "rmw_dds_common/msg/ParticipantEntitiesInfo",
        PARTICIPANT_ENTITIES_INFO,
    ),
];

/// The definition of a built-in type; `None`: not built in.
pub fn built_in(name: &str) -> Option<&'static str> {
    BUILT_IN.iter().find(|(n, _)| *n == name).map(|(_, d)| *d)
}

/// The DDS type name of a ROS 2 type: `sensor_msgs/msg/JointState` is
/// `sensor_msgs::msg::dds_::JointState_`. `None`: not `pkg/msg/Name`.
pub fn dds_type_name(name: &str) -> Option<String> {
    let mut parts = name.split('/');
    let (pkg, kind, ty) = (parts.next()?, parts.next()?, parts.next()?);
    let ident = |s: &str| {
        !s.is_empty()
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !s.starts_with(|c: char| c.is_ascii_digit())
    };
    if parts.next().is_some() || !(ident(pkg) && ident(ty)) || !matches!(kind, "msg" | "srv") {
        return None;
    }
    Some(format!("{pkg}::{kind}::dds_::{ty}_"))
}

/// The DDS topic of a ROS 2 topic: `/joint_states` is `rt/joint_states`.
/// `None`: not an absolute ROS 2 name (`/` then tokens of letters, digits
/// and `_`, separated by `/`).
pub fn dds_topic_name(topic: &str) -> Option<String> {
    let rest = topic.strip_prefix('/')?;
    let ok = !rest.is_empty()
        && rest.split('/').all(|t| {
            !t.is_empty()
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !t.starts_with(|c: char| c.is_ascii_digit())
        });
    ok.then(|| format!("rt/{rest}"))
}

/// The ROS 2 name of a DDS type name: `sensor_msgs::msg::dds_::JointState_`
/// is `sensor_msgs/msg/JointState`; a name not of that form as it is.
pub fn ros2_type_name(dds: &str) -> String {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", ty] if ty.ends_with('_') => {
            format!("{pkg}/{kind}/{}", &ty[..ty.len() - 1])
        }
        _ => dds.to_owned(),
    }
}
