//! `ros2msg` schemas: the message definitions an MCAP file stores for its
//! ROS 2 channels, parsed into a type registry so that any lab's custom
//! message decodes, not only a fixed list.
//!
//! Accepted: the main definition followed by its dependencies, each after a
//! line of `=` and a `MSG: pkg/Name` line; comments (`#`); constants
//! (`int32 X=1`), which take no space in a message; default values after a
//! field name; primitive types (`bool byte char int8..uint64 float32 float64
//! string wstring`, and ROS 1 `time`/`duration`); bounded strings
//! (`string<=10`); fixed arrays (`float64[3]`), unbounded (`float64[]`) and
//! bounded (`float64[<=5]`) sequences; nested types by full name
//! (`geometry_msgs/Vector3`, `geometry_msgs/msg/Vector3`), by bare name in the
//! same package, and `Header` for `std_msgs/Header`.
//!
//! A schema is hostile input: its text is capped at
//! [`Limits::schema_bytes`], its nesting at [`Limits::schema_depth`] (checked
//! in time linear in the schema, each type visited once), a recursive type
//! is refused, and so is a fixed array of no elements, so that every
//! element on the wire takes at least one byte (a type without fields
//! takes one, the `uint8` ROS 2 writes for it) and decoding is bounded by
//! the message's bytes.

use std::collections::BTreeMap;

use crate::config::limits::Limits;

/// A primitive CDR type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    /// `bool`.
    Bool,
    /// `int8`, `byte`, `char`.
    I8,
    /// `uint8`.
    U8,
    /// `int16`.
    I16,
    /// `uint16`.
    U16,
    /// `int32`.
    I32,
    /// `uint32`.
    U32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
    /// `string`.
    String,
    /// `wstring` (UTF-32 code units in ROS 2 CDR).
    WString,
}

impl Primitive {
    fn parse(s: &str) -> Option<Primitive> {
        // Bounded strings: `string<=10`.
        let base = s.split("<=").next().unwrap_or(s);
        Some(match base {
            "bool" => Primitive::Bool,
            "int8" | "byte" | "char" => Primitive::I8,
            "uint8" => Primitive::U8,
            "int16" => Primitive::I16,
            "uint16" => Primitive::U16,
            "int32" => Primitive::I32,
            "uint32" => Primitive::U32,
            "int64" => Primitive::I64,
            "uint64" => Primitive::U64,
            "float32" => Primitive::F32,
            "float64" => Primitive::F64,
            "string" => Primitive::String,
            "wstring" => Primitive::WString,
            _ => return None,
        })
    }

    /// Size and alignment in bytes (strings: their length prefix).
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool | Primitive::I8 | Primitive::U8 => 1,
            Primitive::I16 | Primitive::U16 => 2,
            Primitive::I32
            | Primitive::U32
            | Primitive::F32
            | Primitive::String
            | Primitive::WString => 4,
            Primitive::I64 | Primitive::U64 | Primitive::F64 => 8,
        }
    }
}

/// The type of one field, before array-ness.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    /// A primitive.
    Primitive(Primitive),
    /// A nested message, by full name `pkg/Name`.
    Message(String),
}

/// How many of a field there are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    /// One.
    Single,
    /// A fixed-size array.
    Fixed(usize),
    /// A sequence with a length prefix (bounded or not).
    Sequence,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Name.
    pub name: String,
    /// Element type.
    pub base: BaseType,
    /// Array-ness.
    pub arity: Arity,
    /// The type as the definition writes it (`string<=10`, `byte[<=4]`):
    /// the bounds and the alias a type description keeps
    /// ([`crate::read::type_hash`]).
    pub written: String,
}

/// A message definition.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MsgDef {
    /// Fields in wire order.
    pub fields: Vec<Field>,
}

/// The definitions of one schema: the root type and its dependencies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Registry {
    /// Full name of the root type.
    pub root: String,
    /// Every definition by full name `pkg/Name`.
    pub defs: BTreeMap<String, MsgDef>,
}

/// `pkg/msg/Name` → `pkg/Name`.
pub fn normalize(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", n] => format!("{pkg}/{n}"),
        _ => name.to_owned(),
    }
}

fn package_of(name: &str) -> &str {
    name.split('/').next().unwrap_or("")
}

/// A schema problem: the 1-based line of the schema text, the field (a
/// path from the root type, or `Type.field`; empty when none) and what is
/// wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaError {
    /// Line of the schema text (0: not tied to one).
    pub line: usize,
    /// The field concerned.
    pub field: String,
    /// What is wrong.
    pub message: String,
    /// The reading budget it is over (its key under `ingest.limits`), if
    /// that is what is wrong.
    pub budget: Option<&'static str>,
}

impl SchemaError {
    fn at(line: usize, message: impl Into<String>) -> Self {
        SchemaError {
            line,
            field: String::new(),
            message: message.into(),
            budget: None,
        }
    }
}

