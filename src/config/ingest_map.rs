//! The map from a source's topics (or columns) to standardized channels, as
//! it stands in a testbed's `ingest:` section.
//!
//! ```yaml
//! ingest:
//!   rate_hz: 100            # the standardized grid (default: the testbed's log rate)
//!   max_gap_s: 0.05         # no interpolation across a longer gap: the run is split there
//!   time: log_time          # or `header`: the message's header.stamp
//!   mcap:
//!     - topic: /joint_states
//!       type: sensor_msgs/msg/JointState           # for live ROS 2 sessions
//!       unit: rad
//!       channels:
//!         position[l_hip]: jointAngles.l_hip_y     # element named l_hip of `name`
//!         position[l_knee]: jointAngles.l_knee_y
//!     - topic: /insole/left
//!       unit: N
//!       channels:
//!         data[0]: insoles.l_heel                  # element 0
//!     - topic: /cuff/l_thigh
//!       unit: N
//!       channels:
//!         wrench.force.x: wrench_l_thigh.force_x   # a scalar field
//!         wrench.force.z: -wrench_l_thigh.force_z  # a leading `-` flips the sign
//!   limits:                 # optional: raise a reading budget (crate::budget)
//!     rows_per_sample: 32
//! ```
//!
//! A live ROS 2 session (`exobench live --ros2`, `drive --device ros2`)
//! subscribes to each topic by its `type`; a lab's own type's definition
//! goes in `definitions:` ([`crate::guide::ros2`]).
//!
//! Selectors: `path` (a scalar field), `path[i]` (element i), `path[name]`
//! (the element whose entry in the message's `name` array, or the array named
//! by `names:`, is `name`). Targets: `<type>.<column>` of the standardized
//! files. Units: `rad`, `deg`, `N`, `kN`, `N.m`, `N.mm`, `1` (as is).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::config::limits::Limits;
use crate::error::{Error, Result};
use crate::format::trial::FileKind;

/// Physical unit of a source value and its factor to the standardized unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Unit {
    /// Radians → degrees.
    #[serde(rename = "rad")]
    Rad,
    /// Degrees.
    #[serde(rename = "deg")]
    Deg,
    /// Newtons.
    #[serde(rename = "N")]
    Newton,
    /// Kilonewtons → N.
    #[serde(rename = "kN")]
    KiloNewton,
    /// Newton metres.
    #[serde(rename = "N.m")]
    NewtonMetre,
    /// Newton millimetres → N.m.
    #[serde(rename = "N.mm")]
    NewtonMillimetre,
    /// Dimensionless, as is.
    #[serde(rename = "1")]
    One,
}

impl Unit {
    /// Factor to the standardized unit (deg, N, N.m).
    pub fn factor(self) -> f64 {
        match self {
            Unit::Rad => 180.0 / std::f64::consts::PI,
            Unit::KiloNewton => 1000.0,
            Unit::NewtonMillimetre => 0.001,
            Unit::Deg | Unit::Newton | Unit::NewtonMetre | Unit::One => 1.0,
        }
    }
}

/// Which timestamp a message's sample takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TimeSource {
    /// The MCAP record's log time.
    #[default]
    LogTime,
    /// The message's `header.stamp`.
    Header,
}

/// One topic's entry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicMap {
    /// The topic.
    pub topic: String,
    /// Unit of every value this entry maps.
    pub unit: Unit,
    /// String array that names the elements of `path[name]` selectors. Default `name`.
    #[serde(default)]
    pub names: Option<String>,
    /// Selector → target.
    pub channels: BTreeMap<String, String>,
    /// A recording without this topic is still complete (e.g. φ̂ exists only
    /// when an estimator ran). Default false.
    #[serde(default)]
    pub optional: bool,
    /// The message type as `ros2 topic info` names it
    /// (`sensor_msgs/msg/JointState`): what a live ROS 2 session subscribes
    /// with (a recording names its own in its schema). A type that is not
    /// built in ([`crate::read::ros2types`]) takes its definition from
    /// `ingest.definitions`.
    #[serde(default, rename = "type")]
    pub msg_type: Option<String>,
}

