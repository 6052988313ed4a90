//! Time-indexed numeric tables: the tolerant CSV reader and the strict writer.
//!
//! Reader tolerance (what real EUROBENCH files need): the separator is
//! detected (`;`, `,` or tab), the time column may be called `time`,
//! `timestamp` or `time_stamp` in any case, a trailing separator on every
//! line is ignored, blanks around cells are trimmed, a UTF-8 byte-order mark
//! is skipped, empty cells read as missing (NaN) and are reported by the
//! validators, and columns holding text (e.g. `R`/`L` labels) are kept aside
//! as text columns instead of failing the file.
//!
//! Writer strictness (the EUROBENCH spec): `;` separator, `time` first, the
//! fixed number format of [`crate::format::number`], no missing values, and
//! an atomic write.

use std::path::{Path, PathBuf};

use crate::error::{Error, Place, Result};
use crate::format::atomic::write_atomic;
use crate::format::number::{fmt_f64, push_f64};
use crate::format::yaml::parse_number;
use crate::names;

/// A table of numeric columns sharing one time column (seconds).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Sample times in seconds.
    pub time: Vec<f64>,
    /// Column names, without the time column.
    pub columns: Vec<String>,
    /// Column-major data: `data[c][i]` is column `c` at `time[i]`.
    pub data: Vec<Vec<f64>>,
}

impl Table {
    /// An empty table with the given columns.
    pub fn with_columns<S: AsRef<str>>(columns: &[S]) -> Self {
        Table {
            time: Vec::new(),
            columns: columns.iter().map(|c| c.as_ref().to_owned()).collect(),
            data: vec![Vec::new(); columns.len()],
        }
    }

    /// Appends one row; `values` in column order.
    pub fn push_row(&mut self, t: f64, values: &[f64]) {
        debug_assert_eq!(values.len(), self.columns.len());
        self.time.push(t);
        for (col, v) in self.data.iter_mut().zip(values) {
            col.push(*v);
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// True when the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Index of a column by exact name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// A column by exact name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.index_of(name).map(|i| self.data[i].as_slice())
    }
}

/// A CSV file as read: the table plus what the reader found.
#[derive(Debug, Clone)]
pub struct CsvFile {
    /// The file read.
    pub path: PathBuf,
    /// The numeric content. Without a time column, `time` is empty.
    pub table: Table,
    /// The separator found.
    pub separator: char,
    /// Name of the time column as spelled in the file, if there is one.
    pub time_column: Option<String>,
    /// Columns holding text, with their cells.
    pub text_columns: Vec<TextColumn>,
    /// 1-based file line of each row, for error messages.
    pub row_lines: Vec<u64>,
}

impl CsvFile {
    /// The file line of row `i`.
    pub fn line(&self, i: usize) -> u64 {
        self.row_lines.get(i).copied().unwrap_or(0)
    }

    /// All column names as in the file (time first if present).
    pub fn header(&self) -> Vec<String> {
        let mut h: Vec<String> = self.time_column.iter().cloned().collect();
        h.extend(self.table.columns.iter().cloned());
        h.extend(self.text_columns.iter().map(|(n, _)| n.clone()));
        h
    }

    /// The header for an error message: [`listing`].
    pub fn header_listing(&self) -> String {
        listing(&self.header())
    }
}

/// Whether the time column must be present.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeColumn {
    /// A time column is required.
    Required,
    /// Use it if present (e.g. event tables of frame indices have none).
    Optional,
}

fn detect_separator(first_line: &str) -> u8 {
    let count = |c| first_line.matches(c).count();
    let (semi, comma, tab) = (count(';'), count(','), count('\t'));
    if semi >= comma && semi >= tab && semi > 0 {
        b';'
    } else if tab > comma {
        b'\t'
    } else {
        b','
    }
}

/// Reads a CSV file tolerantly (see the module docs).
pub fn read_csv(path: &Path, time: TimeColumn) -> Result<CsvFile> {
    let bytes = crate::budget::read_file(path, crate::budget::FILE_BYTES)?;
    parse_csv(&bytes, path, time)
}