impl Registry {
    /// Parses a `ros2msg` schema for the type `root_name` (as the schema
    /// record names it), within `limits`.
    pub fn parse(root_name: &str, text: &str, limits: &Limits) -> Result<Registry, SchemaError> {
        if text.len() > limits.schema_bytes {
            return Err(SchemaError {
                budget: Some("schema_bytes"),
                ..SchemaError::at(
                    0,
                    format!(
                        "the schema has {} bytes, over the budget of {}",
                        text.len(),
                        limits.schema_bytes
                    ),
                )
            });
        }
        crate::budget::charge(text.len() as u64);
        let root = normalize(root_name);
        let mut defs: BTreeMap<String, MsgDef> = BTreeMap::new();
        let mut current = root.clone();
        let mut def = MsgDef::default();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            if line.chars().all(|c| c == '=') && line.len() >= 3 {
                defs.insert(std::mem::take(&mut current), std::mem::take(&mut def));
                continue;
            }
            if let Some(name) = line.strip_prefix("MSG:") {
                current = normalize(name.trim());
                continue;
            }
            if current.is_empty() {
                return Err(SchemaError::at(
                    line_no,
                    "a definition after `===` must start with `MSG: pkg/Name`",
                ));
            }
            let mut it = line.split_whitespace();
            let (Some(ty), Some(rest)) = (it.next(), it.next()) else {
                return Err(SchemaError::at(
                    line_no,
                    format!("`{line}` is not `type name`"),
                ));
            };
            // Constants take no space on the wire.
            if rest.contains('=') || it.clone().next().is_some_and(|t| t.starts_with('=')) {
                continue;
            }
            let name = rest.to_owned();
            let (base_s, arity) = match ty.find('[') {
                None => (ty, Arity::Single),
                Some(b) => {
                    let inner = ty[b + 1..].strip_suffix(']').ok_or_else(|| {
                        SchemaError::at(line_no, format!("unclosed `[` in `{ty}`"))
                    })?;
                    let arity = if inner.is_empty() || inner.starts_with("<=") {
                        Arity::Sequence
                    } else {
                        match inner.parse() {
                            Ok(0) => {
                                return Err(SchemaError {
                                    line: line_no,
                                    field: name,
                                    message: "a fixed array of no elements".into(),
                                    budget: None,
                                })
                            }
                            Ok(n) => Arity::Fixed(n),
                            Err(_) => {
                                return Err(SchemaError::at(
                                    line_no,
                                    format!("array size `{inner}` is not a number"),
                                ))
                            }
                        }
                    };
                    (&ty[..b], arity)
                }
            };
            let base = match base_s {
                "time" | "duration" => BaseType::Message("builtin_interfaces/Time".into()),
                _ => match Primitive::parse(base_s) {
                    Some(p) => BaseType::Primitive(p),
                    None if base_s == "Header" => BaseType::Message("std_msgs/Header".into()),
                    None if base_s.contains('/') => BaseType::Message(normalize(base_s)),
                    None => BaseType::Message(format!("{}/{base_s}", package_of(&current))),
                },
            };
            def.fields.push(Field {
                name,
                base,
                arity,
                written: ty.to_owned(),
            });
        }
        if !current.is_empty() {
            defs.insert(current, def);
        }
        // ROS 1 `time` maps onto the ROS 2 definition when the schema lacks it.
        defs.entry("builtin_interfaces/Time".into())
            .or_insert_with(|| MsgDef {
                fields: vec![
                    Field {
                        name: "sec".into(),
                        base: BaseType::Primitive(Primitive::I32),
                        arity: Arity::Single,
                        written: "int32".into(),
                    },
                    Field {
                        name: "nanosec".into(),
                        base: BaseType::Primitive(Primitive::U32),
                        arity: Arity::Single,
                        written: "uint32".into(),
                    },
                ],
            });
        let reg = Registry { root, defs };
        reg.check(limits.schema_depth)?;
        Ok(reg)
    }

    /// Every nested type defined, none recursive, none nested deeper than
    /// `max_depth`: one depth-first walk, each type's depth memoized, so
    /// a schema whose types branch costs its size, not its expansion.
    fn check(&self, max_depth: usize) -> Result<(), SchemaError> {
        if !self.defs.contains_key(&self.root) {
            return Err(SchemaError::at(
                1,
                format!("no definition of the root type `{}`", self.root),
            ));
        }
        for (name, d) in &self.defs {
            for f in &d.fields {
                if let BaseType::Message(m) = &f.base {
                    if !self.defs.contains_key(m) {
                        return Err(SchemaError {
                            line: 1,
                            field: format!("{name}.{}", f.name),
                            message: format!(
                                "`{name}.{}` has type `{m}`, which the schema does not define",
                                f.name
                            ),
                            budget: None,
                        });
                    }
                }
            }
        }
        /// A type's state in the walk: on the current path, or done with its depth.
        enum Mark {
            Open,
            Done(usize),
        }
        fn depth<'r>(
            r: &'r Registry,
            t: &'r str,
            marks: &mut BTreeMap<&'r str, Mark>,
            level: usize,
            max: usize,
        ) -> Result<usize, SchemaError> {
            match marks.get(t) {
                Some(Mark::Done(d)) => return Ok(*d),
                Some(Mark::Open) => {
                    return Err(SchemaError {
                        line: 1,
                        field: t.to_owned(),
                        message: format!(
                            "the schema's types are recursive (`{t}` contains itself)"
                        ),
                        budget: None,
                    })
                }
                None => {}
            }
            if level > max {
                return Err(too_deep(t, max));
            }
            marks.insert(t, Mark::Open);
            let mut below = 0;
            for f in &r.defs[t].fields {
                crate::budget::charge(1);
                if let BaseType::Message(m) = &f.base {
                    below = below.max(depth(r, m, marks, level + 1, max)?);
                }
            }
            marks.insert(t, Mark::Done(below + 1));
            Ok(below + 1)
        }
        // A type met again is not walked again; the root's depth is the
        // longest chain, wherever it was first met.
        if depth(self, &self.root, &mut BTreeMap::new(), 1, max_depth)? > max_depth {
            return Err(too_deep(&self.root, max_depth));
        }
        Ok(())
    }
}

fn too_deep(t: &str, max: usize) -> SchemaError {
    SchemaError {
        line: 1,
        field: t.to_owned(),
        message: format!("types nest deeper than the budget of {max}"),
        budget: Some("schema_depth"),
    }
}
