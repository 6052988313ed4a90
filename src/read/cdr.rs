//! A CDR decoder driven by a parsed `ros2msg` schema.
//!
//! A [`Plan`] is compiled once per channel from the schema and the field
//! paths wanted (`position`, `wrench.force.x`, `data`, `header.stamp.sec`);
//! decoding a message then walks the bytes, appends wanted numbers (as f64)
//! and string byte ranges to reused buffers and skips the rest, so decoding
//! allocates nothing once the buffers have grown. Both byte orders of plain
//! CDR (XCDR1) are read; alignment counts from the end of the 4-byte
//! encapsulation header, 8-byte types aligned to 8, as ROS 2 writes them.
//! Every read is bounds-checked: bytes that do not match the schema are an
//! error naming the field and the byte offset, never a panic.
//!
//! Only the fields on the way to a wanted value are compiled into nodes
//! (with their siblings, to skip them); every other nested message is
//! skipped by its type, so a schema whose types branch compiles to a plan
//! of its wanted paths' size ([`Limits::decoder_nodes`] caps it), and
//! decoding takes steps bounded by the message's bytes, as every element
//! takes at least one byte (see [`crate::read::ros2msg`]).

use std::collections::BTreeMap;

use crate::config::limits::Limits;
use crate::read::ros2msg::{Arity, BaseType, Primitive, Registry, SchemaError};

#[derive(Debug, Clone)]
enum Node {
    Prim {
        prim: Primitive,
        arity: Arity,
        slot: Slot,
        path: String,
    },
    Msg {
        fields: Vec<Node>,
        arity: Arity,
        path: String,
    },
    /// A nested message with nothing wanted in it: skipped by its type.
    Skip {
        ty: usize,
        arity: Arity,
        path: String,
    },
}

/// One field of a type, for skipping: element and array-ness.
#[derive(Debug, Clone, Copy)]
enum Elem {
    Prim(Primitive),
    Msg(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    None,
    Num(usize),
    Str(usize),
}

/// Decoded values of one message, buffers reused across messages.
#[derive(Debug, Clone, Default)]
pub struct Decoded {
    /// Numbers of each wanted numeric path, in the order wanted.
    pub nums: Vec<Vec<f64>>,
    /// Byte ranges (start, end) in the message of each wanted string path.
    pub strs: Vec<Vec<(usize, usize)>>,
}

/// Why a message did not decode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeError {
    /// The field being read.
    pub field: String,
    /// Byte offset in the message.
    pub offset: usize,
    /// What went wrong.
    pub message: String,
}

/// A compiled decoder for one message type.
#[derive(Debug, Clone)]
pub struct Plan {
    root: Vec<Node>,
    /// Every type's fields by index, for skipping.
    types: Vec<Vec<(Elem, Arity)>>,
    /// The wanted paths that exist, with their slot: (path, is_string, index).
    slots: Vec<(String, bool, usize)>,
    /// How many of them are numeric.
    n_num: usize,
}

/// What compiling a plan needs at every level.
struct Compiler<'a> {
    reg: &'a Registry,
    index: BTreeMap<&'a str, usize>,
    wanted: &'a [&'a str],
    slots: Vec<(String, bool, usize)>,
    nodes: usize,
    max_nodes: usize,
}