/// The `ingest:` section of a testbed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IngestMap {
    /// Output rate, Hz; default the testbed's log rate.
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// Largest gap bridged by interpolation, s. Default 0.05.
    #[serde(default = "default_gap")]
    pub max_gap_s: f64,
    /// Timestamp used.
    #[serde(default)]
    pub time: TimeSource,
    /// MCAP topics.
    #[serde(default)]
    pub mcap: Vec<TopicMap>,
    /// Wide tables (CSV exports, OpenSim `.mot`/`.sto`).
    #[serde(default)]
    pub tables: Vec<TableMap>,
    /// Foot contact from force plates (else from the insoles).
    #[serde(default)]
    pub contact: Option<ContactMap>,
    /// C3D model outputs and events.
    #[serde(default)]
    pub c3d: Option<C3dMap>,
    /// Gait events from a file of the trial (any encoding the events reader
    /// takes), when neither insoles nor force plates give them.
    #[serde(default)]
    pub events: Option<EventsMap>,
    /// What reading one input may spend ([`crate::budget`]); each key
    /// defaults to its budget.
    #[serde(default)]
    pub limits: Limits,
    /// The `ros2msg` definitions of a lab's own message types, by type
    /// (`my_exo_msgs/msg/Insole`: its `.msg` text, then its dependencies
    /// as MCAP stores them), for live ROS 2 sessions.
    #[serde(default)]
    pub definitions: BTreeMap<String, String>,
}

fn default_gap() -> f64 {
    0.05
}

/// How a selector picks a value out of a decoded field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pick {
    /// The field's only value.
    Scalar,
    /// Element by position.
    Index(usize),
    /// Element by name.
    Name(String),
}

/// A parsed channel: field path, pick, target file kind and column, sign.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Field path in the message.
    pub field: String,
    /// Which element.
    pub pick: Pick,
    /// Target file kind.
    pub kind: FileKind,
    /// Target column.
    pub column: String,
    /// Factor: unit conversion times sign.
    pub factor: f64,
}

/// Parses `position[l_hip]` into (`position`, Name("l_hip")).
pub fn parse_selector(s: &str) -> Option<(String, Pick)> {
    let s = s.trim();
    match s.find('[') {
        None => (!s.is_empty()).then(|| (s.to_owned(), Pick::Scalar)),
        Some(b) => {
            let inner = s[b + 1..].strip_suffix(']')?.trim();
            let field = s[..b].trim();
            if field.is_empty() || inner.is_empty() {
                return None;
            }
            let pick = match inner.parse::<usize>() {
                Ok(i) => Pick::Index(i),
                Err(_) => Pick::Name(inner.to_owned()),
            };
            Some((field.to_owned(), pick))
        }
    }
}

impl TopicMap {
    /// The entry's channels, parsed and checked; `key` names the entry in errors.
    pub fn parsed(&self, path: &Path, key: &str) -> Result<Vec<Channel>> {
        let mut out = Vec::new();
        for (sel, target) in &self.channels {
            let at = format!("{key}.channels.{sel}");
            let (field, pick) = parse_selector(sel).ok_or_else(|| {
                Error::in_field(
                    path,
                    &at,
                    "not a selector (`path`, `path[i]` or `path[name]`)",
                )
            })?;
            let (sign, target) = match target.trim().strip_prefix('-') {
                Some(t) => (-1.0, t.trim()),
                None => (1.0, target.trim()),
            };
            let (ty, column) = target.split_once('.').ok_or_else(|| {
                Error::in_field(
                    path,
                    &at,
                    format!("target `{target}` is not `<type>.<column>`"),
                )
            })?;
            let kind = FileKind::from_type(ty).ok_or_else(|| {
                Error::in_field(path, &at, format!("`{ty}` is not a standardized file type"))
            })?;
            let known = kind
                .required()
                .iter()
                .chain(kind.optional())
                .any(|c| *c == column);
            if !known {
                return Err(Error::in_field(
                    path,
                    &at,
                    format!(
                        "`{column}` is not a column of {ty} ({})",
                        kind.required().join(", ")
                    ),
                ));
            }
            out.push(Channel {
                field,
                pick,
                kind,
                column: column.to_owned(),
                factor: sign * self.unit.factor(),
            });
        }
        Ok(out)
    }
}

