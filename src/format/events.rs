//! Gait events: `gaitEvents.yaml`, read in every encoding found in the wild,
//! written in the one the EUROBENCH spec shows.
//!
//! Accepted encodings, per key (`l_heel_strike`, `l_toe_off`,
//! `r_heel_strike`, `r_toe_off`, in seconds):
//! - a YAML block list (`- 0.75` lines) or a flow list (`[0.74, 2.4]`);
//! - a string of blank-separated numbers, bare or inside a flow list
//!   (`[0.90 1.68 2.8]`, which YAML reads as a one-string list);
//! - numbers as a multi-line plain scalar, one per line under the key;
//! - any of these below a `vector:` (or `value:`) key under the event key;
//! - the `begin_stance_<side>` / `begin_swing_<side>` keys of gait-cycle files
//!   (heel strike = begin of stance, toe off = begin of swing);
//! - a CSV with one column per event key holding frame indices, blank cells
//!   allowed, converted to seconds with the frame rate the caller gives.
//!
//! A key that is absent reads as no events (heel-strike-only files exist).

use std::path::Path;

use crate::error::{Error, Place, Result};
use crate::format::atomic::write_atomic;
use crate::format::number::fmt_f64;
use crate::format::table::{read_csv, TimeColumn};
use crate::format::yaml::Yaml;
use crate::names;

/// Side of the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Side {
    /// Left leg.
    Left,
    /// Right leg.
    Right,
}

impl Side {
    /// The other leg.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
    /// EUROBENCH prefix (`l`, `r`).
    pub fn prefix(self) -> &'static str {
        match self {
            Side::Left => names::SIDES[0],
            Side::Right => names::SIDES[1],
        }
    }
}

/// Kind of gait event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum EventKind {
    /// Initial contact.
    HeelStrike,
    /// End of contact.
    ToeOff,
}

/// One gait event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitEvent {
    /// Time in seconds.
    pub time: f64,
    /// Which leg.
    pub side: Side,
    /// Heel strike or toe off.
    pub kind: EventKind,
}

/// How the events were encoded in the file read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventsEncoding {
    /// YAML, any of the list and string forms.
    Yaml,
    /// YAML gait-cycle keys (`begin_stance_left`, ...).
    GaitCycleYaml,
    /// CSV of frame indices.
    CsvFrames,
}

/// The four event lists of a run, in seconds, each strictly increasing.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitEvents {
    /// Left heel strikes.
    pub l_heel_strike: Vec<f64>,
    /// Left toe offs.
    pub l_toe_off: Vec<f64>,
    /// Right heel strikes.
    pub r_heel_strike: Vec<f64>,
    /// Right toe offs.
    pub r_toe_off: Vec<f64>,
}

impl GaitEvents {
    /// The list of one side and kind.
    pub fn list(&self, side: Side, kind: EventKind) -> &[f64] {
        match (side, kind) {
            (Side::Left, EventKind::HeelStrike) => &self.l_heel_strike,
            (Side::Left, EventKind::ToeOff) => &self.l_toe_off,
            (Side::Right, EventKind::HeelStrike) => &self.r_heel_strike,
            (Side::Right, EventKind::ToeOff) => &self.r_toe_off,
        }
    }

    fn list_mut(&mut self, side: Side, kind: EventKind) -> &mut Vec<f64> {
        match (side, kind) {
            (Side::Left, EventKind::HeelStrike) => &mut self.l_heel_strike,
            (Side::Left, EventKind::ToeOff) => &mut self.l_toe_off,
            (Side::Right, EventKind::HeelStrike) => &mut self.r_heel_strike,
            (Side::Right, EventKind::ToeOff) => &mut self.r_toe_off,
        }
    }