impl Compiler<'_> {
    /// Whether a wanted path lies below `path`.
    fn leads_somewhere(&self, path: &str) -> bool {
        self.wanted.iter().any(|w| {
            w.len() > path.len() && w.starts_with(path) && w.as_bytes()[path.len()] == b'.'
        })
    }

    fn compile(&mut self, ty: &str, prefix: &str) -> Result<Vec<Node>, SchemaError> {
        let mut out = Vec::new();
        for f in &self.reg.defs[ty].fields {
            self.nodes += 1;
            crate::budget::charge(1);
            let path = if prefix.is_empty() {
                f.name.clone()
            } else {
                format!("{prefix}.{}", f.name)
            };
            if self.nodes > self.max_nodes {
                return Err(SchemaError {
                    line: 0,
                    field: path,
                    message: format!(
                        "the decoder needs more than the budget of {} nodes",
                        self.max_nodes
                    ),
                    budget: Some("decoder_nodes"),
                });
            }
            match &f.base {
                BaseType::Primitive(p) => {
                    // Values inside sequences of messages are not taken.
                    let slot = if self.wanted.contains(&path.as_str()) {
                        let is_str = matches!(p, Primitive::String | Primitive::WString);
                        let idx = self.slots.iter().filter(|s| s.1 == is_str).count();
                        self.slots.push((path.clone(), is_str, idx));
                        if is_str {
                            Slot::Str(idx)
                        } else {
                            Slot::Num(idx)
                        }
                    } else {
                        Slot::None
                    };
                    out.push(Node::Prim {
                        prim: *p,
                        arity: f.arity,
                        slot,
                        path,
                    });
                }
                BaseType::Message(m) => {
                    let live = f.arity != Arity::Sequence
                        && !self.reg.defs[m].fields.is_empty()
                        && self.leads_somewhere(&path);
                    if live {
                        let fields = self.compile(m, &path)?;
                        out.push(Node::Msg {
                            fields,
                            arity: f.arity,
                            path,
                        });
                    } else {
                        out.push(Node::Skip {
                            ty: self.index[m.as_str()],
                            arity: f.arity,
                            path,
                        });
                    }
                }
            }
        }
        Ok(out)
    }
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
    /// Elements visited (charged to the work counter once per message).
    steps: u64,
}

impl Reader<'_> {
    #[cold]
    #[inline(never)]
    fn fail(&self, field: &str, message: &str) -> DecodeError {
        DecodeError {
            field: field.to_owned(),
            offset: self.pos,
            message: message.to_owned(),
        }
    }

    #[inline]
    fn align(&mut self, n: usize, field: &str) -> Result<(), DecodeError> {
        let rel = self.pos - 4;
        let pad = (n - rel % n) % n;
        if self.pos + pad > self.data.len() {
            return Err(self.fail(field, "message ends inside padding"));
        }
        self.pos += pad;
        Ok(())
    }

    #[inline]
    fn take(&mut self, n: usize, field: &str) -> Result<&[u8], DecodeError> {
        let Some(s) = self.data.get(self.pos..self.pos.saturating_add(n)) else {
            return Err(self.ends(n, field));
        };
        self.pos += n;
        Ok(s)
    }

    #[cold]
    #[inline(never)]
    fn ends(&self, n: usize, field: &str) -> DecodeError {
        self.fail(
            field,
            &format!(
                "message ends: {n} more bytes needed, {} left",
                self.data.len() - self.pos
            ),
        )
    }

    #[inline]
    fn u32(&mut self, field: &str) -> Result<u32, DecodeError> {
        self.align(4, field)?;
        let b = self.take(4, field)?;
        let a = [b[0], b[1], b[2], b[3]];
        Ok(if self.big_endian {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        })
    }

    #[inline]
    fn string(&mut self, p: Primitive, field: &str) -> Result<(usize, usize), DecodeError> {
        let len = self.u32(field)? as usize;
        let unit = if p == Primitive::WString { 4 } else { 1 };
        let start = self.pos;
        let bytes = len
            .checked_mul(unit)
            .ok_or_else(|| self.fail(field, "string length overflows"))?;
        self.take(bytes, field)?;
        // Drop the terminating null of a plain string.
        let end = if p == Primitive::String && len > 0 && self.data[self.pos - 1] == 0 {
            self.pos - 1
        } else {
            self.pos
        };
        Ok((start, end))
    }

    #[inline]
    fn count(&mut self, arity: Arity, field: &str) -> Result<usize, DecodeError> {
        Ok(match arity {
            Arity::Single => 1,
            Arity::Fixed(n) => n,
            Arity::Sequence => {
                let n = self.u32(field)? as usize;
                // Each element takes at least one byte: a larger count is corrupt.
                if n > self.data.len() - self.pos {
                    return Err(self.fail(
                        field,
                        &format!(
                            "sequence of {n} elements in {} bytes",
                            self.data.len() - self.pos
                        ),
                    ));
                }
                n
            }
        })
    }
}

