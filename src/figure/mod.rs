//! Every figure exobench draws (plotters: SVG for the pages, PNG beside it
//! for the reports), from one description of what it shows.
//!
//! A caller says what is plotted, in the reader's words, and this module
//! decides how: [`Plot::Dots`] for values per category (a dot per group
//! and category, its 95 % interval as a whisker, no line between two
//! categories), [`Plot::Strip`] for every subject's value per category,
//! [`Plot::Lines`] only where x is continuous (time). Every figure gets the
//! same colour-blind-safe palette (Okabe and Ito), a marker shape or a dash
//! pattern per group as well as a colour, a y axis that says which way is
//! better, a readable range and a note when the values are all equal, and
//! an SVG `<title>` and `<desc>` (its alt text: what is shown, per
//! category and group, with the values).
//!
//! Read `mod.rs` for the description, then `axis.rs` (ranges and ticks),
//! `style.rs` (palette, markers, dashes), `render.rs` (the drawing) and
//! `describe.rs` (the text a figure carries). A figure reads from JSON too
//! (its fields by name, `plot` as `{"dots": …}`), as the golden tests'
//! inputs do.

mod axis;
mod describe;
mod font;
mod render;
mod style;

use std::path::{Path, PathBuf};

pub use axis::equal_note;
pub use describe::describe;
pub use font::font;

use serde::Deserialize;

use crate::config::pi_definition::Direction;
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;

/// One figure: what it shows and how it is labelled.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figure {
    /// What is shown, e.g. "Transition peak torque rate per condition".
    pub title: String,
    /// What is aggregated over whom and what the whiskers are, e.g. "mean
    /// over 4 subjects; whiskers: 95 % t interval of the mean".
    pub subtitle: String,
    /// The x axis's label.
    pub x_label: String,
    /// The quantity on the y axis and its unit (see [`quantity`]).
    pub y_label: String,
    /// Which way is better, when the quantity is ranked.
    pub better: Option<Direction>,
    /// What is drawn.
    pub plot: Plot,
}

/// What a figure draws.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Plot {
    /// A value per group and category, with its interval.
    Dots(Dots),
    /// Every value (each subject's) per group and category.
    Strip(Strip),
    /// Lines over a continuous x.
    Lines(Lines),
}

/// A category of the x axis: the reader's label, and its id for the
/// footnote (empty when the label is all there is).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Category {
    /// What the reader sees, e.g. "FSM, 1 km/h, treadmill".
    pub label: String,
    /// The id it stands for, e.g. "02".
    pub id: String,
}

/// Values per group and category.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dots {
    /// The x axis.
    pub categories: Vec<Category>,
    /// The groups, side by side within each category.
    pub groups: Vec<DotGroup>,
}

/// One group's value at each category (`None`: it has none there).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DotGroup {
    /// Its name in the legend.
    pub name: String,
    /// One per category, in the categories' order.
    pub points: Vec<Option<Dot>>,
}

/// A value and its interval.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dot {
    /// The value (a mean).
    pub value: f64,
    /// Its interval's ends, when it has one.
    pub interval: Option<(f64, f64)>,
}

/// Every value per group and category.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Strip {
    /// The x axis.
    pub categories: Vec<Category>,
    /// The groups, side by side within each category.
    pub groups: Vec<StripGroup>,
}

/// One group's values at each category.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripGroup {
    /// Its name in the legend.
    pub name: String,
    /// One list per category, in the categories' order.
    pub values: Vec<Vec<f64>>,
}

/// Lines over a continuous x.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lines {
    /// The lines.
    pub series: Vec<Line>,
    /// Vertical marks at moments of note (e.g. "assistance starts").
    pub marks: Vec<Mark>,
}

/// One line.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    /// Its name in the legend.
    pub name: String,
    /// (x, y) in order of x.
    pub points: Vec<(f64, f64)>,
    /// Whether each sample is marked too (a few samples, read one by one).
    pub markers: bool,
}

/// A vertical mark.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mark {
    /// Where.
    pub x: f64,
    /// What happens there.
    pub label: String,
}

/// A quantity's axis label: its name with underscores as spaces, and its
/// unit in brackets unless it is none (`1`, empty).
pub fn quantity(name: &str, unit: &str) -> String {
    let name = name.replace('_', " ");
    match unit.trim() {
        "" | "1" | "-" => name,
        u => format!("{name} ({u})"),
    }
}

/// The size of every figure, in pixels.
pub const SIZE: (u32, u32) = (960, 540);

/// `fig` as SVG text, with its `<title>` and `<desc>`; `path` names the
/// file it is for in errors.
pub fn svg(fig: &Figure, path: &Path) -> Result<String> {
    font().map_err(|why| Error::in_field(path, "", why))?;
    let mut svg = String::new();
    render::plot(
        plotters::prelude::SVGBackend::with_string(&mut svg, SIZE),
        fig,
    )
    .map_err(|e| Error::in_field(path, "", format!("cannot draw: {e}")))?;
    Ok(describe::accessible(&svg, fig))
}

/// Draws `fig` as `<stem>.svg` and `<stem>.png` (each written under a
/// temporary name and renamed); the files written.
pub fn draw(fig: &Figure, stem: &Path) -> Result<Vec<PathBuf>> {
    let (w, h) = SIZE;
    let svg_path = stem.with_extension("svg");
    write_atomic(&svg_path, svg(fig, &svg_path)?.as_bytes())?;
    let png_path = stem.with_extension("png");
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    render::plot(
        plotters::prelude::BitMapBackend::with_buffer(&mut rgb, (w, h)),
        fig,
    )
    .map_err(|e| Error::in_field(&png_path, "", format!("cannot draw: {e}")))?;
    write_atomic(
        &png_path,
        &encode_png(&rgb, w, h)
            .map_err(|e| Error::in_field(&png_path, "", format!("cannot encode: {e}")))?,
    )?;
    Ok(vec![png_path, svg_path])
}

/// An RGB buffer as PNG bytes (the `png` crate alone: plotters' own encoder
/// brings the whole `image` crate, JPEG and BMP included).
fn encode_png(rgb: &[u8], w: u32, h: u32) -> std::result::Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(rgb)?;
    Ok(out)
}
