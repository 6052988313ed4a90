//! Wide tables with a time column as sources: device CSV exports (a Simulink
//! logger's one big table), OpenSim `.mot`/`.sto` files (inverse kinematics,
//! inverse dynamics, ground reaction forces) and other labs' EUROBENCH CSV
//! files, mapped column by column by the testbed's `ingest.tables`.
//!
//! ```yaml
//! ingest:
//!   rate_hz: 100
//!   tables:
//!     - file: "*_IK.mot"              # which input files (`*` matches anything)
//!       unit: deg
//!       columns: { hip_flexion_l: jointAngles.l_hip_y, knee_angle_l: -jointAngles.l_knee_y }
//!   contact:                          # events and φ from force plates, not insoles
//!     file: "*_grf.mot"
//!     left: 1_ground_force_vy
//!     right: ground_force_vy
//!     threshold_n: 20
//! ```
//!
//! OpenSim headers (`name`, `version=1`, `inDegrees=yes`, …, `endheader`) are
//! read and checked: a table declared `inDegrees=no` mapped with `unit: deg`
//! (or the reverse) is an error rather than a silent 57-fold error.

use std::path::Path;

use crate::config::ingest_map::{Channel, Pick, TableMap, Unit};
use crate::error::{Error, Place, Result};
use crate::format::table::{parse_csv, CsvFile, TimeColumn};
use crate::read::align::Series;

/// Whether `name` matches `pattern` (`*` matches any run of characters).
pub fn matches(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || !name.ends_with(last) || name.len() < first.len() + last.len() {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    for mid in &parts[1..parts.len() - 1] {
        match rest.find(mid) {
            Some(i) => rest = &rest[i + mid.len()..],
            None => return false,
        }
    }
    true
}

/// A table as read, with what its header declared.
#[derive(Debug, Clone)]
pub struct SourceTable {
    /// The parsed table.
    pub csv: CsvFile,
    /// `inDegrees` of an OpenSim header, if present.
    pub in_degrees: Option<bool>,
}

/// Reads a CSV, `.mot` or `.sto` table.
pub fn read_table(path: &Path) -> Result<SourceTable> {
    let bytes = crate::budget::read_file(path, crate::budget::FILE_BYTES)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| Error::in_field(path, "", format!("not UTF-8 text: {e}")))?;
    let mut in_degrees = None;
    let mut body_start = 0;
    let mut header_lines = 0;
    if let Some(pos) = text
        .lines()
        .position(|l| l.trim().eq_ignore_ascii_case("endheader"))
    {
        for l in text.lines().take(pos) {
            if let Some(v) = l.trim().strip_prefix("inDegrees=") {
                in_degrees = Some(v.trim().eq_ignore_ascii_case("yes"));
            }
        }
        header_lines = pos + 1;
        body_start = text.split_inclusive('\n').take(pos + 1).map(str::len).sum();
    }
    let mut csv = parse_csv(&text.as_bytes()[body_start..], path, TimeColumn::Optional)?;
    // Line numbers of the file, not of the body.
    for l in &mut csv.row_lines {
        *l += header_lines as u64;
    }
    Ok(SourceTable { csv, in_degrees })
}

/// The series of one table's mapped columns, converted and signed.
pub fn table_series(
    path: &Path,
    t: &SourceTable,
    map: &TableMap,
    map_file: &Path,
    key: &str,
) -> Result<Vec<(Channel, Series)>> {
    if let Some(deg) = t.in_degrees {
        let declared_deg = map.unit == Unit::Deg;
        let declared_rad = map.unit == Unit::Rad;
        if (deg && declared_rad) || (!deg && declared_deg) {
            return Err(Error::in_field(
                path,
                "inDegrees",
                format!(
                    "the file says inDegrees={}, the testbed maps it as `{:?}`",
                    if deg { "yes" } else { "no" },
                    map.unit
                ),
            ));
        }
    }
    let scale_t = match map.time_unit.as_deref() {
        None | Some("s") => 1.0,
        Some("ms") => 0.001,
        Some(u) => {
            return Err(Error::in_field(
                map_file,
                format!("{key}.time_unit"),
                format!("`{u}` is not `s` or `ms`"),
            ))
        }
    };
    let time: Vec<f64> = match &map.time_column {
        Some(name) => t
            .csv
            .table
            .column(name)
            .ok_or_else(|| Error::in_field(path, name.as_str(), format!("the testbed names this the time column; the file has {}", t.csv.header_listing())))?
            .to_vec(),
        None if t.csv.time_column.is_some() => t.csv.table.time.clone(),
        None => {
            return Err(Error::in_field(
                path,
                "time",
                format!("no time column (time, timestamp, time_stamp) and the testbed names none (`time_column:`); the file has {}", t.csv.header_listing()),
            ))
        }
    };
    if let Some(i) = time.iter().position(|v| !v.is_finite()) {
        return Err(Error::content(
            path,
            Place::Line(t.csv.line(i)),
            map.time_column.as_deref().unwrap_or("time"),
            "empty or not a finite time",
        ));
    }
    let entry = crate::config::ingest_map::TopicMap {
        topic: map.file.clone(),
        unit: map.unit,
        names: None,
        channels: map.columns.clone(),
        optional: false,
        msg_type: None,
    };
    let mut out = Vec::new();
    for c in entry.parsed(map_file, key)? {
        debug_assert_eq!(c.pick, Pick::Scalar);
        let col = t.csv.table.column(&c.field).ok_or_else(|| {
            Error::in_field(
                path,
                c.field.as_str(),
                format!(
                    "the testbed maps this column, but the file has {}",
                    t.csv.header_listing()
                ),
            )
        })?;
        if let Some(i) = col.iter().position(|v| !v.is_finite()) {
            return Err(Error::content(
                path,
                Place::Line(t.csv.line(i)),
                c.field.as_str(),
                "empty or not a finite number",
            ));
        }
        let series = Series {
            t: time.iter().map(|x| x * scale_t).collect(),
            v: col.iter().map(|v| v * c.factor).collect(),
        };
        out.push((c, series));
    }
    Ok(out)
}