impl Plan {
    /// Compiles a decoder for the registry's root type, collecting `wanted`
    /// paths, within `limits`.
    pub fn new(reg: &Registry, wanted: &[&str], limits: &Limits) -> Result<Plan, SchemaError> {
        let index: BTreeMap<&str, usize> = reg
            .defs
            .keys()
            .enumerate()
            .map(|(i, k)| (k.as_str(), i))
            .collect();
        let types = reg
            .defs
            .values()
            .map(|d| {
                d.fields
                    .iter()
                    .map(|f| {
                        let e = match &f.base {
                            BaseType::Primitive(p) => Elem::Prim(*p),
                            BaseType::Message(m) => Elem::Msg(index[m.as_str()]),
                        };
                        (e, f.arity)
                    })
                    .collect()
            })
            .collect();
        let mut c = Compiler {
            reg,
            index,
            wanted,
            slots: Vec::new(),
            nodes: 0,
            max_nodes: limits.decoder_nodes,
        };
        let root = c.compile(&reg.root, "")?;
        let slots = c.slots;
        let n_num = slots.iter().filter(|s| !s.1).count();
        Ok(Plan {
            root,
            types,
            slots,
            n_num,
        })
    }

    /// Index of a wanted numeric path in [`Decoded::nums`], if the type has it.
    pub fn num_slot(&self, path: &str) -> Option<usize> {
        self.slots.iter().find(|s| s.0 == path && !s.1).map(|s| s.2)
    }

    /// Index of a wanted string path in [`Decoded::strs`], if the type has it.
    pub fn str_slot(&self, path: &str) -> Option<usize> {
        self.slots.iter().find(|s| s.0 == path && s.1).map(|s| s.2)
    }

    /// Decodes one CDR message into `out` (cleared first).
    pub fn decode(&self, data: &[u8], out: &mut Decoded) -> Result<(), DecodeError> {
        let n_num = self.n_num;
        let n_str = self.slots.len() - n_num;
        out.nums.resize_with(n_num, Vec::new);
        out.strs.resize_with(n_str, Vec::new);
        out.nums.iter_mut().for_each(Vec::clear);
        out.strs.iter_mut().for_each(Vec::clear);
        if data.len() < 4 {
            return Err(DecodeError {
                field: String::new(),
                offset: 0,
                message: "shorter than the CDR encapsulation header".into(),
            });
        }
        let big_endian = match data[1] {
            0x00 | 0x02 => true,
            0x01 | 0x03 => false,
            other => {
                return Err(DecodeError {
                    field: String::new(),
                    offset: 1,
                    message: format!("unknown CDR encapsulation kind {other:#04x}"),
                })
            }
        };
        let mut r = Reader {
            data,
            pos: 4,
            big_endian,
            steps: 0,
        };
        let done = walk(&self.root, &self.types, &mut r, out);
        crate::budget::charge(r.steps);
        done
    }
}

