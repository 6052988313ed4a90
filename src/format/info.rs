//! Subject and condition metadata: `subject_XX_info.yaml`, `condition_YY.yaml`.
//!
//! Readers accept any extra keys (kept, in order, in `extra`), numbers
//! written as strings, and keys in any case; writers emit the known keys in
//! a fixed order, then the extras.

use std::path::Path;

use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::number::fmt_f64;
use crate::format::yaml::Yaml;
use crate::names::{condition as ck, subject as sk};

/// `subject_XX_info.yaml`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SubjectInfo {
    /// Subject identifier as written (e.g. `03`).
    pub id: String,
    /// Age in years.
    pub age: Option<f64>,
    /// Gender as written.
    pub gender: Option<String>,
    /// Height in m.
    pub height_m: Option<f64>,
    /// Body mass in kg.
    pub mass_kg: Option<f64>,
    /// Leg length in m.
    pub leg_length_m: Option<f64>,
    /// Other keys, as text, in file order.
    pub extra: Vec<(String, String)>,
}

/// `condition_YY.yaml`: what a run was.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Condition {
    /// `none`, `fsm`, `sfsm` or `blend`.
    pub controller: String,
    /// Treadmill speed in km/h; `None` for free-speed overground walking.
    pub speed_kmh: Option<f64>,
    /// `treadmill` or `overground`.
    pub terrain: String,
    /// Protocol identifier.
    pub protocol_id: String,
    /// Protocol version.
    pub protocol_version: String,
    /// Other keys, as text, in file order.
    pub extra: Vec<(String, String)>,
}

fn number(doc: &Yaml, path: &Path, key: &str) -> Result<Option<f64>> {
    match doc.get(key) {
        None | Some(Yaml::Null) => Ok(None),
        Some(v) => v
            .as_f64()
            .map(Some)
            .ok_or_else(|| Error::in_field(path, key, "expected a number")),
    }
}

fn text(doc: &Yaml, path: &Path, key: &str) -> Result<Option<String>> {
    match doc.get(key) {
        None | Some(Yaml::Null) => Ok(None),
        Some(v) => v
            .as_text()
            .map(Some)
            .ok_or_else(|| Error::in_field(path, key, "expected a single value")),
    }
}

fn extras(doc: &Yaml, known: &[&str]) -> Vec<(String, String)> {
    doc.as_map()
        .unwrap_or(&[])
        .iter()
        .filter(|(k, _)| !known.iter().any(|n| n.eq_ignore_ascii_case(k)))
        .map(|(k, v)| (k.clone(), v.as_text().unwrap_or_else(|| format!("{v:?}"))))
        .collect()
}

fn mapping(path: &Path) -> Result<Yaml> {
    let doc = Yaml::read(path)?;
    if doc.as_map().is_none() {
        return Err(Error::in_field(
            path,
            "",
            "expected a mapping of keys to values",
        ));
    }
    Ok(doc)
}

fn line(out: &mut String, key: &str, value: &str) {
    out.push_str(key);
    out.push_str(": ");
    out.push_str(&quote(value));
    out.push('\n');
}