impl IngestMap {
    /// Checks the map: values in range, selectors and targets valid, each
    /// target mapped once.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if let Some(r) = self.rate_hz {
            crate::format::yaml::in_range(path, "ingest.rate_hz", r, 1.0, 10_000.0)?;
        }
        crate::format::yaml::in_range(path, "ingest.max_gap_s", self.max_gap_s, 0.0, 10.0)?;
        self.limits.validate(path)?;
        let mut seen = BTreeMap::new();
        let tables: Vec<(String, TopicMap)> = self
            .tables
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let key = format!("ingest.tables[{i}]");
                check_columns(t, path, &key)?;
                let entry = TopicMap {
                    topic: t.file.clone(),
                    unit: t.unit,
                    names: None,
                    channels: t.columns.clone(),
                    optional: false,
                    msg_type: None,
                };
                Ok((key, entry))
            })
            .collect::<Result<_>>()?;
        if let Some(c) = &self.contact {
            crate::format::yaml::in_range(
                path,
                "ingest.contact.threshold_n",
                c.threshold_n,
                0.0,
                10_000.0,
            )?;
        }
        let topics = self
            .mcap
            .iter()
            .enumerate()
            .map(|(i, t)| (format!("ingest.mcap[{i}]"), t.clone()));
        for (key, t) in topics.chain(tables) {
            for c in t.parsed(path, &key)? {
                let target = format!("{}.{}", c.kind.type_name(), c.column);
                if let Some(prev) = seen.insert(target.clone(), key.clone()) {
                    return Err(Error::in_field(
                        path,
                        &key,
                        format!("`{target}` is already mapped by {prev}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// One table's entry in the map.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableMap {
    /// File-name pattern with `*` wildcards.
    pub file: String,
    /// Unit of every mapped column.
    pub unit: Unit,
    /// Unit of the time column: `s` (default) or `ms`.
    #[serde(default)]
    pub time_unit: Option<String>,
    /// Name of the time column, when it is not `time`, `timestamp` or `time_stamp`.
    #[serde(default)]
    pub time_column: Option<String>,
    /// Column → target (`-` to flip the sign).
    pub columns: std::collections::BTreeMap<String, String>,
}

/// Foot contact from force plates.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactMap {
    /// File-name pattern of the force-plate table.
    pub file: String,
    /// Vertical force column under the left foot.
    pub left: String,
    /// Vertical force column under the right foot.
    pub right: String,
    /// Contact above this force, N.
    pub threshold_n: f64,
}

/// Gait events taken from a file of the trial.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventsMap {
    /// File-name pattern of the events file (YAML or CSV).
    pub file: String,
    /// Frame rate of events given as frame indices (CSV), Hz.
    #[serde(default)]
    pub frame_rate: Option<f64>,
}

/// The `ingest.c3d` map.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct C3dMap {
    /// Unit of the mapped point components.
    pub unit: Unit,
    /// `Label[component]` → target.
    pub points: BTreeMap<String, String>,
    /// Take the file's foot strike / foot off events. Default true.
    #[serde(default = "yes")]
    pub events: bool,
}

fn yes() -> bool {
    true
}

/// Checks that every column selector of a table map is a plain column name.
pub fn check_columns(map: &TableMap, map_file: &Path, key: &str) -> Result<()> {
    for sel in map.columns.keys() {
        match parse_selector(sel) {
            Some((_, Pick::Scalar)) => {}
            _ => {
                return Err(Error::in_field(
                    map_file,
                    format!("{key}.columns.{sel}"),
                    "a table column is named as in the header, without [..]",
                ))
            }
        }
    }
    Ok(())
}
