//! The text a figure carries for a reader who cannot see it: the SVG's
//! `<title>` and `<desc>`, which screen readers read and browsers show.

use super::axis::{equal_note, short};
use super::render::values;
use super::{Figure, Plot};
use crate::config::pi_definition::Direction;
use crate::format::escape::xml_text;

/// What `fig` shows, in words: the title and subtitle, the axes, then every value
/// per category and group (or each line's range), so nothing needs the
/// picture to be read.
pub fn describe(fig: &Figure) -> String {
    let mut out = String::new();
    let mut say = |s: &str| {
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(s);
    };
    say(&format!("{}.", fig.title.trim_end_matches('.')));
    if !fig.subtitle.is_empty() {
        say(&format!("{}.", fig.subtitle.trim_end_matches('.')));
    }
    let better = match fig.better {
        Some(Direction::Higher) => ", higher is better",
        Some(Direction::Lower) => ", lower is better",
        None => "",
    };
    say(&format!("y: {}{better}; x: {}.", fig.y_label, fig.x_label));
    if let Some(note) = equal_note(values(&fig.plot)) {
        say(&note);
    }
    let interval = |i: Option<(f64, f64)>| match i {
        Some((lo, hi)) => format!(" [{}, {}]", short(lo), short(hi)),
        None => String::new(),
    };
    match &fig.plot {
        Plot::Dots(d) => {
            for (i, c) in d.categories.iter().enumerate() {
                let id = if c.id.is_empty() || c.id == c.label {
                    String::new()
                } else {
                    format!(" ({})", c.id)
                };
                let vals: Vec<String> = d
                    .groups
                    .iter()
                    .filter_map(|g| {
                        let p = g.points.get(i).copied().flatten()?;
                        Some(format!(
                            "{} {}{}",
                            g.name,
                            short(p.value),
                            interval(p.interval)
                        ))
                    })
                    .collect();
                let vals = if vals.is_empty() {
                    "no values".to_owned()
                } else {
                    vals.join(", ")
                };
                say(&format!("{}{id}: {vals}.", c.label));
            }
        }
        Plot::Strip(s) => {
            for (i, c) in s.categories.iter().enumerate() {
                let vals: Vec<String> = s
                    .groups
                    .iter()
                    .map(|g| {
                        let v: Vec<String> = g
                            .values
                            .get(i)
                            .map(|v| v.iter().map(|x| short(*x)).collect())
                            .unwrap_or_default();
                        format!(
                            "{}: {}",
                            g.name,
                            if v.is_empty() {
                                "none".into()
                            } else {
                                v.join(", ")
                            }
                        )
                    })
                    .collect();
                say(&format!("{} ({}): {}.", c.label, c.id, vals.join("; ")));
            }
        }
        Plot::Lines(l) => {
            for s in &l.series {
                let ys = s.points.iter().map(|p| p.1).filter(|v| v.is_finite());
                let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
                let xs = (s.points.first().map(|p| p.0), s.points.last().map(|p| p.0));
                match (lo.is_finite(), xs) {
                    (true, (Some(a), Some(b))) => say(&format!(
                        "{}: from x {} to {}, y between {} and {}.",
                        s.name,
                        short(a),
                        short(b),
                        short(lo),
                        short(hi)
                    )),
                    _ => say(&format!("{}: no values.", s.name)),
                }
            }
            for m in &l.marks {
                say(&format!("{} at x {}.", m.label, short(m.x)));
            }
        }
    }
    out
}

/// `svg` with `fig`'s `<title>` and `<desc>` as the root element's first
/// children, and `role="img"`, so it is announced as one image with them.
pub(super) fn accessible(svg: &str, fig: &Figure) -> String {
    let Some(open) = svg.find("<svg") else {
        return svg.to_owned();
    };
    let Some(end) = svg[open..].find('>').map(|e| open + e) else {
        return svg.to_owned();
    };
    let self_closing = svg[..end].ends_with('/');
    let head = &svg[..if self_closing { end - 1 } else { end }];
    let mut out = String::with_capacity(svg.len() + 512);
    out.push_str(head);
    out.push_str(" role=\"img\" aria-labelledby=\"fig-title fig-desc\">");
    out.push_str(&format!(
        "<title id=\"fig-title\">{}</title><desc id=\"fig-desc\">{}</desc>",
        xml_text(&fig.title),
        xml_text(&describe(fig))
    ));
    if self_closing {
        out.push_str("</svg>");
    }
    out.push_str(&svg[end + 1..]);
    out
}
