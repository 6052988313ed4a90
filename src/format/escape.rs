//! Text from submissions in the tables exobench writes: escaped, so no
//! field can add a row or a column, or markup.

use std::borrow::Cow;

/// A field of a `;`-separated table: quoted (RFC 4180, with `;` as the
/// separator) when it holds a separator, a quote or a line break.
pub fn csv_field(s: &str) -> Cow<'_, str> {
    if s.contains([';', '"', '\n', '\r']) {
        Cow::Owned(format!("\"{}\"", s.replace('"', "\"\"")))
    } else {
        Cow::Borrowed(s)
    }
}

/// A Markdown table cell: `|`, backticks and HTML's `<`, `>`, `&` escaped,
/// line breaks as spaces.
pub fn md_cell(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '|' => out.push_str("\\|"),
            '`' => out.push_str("\\`"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '\n' | '\r' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// Whether `s` is one line of printable text (no control characters), at
/// most `max` characters: what a manifest's free-text fields must be.
pub fn one_line(s: &str, max: usize) -> Result<(), String> {
    if let Some(c) = s.chars().find(|c| c.is_control()) {
        return Err(format!(
            "`{}` has a control character ({:?}): one line of text",
            s.escape_debug(),
            c
        ));
    }
    if s.chars().count() > max {
        return Err(format!("longer than {max} characters"));
    }
    Ok(())
}
