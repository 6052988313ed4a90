//! A small YAML value tree read with serde-saphyr, for the tolerant readers.
//!
//! EUROBENCH files in the wild are YAML only loosely: numbers hide in
//! strings (`[0.90 1.68 2.8]`, Octave matrices `[1 2; 3 4]`), `NaN` is
//! written plainly, keys carry spaces. Reading into a generic tree first and
//! interpreting it afterwards keeps those quirks in one place.

use std::fmt;
use std::path::Path;

use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

use crate::error::{Error, Place, Result};

/// A parsed YAML node.
#[derive(Debug, Clone, PartialEq)]
pub enum Yaml {
    /// `null`, `~` or an empty value.
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// Any number YAML recognised.
    Number(f64),
    /// Any other scalar.
    String(String),
    /// A block or flow list.
    Seq(Vec<Yaml>),
    /// A mapping, keys in file order (non-string keys rendered as text).
    Map(Vec<(String, Yaml)>),
}

impl<'de> Deserialize<'de> for Yaml {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_any(YamlVisitor)
    }
}

struct YamlVisitor;

impl<'de> Visitor<'de> for YamlVisitor {
    type Value = Yaml;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any YAML value")
    }
    fn visit_bool<E>(self, v: bool) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Number(v as f64))
    }
    fn visit_u64<E>(self, v: u64) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Number(v as f64))
    }
    fn visit_i128<E>(self, v: i128) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Number(v as f64))
    }
    fn visit_u128<E>(self, v: u128) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Number(v as f64))
    }
    fn visit_f64<E>(self, v: f64) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Number(v))
    }
    fn visit_str<E>(self, v: &str) -> std::result::Result<Yaml, E> {
        Ok(Yaml::String(v.to_owned()))
    }
    fn visit_string<E>(self, v: String) -> std::result::Result<Yaml, E> {
        Ok(Yaml::String(v))
    }
    fn visit_bytes<E>(self, v: &[u8]) -> std::result::Result<Yaml, E> {
        Ok(Yaml::String(String::from_utf8_lossy(v).into_owned()))
    }
    fn visit_unit<E>(self) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Null)
    }
    fn visit_none<E>(self) -> std::result::Result<Yaml, E> {
        Ok(Yaml::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> std::result::Result<Yaml, D::Error> {
        Yaml::deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> std::result::Result<Yaml, A::Error> {
        let mut v = Vec::new();
        while let Some(x) = a.next_element()? {
            v.push(x);
        }
        Ok(Yaml::Seq(v))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> std::result::Result<Yaml, A::Error> {
        let mut v = Vec::new();
        while let Some((k, x)) = a.next_entry::<Yaml, Yaml>()? {
            v.push((k.key_text(), x));
        }
        Ok(Yaml::Map(v))
    }
}

impl Yaml {
    /// Parses YAML text; `path` is only used to name the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Yaml> {
        let mut opts = options();
        opts.non_finite_float_policy = serde_saphyr::NonFiniteFloatPolicy::PassThrough;
        serde_saphyr::from_str_with_options::<Yaml>(text, opts).map_err(|e| yaml_error(path, e))
    }

    /// Reads and parses a YAML file.
    pub fn read(path: &Path) -> Result<Yaml> {
        let bytes = crate::budget::read_file(path, crate::budget::FILE_BYTES)?;
        let text = String::from_utf8(bytes)
            .map_err(|e| Error::in_field(path, "", format!("not UTF-8 text: {e}")))?;
        Yaml::parse(&text, path)
    }

    fn key_text(&self) -> String {
        match self {
            Yaml::String(s) => s.clone(),
            Yaml::Number(n) => crate::format::number::fmt_f64(*n),
            Yaml::Bool(b) => b.to_string(),
            Yaml::Null => String::new(),
            other => format!("{other:?}"),
        }
    }

    /// The entries of a mapping, or `None`.
    pub fn as_map(&self) -> Option<&[(String, Yaml)]> {
        match self {
            Yaml::Map(m) => Some(m),
            _ => None,
        }
    }

    /// Value of `key` in a mapping (exact match first, then case-insensitive).
    pub fn get(&self, key: &str) -> Option<&Yaml> {
        let m = self.as_map()?;
        m.iter()
            .find(|(k, _)| k == key)
            .or_else(|| m.iter().find(|(k, _)| k.eq_ignore_ascii_case(key)))
            .map(|(_, v)| v)
    }

    /// The scalar as text (numbers and booleans rendered), or `None` for collections.
    pub fn as_text(&self) -> Option<String> {
        match self {
            Yaml::String(s) => Some(s.clone()),
            Yaml::Number(_) | Yaml::Bool(_) => Some(self.key_text()),
            Yaml::Null => Some(String::new()),
            _ => None,
        }
    }

    /// The node as one number: a number, a numeric string, or a one-element list of either.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Yaml::Number(n) => Some(*n),
            Yaml::String(s) => parse_number(s.trim()),
            Yaml::Seq(v) if v.len() == 1 => v[0].as_f64(),
            _ => None,
        }
    }

    /// The node as a flat list of numbers, accepting every encoding seen in
    /// EUROBENCH files: a list of numbers, a number, a string of numbers
    /// separated by blanks, commas or semicolons (also inside a list), and
    /// `NaN`/`Inf` spelled in any case. An empty value is an empty list.
    /// The error names the 0-based element that is not a number.
    pub fn as_f64_list(&self) -> std::result::Result<Vec<f64>, (usize, String)> {
        let mut out = Vec::new();
        self.flatten_numbers(&mut out)?;
        Ok(out)
    }

    fn flatten_numbers(&self, out: &mut Vec<f64>) -> std::result::Result<(), (usize, String)> {
        match self {
            Yaml::Null => Ok(()),
            Yaml::Number(n) => {
                out.push(*n);
                Ok(())
            }
            Yaml::String(s) => {
                let s = s.trim().trim_start_matches('[').trim_end_matches(']');
                for tok in s.split(|c: char| c.is_whitespace() || c == ',' || c == ';') {
                    if tok.is_empty() {
                        continue;
                    }
                    match parse_number(tok) {
                        Some(n) => out.push(n),
                        None => return Err((out.len(), format!("`{tok}` is not a number"))),
                    }
                }
                Ok(())
            }
            Yaml::Seq(items) => {
                for it in items {
                    if let Yaml::Seq(_) | Yaml::Map(_) = it {
                        return Err((out.len(), "nested list where a number was expected".into()));
                    }
                    it.flatten_numbers(out)?;
                }
                Ok(())
            }
            Yaml::Bool(_) => Err((out.len(), "a boolean where a number was expected".into())),
            Yaml::Map(_) => Err((out.len(), "a mapping where a number was expected".into())),
        }
    }

    /// The node as a list of texts (labels). Scalars inside a list are rendered as text.
    pub fn as_text_list(&self) -> Option<Vec<String>> {
        match self {
            Yaml::Seq(v) => v.iter().map(Yaml::as_text).collect(),
            Yaml::Null => Some(Vec::new()),
            _ => None,
        }
    }
}