/// Quotes a YAML scalar when it would otherwise not read back as the same text.
pub fn quote(s: &str) -> String {
    let plain_ok = !s.is_empty()
        && !s.starts_with([
            ' ', '-', '?', ':', '[', ']', '{', '}', '#', '&', '*', '!', '|', '>', '\'', '"', '%',
            '@', '`', ',',
        ])
        && !s.ends_with(' ')
        && !s.contains([
            ':', '#', '\'', '"', ',', '[', ']', '{', '}', '\n', '\t', '\r',
        ])
        && crate::format::yaml::parse_number(s).is_none()
        // YAML may read these as numbers (`1_0`, `0x10`, `.5`, `+1`): quote them.
        && !s.starts_with(|c: char| c.is_ascii_digit() || c == '+' || c == '.')
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "yes" | "no" | "on" | "off" | "null" | "~" | "y" | "n"
        );
    if plain_ok {
        s.to_owned()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

impl SubjectInfo {
    const KNOWN: [&'static str; 6] = [
        sk::ID,
        sk::AGE,
        sk::GENDER,
        sk::HEIGHT,
        sk::MASS,
        sk::LEG_LENGTH,
    ];

    /// Reads a subject file.
    pub fn read(path: &Path) -> Result<Self> {
        let doc = mapping(path)?;
        let id =
            text(&doc, path, sk::ID)?.ok_or_else(|| Error::in_field(path, sk::ID, "missing"))?;
        let s = SubjectInfo {
            id,
            age: number(&doc, path, sk::AGE)?,
            gender: text(&doc, path, sk::GENDER)?,
            height_m: number(&doc, path, sk::HEIGHT)?,
            mass_kg: number(&doc, path, sk::MASS)?,
            leg_length_m: number(&doc, path, sk::LEG_LENGTH)?,
            extra: extras(&doc, &Self::KNOWN),
        };
        let bounds = [
            (sk::AGE, s.age, 0.0, 130.0),
            (sk::HEIGHT, s.height_m, 0.3, 2.6),
            (sk::MASS, s.mass_kg, 2.0, 400.0),
            (sk::LEG_LENGTH, s.leg_length_m, 0.1, 1.5),
        ];
        for (key, v, lo, hi) in bounds {
            if let Some(x) = v.filter(|x| !(lo..=hi).contains(x)) {
                return Err(Error::in_field(
                    path,
                    key,
                    format!("{} is outside {}..{}", fmt_f64(x), fmt_f64(lo), fmt_f64(hi)),
                ));
            }
        }
        Ok(s)
    }

    /// The YAML text the writer produces.
    pub fn to_yaml(&self) -> String {
        let mut out = String::new();
        // The identifier is written quoted so `03` stays text.
        out.push_str(&format!("{}: '{}'\n", sk::ID, self.id.replace('\'', "''")));
        let nums = [
            (sk::AGE, self.age),
            (sk::HEIGHT, self.height_m),
            (sk::MASS, self.mass_kg),
            (sk::LEG_LENGTH, self.leg_length_m),
        ];
        if let Some(g) = &self.gender {
            line(&mut out, sk::GENDER, g);
        }
        for (k, v) in nums {
            if let Some(v) = v {
                out.push_str(&format!("{k}: {}\n", fmt_f64(v)));
            }
        }
        for (k, v) in &self.extra {
            line(&mut out, &quote(k), v);
        }
        out
    }

    /// Writes the subject file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_yaml().as_bytes())
    }
}

impl Condition {
    const KNOWN: [&'static str; 5] = [
        ck::CONTROLLER,
        ck::SPEED_KMH,
        ck::TERRAIN,
        ck::PROTOCOL_ID,
        ck::PROTOCOL_VERSION,
    ];
    /// Controllers a condition may name.
    pub const CONTROLLERS: [&'static str; 4] = ["none", "fsm", "sfsm", "blend"];
    /// Terrains a condition may name.
    pub const TERRAINS: [&'static str; 2] = ["treadmill", "overground"];

    /// Reads a condition file.
    pub fn read(path: &Path) -> Result<Self> {
        let doc = mapping(path)?;
        let req = |key: &str| -> Result<String> {
            text(&doc, path, key)?.ok_or_else(|| Error::in_field(path, key, "missing"))
        };
        let c = Condition {
            controller: req(ck::CONTROLLER)?.to_ascii_lowercase(),
            speed_kmh: number(&doc, path, ck::SPEED_KMH)?,
            terrain: req(ck::TERRAIN)?.to_ascii_lowercase(),
            protocol_id: req(ck::PROTOCOL_ID)?,
            protocol_version: req(ck::PROTOCOL_VERSION)?,
            extra: extras(&doc, &Self::KNOWN),
        };
        if !Self::CONTROLLERS.contains(&c.controller.as_str()) {
            return Err(Error::in_field(
                path,
                ck::CONTROLLER,
                format!(
                    "`{}` is not one of {}",
                    c.controller,
                    Self::CONTROLLERS.join(", ")
                ),
            ));
        }
        if !Self::TERRAINS.contains(&c.terrain.as_str()) {
            return Err(Error::in_field(
                path,
                ck::TERRAIN,
                format!(
                    "`{}` is not one of {}",
                    c.terrain,
                    Self::TERRAINS.join(", ")
                ),
            ));
        }
        if let Some(v) = c.speed_kmh.filter(|v| !(0.0..=30.0).contains(v)) {
            return Err(Error::in_field(
                path,
                ck::SPEED_KMH,
                format!("{} km/h is not a walking speed", fmt_f64(v)),
            ));
        }
        Ok(c)
    }

    /// The YAML text the writer produces.
    pub fn to_yaml(&self) -> String {
        let mut out = String::new();
        line(&mut out, ck::CONTROLLER, &self.controller);
        if let Some(v) = self.speed_kmh {
            out.push_str(&format!("{}: {}\n", ck::SPEED_KMH, fmt_f64(v)));
        }
        line(&mut out, ck::TERRAIN, &self.terrain);
        line(&mut out, ck::PROTOCOL_ID, &self.protocol_id);
        line(&mut out, ck::PROTOCOL_VERSION, &self.protocol_version);
        for (k, v) in &self.extra {
            line(&mut out, &quote(k), v);
        }
        out
    }

    /// Writes the condition file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_yaml().as_bytes())
    }
}
