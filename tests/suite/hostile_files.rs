//! Hostile files, third round: no size read from a file allocates blindly.
//! A sparse file that claims more than the limit is an error naming it,
//! before anything is allocated; a table wider than the column limit is
//! an error naming its header line; a wide table of short cells is read
//! within a small stated factor of its size.

use exobench::budget::{FILE_BYTES, TABLE_COLUMNS};
use exobench::format::{read_csv, TimeColumn};

use super::common::tmp;
use super::counting::measure;

/// A sparse file of `len` bytes: it claims the size, holds nothing.
fn sparse(path: &std::path::Path, len: u64) {
    std::fs::File::create(path).unwrap().set_len(len).unwrap();
}

#[test]
fn a_sparse_file_past_the_limit_is_refused_before_it_is_read() {
    let dir = tmp();
    let p = dir.path().join("subject_01_cond_02_run_01_phase.csv");
    sparse(&p, 2 * FILE_BYTES);
    let (r, cost) = measure(|| read_csv(&p, TimeColumn::Required));
    let e = r.unwrap_err().to_string();
    assert!(
        e.contains("_phase.csv") && e.contains("over the limit"),
        "{e}"
    );
    assert!(cost.peak < 1 << 20, "{cost:?}");
    // The command line says so too, with its error status (not an abort).
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .args(["check"])
        .arg(dir.path())
        .output()
        .unwrap();
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        matches!(out.status.code(), Some(1) | Some(3)),
        "{:?} {said}",
        out.status
    );
    assert!(said.contains("over the limit"), "{said}");
}

/// `columns` columns of one-digit cells, `rows` rows, `;`-separated.
fn wide(columns: usize, rows: usize) -> String {
    let header: Vec<String> = std::iter::once("time".to_owned())
        .chain((1..columns).map(|c| format!("c{c}")))
        .collect();
    let mut s = header.join(";");
    s.push('\n');
    for r in 0..rows {
        s.push_str(&r.to_string());
        for _ in 1..columns {
            s.push_str(";0");
        }
        s.push('\n');
    }
    s
}

#[test]
fn a_table_wider_than_the_limit_is_refused_and_a_wide_one_is_read_in_bounded_memory() {
    let dir = tmp();
    let p = dir.path().join("too_wide.csv");
    std::fs::write(&p, wide(TABLE_COLUMNS + 1, 2)).unwrap();
    let e = read_csv(&p, TimeColumn::Required).unwrap_err().to_string();
    assert!(e.contains("too_wide.csv") && e.contains("columns"), "{e}");
    // As wide as allowed: memory within 10 times the file (the stated factor).
    let p = dir.path().join("wide.csv");
    let text = wide(TABLE_COLUMNS, 200);
    std::fs::write(&p, &text).unwrap();
    let (f, cost) = measure(|| read_csv(&p, TimeColumn::Required).unwrap());
    assert_eq!(f.table.columns.len(), TABLE_COLUMNS - 1);
    assert_eq!(f.table.time.len(), 200);
    let size = text.len() as u64;
    assert!(
        cost.peak <= 10 * size,
        "peak {} for {size} bytes",
        cost.peak
    );
}
