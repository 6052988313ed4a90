//! HTML pages from compile-time templates (`maud`): the layout every page
//! shares, sortable tables, and a Markdown report as a page.
//!
//! Every text goes through maud's escaping; nothing here joins HTML by
//! hand. Pages work opened from disk: every link is relative, the style
//! sheet and the sorting script are files beside the pages
//! ([`STYLE`], [`SCRIPT`]), and nothing is fetched from a network.

use maud::{html, Markup, PreEscaped, DOCTYPE};

/// The style sheet every page links (`style.css` at the site's root).
pub const STYLE: &str = include_str!("html/style.css");
/// The script that sorts a table by the column whose header is clicked
/// (`sort.js` at the site's root).
pub const SCRIPT: &str = include_str!("html/sort.js");
/// The style sheet's file name.
pub const STYLE_FILE: &str = "style.css";
/// The script's file name.
pub const SCRIPT_FILE: &str = "sort.js";

/// A page: `title`, `body`, at `depth` folders below the site's root (its
/// links to the style sheet, the script and the index go up that many),
/// with `footer` at its foot; `nav`: a link to the site's index heads it.
pub fn page(title: &str, depth: usize, nav: bool, footer: Markup, body: Markup) -> String {
    let up = "../".repeat(depth);
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) " · exobench" }
                link rel="stylesheet" href={ (up) (STYLE_FILE) };
            }
            body {
                header {
                    @if nav { nav { a href={ (up) "index.html" } { "exobench results" } } }
                    @else { "exobench" }
                }
                main {
                    h1 { (title) }
                    (body)
                }
                footer { (footer) }
                script src={ (up) (SCRIPT_FILE) } {}
            }
        }
    }
    .into_string()
}

/// One cell of a [`Table`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cell {
    /// What it shows.
    pub text: String,
    /// What it sorts by (`data-v`), when not its text: a number's full
    /// digits, empty for a value that is not a number (sorted last).
    pub sort: Option<String>,
    /// A relative link.
    pub link: Option<String>,
}

impl Cell {
    /// A cell of text.
    pub fn text(t: impl Into<String>) -> Cell {
        Cell {
            text: t.into(),
            ..Cell::default()
        }
    }

    /// A number: shown with 4 significant digits, sorted by all of them;
    /// not a number shows as "—" and sorts last.
    pub fn number(v: f64) -> Cell {
        Cell {
            text: short(v),
            sort: Some(if v.is_finite() {
                crate::format::number::fmt_f64(v)
            } else {
                String::new()
            }),
            link: None,
        }
    }

    /// A count.
    pub fn count(n: usize) -> Cell {
        Cell {
            text: n.to_string(),
            sort: Some(n.to_string()),
            link: None,
        }
    }

    /// A link.
    pub fn link(t: impl Into<String>, href: impl Into<String>) -> Cell {
        Cell {
            text: t.into(),
            sort: None,
            link: Some(href.into()),
        }
    }
}

/// A number as a reader wants it: 4 significant digits (no exponent
/// within 1e-3 … 1e6), "—" when it is not a number.
pub fn short(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e6).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A table whose columns sort when their header is clicked.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Its `class` besides `sortable`, for tests and styles.
    pub class: String,
    /// Column headers.
    pub head: Vec<String>,
    /// Rows of cells, as many as headers.
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// The table's markup.
    pub fn markup(&self) -> Markup {
        html! {
            table class={ "sortable " (self.class) } {
                thead { tr { @for h in &self.head { th scope="col" { (h) } } } }
                tbody {
                    @for row in &self.rows {
                        tr {
                            @for c in row {
                                td data-v=[c.sort.as_deref()] {
                                    @if let Some(href) = &c.link {
                                        a href=(href) { (c.text) }
                                    } @else {
                                        (c.text)
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// A Markdown document (exobench's own reports) as a page: CommonMark
/// with tables, rendered by `pulldown-cmark`, any raw HTML in it shown as
/// text, so a protocol's or a lab's words cannot become markup. Its first
/// line, a `# ` heading, is the page's title.
pub fn markdown_page(md: &str, footer: Markup) -> String {
    use pulldown_cmark::{Event, Options, Parser};
    let (title, md) = match md.strip_prefix("# ") {
        Some(rest) => rest.split_once('\n').unwrap_or((rest, "")),
        None => ("report", md),
    };
    let events = Parser::new_ext(md, Options::ENABLE_TABLES).map(|e| match e {
        Event::Html(t) | Event::InlineHtml(t) => Event::Text(t),
        e => e,
    });
    let mut body = String::new();
    pulldown_cmark::html::push_html(&mut body, events);
    // The renderer's output: its text escaped by pulldown-cmark itself.
    page(
        title.trim(),
        0,
        false,
        footer,
        html! { div class="report" { (PreEscaped(body)) } },
    )
}