/// Parses CSV bytes; `path` names the source in errors.
pub fn parse_csv(bytes: &[u8], path: &Path, time: TimeColumn) -> Result<CsvFile> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| Error::content(path, Place::File, "", format!("not UTF-8 text: {e}")))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let first = text.lines().find(|l| !l.trim().is_empty()).ok_or_else(|| {
        Error::content(path, Place::File, "", "the file is empty: no header line")
    })?;
    let sep = detect_separator(first);
    let mut rdr = csv::ReaderBuilder::new()
        .delimiter(sep)
        .flexible(true)
        // Fields are trimmed as they are read (see `read_cells`).
        .trim(csv::Trim::Headers)
        .has_headers(true)
        .from_reader(text.as_bytes());
    // The csv crate's own line count skips blank lines; count from byte offsets.
    // Offsets in u32: 4 bytes a line (a table is below 4 GiB, see read_cells).
    if u32::try_from(text.len()).is_err() {
        return Err(Error::content(
            path,
            Place::File,
            "",
            format!(
                "{} bytes: a table is read whole only below 4 GiB",
                text.len()
            ),
        ));
    }
    let line_starts: Vec<u32> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i as u32 + 1))
        .collect();
    // A record's offset may point at blank lines the parser skipped before it.
    let line_at = |byte: u64| {
        let mut i = line_starts.partition_point(|&s| s as u64 <= byte).max(1);
        while i < line_starts.len() {
            let end = line_starts.get(i).map_or(text.len(), |&e| e as usize);
            if !text[line_starts[i - 1] as usize..end].trim().is_empty() {
                break;
            }
            i += 1;
        }
        i as u64
    };
    let lines = LineIndex(&line_at);
    let headers = rdr
        .headers()
        .map_err(|e| csv_error(path, e, &lines))?
        .iter()
        .map(str::to_owned)
        .collect::<Vec<_>>();
    let hline = line_at((text.len() - text.trim_start().len()) as u64);
    let names = header_names(headers, path, hline)?;
    let time_idx = names.iter().position(|n| {
        names::TIME_ALIASES
            .iter()
            .any(|a| a.eq_ignore_ascii_case(n))
    });
    if time == TimeColumn::Required && time_idx.is_none() {
        return Err(Error::content(
            path,
            Place::Line(hline),
            names::TIME,
            format!(
                "no time column (looked for {}; the header has {})",
                names::TIME_ALIASES.join(", "),
                listing(&names)
            ),
        ));
    }
    let cells = read_cells(&mut rdr, names.len(), path, &lines)?;
    let (table, text_columns) = columns(&names, &cells, time_idx, path)?;
    Ok(CsvFile {
        path: path.to_path_buf(),
        table,
        separator: sep as char,
        time_column: time_idx.map(|i| names[i].clone()),
        text_columns,
        row_lines: cells.row_lines,
    })
}

/// The header's column names, checked: none empty, none twice (a trailing
/// separator's empty last name dropped).
fn header_names(mut names: Vec<String>, path: &Path, hline: u64) -> Result<Vec<String>> {
    // A trailing separator leaves an empty last header.
    while names.last().is_some_and(|n| n.is_empty()) && names.len() > 1 {
        names.pop();
    }
    if names.len() > crate::budget::TABLE_COLUMNS {
        return Err(Error::content(
            path,
            Place::Line(hline),
            "",
            format!(
                "{} columns: over the limit of {} for a table",
                names.len(),
                crate::budget::TABLE_COLUMNS
            ),
        ));
    }
    // One set of the names seen: linear in the header, however wide.
    let mut seen = std::collections::HashSet::with_capacity(names.len());
    for (i, n) in names.iter().enumerate() {
        crate::budget::charge(1);
        if n.is_empty() {
            return Err(Error::content(
                path,
                Place::Line(hline),
                format!("#{}", i + 1),
                "empty column name in the header",
            ));
        }
        if !seen.insert(n.as_str()) {
            return Err(Error::content(
                path,
                Place::Line(hline),
                n.clone(),
                "column name appears twice in the header",
            ));
        }
    }
    Ok(names)
}