/// Appends the numbers of a contiguous array of `p` to `out`.
fn convert(p: Primitive, raw: &[u8], be: bool, out: &mut Vec<f64>) {
    macro_rules! each {
        ($t:ty, $n:expr) => {
            out.extend(raw.chunks_exact($n).map(|c| {
                let mut a = [0u8; $n];
                a.copy_from_slice(c);
                (if be {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }))
        };
    }
    match p {
        Primitive::Bool | Primitive::U8 => out.extend(raw.iter().map(|b| f64::from(*b))),
        Primitive::I8 => out.extend(raw.iter().map(|b| f64::from(*b as i8))),
        Primitive::I16 => each!(i16, 2),
        Primitive::U16 => each!(u16, 2),
        Primitive::I32 => each!(i32, 4),
        Primitive::U32 => each!(u32, 4),
        Primitive::I64 => each!(i64, 8),
        Primitive::U64 => each!(u64, 8),
        Primitive::F32 => each!(f32, 4),
        Primitive::F64 => each!(f64, 8),
        Primitive::String | Primitive::WString => {}
    }
}

fn walk(
    nodes: &[Node],
    types: &[Vec<(Elem, Arity)>],
    r: &mut Reader<'_>,
    out: &mut Decoded,
) -> Result<(), DecodeError> {
    for n in nodes {
        r.steps += 1;
        match n {
            Node::Prim {
                prim,
                arity,
                slot,
                path,
            } => {
                let count = r.count(*arity, path)?;
                match prim {
                    Primitive::String | Primitive::WString => {
                        for _ in 0..count {
                            r.steps += 1;
                            let range = r.string(*prim, path)?;
                            if let Slot::Str(i) = slot {
                                out.strs[*i].push(range);
                            }
                        }
                    }
                    p => {
                        if let Slot::Num(i) = slot {
                            if count > 0 {
                                // Elements are contiguous once the first is aligned:
                                // one bounds check, then a tight conversion loop.
                                r.align(p.size(), path)?;
                                let bytes = count
                                    .checked_mul(p.size())
                                    .ok_or_else(|| r.fail(path, "array too large"))?;
                                let be = r.big_endian;
                                let raw = r.take(bytes, path)?;
                                convert(*p, raw, be, &mut out.nums[*i]);
                            }
                        } else if count > 0 {
                            // Skip without converting: align once, then the elements are contiguous.
                            r.align(p.size(), path)?;
                            let bytes = count
                                .checked_mul(p.size())
                                .ok_or_else(|| r.fail(path, "array too large"))?;
                            r.take(bytes, path)?;
                        }
                    }
                }
            }
            Node::Msg {
                fields,
                arity,
                path,
            } => {
                let count = r.count(*arity, path)?;
                for _ in 0..count {
                    walk(fields, types, r, out)?;
                }
            }
            Node::Skip { ty, arity, path } => {
                let count = r.count(*arity, path)?;
                skip_n(types, *ty, count, r, path)?;
            }
        }
    }
    Ok(())
}

/// Skips `count` messages of type `ty`: a type without fields is one byte
/// each, so an array of them is skipped at once, whatever its length.
fn skip_n(
    types: &[Vec<(Elem, Arity)>],
    ty: usize,
    count: usize,
    r: &mut Reader<'_>,
    path: &str,
) -> Result<(), DecodeError> {
    if types[ty].is_empty() {
        // ROS 2 writes a type without fields as one uint8.
        r.take(count, path)?;
        return Ok(());
    }
    for _ in 0..count {
        skip(types, ty, r, path)?;
    }
    Ok(())
}

/// Skips one message of type `ty`; errors name `path`, the skipped field.
/// Every element takes at least a byte, so the steps are bounded by the
/// bytes left.
fn skip(
    types: &[Vec<(Elem, Arity)>],
    ty: usize,
    r: &mut Reader<'_>,
    path: &str,
) -> Result<(), DecodeError> {
    for &(e, arity) in &types[ty] {
        r.steps += 1;
        let count = r.count(arity, path)?;
        match e {
            Elem::Prim(p @ (Primitive::String | Primitive::WString)) => {
                for _ in 0..count {
                    r.steps += 1;
                    r.string(p, path)?;
                }
            }
            Elem::Prim(p) => {
                if count > 0 {
                    r.align(p.size(), path)?;
                    let bytes = count
                        .checked_mul(p.size())
                        .ok_or_else(|| r.fail(path, "array too large"))?;
                    r.take(bytes, path)?;
                }
            }
            Elem::Msg(t) => skip_n(types, t, count, r, path)?,
        }
    }
    Ok(())
}
