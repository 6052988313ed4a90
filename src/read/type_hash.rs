//! The RIHS01 type hash of a ROS 2 message type (REP 2016), from its
//! `ros2msg` definition: what a ROS 2 node since Iron shares for each of
//! its endpoints (`typehash=RIHS01_…;` in USER_DATA), and what
//! `ros2 topic info -v` shows.
//!
//! The hash is the SHA-256 of a JSON text of the type's description: its
//! name and fields (each field's name, type id, array capacity, string
//! capacity and nested type's name; no constants, no default values),
//! then the description of every type it refers to, at any depth, sorted
//! by name. A type without fields gets the one `uint8` field ROS 2 gives
//! it. The JSON separates items by `, ` and keys by `: `, in that order of
//! keys, as the reference generator writes it.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use crate::config::limits::Limits;
use crate::digest::sha256;
use crate::read::ros2msg::{BaseType, MsgDef, Registry, SchemaError};

/// The RIHS01 hash of type `name` (`sensor_msgs/msg/JointState`) given
/// its definition with its dependencies, as `RIHS01_<64 hex digits>`.
pub fn type_hash(name: &str, definition: &str) -> Result<String, SchemaError> {
    let reg = Registry::parse(name, definition, &Limits::default())?;
    Ok(format!("RIHS01_{}", sha256(description(&reg)?.as_bytes())))
}

/// The hashed JSON text of a parsed type.
pub fn description(reg: &Registry) -> Result<String, SchemaError> {
    let mut referenced = BTreeSet::new();
    let mut todo = vec![reg.root.clone()];
    while let Some(t) = todo.pop() {
        for f in &def(reg, &t)?.fields {
            if let BaseType::Message(m) = &f.base {
                if referenced.insert(full_name(m)) {
                    todo.push(m.clone());
                }
            }
        }
    }
    let mut s = String::from("{\"type_description\": ");
    individual(&mut s, reg, &reg.root)?;
    s.push_str(", \"referenced_type_descriptions\": [");
    // Sorted by the full name the description carries.
    for (k, t) in referenced.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        individual(&mut s, reg, &short_name(t))?;
    }
    s.push_str("]}");
    Ok(s)
}

fn def<'a>(reg: &'a Registry, name: &str) -> Result<&'a MsgDef, SchemaError> {
    reg.defs.get(name).ok_or_else(|| SchemaError {
        line: 0,
        field: name.to_owned(),
        message: "the definition refers to this type but does not define it".into(),
        budget: None,
    })
}

/// `pkg/Name` → `pkg/msg/Name`.
fn full_name(name: &str) -> String {
    match name.split_once('/') {
        Some((pkg, n)) if !n.contains('/') => format!("{pkg}/msg/{n}"),
        _ => name.to_owned(),
    }
}

/// `pkg/msg/Name` → `pkg/Name`, the registry's key.
fn short_name(name: &str) -> String {
    crate::read::ros2msg::normalize(name)
}

fn json_str(s: &mut String, v: &str) {
    s.push_str(&serde_json::Value::String(v.to_owned()).to_string());
}

/// One type's own description: its name and fields.
fn individual(s: &mut String, reg: &Registry, name: &str) -> Result<(), SchemaError> {
    s.push_str("{\"type_name\": ");
    json_str(s, &full_name(name));
    s.push_str(", \"fields\": [");
    let fields = &def(reg, name)?.fields;
    if fields.is_empty() {
        field(s, "structure_needs_at_least_one_member", (3, 0, 0, ""));
    }
    for (k, f) in fields.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        let nested = match &f.base {
            BaseType::Message(m) => full_name(m),
            BaseType::Primitive(_) => String::new(),
        };
        let (id, capacity, string_capacity) =
            field_type(&f.written).ok_or_else(|| SchemaError {
                line: 0,
                field: format!("{name}.{}", f.name),
                message: format!("type `{}` has no type id", f.written),
                budget: None,
            })?;
        field(s, &f.name, (id, capacity, string_capacity, &nested));
    }
    s.push_str("]}");
    Ok(())
}

fn field(
    s: &mut String,
    name: &str,
    (id, capacity, string_capacity, nested): (u32, u64, u64, &str),
) {
    s.push_str("{\"name\": ");
    json_str(s, name);
    let _ = write!(
        s,
        ", \"type\": {{\"type_id\": {id}, \"capacity\": {capacity}, \"string_capacity\": {string_capacity}, \"nested_type_name\": "
    );
    json_str(s, nested);
    s.push_str("}}");
}

/// A written type's (type id, capacity, string capacity), by the ids of
/// `type_description_interfaces/msg/FieldType`: a fixed array adds 48 to
/// its element's id, a bounded sequence 96, an unbounded one 144.
fn field_type(written: &str) -> Option<(u32, u64, u64)> {
    let (base, array) = match written.split_once('[') {
        Some((b, rest)) => (b, Some(rest.strip_suffix(']')?)),
        None => (written, None),
    };
    let (base, bound) = match base.split_once("<=") {
        Some((b, n)) => (b, Some(n.parse::<u64>().ok()?)),
        None => (base, None),
    };
    let element = match (base, bound) {
        ("string", Some(_)) => 21,
        ("wstring", Some(_)) => 22,
        (_, Some(_)) => return None,
        ("int8", _) => 2,
        // ROS 2 reads a definition's `char` as `uint8`, and `byte` as an octet.
        ("uint8" | "char", _) => 3,
        ("int16", _) => 4,
        ("uint16", _) => 5,
        ("int32", _) => 6,
        ("uint32", _) => 7,
        ("int64", _) => 8,
        ("uint64", _) => 9,
        ("float32", _) => 10,
        ("float64", _) => 11,
        ("bool", _) => 15,
        ("byte", _) => 16,
        ("string", _) => 17,
        ("wstring", _) => 18,
        _ => 1,
    };
    let string_capacity = bound.unwrap_or(0);
    Some(match array {
        None => (element, 0, string_capacity),
        Some("") => (element + 144, 0, string_capacity),
        Some(a) => match a.strip_prefix("<=") {
            Some(n) => (element + 96, n.parse().ok()?, string_capacity),
            None => (element + 48, a.parse().ok()?, string_capacity),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hash ROS 2 Jazzy reports for `std_msgs/msg/String`.
    #[test]
    fn a_string_message_has_its_published_hash() {
        assert_eq!(
            type_hash("std_msgs/msg/String", "string data").unwrap(),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
    }

    /// The hash control_msgs' generated code carries for its
    /// `JointCommand` (rosidl_generator_c's `get_type_hash`).
    #[test]
    fn joint_command_has_its_generated_hash() {
        let def = crate::read::ros2types::JOINT_COMMAND;
        assert_eq!(
            type_hash("control_msgs/msg/JointCommand", def).unwrap(),
            "RIHS01_6080a1df9d28b6badffa5efb27d4ba4ae657c4f6dd2b519b178a32db12405985"
        );
    }

    #[test]
    fn field_types_take_the_type_ids_and_bounds() {
        assert_eq!(field_type("float64"), Some((11, 0, 0)));
        assert_eq!(field_type("string<=256"), Some((21, 0, 256)));
        assert_eq!(field_type("uint8[16]"), Some((51, 16, 0)));
        assert_eq!(field_type("float64[]"), Some((155, 0, 0)));
        assert_eq!(field_type("string<=8[<=3]"), Some((117, 3, 8)));
        assert_eq!(field_type("geometry_msgs/Vector3"), Some((1, 0, 0)));
        assert_eq!(field_type("float64<=3"), None);
    }
}