/// `s` trimmed as `str::trim` trims, at the cost of two byte tests when it
/// neither starts nor ends with a blank (nearly every cell of a table): a
/// printable ASCII byte at an end is a whole character and not a space.
pub(crate) fn trim(s: &str) -> &str {
    match s.as_bytes() {
        [first, .., last] if first.is_ascii_graphic() && last.is_ascii_graphic() => s,
        [only] if only.is_ascii_graphic() => s,
        _ => s.trim(),
    }
}

/// Parses a number as found in EUROBENCH files: decimal, exponent, and
/// `NaN`, `nan`, `.nan`, `Inf`, `-inf`, `.inf` in any case.
pub fn parse_number(s: &str) -> Option<f64> {
    let t = trim(s);
    // Plain numbers (nearly every cell) without the allocations below.
    let b = t.as_bytes();
    let digit_at = |i: usize| b.get(i).is_some_and(u8::is_ascii_digit);
    let plain = match b.first() {
        Some(c) if c.is_ascii_digit() => true,
        Some(b'-' | b'+') => digit_at(1) || (b.get(1) == Some(&b'.') && digit_at(2)),
        Some(b'.') => digit_at(1),
        _ => false,
    };
    if plain {
        return t.parse::<f64>().ok();
    }
    let lower = t.to_ascii_lowercase();
    let bare = lower.replace('.', "");
    match bare.as_str() {
        "nan" => return Some(f64::NAN),
        "inf" | "+inf" | "infinity" => return Some(f64::INFINITY),
        "-inf" | "-infinity" => return Some(f64::NEG_INFINITY),
        _ => {}
    }
    // Rust accepts "inf"/"nan" spellings handled above; reject other words.
    if t.is_empty() || !t.bytes().any(|b| b.is_ascii_digit()) {
        return None;
    }
    t.parse::<f64>().ok()
}

/// Reads a YAML file into a typed configuration. Unknown keys are errors
/// when `T` denies them (`#[serde(deny_unknown_fields)]`); the error names
/// the file, line and column, and the key.
pub fn read_typed<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = crate::budget::read_file(path, crate::budget::FILE_BYTES)?;
    let text = String::from_utf8(bytes)
        .map_err(|e| Error::in_field(path, "", format!("not UTF-8 text: {e}")))?;
    parse_typed(&text, path)
}

/// Parses YAML text into a typed configuration; `path` names it in errors.
pub fn parse_typed<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    serde_saphyr::from_str_with_options::<T>(text, options()).map_err(|e| yaml_error(path, e))
}

fn options() -> serde_saphyr::Options {
    let mut opts = serde_saphyr::Options::default();
    opts.with_snippet = false;
    opts.duplicate_keys = serde_saphyr::DuplicateKeyPolicy::Error;
    opts
}

fn yaml_error(path: &Path, e: serde_saphyr::Error) -> Error {
    let place = e
        .location()
        .map(|l| Place::LineColumn(l.line(), l.column()))
        .unwrap_or(Place::File);
    let msg = e.to_string();
    // The rendered message repeats the position; keep the words only.
    let msg = msg
        .split_once(": ")
        .filter(|(head, _)| head.starts_with("error: line") || head.starts_with("line"))
        .map(|(_, rest)| rest.to_owned())
        .unwrap_or(msg);
    Error::content(path, place, "", format!("YAML: {msg}"))
}

/// A configuration value's range check: `key` of the file at `path` lies
/// in `lo..=hi` (and is finite).
pub fn in_range(path: &Path, key: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        return Err(Error::in_field(
            path,
            key,
            format!("{v} is outside the accepted range {lo}..{hi}"),
        ));
    }
    Ok(())
}