    /// The EUROBENCH key of a list.
    pub fn key(side: Side, kind: EventKind) -> &'static str {
        match (side, kind) {
            (Side::Left, EventKind::HeelStrike) => names::L_HEEL_STRIKE,
            (Side::Left, EventKind::ToeOff) => names::L_TOE_OFF,
            (Side::Right, EventKind::HeelStrike) => names::R_HEEL_STRIKE,
            (Side::Right, EventKind::ToeOff) => names::R_TOE_OFF,
        }
    }

    /// The four lists with their side and kind, in file order.
    pub fn lists() -> [(Side, EventKind); 4] {
        [
            (Side::Left, EventKind::HeelStrike),
            (Side::Left, EventKind::ToeOff),
            (Side::Right, EventKind::HeelStrike),
            (Side::Right, EventKind::ToeOff),
        ]
    }

    /// All events in time order (ties: file order of the keys).
    pub fn sorted(&self) -> Vec<GaitEvent> {
        let mut all: Vec<GaitEvent> = Self::lists()
            .iter()
            .flat_map(|&(side, kind)| {
                self.list(side, kind)
                    .iter()
                    .map(move |&time| GaitEvent { time, side, kind })
            })
            .collect();
        // Stable sort keeps key order for simultaneous events.
        all.sort_by(|a, b| a.time.total_cmp(&b.time));
        all
    }

    /// Number of events of one side.
    pub fn count(&self, side: Side) -> usize {
        self.list(side, EventKind::HeelStrike).len() + self.list(side, EventKind::ToeOff).len()
    }

    /// First and last event time, if any.
    pub fn span(&self) -> Option<(f64, f64)> {
        let s = self.sorted();
        Some((s.first()?.time, s.last()?.time))
    }

    /// Checks the events: finite, strictly increasing per key, heel strikes
    /// and toe offs alternating per side (when the file has both), and,
    /// if `recording` is given, inside the recording's time span.
    pub fn validate(&self, path: &Path, recording: Option<(f64, f64)>) -> Result<()> {
        for (side, kind) in Self::lists() {
            let key = Self::key(side, kind);
            let v = self.list(side, kind);
            for (i, &t) in v.iter().enumerate() {
                if !t.is_finite() {
                    return Err(Error::content(
                        path,
                        Place::Record(i),
                        key,
                        "not a finite time",
                    ));
                }
                if i > 0 && t <= v[i - 1] {
                    return Err(Error::content(
                        path,
                        Place::Record(i),
                        key,
                        format!(
                            "event at {} s is not after the previous one at {} s",
                            fmt_f64(t),
                            fmt_f64(v[i - 1])
                        ),
                    ));
                }
                if let Some((a, b)) = recording {
                    // Half a millisecond of slack for rounded event times.
                    if t < a - 5e-4 || t > b + 5e-4 {
                        return Err(Error::content(
                            path,
                            Place::Record(i),
                            key,
                            format!(
                                "event at {} s is outside the recording ({} to {} s)",
                                fmt_f64(t),
                                fmt_f64(a),
                                fmt_f64(b)
                            ),
                        ));
                    }
                }
            }
        }
        for side in [Side::Left, Side::Right] {
            let hs = self.list(side, EventKind::HeelStrike);
            let to = self.list(side, EventKind::ToeOff);
            if hs.is_empty() || to.is_empty() {
                continue;
            }
            let mut merged: Vec<(f64, EventKind, usize)> = hs
                .iter()
                .enumerate()
                .map(|(i, &t)| (t, EventKind::HeelStrike, i))
                .chain(
                    to.iter()
                        .enumerate()
                        .map(|(i, &t)| (t, EventKind::ToeOff, i)),
                )
                .collect();
            merged.sort_by(|a, b| a.0.total_cmp(&b.0));
            for w in merged.windows(2) {
                if w[0].1 == w[1].1 {
                    let key = Self::key(side, w[1].1);
                    let what = match w[1].1 {
                        EventKind::HeelStrike => "heel strikes",
                        EventKind::ToeOff => "toe offs",
                    };
                    return Err(Error::content(
                        path,
                        Place::Record(w[1].2),
                        key,
                        format!(
                            "two {what} in a row ({} s and {} s) with no {} between",
                            fmt_f64(w[0].0),
                            fmt_f64(w[1].0),
                            if w[1].1 == EventKind::HeelStrike {
                                "toe off"
                            } else {
                                "heel strike"
                            }
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Reads a gait-events file (YAML or CSV, by extension). `frame_rate`
    /// converts the frame indices of a CSV; it is required for CSV input.
    pub fn read(path: &Path, frame_rate: Option<f64>) -> Result<(GaitEvents, EventsEncoding)> {
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if is_csv {
            Self::read_csv_frames(path, frame_rate).map(|e| (e, EventsEncoding::CsvFrames))
        } else {
            Self::from_yaml(&Yaml::read(path)?, path)
        }
    }

    /// Interprets a parsed YAML document as gait events.
    pub fn from_yaml(doc: &Yaml, path: &Path) -> Result<(GaitEvents, EventsEncoding)> {
        let Some(map) = doc.as_map() else {
            return Err(Error::in_field(
                path,
                "",
                "expected a mapping of event lists",
            ));
        };
        let mut ev = GaitEvents::default();
        let mut found = false;
        for (side, kind) in Self::lists() {
            let key = Self::key(side, kind);
            if let Some(v) = doc.get(key) {
                *ev.list_mut(side, kind) = event_list(v, path, key)?;
                found = true;
            }
        }
        if found {
            return Ok((ev, EventsEncoding::Yaml));
        }
        for (side, kind) in Self::lists() {
            let word = if side == Side::Left { "left" } else { "right" };
            let key = match kind {
                EventKind::HeelStrike => format!("begin_stance_{word}"),
                EventKind::ToeOff => format!("begin_swing_{word}"),
            };
            if let Some(v) = doc.get(&key) {
                *ev.list_mut(side, kind) = event_list(v, path, &key)?;
                found = true;
            }
        }
        if found {
            return Ok((ev, EventsEncoding::GaitCycleYaml));
        }
        let keys: Vec<&str> = map.iter().map(|(k, _)| k.as_str()).collect();
        Err(Error::in_field(
            path,
            "",
            format!(
                "no gait event keys ({}); the file has: {}",
                names::EVENT_KEYS.join(", "),
                keys.join(", ")
            ),
        ))
    }

    fn read_csv_frames(path: &Path, frame_rate: Option<f64>) -> Result<GaitEvents> {
        let f = read_csv(path, TimeColumn::Optional)?;
        let rate = frame_rate
            .filter(|r| r.is_finite() && *r > 0.0)
            .ok_or_else(|| {
                Error::Usage(format!(
                    "{}: gait events as frame indices need a frame rate (e.g. 100 Hz)",
                    path.display()
                ))
            })?;
        let mut ev = GaitEvents::default();
        let mut found = false;
        for (side, kind) in Self::lists() {
            let key = Self::key(side, kind);
            let Some(col) = f.table.column(key) else {
                if f.text_columns.iter().any(|(n, _)| n == key) {
                    return Err(Error::in_field(
                        path,
                        key,
                        "holds text, expected frame indices",
                    ));
                }
                continue;
            };
            found = true;
            let mut out = Vec::new();
            for (i, &x) in col.iter().enumerate() {
                if x.is_nan() {
                    continue;
                }
                if x < 0.0 || x.fract() != 0.0 {
                    return Err(Error::content(
                        path,
                        Place::Line(f.line(i)),
                        key,
                        format!("`{}` is not a frame index", fmt_f64(x)),
                    ));
                }
                out.push(x / rate);
            }
            // Columns are filled top-down with blanks after; order by time.
            out.sort_by(f64::total_cmp);
            *ev.list_mut(side, kind) = out;
        }
        if !found {
            return Err(Error::in_field(
                path,
                "",
                format!("no gait event columns ({})", names::EVENT_KEYS.join(", ")),
            ));
        }
        Ok(ev)
    }

    /// The YAML text the writer produces.
    pub fn to_yaml(&self) -> String {
        let mut s = String::new();
        for (side, kind) in Self::lists() {
            let v = self.list(side, kind);
            s.push_str(Self::key(side, kind));
            if v.is_empty() {
                s.push_str(": []\n");
                continue;
            }
            s.push_str(":\n");
            for t in v {
                s.push_str("- ");
                s.push_str(&fmt_f64(*t));
                s.push('\n');
            }
        }
        s
    }

    /// Validates and writes `gaitEvents.yaml` atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        self.validate(path, None)?;
        write_atomic(path, self.to_yaml().as_bytes())
    }
}

fn event_list(v: &Yaml, path: &Path, key: &str) -> Result<Vec<f64>> {
    // `key: {vector: ...}` or `key: {value: ...}`.
    let v = match v {
        Yaml::Map(m) if m.len() == 1 && (m[0].0 == "vector" || m[0].0 == "value") => &m[0].1,
        other => other,
    };
    v.as_f64_list()
        .map_err(|(i, msg)| Error::content(path, Place::Record(i), key, msg))
}
