//! Text from submissions in the tables exobench writes: escaped, so no
//! field can add a row or a column, or markup.

use std::borrow::Cow;

/// A field of a `;`-separated table: quoted (RFC 4180, with `;` as the
/// separator) when it holds a separator, a quote or a line break, and
/// guarded with a leading `'` when a spreadsheet would take it for a
/// formula (it begins with `=`, `+`, `-`, `@`, a tab or a carriage return).
pub fn csv_field(s: &str) -> Cow<'_, str> {
    let formula = s.starts_with(['=', '+', '-', '@', '\t', '\r']);
    if formula || s.contains([';', '"', '\n', '\r']) {
        let guard = if formula { "'" } else { "" };
        Cow::Owned(format!("\"{guard}{}\"", s.replace('"', "\"\"")))
    } else {
        Cow::Borrowed(s)
    }
}

/// `s` with `<`, `>` and `&` as entities, which start or end markup in
/// HTML, Markdown and XML alike, and every other character as `rest`
/// writes it.
fn escaped(s: &str, rest: impl Fn(char, &mut String)) -> String {
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            c => rest(c, &mut out),
        }
    }
    out
}

/// A Markdown table cell: HTML's `<`, `>`, `&` as entities, every other
/// ASCII punctuation character backslash-escaped (so no link, image,
/// emphasis, code span, autolink or extended autolink — `https\://`,
/// `www\.` — can be made of it), line breaks as spaces.
pub fn md_cell(s: &str) -> String {
    escaped(s, |c, out| match c {
        '\n' | '\r' => out.push(' '),
        c if c.is_ascii_punctuation() => {
            out.push('\\');
            out.push(c);
        }
        c => out.push(c),
    })
}

/// Text inside an XML element or a quoted attribute (an SVG's `<title>`,
/// `<desc>`): `<`, `>`, `&` and both quotes as entities, control
/// characters other than tab and line breaks dropped (XML 1.0 has none).
pub fn xml_text(s: &str) -> String {
    escaped(s, |c, out| match c {
        '"' => out.push_str("&quot;"),
        '\'' => out.push_str("&apos;"),
        '\t' | '\n' | '\r' => out.push(c),
        c if c.is_control() => {}
        c => out.push(c),
    })
}

/// Text for a Markdown code span inside a table cell: inside one nothing
/// is markup, and escapes are not read, so only the table's `|` is escaped
/// and a backtick, which would end the span, becomes `'`.
pub fn md_code(s: &str) -> String {
    s.replace('|', "\\|")
        .replace('`', "'")
        .replace(['\n', '\r'], " ")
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
    if let Some(c) = s.chars().find(|&c| is_format(c)) {
        return Err(format!(
            "`{}` has a format character (U+{:04X}: a direction override, an \
             isolate or an invisible one), which would change how others' text reads",
            s.escape_debug(),
            u32::from(c)
        ));
    }
    if s.chars().count() > max {
        return Err(format!("longer than {max} characters"));
    }
    Ok(())
}

/// Unicode's format characters (General_Category Cf, Unicode 15.1): bidi
/// overrides and isolates, zero-width joiners and spaces, tags. Twenty
/// ranges, so a table here rather than a Unicode-data crate in every build.
const FORMAT: [(u32, u32); 21] = [
    (0x00AD, 0x00AD),
    (0x0600, 0x0605),
    (0x061C, 0x061C),
    (0x06DD, 0x06DD),
    (0x070F, 0x070F),
    (0x0890, 0x0891),
    (0x08E2, 0x08E2),
    (0x180E, 0x180E),
    (0x200B, 0x200F),
    (0x202A, 0x202E),
    (0x2060, 0x2064),
    (0x2066, 0x206F),
    (0xFEFF, 0xFEFF),
    (0xFFF9, 0xFFFB),
    (0x110BD, 0x110BD),
    (0x110CD, 0x110CD),
    (0x13430, 0x1343F),
    (0x1BCA0, 0x1BCA3),
    (0x1D173, 0x1D17A),
    (0xE0001, 0xE0001),
    (0xE0020, 0xE007F),
];

/// Whether `c` is a format character (General_Category Cf).
pub fn is_format(c: char) -> bool {
    let c = u32::from(c);
    FORMAT.iter().any(|&(a, b)| (a..=b).contains(&c))
}
