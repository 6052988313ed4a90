//! Figures for the reports (plotters): line charts as PNG and SVG.
//!
//! Text needs a TrueType font; plotters' pure-Rust `ab_glyph` renderer is
//! used so nothing links against the system's font libraries. The font is
//! read at run time from `EXOBENCH_FONT` or the usual places of DejaVu Sans
//! and Liberation Sans; without one, [`draw`] says so and writes nothing,
//! and the report lists the figures it could not draw.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// (x, y) points in order.
    pub points: Vec<(f64, f64)>,
    /// How its points are drawn.
    pub style: Style,
}

/// How a series' points are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A line through them.
    Line,
    /// A line, and a marker at each (for categories).
    LineAndMarkers,
    /// Small markers only (a strip of values).
    Markers,
}

/// A line chart.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Names of the x axis's categories, at x = 0, 1, …; empty for a
    /// numeric axis.
    pub x_categories: Vec<String>,
    /// The lines.
    pub series: Vec<Series>,
}

const FONT_PATHS: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Registers a font with plotters once; the path used, or why none.
pub fn font() -> std::result::Result<&'static Path, &'static str> {
    static FONT: OnceLock<std::result::Result<PathBuf, &'static str>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = std::env::var_os("EXOBENCH_FONT")
            .map(PathBuf::from)
            .into_iter()
            .chain(FONT_PATHS.iter().map(PathBuf::from))
            .collect();
        for p in candidates {
            if let Ok(bytes) = std::fs::read(&p) {
                // plotters keeps fonts for the whole process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(p);
                }
            }
        }
        Err("no TrueType font found (set EXOBENCH_FONT to a .ttf file)")
    })
    .as_ref()
    .map(PathBuf::as_path)
    .map_err(|e| *e)
}

const COLORS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

fn plot<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    c: &Chart,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let pts = c
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    (x0, x1) = if c.x_categories.is_empty() {
        span(x0, x1)
    } else {
        (-0.5, c.x_categories.len() as f64 - 0.5)
    };
    (y0, y1) = span(y0, y1);
    let pad = 0.05 * (y1 - y0);
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&c.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .x_labels(c.x_categories.len().max(10))
        .x_label_formatter(&|v| x_tick(c, *v))
        .y_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in c.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        if s.style == Style::Markers {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&p| Circle::new(p, 3, color.mix(0.6).filled())),
                )
                .map_err(|e| e.to_string())?
                .label(&s.name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
            continue;
        }
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(&s.name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        if s.style == Style::LineAndMarkers {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(|e| e.to_string())?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// An axis tick's text: short, and never "-0" for a zero that rounding
/// left negative.
fn tick(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

/// An x tick's text: the category at an integer position (none between),
/// else the number.
fn x_tick(c: &Chart, v: f64) -> String {
    if c.x_categories.is_empty() {
        return tick(v);
    }
    let i = v.round();
    if (v - i).abs() > 1e-6 || i < 0.0 {
        return String::new();
    }
    c.x_categories.get(i as usize).cloned().unwrap_or_default()
}

/// An axis range: [lo, hi] widened by one around a single value, [0, 1]
/// without values.
fn span(lo: f64, hi: f64) -> (f64, f64) {
    if !lo.is_finite() || !hi.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    }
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

const SIZE: (u32, u32) = (900, 500);

/// `chart` as SVG text; `path` names the file it is for in errors.
pub fn svg(chart: &Chart, path: &Path) -> Result<String> {
    font().map_err(|why| Error::in_field(path, "", why))?;
    let mut svg = String::new();
    plot(
        SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(),
        chart,
    )
    .map_err(|e| Error::in_field(path, "", format!("cannot draw: {e}")))?;
    Ok(svg)
}

/// Draws `chart` as `<stem>.png` and `<stem>.svg` (each written under a
/// temporary name and renamed); the files written.
pub fn draw(chart: &Chart, stem: &Path) -> Result<Vec<PathBuf>> {
    let (w, h) = SIZE;
    let svg_path = stem.with_extension("svg");
    write_atomic(&svg_path, svg(chart, &svg_path)?.as_bytes())?;
    let png_path = stem.with_extension("png");
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    plot(
        BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area(),
        chart,
    )
    .map_err(|e| Error::in_field(&png_path, "", format!("cannot draw: {e}")))?;
    write_atomic(
        &png_path,
        &encode_png(&rgb, w, h)
            .map_err(|e| Error::in_field(&png_path, "", format!("cannot encode: {e}")))?,
    )?;
    Ok(vec![png_path, svg_path])
}