/// Every cell's text in one buffer, row by row, and where each cell ends
/// in it (a cell starts where the one before it ends): 4 bytes a cell
/// besides its text, as one allocation per cell made reading a large file
/// mostly malloc and free, and a table of many narrow columns cost many
/// times its size.
struct Cells {
    arena: String,
    /// Cell `r × columns + c`'s end in `arena`.
    ends: Vec<u32>,
    columns: usize,
    row_lines: Vec<u64>,
}

impl Cells {
    fn rows(&self) -> usize {
        self.row_lines.len()
    }

    /// Row `r`'s cell in column `c`.
    fn get(&self, r: usize, c: usize) -> &str {
        let i = r * self.columns + c;
        let start = if i == 0 { 0 } else { self.ends[i - 1] as usize };
        &self.arena[start..self.ends[i] as usize]
    }
}

/// A field's text, trimmed as `str::trim` trims.
fn trimmed<'a>(f: &'a [u8], path: &Path, line: u64) -> Result<&'a str> {
    std::str::from_utf8(f)
        .map(crate::format::yaml::trim)
        .map_err(|e| Error::content(path, Place::Line(line), "", format!("not UTF-8 text: {e}")))
}

/// Reads the rows' cells; a row with more or fewer cells than the header
/// has columns is an error naming its line.
fn read_cells(
    rdr: &mut csv::Reader<&[u8]>,
    n: usize,
    path: &Path,
    lines: &LineIndex<'_>,
) -> Result<Cells> {
    let line_at = lines.0;
    // Never more text than the input, which parse_csv found below 4 GiB:
    // the ends fit in u32.
    let mut cells = Cells {
        arena: String::with_capacity(rdr.get_ref().len()),
        ends: Vec::new(),
        columns: n,
        row_lines: Vec::new(),
    };
    // Byte records, each field trimmed here as `str::trim` does: the csv
    // crate's trimmed string records allocate a new record per row. The
    // text is UTF-8 (parse_csv checked it whole) and the parser takes out
    // only ASCII (quotes, separators), so every field is UTF-8 too.
    let mut rec = csv::ByteRecord::new();
    while rdr
        .read_byte_record(&mut rec)
        .map_err(|e| csv_error(path, e, lines))?
    {
        let line = rec.position().map(|p| line_at(p.byte())).unwrap_or(0);
        let field = |f| trimmed(f, path, line);
        let mut empty = true;
        for f in rec.iter() {
            if !field(f)?.is_empty() {
                empty = false;
                break;
            }
        }
        // Skip lines that hold only separators or blanks.
        if empty {
            continue;
        }
        let mut extra = false;
        for f in rec.iter().skip(n) {
            extra |= !field(f)?.is_empty();
        }
        if rec.len() < n || extra {
            return Err(Error::content(
                path,
                Place::Line(line),
                "",
                format!("{} cells, but the header has {} columns", rec.len(), n),
            ));
        }
        for f in rec.iter().take(n) {
            cells.arena.push_str(field(f)?);
            cells.ends.push(cells.arena.len() as u32);
        }
        cells.row_lines.push(line);
    }
    Ok(cells)
}

/// The columns parsed: numbers into the table (the time column into its
/// time), any column with a cell that is not a number kept as text.
fn columns(
    names: &[String],
    cells: &Cells,
    time_idx: Option<usize>,
    path: &Path,
) -> Result<(Table, Vec<TextColumn>)> {
    let mut table = Table::default();
    let mut text_columns = Vec::new();
    let rows = cells.rows();
    for (c, name) in names.iter().enumerate() {
        let mut values = Vec::with_capacity(rows);
        let mut bad = None;
        for r in 0..rows {
            let s = cells.get(r, c);
            match if s.is_empty() {
                Some(f64::NAN)
            } else {
                parse_number(s)
            } {
                Some(v) => values.push(v),
                None => {
                    bad = Some(r);
                    break;
                }
            }
        }
        if let Some(bad) = bad {
            if Some(c) == time_idx {
                return Err(Error::content(
                    path,
                    Place::Line(cells.row_lines[bad]),
                    name.clone(),
                    format!("`{}` is not a number", cells.get(bad, c)),
                ));
            }
            let text = (0..rows).map(|r| cells.get(r, c).to_owned()).collect();
            text_columns.push((name.clone(), text));
            continue;
        }
        if Some(c) == time_idx {
            table.time = values;
        } else {
            table.columns.push(name.clone());
            table.data.push(values);
        }
    }
    Ok((table, text_columns))
}

/// A column kept as text: its name and its cells.
pub type TextColumn = (String, Vec<String>);

/// Maps a byte offset to its 1-based line.
struct LineIndex<'a>(&'a dyn Fn(u64) -> u64);

fn csv_error(path: &Path, e: csv::Error, lines: &LineIndex<'_>) -> Error {
    let place = e
        .position()
        .map(|p| Place::Line((lines.0)(p.byte())))
        .unwrap_or(Place::File);
    let msg = match e.kind() {
        csv::ErrorKind::Utf8 { .. } => "not UTF-8 text".to_owned(),
        _ => e.to_string(),
    };
    Error::content(path, place, "", format!("CSV: {msg}"))
}

/// Writes `table` as a EUROBENCH CSV file, atomically. Refuses missing or
/// non-finite values, and rows that are not in strictly increasing time.
pub fn write_csv(path: &Path, table: &Table) -> Result<()> {
    if table.columns.len() != table.data.len() {
        return Err(Error::Usage(format!(
            "{}: {} column names for {} columns",
            path.display(),
            table.columns.len(),
            table.data.len()
        )));
    }
    let mut out = String::with_capacity(table.len() * (table.columns.len() + 1) * 12 + 64);
    out.push_str(names::TIME);
    for c in &table.columns {
        out.push(';');
        out.push_str(c);
    }
    out.push('\n');
    for i in 0..table.len() {
        let t = table.time[i];
        if !t.is_finite() || (i > 0 && t <= table.time[i - 1]) {
            return Err(Error::content(
                path,
                Place::Record(i),
                names::TIME,
                format!(
                    "refusing to write time {} (not finite or not increasing)",
                    fmt_f64(t)
                ),
            ));
        }
        push_f64(&mut out, t);
        for (c, col) in table.data.iter().enumerate() {
            let v = *col.get(i).ok_or_else(|| {
                Error::content(
                    path,
                    Place::Record(i),
                    table.columns[c].clone(),
                    "column too short",
                )
            })?;
            if !v.is_finite() {
                return Err(Error::content(
                    path,
                    Place::Record(i),
                    table.columns[c].clone(),
                    format!("refusing to write {}", fmt_f64(v)),
                ));
            }
            out.push(';');
            push_f64(&mut out, v);
        }
        out.push('\n');
    }
    write_atomic(path, out.as_bytes())
}

/// Names for an error message: the first 24, then how many there are in
/// all, so that a file with 10^6 columns gives a short message.
pub fn listing(names: &[String]) -> String {
    const SHOWN: usize = 24;
    if names.len() <= SHOWN {
        return names.join(", ");
    }
    format!("{}, … ({} in all)", names[..SHOWN].join(", "), names.len())
}

/// Checks that `got` is the same time grid as `want` (1 ns), naming the
/// first row that is not: a run's files share one grid (the standardized
/// format's rule).
pub fn same_time(path: &Path, want: &[f64], got: &[f64]) -> Result<()> {
    if let Some(i) = (0..want.len().max(got.len())).find(|&i| match (want.get(i), got.get(i)) {
        (Some(a), Some(b)) => (a - b).abs() > 1e-9,
        _ => true,
    }) {
        // Line 1 is the header.
        return Err(Error::content(
            path,
            Place::Line(i as u64 + 2),
            names::TIME,
            format!(
                "the run's files must share one time grid; phase.csv has {} rows{}",
                want.len(),
                want.get(i)
                    .map_or(String::new(), |t| format!(", and time {t} on this row"))
            ),
        ));
    }
    Ok(())
}
